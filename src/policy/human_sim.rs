//! A human-like scripted pilot: it decides as the [`Teacher`] does, but as a person at a
//! keyboard would carry it out. It reacts late, holds keys for several frames, sometimes
//! turns late or holds a turn too long, and differs from one person to the next by a seed.
//!
//! The figures it draws from (LEARNING-NOTES.md, "Learning from people"):
//! - **Reaction delay.** Simple visual reaction time is about 0.19 s, and choice reaction time
//!   grows by about 0.155 s per bit of choice (Hick's law). Choosing among three keys, plus
//!   "no change", is two bits: about 0.35 s. A pilot who watches obstacles come is partly
//!   anticipating, so each person's delay is drawn between the two, 0.20–0.35 s.
//! - **Key holds.** Hold times are skewed (log-normal fits), so every press lasts at least a
//!   log-normal draw around the person's median hold of 0.15–0.30 s (σ = 0.5 in log space).
//! - **Errors.** A person sometimes starts a turn late (a lapse of 0.2–0.8 s, at a rate of
//!   5–15 % of turns, which past the point of no return is a missed turn) and sometimes holds
//!   a turn on past the moment to let go (over-correction, 0.1–0.4 s at a rate of 10–25 % of
//!   turns).
//!
//! The person's traits come from the seed alone (`human-sim:seed=S`); the moments of their
//! errors also vary from episode to episode, seeded by where the episode starts, as a person
//! differs from one pass to the next.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::teacher::{Teacher, TeacherConfig};
use super::{Observation, Policy};
use crate::vocab::{Command, DECISION_HZ};

/// One simulated person: how late and how long they press, and how often they err.
#[derive(Debug, Clone, PartialEq)]
pub struct Person {
    /// Reaction delay, seconds: the pilot acts on what the teacher would have chosen this long
    /// ago (rounded to whole decision ticks).
    pub delay_s: f32,
    /// Median of the shortest time a press is held, seconds.
    pub hold_s: f32,
    /// Chance that a turn starts late, 0–1.
    pub late_rate: f32,
    /// Each late start comes this much later still, seconds (uniform range).
    pub late_s: (f32, f32),
    /// Chance that a turn is held on past the moment to let go, 0–1.
    pub over_rate: f32,
    /// Each over-correction lasts this long, seconds (uniform range).
    pub over_s: (f32, f32),
}

/// Spread of hold times in log space (log-normal σ).
const HOLD_SIGMA: f32 = 0.5;

impl Person {
    /// The person of `seed`: every trait drawn from the ranges in the module's notes.
    pub fn from_seed(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4855_4D41_4E00_0001);
        Self {
            delay_s: rng.random_range(0.20..0.35),
            hold_s: rng.random_range(0.15..0.30),
            late_rate: rng.random_range(0.05..0.15),
            late_s: (0.2, 0.8),
            over_rate: rng.random_range(0.10..0.25),
            over_s: (0.1, 0.4),
        }
    }

    /// `seed=S` picks the person; `delay`, `hold` (seconds), `late` and `over` (rates 0–1)
    /// then override their traits; `errors=0` turns both kinds of error off.
    pub fn parse(text: &str) -> Result<Self, String> {
        let pairs: Vec<(&str, &str)> = text
            .split(',')
            .filter(|p| !p.is_empty())
            .map(|pair| {
                pair.split_once('=')
                    .ok_or_else(|| format!("`{pair}`: expected key=value"))
            })
            .collect::<Result<_, _>>()?;
        let mut person = Self::from_seed(0);
        for &(key, value) in &pairs {
            if key == "seed" {
                let seed = value
                    .parse()
                    .map_err(|_| format!("`seed={value}`: expected a whole number ≥ 0"))?;
                person = Self::from_seed(seed);
            }
        }
        for (key, value) in pairs.into_iter().filter(|&(k, _)| k != "seed") {
            let number: f32 = value
                .parse()
                .ok()
                .filter(|v: &f32| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("`{key}={value}`: `{value}` is not a number ≥ 0"))?;
            let rate = || {
                (number <= 1.0)
                    .then_some(number)
                    .ok_or_else(|| format!("`{key}={value}`: a rate is between 0 and 1"))
            };
            match key {
                "delay" => person.delay_s = number,
                "hold" => person.hold_s = number,
                "late" => person.late_rate = rate()?,
                "over" => person.over_rate = rate()?,
                "errors" if number == 0.0 => (person.late_rate, person.over_rate) = (0.0, 0.0),
                "errors" => return Err(format!("`{key}={value}`: only errors=0 is accepted")),
                _ => {
                    return Err(format!(
                        "unknown human-sim setting `{key}`: use seed, delay, hold, late, over or errors, or a teacher's setting"
                    ));
                }
            }
        }
        Ok(person)
    }

    /// The reaction delay in whole decision ticks.
    pub fn delay_ticks(&self) -> usize {
        ticks(self.delay_s)
    }
}

