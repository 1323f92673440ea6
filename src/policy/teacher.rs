//! The imitable teacher: a scripted pilot that decides only from what the drone camera has
//! seen, so that a network looking at the same frames can learn its choices.
//!
//! At every tick it casts horizontal rays across the camera's field of view, from the
//! camera's optical centre, and remembers the surface points they hit within its sensing
//! range (for the whole episode by default). It plans in two layers, as the expert does, but
//! over its own map instead of the true geometry:
//! - a cost-to-go field to the goal line (Dijkstra over a grid of the corridor) that treats
//!   every remembered point as an obstacle and all space it has not seen as free, so that it
//!   commits early to the open side of a barrier and never heads back into a pocket it has
//!   once seen, even after it has turned away from it;
//! - at every tick, one rollout per candidate manoeuvre ("turn at full rate towards θ, then
//!   hold θ", θ within the field of view), checked against the remembered points; the one
//!   that stays clear and ends lowest on the field wins, with a cost on changing the target.
//!
//! A turn, once begun, is held while the heading it would settle on is still blocked by what
//! is in memory, which turns one-frame pulses into whole manoeuvres. Besides what it saw, it
//! knows the mission: the goal line and where the side walls stand (the corridor's width),
//! which bound its plan; of the obstacles it knows only what its camera has seen.

use std::collections::HashMap;

use super::plan::{CostToGo, Grid, PlanCosts};
use super::{Observation, Policy};
use crate::vocab::{Command, forward};

/// Tuning of the [`Teacher`]; see BENCHMARKS.md for how the defaults were chosen (on
/// generator seeds and validation suites, never on the test maps).
#[derive(Debug, Clone)]
pub struct TeacherConfig {
    /// Surfaces farther than this from the camera are not sensed, metres.
    pub range: f32,
    /// Sensed points are forgotten after this long, seconds (infinite: the whole episode).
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
    /// Whether rollouts end on the cost-to-go over the seen map (true) or just prefer the
    /// heading closest to the goal direction (false, the teacher before planning).
    pub plan: bool,
    /// Side of a planning grid cell, metres.
    pub cell: f32,
    /// Cells whose body clearance to a remembered point is below this are impassable for the
    /// plan, metres.
    pub plan_clearance: f32,
    /// A plan step costs its length times `1 + clearance_cost / body clearance` (metres).
    pub clearance_cost: f32,
    /// Cost per radian of changing the target since the last tick, in metres of cost-to-go
    /// (with `plan` only).
    pub inertia_weight: f32,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        Self {
            range: 6.0,
            memory_s: f64::INFINITY,
            rays: 61,
            horizon: 2.0,
            spacing: 0.1,
            hard_clearance: 0.15,
            soft_clearance: 0.45,
            clearance_weight: 0.5,
            candidates: 19,
            engage: 12f32.to_radians(),
            release: 1f32.to_radians(),
            plan: true,
            cell: 0.1,
            plan_clearance: 0.2,
            clearance_cost: 0.15,
            inertia_weight: 0.2,
        }
    }
}

impl TeacherConfig {
    /// The keys [`Self::parse`] reads.
    pub const SETTINGS: [&str; 9] = [
        "range",
        "memory",
        "engage",
        "release",
        "inertia",
        "horizon",
        "clearance",
        "standoff",
        "plan",
    ];

    /// The defaults with `key=value` overrides, comma-separated: `range` (m), `memory` (s, or
    /// `inf` for the whole episode), `engage` and `release` (degrees), `plan` (1 or 0) and
    /// `inertia` (metres per radian), `horizon` (the rollouts' length, m), `clearance` (the
    /// plan's, m) and `standoff` (the plan's clearance cost, m), as in `--policy
    /// teacher:range=3,memory=1,plan=0`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut config = Self::default();
        for pair in text.split(',').filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| format!("`{pair}`: expected key=value"))?;
            let number: f32 = value
                .parse()
                .ok()
                .filter(|v: &f32| !v.is_nan() && *v >= 0.0)
                .filter(|v: &f32| v.is_finite() || key == "memory")
                .ok_or_else(|| format!("`{pair}`: `{value}` is not a number ≥ 0"))?;
            match key {
                "range" => config.range = number,
                "memory" => config.memory_s = number as f64,
                "engage" => config.engage = number.to_radians(),
                "release" => config.release = number.to_radians(),
                "inertia" => config.inertia_weight = number,
                "horizon" if number > 0.0 => config.horizon = number,
                "horizon" => return Err(format!("`{pair}`: the horizon is a length > 0")),
                "clearance" => config.plan_clearance = number,
                "standoff" => config.clearance_cost = number,
                "plan" if number == 0.0 || number == 1.0 => config.plan = number == 1.0,
                "plan" => return Err(format!("`{pair}`: plan is 1 (on) or 0 (off)")),
                _ => {
                    return Err(format!(
                        "unknown teacher setting `{key}`: use range, memory, engage, release, plan, inertia, horizon, clearance or standoff"
                    ));
                }
            }
        }
        Ok(config)
    }
}

