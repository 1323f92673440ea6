//! The imitable teacher: a scripted pilot that decides only from what the drone camera has
//! seen, so that a network looking at the same frames can learn its choices.
//!
//! At every tick it casts horizontal rays across the camera's field of view, from the
//! camera's optical centre, and remembers the surface points they hit within its sensing
//! range for a short memory window. It plans nothing over space it has not seen: each
//! candidate manoeuvre ("turn at full rate towards θ, then hold θ", θ within the field of
//! view) is checked against the remembered points only, and the one that stays clear while
//! heading closest to the goal direction wins. A turn, once begun, is held while the heading
//! it would settle on is still blocked by what is in memory, which turns the expert's
//! one-frame pulses into whole manoeuvres.

use super::{Observation, Policy};
use crate::vocab::{Command, forward};

/// Tuning of the [`Teacher`]; see BENCHMARKS.md for how the defaults were chosen (on
/// generator seeds, never on the test maps).
#[derive(Debug, Clone)]
pub struct TeacherConfig {
    /// Surfaces farther than this from the camera are not sensed, metres.
    pub range: f32,
    /// Sensed points are forgotten after this long, seconds.
    pub memory_s: f64,
    /// Rays cast across the horizontal field of view per tick.
    pub rays: usize,
    /// Length of each rollout, metres.
    pub horizon: f32,
    /// Spacing of samples along a rollout, metres.
    pub spacing: f32,
    /// A rollout is blocked where its body clearance to a remembered point drops below this,
    /// metres.
    pub hard_clearance: f32,
    /// Clearance below which a rollout pays `clearance_weight` per metre missing, per
    /// sample, metres.
    pub soft_clearance: f32,
    /// Weight of the soft-clearance penalty.
    pub clearance_weight: f32,
    /// Candidate target headings across the field of view.
    pub candidates: usize,
    /// A turn starts when the target lies this far from where the heading settles, radians.
    pub engage: f32,
    /// A turn ends when the remaining error falls below this and holding is clear, radians.
    pub release: f32,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        Self {
            range: 3.0,
            memory_s: 1.0,
            rays: 61,
            horizon: 2.5,
            spacing: 0.1,
            hard_clearance: 0.15,
            soft_clearance: 0.45,
            clearance_weight: 0.5,
            candidates: 19,
            engage: 12f32.to_radians(),
            release: 1f32.to_radians(),
        }
    }
}

impl TeacherConfig {
    /// The defaults with `key=value` overrides, comma-separated: `range` (m), `memory` (s),
    /// `engage` and `release` (degrees), as in `--policy teacher:range=3,engage=12`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut config = Self::default();
        for pair in text.split(',').filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| format!("`{pair}`: expected key=value"))?;
            let number: f32 = value
                .parse()
                .ok()
                .filter(|v: &f32| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("`{pair}`: `{value}` is not a number ≥ 0"))?;
            match key {
                "range" => config.range = number,
                "memory" => config.memory_s = number as f64,
                "engage" => config.engage = number.to_radians(),
                "release" => config.release = number.to_radians(),
                _ => {
                    return Err(format!(
                        "unknown teacher setting `{key}`: use range, memory, engage or release"
                    ));
                }
            }
        }
        Ok(config)
    }
}

/// A surface point the camera saw.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    at: [f32; 2],
    time_s: f64,
}

/// The imitable teacher; see the module docs and [`TeacherConfig`].
#[derive(Debug, Clone, Default)]
pub struct Teacher {
    /// Its tuning.
    pub config: TeacherConfig,
    memory: Vec<Seen>,
    turning: Option<Command>,
}

impl Teacher {
    /// A teacher with this tuning and an empty memory.
    pub fn new(config: TeacherConfig) -> Self {
        Self {
            config,
            memory: Vec::new(),
            turning: None,
        }
    }
}

/// Cost of a blocked rollout, above any clear one.
const BLOCKED: f32 = 1.0e4;