/// Seconds to whole decision ticks, rounded.
fn ticks(seconds: f32) -> usize {
    (seconds * DECISION_HZ as f32).round() as usize
}

/// The teacher's decisions as the [`Person`] would press them.
pub struct HumanSim {
    /// Who is flying.
    pub person: Person,
    teacher: Teacher,
    /// The teacher's choices still on their way through the reaction delay, oldest first.
    seen: VecDeque<Command>,
    held: Command,
    /// Ticks the held command has been flown, and the fewest it must be.
    held_ticks: usize,
    min_ticks: usize,
    /// A change the person has decided on but not yet made, and the ticks until they make it.
    pending: Option<(Command, usize)>,
    person_seed: u64,
    rng: Option<ChaCha8Rng>,
}

impl HumanSim {
    /// `person` flying the decisions of a teacher configured by `teacher`.
    pub fn new(person: Person, person_seed: u64, teacher: TeacherConfig) -> Self {
        Self {
            person,
            teacher: Teacher::new(teacher),
            seen: VecDeque::new(),
            held: Command::Straight,
            held_ticks: 0,
            min_ticks: 0,
            pending: None,
            person_seed,
            rng: None,
        }
    }

    /// Parses `human-sim`'s argument: the person's settings (see [`Person::parse`]) and the
    /// teacher's they follow (see [`TeacherConfig::parse`]), in one comma-separated list, as in
    /// `seed=2,delay=0.3,horizon=2.5`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (person, teacher): (Vec<&str>, Vec<&str>) =
            text.split(',').filter(|p| !p.is_empty()).partition(|p| {
                !TeacherConfig::SETTINGS.contains(&p.split('=').next().unwrap_or_default())
            });
        let seed = person
            .iter()
            .find_map(|p| p.strip_prefix("seed="))
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        let teacher = TeacherConfig::parse(&teacher.join(","))?;
        Ok(Self::new(Person::parse(&person.join(","))?, seed, teacher))
    }

    /// What the person makes of the teacher's choice `intent` (already delayed).
    fn press(&mut self, intent: Command, rng: &mut ChaCha8Rng) -> Command {
        self.held_ticks += 1;
        if self.held_ticks < self.min_ticks || intent == self.held {
            if intent == self.held {
                self.pending = None;
            }
            return self.held;
        }
        let p = &self.person;
        let wait = match self.pending {
            Some((c, left)) if c == intent => left,
            _ => {
                let (rate, (lo, hi)) = if intent == Command::Straight {
                    (p.over_rate, p.over_s)
                } else {
                    (p.late_rate, p.late_s)
                };
                // Both draws every time, so one kind of error does not shift the other.
                let (err, length) = (rng.random::<f32>(), rng.random_range(lo..=hi));
                if err < rate { ticks(length) } else { 0 }
            }
        };
        if wait > 0 {
            self.pending = Some((intent, wait - 1));
            return self.held;
        }
        self.pending = None;
        self.held = intent;
        self.held_ticks = 0;
        let hold: f32 = p.hold_s * (HOLD_SIGMA * normal(rng)).exp();
        self.min_ticks = ticks(hold).max(1);
        intent
    }
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f32 {
    let u: f32 = rng.random_range(f32::EPSILON..1.0);
    let v: f32 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
}

