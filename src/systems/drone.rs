//! Heading dynamics: the held command sets a target yaw rate, reached through a first-order
//! lag; the result becomes the kinematic body's velocity for the next physics step.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use crate::SimSystems;
use crate::components::drone::{Drone, HeadingCommand, heading};

pub(crate) fn plugin(app: &mut App) {
    app.add_systems(
        FixedUpdate,
        apply_heading_command
            .in_set(SimSystems::Act)
            .run_if(crate::systems::episode::running),
    );
}

/// Turns each drone's command into the velocity of its kinematic body.
pub fn apply_heading_command(
    time: Res<Time<Fixed>>,
    mut drones: Query<(&mut Drone, &HeadingCommand, &Transform, &mut Velocity)>,
) {
    let dt = time.timestep().as_secs_f32();
    for (mut drone, command, transform, mut velocity) in &mut drones {
        let target = command.0.yaw_sign() * drone.max_yaw_rate;
        let blend = if drone.response_s > 0.0 {
            1.0 - (-dt / drone.response_s).exp()
        } else {
            1.0
        };
        drone.yaw_rate += (target - drone.yaw_rate) * blend;
        let [fx, fz] = crate::vocab::forward(heading(transform));
        velocity.linear = Vec3::new(fx, 0.0, fz) * drone.speed;
        velocity.angular = Vec3::new(0.0, drone.yaw_rate, 0.0);
    }
}