impl Teacher {
    /// Looks across the field of view and updates the memory.
    fn sense(&mut self, obs: &Observation) {
        let c = &self.config;
        self.memory
            .retain(|p| obs.time_s - p.time_s <= c.memory_s + 1e-9);
        let [fx, fz] = forward(obs.pose.heading);
        let eye = [obs.pose.x + fx * obs.radius, obs.pose.z + fz * obs.radius];
        // Pinhole columns: evenly spaced on the image plane, like the renderer's.
        let half = (0.5 * obs.hfov).tan();
        for i in 0..c.rays {
            let a = half * (2.0 * (i as f32 + 0.5) / c.rays as f32 - 1.0);
            let angle = obs.pose.heading - a.atan();
            let dir = forward(angle);
            if let Some(s) = obs.free_space.ray(eye, dir, c.range) {
                self.memory.push(Seen {
                    at: [eye[0] + dir[0] * s, eye[1] + dir[1] * s],
                    time_s: obs.time_s,
                });
            }
        }
    }

    /// Body clearance from (x, z) to the nearest of `near`, metres (infinite when empty).
    fn clearance(near: &[[f32; 2]], x: f32, z: f32, radius: f32) -> f32 {
        near.iter()
            .map(|p| (p[0] - x).hypot(p[1] - z))
            .fold(f32::INFINITY, f32::min)
            - radius
    }

    /// Cost of turning towards `target` and holding it, against remembered points only.
    fn rollout_cost(&self, obs: &Observation, near: &[[f32; 2]], target: f32) -> f32 {
        let c = &self.config;
        let max_turn = obs.max_yaw_rate * c.spacing / obs.speed.max(0.1);
        let (mut x, mut z) = (obs.pose.x, obs.pose.z);
        let mut heading = obs.pose.heading + obs.yaw_rate * obs.response_s;
        let steps = (c.horizon / c.spacing).ceil() as usize;
        let mut penalty = 0.0;
        for i in 1..=steps {
            heading += (target - heading).clamp(-max_turn, max_turn);
            let [fx, fz] = forward(heading);
            x += fx * c.spacing;
            z += fz * c.spacing;
            let clear = Self::clearance(near, x, z, obs.radius);
            if clear < c.hard_clearance {
                return BLOCKED + (steps - i + 1) as f32 * c.spacing;
            }
            penalty += c.clearance_weight * (c.soft_clearance - clear).max(0.0);
        }
        target.abs() + penalty
    }

    /// The heading the teacher steers towards, and whether holding the heading the drone
    /// settles on is blocked, radians.
    fn plan(&self, obs: &Observation) -> (f32, bool) {
        let c = &self.config;
        let reach = c.horizon + c.spacing + obs.radius + c.hard_clearance;
        let near: Vec<[f32; 2]> = self
            .memory
            .iter()
            .map(|p| p.at)
            .filter(|p| (p[0] - obs.pose.x).hypot(p[1] - obs.pose.z) <= reach)
            .collect();
        let settle = obs.pose.heading + obs.yaw_rate * obs.response_s;
        let hold_blocked = self.rollout_cost(obs, &near, settle) >= BLOCKED;
        let half = 0.5 * obs.hfov;
        let mut best = (f32::INFINITY, settle);
        for i in 0..c.candidates {
            let t = i as f32 / (c.candidates - 1).max(1) as f32;
            let target = obs.pose.heading - half + 2.0 * half * t;
            let cost = self.rollout_cost(obs, &near, target);
            if cost < best.0 {
                best = (cost, target);
            }
        }
        (best.1, hold_blocked)
    }
}

