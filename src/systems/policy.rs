//! The policy loop: at each 15 Hz decision tick every drone's [`Pilot`] reads an
//! [`Observation`] and its [`Command`] becomes the drone's [`HeadingCommand`]. The policies
//! come from plugins: [`BuiltinPoliciesPlugin`] here, the learned ones from the binaries.

use bevy::prelude::*;
use bevy_rapier3d::prelude::ReadRapierContext;

use crate::SimSystems;
use crate::components::camera::{DroneCamera, Frames};
use crate::components::drone::{Drone, HeadingCommand, heading};
use crate::components::episode::{EpisodeSeed, SimClock};
use crate::components::policy::{Pilot, PolicyRegistry};
use crate::policy::{Observation, Pose};
use crate::render::sensor::compass_reading;
use crate::scene::Scene;
use crate::systems::episode::RapierFreeSpace;
use crate::systems::scripted::BuiltinPoliciesPlugin;
use crate::vocab::{Command, FrameHistory};

pub(crate) fn plugin(app: &mut App) {
    app.add_plugins(BuiltinPoliciesPlugin)
        .init_resource::<PolicyRegistry>()
        .add_systems(
            FixedUpdate,
            decide_heading
                .in_set(SimSystems::Decide)
                .run_if(crate::systems::episode::running),
        );
}

/// The registry a trial app will have, for binaries that choose a policy before any trial
/// app exists: the built-in policies plus those `extend` adds (the learned policies, user
/// plugins).
pub fn policy_registry(extend: &dyn Fn(&mut App)) -> PolicyRegistry {
    let mut app = App::new();
    app.add_plugins(BuiltinPoliciesPlugin);
    extend(&mut app);
    app.world().resource::<PolicyRegistry>().clone()
}

/// Asks each drone's policy for a command on decision ticks.
pub fn decide_heading(
    clock: Res<SimClock>,
    scene: Res<Scene>,
    seed: Option<Res<EpisodeSeed>>,
    rapier: ReadRapierContext,
    mut drones: Query<(Entity, &Drone, &Transform, &mut Pilot, &mut HeadingCommand)>,
    cameras: Query<(&ChildOf, &Frames), With<DroneCamera>>,
) {
    if !clock.is_decision_tick() {
        return;
    }
    let Ok(context) = rapier.single() else {
        return;
    };
    let free_space = RapierFreeSpace {
        context: &context,
        altitude: scene.altitude,
    };
    const NO_FRAMES: &FrameHistory = &FrameHistory::new();
    let seed = seed.map_or(0, |s| s.0);
    let tick = clock.step / clock.steps_per_decision as u64;
    for (entity, drone, transform, mut pilot, mut command) in &mut drones {
        let frames = cameras
            .iter()
            .find(|(parent, _)| parent.parent() == entity)
            .map_or(NO_FRAMES, |(_, frames)| &frames.0);
        let pose = Pose {
            x: transform.translation.x,
            z: transform.translation.z,
            heading: heading(transform),
        };
        let observation = Observation {
            time_s: clock.time_s(),
            pose,
            compass: compass_reading(&scene.compass, pose.heading, seed, tick),
            yaw_rate: drone.yaw_rate,
            speed: drone.speed,
            max_yaw_rate: drone.max_yaw_rate,
            response_s: drone.response_s,
            radius: drone.radius,
            hfov: scene.camera.hfov_deg.to_radians(),
            goal_x: scene.length,
            half_width: 0.5 * scene.width,
            free_space: &free_space,
            frames,
        };
        let chosen: Command = pilot.0.decide(&observation);
        command.0 = chosen;
    }
}
