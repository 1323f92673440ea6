//! Spawns the loaded [`Scene`] as entities: side walls, obstacles and the drone, each with a
//! rapier collider and a `Name`.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::components::drone::Drone;
use crate::components::episode::EpisodeSeed;
use crate::components::scene::{ObstacleIndex, Wall};
use crate::scene::{Obstacle, Scene};
use crate::vocab::forward;

pub(crate) fn plugin(app: &mut App) {
    app.init_resource::<EpisodeSeed>()
        .add_systems(Startup, spawn_scene);
}

/// The drone's start in the floor plane for one episode: the scene's start plus seeded jitter.
/// Returns (x, z, heading) in metres and radians.
pub fn start_pose(scene: &Scene, seed: u64) -> (f32, f32, f32) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let s = &scene.start;
    let dz = if s.jitter_z > 0.0 {
        rng.random_range(-s.jitter_z..=s.jitter_z)
    } else {
        0.0
    };
    let dyaw = if s.jitter_yaw_deg > 0.0 {
        rng.random_range(-s.jitter_yaw_deg..=s.jitter_yaw_deg)
    } else {
        0.0
    };
    (s.x, s.z + dz, (s.yaw_deg + dyaw).to_radians())
}

/// Spawns walls, obstacles and the drone of the scene resource.
pub fn spawn_scene(mut commands: Commands, scene: Res<Scene>, seed: Res<EpisodeSeed>) {
    let wall_height = crate::scene::view::wall_height(scene.altitude);
    for (name, (x, z, hx, hz)) in ["wall_left", "wall_right"]
        .into_iter()
        .zip(crate::scene::view::walls(&scene))
    {
        commands.spawn((
            Name::new(name),
            Wall,
            RigidBody::Fixed,
            Collider::cuboid(hx, 0.5 * wall_height, hz),
            Transform::from_xyz(x, 0.5 * wall_height, z),
        ));
    }
    for (i, obstacle) in scene.layout.iter().enumerate() {
        let (kind, collider, transform) = obstacle_body(obstacle);
        commands.spawn((
            Name::new(format!("obstacle_{i}_{kind}")),
            ObstacleIndex(i),
            RigidBody::Fixed,
            collider,
            transform,
        ));
    }
    let (x, z, yaw) = start_pose(&scene, seed.0);
    let drone = Drone::new(&scene.drone);
    let [fx, fz] = forward(yaw);
    commands.spawn((
        Name::new("drone"),
        RigidBody::KinematicVelocityBased,
        Collider::ball(drone.radius),
        Velocity::linear(Vec3::new(fx, 0.0, fz) * drone.speed),
        Transform::from_xyz(x, scene.altitude, z).with_rotation(Quat::from_rotation_y(yaw)),
        drone,
    ));
}

/// An obstacle's kind (for its name), collider and pose: its footprint extruded to its
/// height, standing on the floor.
fn obstacle_body(obstacle: &Obstacle) -> (&'static str, Collider, Transform) {
    match *obstacle {
        Obstacle::Cylinder {
            x,
            z,
            radius,
            height,
            ..
        } => (
            "cylinder",
            Collider::cylinder(0.5 * height, radius),
            Transform::from_xyz(x, 0.5 * height, z),
        ),
        Obstacle::Box {
            x,
            z,
            size_x,
            size_z,
            yaw_deg,
            height,
            ..
        } => (
            "box",
            Collider::cuboid(0.5 * size_x, 0.5 * height, 0.5 * size_z),
            Transform::from_xyz(x, 0.5 * height, z)
                .with_rotation(Quat::from_rotation_y(yaw_deg.to_radians())),
        ),
    }
}
