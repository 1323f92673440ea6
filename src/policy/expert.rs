//! The privileged scripted expert. It sees the true geometry and plans in two layers:
//! - once per episode, a cost-to-go field over a grid of the map (Dijkstra from the goal
//!   line, paths kept away from obstacles), so it never steers into a dead end;
//! - at every tick, one rollout per target heading of the manoeuvre "turn at full rate
//!   towards θ, then hold θ", which respects the drone's turn rate; it steers towards the
//!   target whose rollout stays clear and ends where the cost-to-go is lowest.

use super::plan::{CostToGo, Grid, PlanCosts};
use super::{Observation, Policy};
use crate::vocab::{Command, forward};

/// Tuning of the [`Expert`]. Defaults reach the goal on every shipped test map.
#[derive(Debug, Clone)]
pub struct ExpertConfig {
    /// Side of a cost-to-go grid cell, metres.
    pub cell: f32,
    /// Cells whose body clearance (centre clearance minus drone radius) is below this are
    /// impassable for the global plan, metres.
    pub plan_clearance: f32,
    /// Cost-to-go grows by `clearance_cost / body clearance` per metre, so the plan prefers
    /// wide gaps (metres × metres).
    pub clearance_cost: f32,
    /// Length of each rollout, metres.
    pub horizon: f32,
    /// Spacing of clearance samples along a rollout, metres.
    pub spacing: f32,
    /// A rollout is blocked where its body clearance first drops below this (or below the
    /// current clearance less 0.02 m when the drone is already closer), metres. With
    /// `spacing` it keeps the clearance between samples above `hard_clearance - spacing / 2`,
    /// which must stay above the 0.05 m failure rule.
    pub hard_clearance: f32,
    /// Target headings span ±this around the goal direction, radians.
    pub fan: f32,
    /// Number of target headings across the fan.
    pub candidates: usize,
    /// Cost per radian of changing the target since the last tick (against dithering),
    /// in metres of cost-to-go.
    pub inertia_weight: f32,
    /// Heading errors below this are flown straight, radians.
    pub deadband: f32,
}

impl Default for ExpertConfig {
    fn default() -> Self {
        Self {
            cell: 0.1,
            plan_clearance: 0.2,
            clearance_cost: 0.15,
            horizon: 1.5,
            spacing: 0.15,
            hard_clearance: 0.13,
            fan: 85f32.to_radians(),
            candidates: 35,
            inertia_weight: 0.2,
            deadband: 2f32.to_radians(),
        }
    }
}

/// The expert's plan: the cost-to-go over the map's true clearances.
fn plan_over_truth(obs: &Observation, config: &ExpertConfig) -> CostToGo {
    let grid = Grid::corridor(obs, config.cell);
    let body_clearance: Vec<f32> = (0..grid.len())
        .map(|i| obs.free_space.clearance(grid.centre(i)) - obs.radius)
        .collect();
    let costs = PlanCosts {
        plan_clearance: config.plan_clearance,
        clearance_cost: config.clearance_cost,
    };
    CostToGo::search(grid, &body_clearance, costs)
}

/// The privileged expert; see the module docs and [`ExpertConfig`].
#[derive(Debug, Clone, Default)]
pub struct Expert {
    /// Its tuning.
    pub config: ExpertConfig,
    plan: Option<CostToGo>,
    last_target: Option<f32>,
}

/// Cost of a rollout that gets blocked, above any reachable cost-to-go on a map.
const BLOCKED: f32 = 1.0e4;

