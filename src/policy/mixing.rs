//! Who flies a recorded tick: the pilot, a seeded perturbation that the pilot then has to
//! correct, or a student: mixed with the pilot by β, with the pilot taking over near a
//! collision (DAgger), or flying every tick until the pilot takes over as a person would
//! (human-gated DAgger). [`super::recorder::Recorder`] writes what this chooses.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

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

/// A policy being trained that flies while the pilot watches.
pub struct Student {
    /// The student.
    pub policy: Box<dyn Policy>,
    /// When the pilot flies instead.
    pub gate: Gate,
    /// The body clearance below which the pilot takes over, metres.
    pub takeover_clearance: f32,
}

/// When the pilot flies instead of the [`Student`].
#[derive(Debug, Clone)]
pub enum Gate {
    /// DAgger: on a tick with probability β (0–1), and on every tick the body clearance is
    /// below the takeover clearance, at once. The pilot labels every frame.
    Mixed {
        /// Chance that the pilot's own command is flown on a tick, 0–1.
        beta: f32,
    },
    /// Human-gated DAgger (Kelly et al. 2019): the student flies every tick until the
    /// clearance has been below the takeover clearance for a person's reaction delay,
    /// [`PERSON_DELAY_S`]. The pilot then flies until the clearance is back to twice the
    /// takeover clearance and at least [`PERSON_HOLD_S`] have passed, and hands back.
    Person,
    /// Human-gated DAgger with a real person (`play --student`): the pilot flies every tick
    /// the flag is set (the play mode sets it while a turn or the take-over input is held).
    Hand(Arc<AtomicBool>),
}

/// How long a person watching the student takes to react to a danger, seconds: within
/// `human-sim`'s reaction delays (0.20–0.35 s, see [`super::human_sim`]).
pub const PERSON_DELAY_S: f64 = 0.3;

/// The least time a person keeps control once they have taken it, seconds.
pub const PERSON_HOLD_S: f64 = 1.0;

/// Chooses the flown command of each tick from the pilot's label, perturbations and an
/// optional student.
pub struct Mixer {
    perturbations: Perturbations,
    rng: ChaCha8Rng,
    forced: Option<(Command, f64)>,
    student: Option<Student>,
    /// Human gate: since when the clearance has been low, and since when the pilot flies.
    danger_since: Option<f64>,
    took_over_at: Option<f64>,
}

