//! The renderers that draw the drone camera's frames from the scene's view
//! ([`crate::scene::view`]): the CPU ray caster, Bevy's GPU renderer, their parity check,
//! and the sensor model both apply.

pub mod cpu;
#[cfg(feature = "render")]
pub mod gpu;
#[cfg(feature = "render")]
pub mod parity;
pub mod sensor;

use bevy::math::Vec3;

/// The camera's pose: at the drone's nose, level, looking along the heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Optical centre, world frame, metres.
    pub position: Vec3,
    /// Heading, radians (0 faces +x, positive left).
    pub heading: f32,
}
