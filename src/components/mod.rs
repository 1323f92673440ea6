//! Plain data of each feature: components, resources and the scene format.

pub mod camera;
pub mod drone;
pub mod episode;
#[cfg(feature = "play")]
pub mod play;
pub mod policy;
pub mod scene;