impl Expert {
    /// Cost of turning towards `target` and holding it, from the observed state.
    fn rollout_cost(&self, obs: &Observation, plan: &CostToGo, target: f32, limit: f32) -> f32 {
        let c = &self.config;
        let max_turn = obs.max_yaw_rate * c.spacing / obs.speed.max(0.1);
        let (mut x, mut z, mut heading) = (obs.pose.x, obs.pose.z, obs.pose.heading);
        let steps = (c.horizon / c.spacing).ceil() as usize;
        // Only whether a sample's clearance is below the limit matters; the bound's centimetre
        // keeps rounding on the safe side of that question.
        let within = limit + obs.radius + 0.01;
        for i in 1..=steps {
            heading += (target - heading).clamp(-max_turn, max_turn);
            let [fx, fz] = forward(heading);
            x += fx * c.spacing;
            z += fz * c.spacing;
            if x >= obs.goal_x {
                // Reaching the goal sooner is better.
                return -((steps - i) as f32) * c.spacing;
            }
            if obs.free_space.clearance_within([x, z], within) - obs.radius < limit {
                return BLOCKED + (steps - i + 1) as f32 * c.spacing;
            }
        }
        let inertia = self.last_target.map_or(0.0, |t| (target - t).abs());
        plan.at(x, z).min(BLOCKED) + c.inertia_weight * inertia
    }

    /// The heading the expert steers towards, radians.
    pub fn target_heading(&mut self, obs: &Observation) -> f32 {
        let plan = self
            .plan
            .take()
            .unwrap_or_else(|| plan_over_truth(obs, &self.config));
        let c = &self.config;
        let now = obs.free_space.clearance([obs.pose.x, obs.pose.z]) - obs.radius;
        let limit = c.hard_clearance.min(now - 0.02);
        let mut best = (f32::INFINITY, 0.0);
        for i in 0..c.candidates {
            let t = i as f32 / (c.candidates - 1).max(1) as f32;
            let target = -c.fan + 2.0 * c.fan * t;
            let cost = self.rollout_cost(obs, &plan, target, limit);
            if cost < best.0 {
                best = (cost, target);
            }
        }
        self.plan = Some(plan);
        best.1
    }
}

impl Policy for Expert {
    fn decide(&mut self, obs: &Observation) -> Command {
        let target = self.target_heading(obs);
        self.last_target = Some(target);
        // Where the heading settles if the current turn is released now (first-order lag).
        let settle = obs.pose.heading + obs.yaw_rate * obs.response_s;
        let error = target - settle;
        if error > self.config.deadband {
            Command::Left
        } else if error < -self.config.deadband {
            Command::Right
        } else {
            Command::Straight
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::FreeSpace;

    /// Side walls at z = ±4 and one pole of radius 0.3 m at (x 3, z `z`).
    struct Pole {
        z: f32,
    }

    impl FreeSpace for Pole {
        fn clearance(&self, at: [f32; 2]) -> f32 {
            let pole = (at[0] - 3.0).hypot(at[1] - self.z) - 0.3;
            pole.min(4.0 - at[1].abs()).max(0.0)
        }

        fn ray(&self, _from: [f32; 2], _dir: [f32; 2], _max: f32) -> Option<f32> {
            unreachable!("the expert probes clearance, never rays")
        }
    }

    fn observe(free_space: &dyn FreeSpace, heading: f32) -> Observation<'_> {
        crate::policy::observe_at_origin(free_space, 0.0, heading)
    }

    #[test]
    fn dodges_a_pole_ahead_and_holds_in_the_open() {
        // +z is the drone's right: a pole just right of the path is passed on the left.
        let right_of_path = Pole { z: 0.1 };
        assert_eq!(
            Expert::default().decide(&observe(&right_of_path, 0.0)),
            Command::Left
        );
        let left_of_path = Pole { z: -0.1 };
        assert_eq!(
            Expert::default().decide(&observe(&left_of_path, 0.0)),
            Command::Right
        );
        let far_away = Pole { z: 50.0 };
        assert_eq!(
            Expert::default().decide(&observe(&far_away, 0.0)),
            Command::Straight
        );
        assert_eq!(
            Expert::default().decide(&observe(&far_away, 0.5)),
            Command::Right
        );
    }

    #[test]
    fn cost_to_go_falls_towards_the_goal_and_is_infinite_inside_obstacles() {
        let free_space = Pole { z: 0.0 };
        let obs = observe(&free_space, 0.0);
        let plan = plan_over_truth(&obs, &ExpertConfig::default());
        assert!(plan.at(10.0, 0.0) < plan.at(5.0, 0.0));
        assert!(
            plan.at(3.0, 0.0).is_infinite(),
            "the pole's centre is impassable"
        );
        assert!(plan.at(23.0, 0.0) < 1.5);
    }
}
