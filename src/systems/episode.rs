//! The episode rules, judged after every physics step on the true geometry: clearance below
//! 0.05 m fails, leaving the corridor (round the end of a wall) fails, crossing the goal line
//! succeeds, running out of time is a timeout.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use crate::SimSystems;
use crate::components::drone::{Drone, HeadingCommand, heading};
use crate::components::episode::{Episode, FAILURE_CLEARANCE_M, SimClock, TrajectoryPoint};
use crate::policy::FreeSpace;
use crate::scene::Scene;
use crate::scene::view::in_corridor;
use crate::vocab::Outcome;

pub(crate) fn plugin(app: &mut App) {
    app.init_resource::<Episode>().add_systems(
        FixedUpdate,
        (
            judge_episode.in_set(SimSystems::Judge).run_if(running),
            record_trajectory.in_set(SimSystems::Trajectory),
        ),
    );
}

/// Run condition: the episode has no outcome yet.
pub fn running(episode: Res<Episode>) -> bool {
    episode.is_running()
}

/// Distance from a sphere of `radius` at `centre` to the nearest fixed collider, metres;
/// negative when the centre is inside one.
pub fn clearance(context: &RapierContext, centre: Vec3, radius: f32) -> f32 {
    clearance_within(context, centre, radius, f32::MAX)
}

/// [`clearance`] where the centre lies within `within` metres of a fixed collider; infinity
/// elsewhere, found without searching the farther colliders.
pub fn clearance_within(context: &RapierContext, centre: Vec3, radius: f32, within: f32) -> f32 {
    match context.project_point(centre, within, true, QueryFilter::only_fixed()) {
        Some((_, p)) if p.is_inside => -radius,
        Some((_, p)) => centre.distance(p.point) - radius,
        None => f32::INFINITY,
    }
}

/// Advances the clock and applies the rules to the drone's new pose.
pub fn judge_episode(
    rapier: ReadRapierContext,
    scene: Res<Scene>,
    mut clock: ResMut<SimClock>,
    mut episode: ResMut<Episode>,
    mut drones: Query<(&Drone, &Transform, &mut Velocity)>,
) {
    clock.step += 1;
    episode.time_s = clock.time_s();
    let Ok(context) = rapier.single() else {
        return;
    };
    for (drone, transform, mut velocity) in &mut drones {
        let position = transform.translation;
        let gap = clearance(&context, position, drone.radius);
        episode.clearance = gap;
        episode.min_clearance = episode.min_clearance.min(gap);
        episode.farthest_x = episode.farthest_x.max(position.x);
        let outcome = if gap < FAILURE_CLEARANCE_M {
            Some(Outcome::Collision)
        } else if !in_corridor(&scene, position.x, position.z) {
            Some(Outcome::OutOfBounds)
        } else if position.x >= scene.length {
            Some(Outcome::Success)
        } else if episode.time_s >= scene.timeout_s as f64 {
            Some(Outcome::Timeout)
        } else {
            None
        };
        if outcome.is_some() {
            episode.outcome = outcome;
            *velocity = Velocity::zero();
        }
    }
}

/// Samples the trajectory at each decision tick, and once more where the episode ended.
pub fn record_trajectory(
    clock: Res<SimClock>,
    mut episode: ResMut<Episode>,
    drones: Query<(&Transform, &HeadingCommand), With<Drone>>,
) {
    let wanted = if episode.is_running() {
        clock.is_decision_tick()
    } else {
        episode
            .trajectory
            .last()
            .is_none_or(|p| p.t < episode.time_s)
    };
    if !wanted {
        return;
    }
    for (transform, command) in &drones {
        let point = TrajectoryPoint {
            t: clock.time_s(),
            x: transform.translation.x,
            z: transform.translation.z,
            heading: heading(transform),
            command: command.0,
        };
        episode.trajectory.push(point);
    }
}

/// The true geometry as seen by rapier scene queries, at flight altitude.
pub(crate) struct RapierFreeSpace<'a, 'w> {
    pub(crate) context: &'a RapierContext<'w>,
    pub(crate) altitude: f32,
}

impl FreeSpace for RapierFreeSpace<'_, '_> {
    fn clearance(&self, at: [f32; 2]) -> f32 {
        self.clearance_within(at, f32::MAX)
    }

    fn clearance_within(&self, at: [f32; 2], within: f32) -> f32 {
        let point = Vec3::new(at[0], self.altitude, at[1]);
        clearance_within(self.context, point, 0.0, within).max(0.0)
    }

    fn ray(&self, from: [f32; 2], dir: [f32; 2], max: f32) -> Option<f32> {
        let origin = Vec3::new(from[0], self.altitude, from[1]);
        let dir = Vec3::new(dir[0], 0.0, dir[1]);
        self.context
            .cast_ray(origin, dir, max, true, QueryFilter::only_fixed())
            .map(|(_, s)| s)
    }
}