impl Policy for HumanSim {
    fn decide(&mut self, obs: &Observation) -> Command {
        // The episode's own stream of moments, from where it starts.
        let mut rng = self.rng.take().unwrap_or_else(|| {
            let start = (obs.pose.z.to_bits() as u64) << 32 | obs.pose.heading.to_bits() as u64;
            ChaCha8Rng::seed_from_u64(self.person_seed ^ start ^ 0x4855_4D41_4E00_0002)
        });
        self.seen.push_back(self.teacher.decide(obs));
        let intent = if self.seen.len() > self.person.delay_ticks() {
            self.seen.pop_front().expect("just pushed")
        } else {
            Command::Straight
        };
        let command = self.press(intent, &mut rng);
        self.rng = Some(rng);
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{FreeSpace, observe_at_origin};

    /// A wall across the plane at x = 2 m with a gap between z = 0.5 and 1.5 m, seen from
    /// poses that sweep across it.
    struct Wall;

    impl FreeSpace for Wall {
        fn clearance(&self, at: [f32; 2]) -> f32 {
            (at[0] - 2.0).abs()
        }

        fn ray(&self, from: [f32; 2], dir: [f32; 2], max: f32) -> Option<f32> {
            let s = (2.0 - from[0]) / dir[0];
            let z = from[1] + s * dir[1];
            (dir[0] > 0.0 && s <= max && !(0.5..1.5).contains(&z)).then_some(s)
        }
    }

    /// A fixed episode: 60 ticks of poses sweeping left and right, the same for any pilot.
    fn episode(pilot: &mut dyn Policy) -> Vec<Command> {
        (0..60)
            .map(|k| {
                let heading = 0.6 * (k as f32 * 0.2).sin();
                let mut obs = observe_at_origin(&Wall, k as f64 / DECISION_HZ as f64, heading);
                obs.pose.z = 0.3 * (k as f32 * 0.13).cos();
                pilot.decide(&obs)
            })
            .collect()
    }

    #[test]
    fn commands_lag_the_teachers_by_the_delay() {
        let teacher = episode(&mut Teacher::default());
        assert!(teacher.windows(2).filter(|w| w[0] != w[1]).count() >= 4);
        for delay_s in [0.2, 0.3] {
            let person = Person::parse(&format!("delay={delay_s},hold=0,errors=0")).unwrap();
            let d = person.delay_ticks();
            let human = episode(&mut HumanSim::new(person, 0, TeacherConfig::default()));
            assert!(human[..d].iter().all(|&c| c == Command::Straight));
            assert_eq!(human[d..], teacher[..60 - d], "delay {delay_s} s");
        }
    }

    #[test]
    fn presses_last_their_minimum_and_persons_differ() {
        let person = Person::parse("seed=3,hold=0.3,errors=0").unwrap();
        let human = episode(&mut HumanSim::new(person, 3, TeacherConfig::default()));
        let mut runs = human.chunk_by(|a, b| a == b).collect::<Vec<_>>();
        runs.pop(); // the last may be cut by the episode's end
        assert!(runs.len() >= 3);
        assert!(runs.iter().all(|r| r.len() >= 2), "{human:?}");
        let (a, b) = (Person::from_seed(1), Person::from_seed(2));
        assert_ne!(a, b);
        assert_eq!(a, Person::from_seed(1));
        let fly = |seed| episode(&mut HumanSim::parse(&format!("seed={seed}")).unwrap());
        assert_eq!(fly(1), fly(1));
        assert_ne!(fly(1), fly(2));
        // A teacher's setting reaches the teacher the person follows: at 1 m of range the
        // wall 2 m ahead is never seen.
        assert_ne!(
            fly(1),
            episode(&mut HumanSim::parse("seed=1,range=1").unwrap())
        );
    }

    #[test]
    fn bad_settings_are_named() {
        for (text, needle) in [
            ("delay", "key=value"),
            ("delay=-1", "delay=-1"),
            ("late=2", "between 0 and 1"),
            ("seed=x", "seed=x"),
            ("speed=1", "unknown human-sim setting `speed`"),
            ("seed=1,horizon=0", "horizon"),
        ] {
            let err = HumanSim::parse(text).err().unwrap();
            assert!(err.contains(needle), "{text}: {err}");
        }
    }
}
