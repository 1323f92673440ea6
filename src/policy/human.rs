//! The human pilot as a policy: it flies whatever command the input devices hold.

use std::sync::{Arc, Mutex};

use super::{Command, Observation, Policy};

/// Flies the command held in `input`, which the play mode's input system keeps current.
#[derive(Debug, Clone, Default)]
pub struct Human {
    /// The command the pilot is holding now.
    pub input: Arc<Mutex<Command>>,
}

impl Policy for Human {
    fn decide(&mut self, _observation: &Observation) -> Command {
        *self
            .input
            .lock()
            .expect("the input command is only ever copied")
    }
}
