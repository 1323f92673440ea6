//! The floor policy: always fly straight.

use super::{Command, Observation, Policy};

/// Holds the heading forever; the baseline every other policy must beat.
#[derive(Debug, Default, Clone)]
pub struct Straight;

impl Policy for Straight {
    fn decide(&mut self, _observation: &Observation) -> Command {
        Command::Straight
    }
}