impl Policy for Teacher {
    fn decide(&mut self, obs: &Observation) -> Command {
        self.sense(obs);
        let (target, hold_blocked) = self.plan(obs);
        let c = &self.config;
        let error = target - (obs.pose.heading + obs.yaw_rate * obs.response_s);
        let command = match self.turning {
            Some(Command::Left) if error > c.release || (hold_blocked && error > 0.0) => {
                Command::Left
            }
            Some(Command::Right) if error < -c.release || (hold_blocked && error < 0.0) => {
                Command::Right
            }
            _ if error > c.engage => Command::Left,
            _ if error < -c.engage => Command::Right,
            _ => Command::Straight,
        };
        self.turning = (command != Command::Straight).then_some(command);
        command
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::FreeSpace;

    /// Discs in an open plane (no walls): (x, z, radius) each.
    struct Discs(Vec<(f32, f32, f32)>);

    impl FreeSpace for Discs {
        fn clearance(&self, at: [f32; 2]) -> f32 {
            self.0
                .iter()
                .map(|&(x, z, r)| (at[0] - x).hypot(at[1] - z) - r)
                .fold(f32::INFINITY, f32::min)
                .max(0.0)
        }

        fn ray(&self, from: [f32; 2], dir: [f32; 2], max: f32) -> Option<f32> {
            self.0
                .iter()
                .filter_map(|&(x, z, r)| {
                    let (ox, oz) = (from[0] - x, from[1] - z);
                    let b = ox * dir[0] + oz * dir[1];
                    let disc = b * b - (ox * ox + oz * oz - r * r);
                    let s = -b - disc.max(0.0).sqrt();
                    (disc >= 0.0 && s >= 0.0 && s <= max).then_some(s)
                })
                .reduce(f32::min)
        }
    }

    fn observe(free_space: &dyn FreeSpace, time_s: f64, heading: f32) -> Observation<'_> {
        crate::policy::observe_at_origin(free_space, time_s, heading)
    }

    /// Ten decisions from a fixed pose, one per tick.
    fn decisions(free_space: &dyn FreeSpace, heading: f32) -> Vec<Command> {
        let mut teacher = Teacher::default();
        (0..10)
            .map(|k| teacher.decide(&observe(free_space, k as f64 / 15.0, heading)))
            .collect()
    }

    #[test]
    fn dodges_what_it_sees_and_holds_in_the_open() {
        let right_of_path = Discs(vec![(2.0, 0.1, 0.3)]);
        assert_eq!(decisions(&right_of_path, 0.0)[0], Command::Left);
        let left_of_path = Discs(vec![(2.0, -0.1, 0.3)]);
        assert_eq!(decisions(&left_of_path, 0.0)[0], Command::Right);
        let open = Discs(vec![]);
        assert!(
            decisions(&open, 0.0)
                .iter()
                .all(|&c| c == Command::Straight)
        );
        assert_eq!(decisions(&open, 0.5)[0], Command::Right, "back to the goal");
    }

    #[test]
    fn what_it_has_not_seen_does_not_change_its_decisions() {
        let ahead = (2.0, 0.1, 0.3);
        let base = decisions(&Discs(vec![ahead]), 0.0);
        // Hidden behind the pole ahead, out of range, behind the drone, outside the frustum.
        for hidden in [
            (3.5, 0.1, 0.3),
            (6.0, 0.0, 0.5),
            (-1.5, 0.0, 0.5),
            (0.8, 1.6, 0.3),
        ] {
            let with = decisions(&Discs(vec![ahead, hidden]), 0.0);
            assert_eq!(
                with, base,
                "an unseen disc at {hidden:?} changed the decisions"
            );
        }
        // The same disc in view does change them.
        let seen = decisions(&Discs(vec![(1.2, -0.6, 0.3)]), 0.0);
        assert_ne!(seen, decisions(&Discs(vec![]), 0.0));
    }

    #[test]
    fn settings_parse_and_bad_ones_are_named() {
        let c = TeacherConfig::parse("range=3,memory=0.5,engage=12").unwrap();
        assert_eq!((c.range, c.memory_s), (3.0, 0.5));
        assert!((c.engage - 12f32.to_radians()).abs() < 1e-6);
        assert!(TeacherConfig::parse("").is_ok());
        assert!(
            TeacherConfig::parse("speed=3")
                .unwrap_err()
                .contains("speed")
        );
        assert!(TeacherConfig::parse("range=-1").unwrap_err().contains("-1"));
    }

    #[test]
    fn forgets_what_left_view_after_its_memory_window() {
        let mut teacher = Teacher::default();
        let pole = Discs(vec![(2.0, 0.0, 0.3)]);
        teacher.decide(&observe(&pole, 0.0, 0.0));
        assert!(!teacher.memory.is_empty());
        let open = Discs(vec![]);
        teacher.decide(&observe(&open, 0.5 * teacher.config.memory_s, 0.0));
        assert!(!teacher.memory.is_empty(), "kept within the window");
        teacher.decide(&observe(&open, 1.01 * teacher.config.memory_s + 0.01, 0.0));
        assert!(teacher.memory.is_empty(), "forgotten after the window");
    }
}
