//! The policy loop: at each 15 Hz decision tick every drone's [`Pilot`] reads an
//! [`Observation`] and its [`Command`] becomes the drone's [`HeadingCommand`].

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use crate::SimSystems;
use crate::components::camera::{DroneCamera, Frames};
use crate::components::drone::{Drone, HeadingCommand, heading};
use crate::components::episode::SimClock;
use crate::components::policy::{Pilot, PolicyRegistry};
use crate::components::scene::Scene;
use crate::policy::expert::Expert;
use crate::policy::straight::Straight;
use crate::policy::teacher::{Teacher, TeacherConfig};
use crate::policy::{Command, FrameHistory, FreeSpace, Observation, Pose};

pub(crate) fn plugin(app: &mut App) {
    add_shipped_policies(app);
    app.init_resource::<PolicyRegistry>().add_systems(
        FixedUpdate,
        decide_heading
            .in_set(SimSystems::Decide)
            .run_if(crate::systems::episode::running),
    );
}

/// Registers the policies that ship with kestrel: `expert` and `straight`.
pub struct BuiltinPoliciesPlugin;

impl Plugin for BuiltinPoliciesPlugin {
    fn build(&self, app: &mut App) {
        let mut registry = app.world_mut().get_resource_or_init::<PolicyRegistry>();
        registry.register(
            "expert",
            "privileged scripted expert: probes the true geometry, steers to the freest heading",
            |_| Ok(Box::new(Expert::default())),
        );
        registry.register(
            "teacher",
            "imitable scripted teacher: decides only from what the camera has seen; teacher[:range=M,memory=S,engage=DEG,release=DEG]",
            |arg| Ok(Box::new(Teacher::new(TeacherConfig::parse(arg)?))),
        );
        registry.register("straight", "always straight: the floor to beat", |_| {
            Ok(Box::new(Straight))
        });
    }
}

/// Every policy plugin kestrel ships: the built-in ones and the learned ones.
fn add_shipped_policies(app: &mut App) {
    app.add_plugins((
        BuiltinPoliciesPlugin,
        crate::systems::learned::LearnedPoliciesPlugin,
    ));
}

/// The registry a trial app will have, for binaries that choose a policy before any trial
/// app exists: the shipped policies plus those `extend` adds (user plugins).
pub fn policy_registry(extend: &dyn Fn(&mut App)) -> PolicyRegistry {
    let mut app = App::new();
    add_shipped_policies(&mut app);
    extend(&mut app);
    app.world().resource::<PolicyRegistry>().clone()
}

/// The registry of the shipped policies alone.
pub fn builtin_registry() -> PolicyRegistry {
    policy_registry(&|_| {})
}

/// The true geometry as seen by rapier scene queries, at flight altitude.
struct RapierFreeSpace<'a, 'w> {
    context: &'a RapierContext<'w>,
    altitude: f32,
}

impl FreeSpace for RapierFreeSpace<'_, '_> {
    fn clearance(&self, at: [f32; 2]) -> f32 {
        let point = Vec3::new(at[0], self.altitude, at[1]);
        crate::systems::episode::clearance(self.context, point, 0.0).max(0.0)
    }

    fn ray(&self, from: [f32; 2], dir: [f32; 2], max: f32) -> Option<f32> {
        let origin = Vec3::new(from[0], self.altitude, from[1]);
        let dir = Vec3::new(dir[0], 0.0, dir[1]);
        self.context
            .cast_ray(origin, dir, max, true, QueryFilter::only_fixed())
            .map(|(_, s)| s)
    }
}

/// Asks each drone's policy for a command on decision ticks.
pub fn decide_heading(
    clock: Res<SimClock>,
    scene: Res<Scene>,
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
    for (entity, drone, transform, mut pilot, mut command) in &mut drones {
        let frames = cameras
            .iter()
            .find(|(parent, _)| parent.parent() == entity)
            .map_or(NO_FRAMES, |(_, frames)| &frames.0);
        let observation = Observation {
            time_s: clock.time_s(),
            pose: Pose {
                x: transform.translation.x,
                z: transform.translation.z,
                heading: heading(transform),
            },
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