/// A surface point the camera saw, and when it last saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    at: [f32; 2],
    time_s: f64,
}

/// Side of the cells that merge nearby sightings into one remembered point, metres: small
/// against the 0.15 m hard clearance, large enough that re-seeing a surface adds nothing.
const POINT_CELL: f32 = 0.02;

/// Distances to remembered points are kept up to this far, metres; beyond it a cell's
/// clearance is this, which the plan's clearance cost barely tells apart from open space.
const NEAR_CAP: f32 = 1.2;

/// A plan is searched again when some cell's distance to a remembered point fell by more
/// than this, metres (re-seeing a surface moves nothing by as much).
const REPLAN_CHANGE: f32 = 0.02;

/// What the teacher has seen this episode, and the plan over it.
#[derive(Debug, Clone, Default)]
struct SeenMap {
    /// Remembered points by their [`POINT_CELL`] cell.
    points: HashMap<(i32, i32), Seen>,
    /// The planning grid, laid out at the first decision.
    grid: Option<Grid>,
    /// Per grid cell, the distance to the nearest remembered point or side wall, capped at
    /// [`NEAR_CAP`].
    near: Vec<f32>,
    /// The side walls stand at z = ±half_width, metres.
    half_width: f32,
    /// The cost-to-go over `near`, and whether it must be searched again.
    plan: Option<CostToGo>,
    stale: bool,
}

impl SeenMap {
    /// Remembers a sighting; updates the distances near a newly remembered point.
    fn remember(&mut self, at: [f32; 2], time_s: f64) {
        let key = (
            (at[0] / POINT_CELL).floor() as i32,
            (at[1] / POINT_CELL).floor() as i32,
        );
        if let Some(seen) = self.points.get_mut(&key) {
            seen.time_s = time_s;
            return;
        }
        self.points.insert(key, Seen { at, time_s });
        self.stamp(at);
    }

    /// Lowers the capped distances of the grid cells around `at`.
    fn stamp(&mut self, at: [f32; 2]) {
        let Some(g) = self.grid else { return };
        let reach = (NEAR_CAP / g.cell).ceil() as isize;
        let ix = ((at[0] - g.x0) / g.cell).round() as isize;
        let iz = ((at[1] - g.z0) / g.cell).round() as isize;
        for jz in (iz - reach).max(0)..=(iz + reach).min(g.nz as isize - 1) {
            for jx in (ix - reach).max(0)..=(ix + reach).min(g.nx as isize - 1) {
                let i = jz as usize * g.nx + jx as usize;
                let c = g.centre(i);
                let d = (c[0] - at[0]).hypot(c[1] - at[1]);
                if d < self.near[i] {
                    self.stale |= self.near[i] - d > REPLAN_CHANGE;
                    self.near[i] = d;
                }
            }
        }
    }

    /// Resets the distances to those of the side walls alone.
    fn lay_walls(&mut self) {
        let Some(g) = self.grid else { return };
        self.near = (0..g.len())
            .map(|i| (self.half_width - g.centre(i)[1].abs()).clamp(0.0, NEAR_CAP))
            .collect();
    }

    /// Forgets points last seen more than `memory_s` ago, and recomputes the distances when
    /// it forgot any.
    fn forget(&mut self, now_s: f64, memory_s: f64) {
        let before = self.points.len();
        self.points
            .retain(|_, p| now_s - p.time_s <= memory_s + 1e-9);
        if self.points.len() < before && self.grid.is_some() {
            self.lay_walls();
            let points: Vec<[f32; 2]> = self.points.values().map(|p| p.at).collect();
            for at in points {
                self.stamp(at);
            }
            self.stale = true;
        }
    }
}

/// The imitable teacher; see the module docs and [`TeacherConfig`].
#[derive(Debug, Clone, Default)]
pub struct Teacher {
    /// Its tuning.
    pub config: TeacherConfig,
    map: SeenMap,
    turning: Option<Command>,
    last_target: Option<f32>,
    /// The last decision's target relative to the heading then, radians.
    last_aim: Option<f32>,
}

impl Teacher {
    /// A teacher with this tuning and an empty memory.
    pub fn new(config: TeacherConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }
}

/// Cost of a blocked rollout, above any clear one.
const BLOCKED: f32 = 1.0e4;

/// Cost of a clear rollout that ends where the plan finds no way to the goal, above any
/// finite cost-to-go and below [`BLOCKED`].
const NO_WAY: f32 = 1.0e3;