impl Mixer {
    /// Perturbations seeded by `seed`; no student.
    pub fn new(perturbations: Perturbations, seed: u64) -> Self {
        Self {
            perturbations,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x7E57_0000_0000_0003),
            forced: None,
            student: None,
            danger_since: None,
            took_over_at: None,
        }
    }

    /// The same mixer with `student` flying instead of the pilot.
    pub fn with_student(mut self, student: Student) -> Self {
        self.student = Some(student);
        self
    }

    /// Whether a person gates the student, so that only takeover frames carry the pilot's
    /// commands ([`crate::dataset::Labelled::Takeovers`]).
    pub fn person_gated(&self) -> bool {
        self.student
            .as_ref()
            .is_some_and(|s| matches!(s.gate, Gate::Person | Gate::Hand(_)))
    }

    /// The student's probabilities behind its last decision, if it has a student that gives
    /// them ([`Policy::probabilities`]).
    pub fn student_probabilities(&self) -> Option<[f32; 3]> {
        self.student.as_ref()?.policy.probabilities()
    }

    /// With a person gating the student, whether they fly this tick; `None` for DAgger's
    /// gate.
    fn person_at_the_keys(
        &mut self,
        gate: &Gate,
        now: f64,
        clearance: f32,
        takeover: f32,
    ) -> Option<bool> {
        match gate {
            Gate::Person => Some(self.person_takes_over(now, clearance, takeover)),
            Gate::Hand(held) => Some(held.load(Ordering::Relaxed)),
            Gate::Mixed { .. } => None,
        }
    }

    /// Whether a person watching takes over (or keeps control) now, at `now` seconds with
    /// the body clearance `clearance` metres.
    fn person_takes_over(&mut self, now: f64, clearance: f32, takeover: f32) -> bool {
        let low = clearance < takeover;
        self.danger_since = match (low, self.danger_since) {
            (false, _) => None,
            (true, since) => since.or(Some(now)),
        };
        // Times are whole ticks apart; the margin keeps float sums from missing one.
        let lasted = |since: f64, span: f64| now - since + 1e-6 >= span;
        if let Some(since) = self.took_over_at {
            let settled = clearance >= 2.0 * takeover && lasted(since, PERSON_HOLD_S);
            if !settled {
                return true;
            }
            self.took_over_at = None;
        }
        // Seen at a tick, acted on at the first tick a reaction delay later.
        let reacted = self
            .danger_since
            .is_some_and(|since| lasted(since, PERSON_DELAY_S));
        if reacted {
            self.took_over_at = Some(now);
        }
        reacted
    }

    /// The command to fly this tick, given the pilot's `label` and the body clearance
    /// (metres), and who chose it: a running perturbation, a new one, the
    /// student (unless its [`Gate`] gives the tick to the pilot), or the label.
    pub fn choose(
        &mut self,
        label: Command,
        obs: &Observation,
        clearance: f32,
    ) -> (Command, FlownBy) {
        let now = obs.time_s;
        // The student decides every tick, so its own state follows the whole flight.
        let student = self
            .student
            .as_mut()
            .map(|s| (s.policy.decide(obs), s.gate.clone(), s.takeover_clearance));
        if let Some((command, gate, takeover)) = &student
            && let Some(taken) = self.person_at_the_keys(gate, now, clearance, *takeover)
        {
            return if taken {
                (label, FlownBy::Takeover)
            } else {
                (*command, FlownBy::Student)
            };
        }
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
            Some((_, _, takeover)) if clearance < takeover => (label, FlownBy::Takeover),
            Some((_, Gate::Mixed { beta }, _)) if mix < beta => (label, FlownBy::Pilot),
            Some((command, _, _)) => (command, FlownBy::Student),
            None => (label, FlownBy::Pilot),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::observe_at_origin;
    use crate::policy::straight::Straight;

    struct Open;

    impl crate::policy::FreeSpace for Open {
        fn clearance(&self, _: [f32; 2]) -> f32 {
            f32::INFINITY
        }

        fn ray(&self, _: [f32; 2], _: [f32; 2], _: f32) -> Option<f32> {
            None
        }
    }

    /// Who flies each tick when the body clearance follows `clearances` (one per tick), the
    /// pilot labelling Left and the student flying Straight.
    fn flown_by(gate: Gate, clearances: &[f32]) -> Vec<FlownBy> {
        let no_perturbations = Perturbations {
            rate_hz: 0.0,
            ..Perturbations::default()
        };
        let mut mixer = Mixer::new(no_perturbations, 1).with_student(Student {
            policy: Box::new(Straight),
            gate,
            takeover_clearance: 0.5,
        });
        clearances
            .iter()
            .enumerate()
            .map(|(k, &c)| {
                let obs = observe_at_origin(&Open, k as f64 / DECISION_HZ as f64, 0.0);
                let (command, by) = mixer.choose(Command::Left, &obs, c);
                let expected = if by == FlownBy::Student {
                    Command::Straight
                } else {
                    Command::Left
                };
                assert_eq!(command, expected, "tick {k}: {by:?} flew {command:?}");
                by
            })
            .collect()
    }

    #[test]
    fn a_person_takes_over_late_keeps_control_and_hands_back() {
        use FlownBy::{Student as S, Takeover as T};
        // Safe for 3 ticks, in danger for 10, then clear at 0.8 m (above 0.5, below 2 × 0.5)
        // for 20 ticks, then at 1.2 m.
        let clearances: Vec<f32> = [(1.2, 3), (0.3, 10), (0.8, 20), (1.2, 20)]
            .iter()
            .flat_map(|&(c, n)| std::iter::repeat_n(c, n))
            .collect();
        let by = flown_by(Gate::Person, &clearances);
        let delay = (PERSON_DELAY_S * DECISION_HZ as f64).ceil() as usize;
        let start = 3 + delay;
        assert!(by[..start].iter().all(|&b| b == S), "{by:?}");
        // Held while the clearance is below twice the takeover's, then handed back.
        assert!(by[start..33].iter().all(|&b| b == T), "{by:?}");
        assert!(by[33..].iter().all(|&b| b == S), "{by:?}");
        // A short dip shorter than the reaction delay goes unnoticed.
        let dip: Vec<f32> = (0..20).map(|k| if k == 5 { 0.3 } else { 1.2 }).collect();
        assert!(flown_by(Gate::Person, &dip).iter().all(|&b| b == S));
        // A takeover lasts at least PERSON_HOLD_S even when the danger passes at once.
        let mut brief = vec![0.3; delay + 1];
        brief.extend([1.2; 40]);
        let by = flown_by(Gate::Person, &brief);
        let hold = (PERSON_HOLD_S * DECISION_HZ as f64).round() as usize;
        assert_eq!(by.iter().filter(|&&b| b == T).count(), hold, "{by:?}");
        // A person at the keys flies exactly while they hold the input, whatever the clearance.
        let held = Arc::new(AtomicBool::new(false));
        let mut mixer = Mixer::new(Perturbations::default(), 1).with_student(Student {
            policy: Box::new(Straight),
            gate: Gate::Hand(held.clone()),
            takeover_clearance: 0.0,
        });
        assert!(mixer.person_gated());
        let by: Vec<FlownBy> = (0..30)
            .map(|k| {
                held.store((10..20).contains(&k), Ordering::Relaxed);
                let obs = observe_at_origin(&Open, k as f64 / DECISION_HZ as f64, 0.0);
                mixer.choose(Command::Left, &obs, 0.1).1
            })
            .collect();
        let expected: Vec<FlownBy> = (0..30)
            .map(|k| if (10..20).contains(&k) { T } else { S })
            .collect();
        assert_eq!(by, expected);
        // DAgger's gate takes over at once and only while the clearance is low.
        let by = flown_by(Gate::Mixed { beta: 0.0 }, &clearances);
        assert!(by[3..13].iter().all(|&b| b == T) && by[13..].iter().all(|&b| b == S));
    }
}
