//! Episode state: the simulation clock, the rules' verdict and what is recorded per trial.

use bevy::prelude::*;
use serde::{Deserialize, Serialize};

use crate::vocab::{Command, Outcome};

/// A drone closer than this to any obstacle or wall has failed, metres (the thesis's rule).
pub const FAILURE_CLEARANCE_M: f32 = 0.05;

/// Seed of the episode's random choices (the start jitter).
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EpisodeSeed(pub u64);

/// Counts physics steps so that simulated time is exact: t = step / physics_hz.
#[derive(Resource, Debug, Clone)]
pub struct SimClock {
    /// Physics steps completed since the episode began.
    pub step: u64,
    /// Physics steps per second.
    pub physics_hz: u32,
    /// Physics steps between two decision ticks.
    pub steps_per_decision: u32,
}

impl SimClock {
    /// A clock at t = 0.
    pub fn new(physics_hz: u32, decision_hz: u32) -> Self {
        Self {
            step: 0,
            physics_hz,
            steps_per_decision: physics_hz / decision_hz,
        }
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.step as f64 / self.physics_hz as f64
    }

    /// True on the steps where policies decide and the trajectory is sampled.
    pub fn is_decision_tick(&self) -> bool {
        self.step.is_multiple_of(self.steps_per_decision as u64)
    }
}

/// One trajectory sample, taken at each decision tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Simulated time, seconds.
    pub t: f64,
    /// Position along the map, metres.
    pub x: f32,
    /// Position across the map, metres.
    pub z: f32,
    /// Heading, radians.
    pub heading: f32,
    /// The command chosen at this tick (held until the next).
    pub command: Command,
}

/// The running tally of the current episode.
#[derive(Resource, Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// `None` while the episode runs.
    pub outcome: Option<Outcome>,
    /// Simulated time when the episode ended (or now), seconds.
    pub time_s: f64,
    /// Largest x the drone's centre has reached, metres: the thesis's farthest point.
    pub farthest_x: f32,
    /// Smallest clearance between the drone's body and any obstacle or wall so far, metres
    /// (negative means interpenetration).
    pub min_clearance: f32,
    /// Clearance between the drone's body and the nearest obstacle or wall after the latest
    /// physics step, metres.
    #[serde(default = "unmeasured")]
    pub clearance: f32,
    /// Where the drone was at every decision tick.
    pub trajectory: Vec<TrajectoryPoint>,
}

impl Default for Episode {
    fn default() -> Self {
        Self {
            outcome: None,
            time_s: 0.0,
            farthest_x: f32::NEG_INFINITY,
            min_clearance: f32::INFINITY,
            clearance: f32::INFINITY,
            trajectory: Vec::new(),
        }
    }
}

fn unmeasured() -> f32 {
    f32::INFINITY
}

impl Episode {
    /// True until an outcome is decided.
    pub fn is_running(&self) -> bool {
        self.outcome.is_none()
    }
}
