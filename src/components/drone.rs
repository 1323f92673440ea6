//! The drone: constant forward speed at constant altitude, heading changed incrementally.

use bevy::prelude::*;

use crate::scene::DroneParams;
use crate::vocab::Command;

/// The simulated drone. Its pose lives in `Transform` (world frame, metres); heading is the
/// yaw about +y, 0 facing +x, positive turning left (towards −z).
#[derive(Component, Debug, Clone)]
#[require(HeadingCommand, Transform)]
pub struct Drone {
    /// Forward speed, metres per second.
    pub speed: f32,
    /// Yaw rate while Left or Right is held, radians per second.
    pub max_yaw_rate: f32,
    /// Time constant of the lag from commanded to actual yaw rate, seconds.
    pub response_s: f32,
    /// Radius of the body sphere, metres.
    pub radius: f32,
    /// Current yaw rate, radians per second (positive = turning left).
    pub yaw_rate: f32,
}

impl Drone {
    /// A drone at rest in yaw with the given dynamics.
    pub fn new(params: &DroneParams) -> Self {
        Self {
            speed: params.speed,
            max_yaw_rate: params.yaw_rate_deg.to_radians(),
            response_s: params.response_s,
            radius: params.radius,
            yaw_rate: 0.0,
        }
    }
}

/// The command in force on a drone; written by its policy at each decision tick and held
/// until the next one.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HeadingCommand(pub Command);

/// Heading of a pose, radians: yaw about +y, 0 facing +x, positive towards −z.
pub fn heading(transform: &Transform) -> f32 {
    transform.rotation.to_euler(EulerRot::YXZ).0
}