impl Teacher {
    /// Looks across the field of view and updates the map.
    fn sense(&mut self, obs: &Observation) {
        let c = &self.config;
        if c.plan && self.map.grid.is_none() {
            let grid = Grid::corridor(obs, c.cell);
            self.map.half_width = obs.half_width;
            self.map.grid = Some(grid);
            self.map.lay_walls();
            self.map.stale = true;
        }
        if c.memory_s.is_finite() {
            self.map.forget(obs.time_s, c.memory_s);
        }
        let [fx, fz] = forward(obs.pose.heading);
        let eye = [obs.pose.x + fx * obs.radius, obs.pose.z + fz * obs.radius];
        // Pinhole columns: evenly spaced on the image plane, like the renderer's.
        let half = (0.5 * obs.hfov).tan();
        for i in 0..c.rays {
            let a = half * (2.0 * (i as f32 + 0.5) / c.rays as f32 - 1.0);
            let angle = obs.pose.heading - a.atan();
            let dir = forward(angle);
            if let Some(s) = obs.free_space.ray(eye, dir, c.range) {
                self.map
                    .remember([eye[0] + dir[0] * s, eye[1] + dir[1] * s], obs.time_s);
            }
        }
        if c.plan && self.map.stale {
            let grid = self.map.grid.expect("laid out above");
            let body: Vec<f32> = self.map.near.iter().map(|d| d - obs.radius).collect();
            let costs = PlanCosts {
                plan_clearance: c.plan_clearance,
                clearance_cost: c.clearance_cost,
            };
            self.map.plan = Some(CostToGo::search(grid, &body, costs));
            self.map.stale = false;
        }
    }

