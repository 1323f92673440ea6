//! Who flies a recorded tick: the pilot, a seeded perturbation that the pilot then has to
//! correct, or (DAgger) a student mixed with the pilot by β, with the pilot taking over near
//! a collision. [`super::recorder::Recorder`] writes what this chooses.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Observation, Policy};
use crate::dataset::FlownBy;
use crate::vocab::{Command, DECISION_HZ};

/// How often and how long perturbations are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbations {
    /// Mean perturbations per simulated second (0 = none).
    pub rate_hz: f32,
    /// Each lasts a uniform draw from this range, seconds.
    pub duration_s: (f32, f32),
    /// A perturbation only starts while the drone's body clearance is at least this, metres,
    /// so that the pilot can still recover.
    pub min_clearance: f32,
}

impl Default for Perturbations {
    fn default() -> Self {
        Self {
            rate_hz: 0.15,
            duration_s: (0.2, 0.5),
            min_clearance: 0.8,
        }
    }
}

/// A policy being trained that flies while the pilot labels (DAgger).
pub struct Student {
    /// The student.
    pub policy: Box<dyn Policy>,
    /// Chance that the pilot's own command is flown on a tick, 0–1 (β of DAgger).
    pub beta: f32,
    /// The pilot flies while the drone's body clearance is below this, metres.
    pub takeover_clearance: f32,
}

/// Chooses the flown command of each tick from the pilot's label, perturbations and an
/// optional student.
pub struct Mixer {
    perturbations: Perturbations,
    rng: ChaCha8Rng,
    forced: Option<(Command, f64)>,
    student: Option<Student>,
}

impl Mixer {
    /// Perturbations seeded by `seed`; no student.
    pub fn new(perturbations: Perturbations, seed: u64) -> Self {
        Self {
            perturbations,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7E57_0000_0000_0003),
            forced: None,
            student: None,
        }
    }

    /// The same mixer with `student` flying instead of the pilot.
    pub fn with_student(mut self, student: Student) -> Self {
        self.student = Some(student);
        self
    }

    /// The command to fly this tick, given the pilot's `label` and the body clearance
    /// (metres), and who chose it: a running perturbation, a new one, the
    /// student (unless β or a takeover gives it to the pilot), or the label.
    pub fn choose(
        &mut self,
        label: Command,
        obs: &Observation,
        clearance: f32,
    ) -> (Command, FlownBy) {
        let now = obs.time_s;
        // The student decides every tick, so its own state follows the whole flight.
        let student = self.student.as_mut().map(|s| {
            (
                s.policy.decide(obs),
                s.beta,
                clearance < s.takeover_clearance,
            )
        });
        // Drawn every tick when a student flies, so that neither gate shifts later draws
        // (and not at all without one, so pilot-only recordings keep their draws).
        let mix = match student {
            Some(_) => self.rng.random::<f32>(),
            None => 1.0,
        };
        if let Some((command, until)) = self.forced {
            if now < until {
                return (command, FlownBy::Perturbation);
            }
            self.forced = None;
        }
        let p = self.perturbations;
        let chance = p.rate_hz / DECISION_HZ as f32;
        // Draw every tick, so that the clearance gate does not shift later draws.
        let draw = self.rng.random::<f32>();
        if draw < chance && clearance >= p.min_clearance {
            let command = if self.rng.random::<bool>() {
                Command::Left
            } else {
                Command::Right
            };
            let (lo, hi) = p.duration_s;
            let length = if hi > lo {
                self.rng.random_range(lo..hi)
            } else {
                lo
            };
            self.forced = Some((command, now + length as f64));
            return (command, FlownBy::Perturbation);
        }
        match student {
            Some((_, _, true)) => (label, FlownBy::Takeover),
            Some((_, beta, false)) if mix < beta => (label, FlownBy::Pilot),
            Some((command, _, false)) => (command, FlownBy::Student),
            None => (label, FlownBy::Pilot),
        }
    }
}