    /// Body clearance from (x, z) to the nearest of `near` and the side walls at
    /// ±`half_width`, metres.
    fn clearance(near: &[[f32; 2]], half_width: f32, x: f32, z: f32, radius: f32) -> f32 {
        near.iter()
            .map(|p| (p[0] - x).hypot(p[1] - z))
            .fold(half_width - z.abs(), f32::min)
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
            let clear = Self::clearance(near, obs.half_width, x, z, obs.radius);
            if clear < c.hard_clearance {
                return BLOCKED + (steps - i + 1) as f32 * c.spacing;
            }
            penalty += c.clearance_weight * (c.soft_clearance - clear).max(0.0);
            if c.plan && x >= obs.goal_x {
                // Past the end of the plan's grid: reaching the goal sooner is better.
                return penalty - (steps - i) as f32 * c.spacing;
            }
        }
        let Some(plan) = self.map.plan.as_ref().filter(|_| c.plan) else {
            return target.abs() + penalty;
        };
        let to_go = plan.at(x, z);
        let end = if to_go.is_finite() {
            to_go
        } else {
            NO_WAY + target.abs()
        };
        let inertia = self.last_target.map_or(0.0, |t| (target - t).abs());
        end + penalty + c.inertia_weight * inertia
    }

    /// The heading the teacher steers towards, and whether holding the heading the drone
    /// settles on is blocked, radians.
    fn plan(&self, obs: &Observation) -> (f32, bool) {
        let c = &self.config;
        let reach = c.horizon + c.spacing + obs.radius + c.hard_clearance;
        let near: Vec<[f32; 2]> = self
            .map
            .points
            .values()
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
        self.last_target = Some(target);
        self.last_aim = Some(target - obs.pose.heading);
        let c = &self.config;
        let error = target - (obs.pose.heading + obs.yaw_rate * obs.response_s);
        let command = match self.turning {
            Some(Command::Left) if error > c.release || (hold_blocked && error > 0.0) => {
                Command::Left
            }
            Some(Command::Right) if error < -c.release || (hold_blocked && error < 0.0) => {
                Command::Right
            }
            // A turn starts when the target is far enough off, or at once when holding the
            // present heading runs into what the teacher has seen.
            _ if error > c.engage || (hold_blocked && error > c.release) => Command::Left,
            _ if error < -c.engage || (hold_blocked && error < -c.release) => Command::Right,
            _ => Command::Straight,
        };
        self.turning = (command != Command::Straight).then_some(command);
        command
    }

    fn aim(&self) -> Option<f32> {
        self.last_aim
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
        let beyond = TeacherConfig::default().range + 1.0;
        for hidden in [
            (3.5, 0.1, 0.3),
            (beyond, 2.0, 0.5),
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
        let c = TeacherConfig::parse("range=3,memory=0.5,engage=12,plan=0").unwrap();
        assert_eq!((c.range, c.memory_s, c.plan), (3.0, 0.5, false));
        assert!(
            TeacherConfig::parse("memory=inf")
                .unwrap()
                .memory_s
                .is_infinite()
        );
        assert!(TeacherConfig::parse("range=inf").is_err());
        assert!(TeacherConfig::parse("plan=2").unwrap_err().contains("plan"));
        assert!((c.engage - 12f32.to_radians()).abs() < 1e-6);
        assert!(TeacherConfig::parse("").is_ok());
        assert!(
            TeacherConfig::parse("speed=3")
                .unwrap_err()
                .contains("speed")
        );
        assert!(TeacherConfig::parse("range=-1").unwrap_err().contains("-1"));
        let c = TeacherConfig::parse("horizon=2.5,clearance=0.3,standoff=0.6").unwrap();
        assert_eq!(
            (c.horizon, c.plan_clearance, c.clearance_cost),
            (2.5, 0.3, 0.6)
        );
        assert!(
            TeacherConfig::parse("horizon=0")
                .unwrap_err()
                .contains("horizon")
        );
        // SETTINGS is the parser's list: each key parses, and the unknown key's error names
        // each.
        let unknown = TeacherConfig::parse("speed=3").unwrap_err();
        for key in TeacherConfig::SETTINGS {
            assert!(TeacherConfig::parse(&format!("{key}=1")).is_ok(), "{key}");
            assert!(unknown.contains(key), "{key}: {unknown}");
        }
    }

    #[test]
    fn forgets_what_left_view_after_its_memory_window() {
        let mut teacher = Teacher::new(TeacherConfig::parse("memory=1").unwrap());
        let pole = Discs(vec![(2.0, 0.0, 0.3)]);
        teacher.decide(&observe(&pole, 0.0, 0.0));
        assert!(!teacher.map.points.is_empty());
        let open = Discs(vec![]);
        teacher.decide(&observe(&open, 0.5, 0.0));
        assert!(!teacher.map.points.is_empty(), "kept within the window");
        teacher.decide(&observe(&open, 1.02, 0.0));
        assert!(teacher.map.points.is_empty(), "forgotten after the window");
    }

    /// A U of discs 3 m ahead, open towards the drone: a pocket with no way through.
    fn pocket() -> Discs {
        let mut discs = Vec::new();
        for k in -6..=6 {
            discs.push((4.0, 0.25 * k as f32, 0.15)); // its back, across the path
        }
        for k in 0..6 {
            let x = 2.5 + 0.25 * k as f32;
            discs.push((x, -1.5, 0.15));
            discs.push((x, 1.5, 0.15));
        }
        Discs(discs)
    }

    /// The teacher's cost-to-go inside the pocket after seeing it at t = 0 and then looking
    /// away (heading 80°, the pocket out of view) for three seconds.
    fn cost_inside_pocket_after_looking_away(config: &str) -> f32 {
        let mut teacher = Teacher::new(TeacherConfig::parse(config).unwrap());
        teacher.decide(&observe(&pocket(), 0.0, 0.0));
        let open = Discs(vec![]);
        for k in 1..=45 {
            teacher.decide(&observe(&open, k as f64 / 15.0, 80f32.to_radians()));
        }
        teacher.map.plan.as_ref().unwrap().at(3.2, 0.0)
    }

    #[test]
    fn remembers_a_pocket_it_has_turned_away_from() {
        let never_saw_it = {
            let mut teacher = Teacher::default();
            teacher.decide(&observe(&Discs(vec![]), 0.0, 0.0));
            teacher.map.plan.as_ref().unwrap().at(3.2, 0.0)
        };
        let remembered = cost_inside_pocket_after_looking_away("");
        // Out of the pocket's mouth and around an arm is at least 3 m longer than straight on.
        assert!(
            remembered > never_saw_it + 3.0,
            "inside the pocket: {remembered} m to go with the pocket remembered, {never_saw_it} m without"
        );
        // The 1 s window of the teacher before planning forgets it.
        let forgotten = cost_inside_pocket_after_looking_away("memory=1");
        assert!(
            (forgotten - never_saw_it).abs() < 1e-3,
            "a 1 s memory forgets the pocket: {forgotten} m vs {never_saw_it} m"
        );
    }

    #[test]
    fn plans_round_the_open_side_of_a_barrier_it_sees_early() {
        // A barrier 4 m ahead from the left wall (z = -4) to z = 1: the open side is right.
        let barrier = Discs(
            (0..=20)
                .map(|k| (4.0, -4.0 + 0.25 * k as f32, 0.15))
                .collect(),
        );
        let first = |config: &str, heading: f32| {
            Teacher::new(TeacherConfig::parse(config).unwrap())
                .decide(&observe(&barrier, 0.0, heading))
        };
        // Heading a little left, towards the barrier's far end: the planner turns right, to
        // the opening; without the plan, the goal direction is clear enough to hold.
        assert_eq!(first("", 0.1), Command::Right);
        assert_ne!(first("plan=0,range=3", 0.1), Command::Right);
    }
}
