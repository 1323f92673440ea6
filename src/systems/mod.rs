//! Systems of each feature, each file with the `plugin` that registers them.

pub mod camera;
pub mod drone;
pub mod episode;
pub mod learned;
#[cfg(feature = "play")]
pub mod play;
pub mod policy;
pub mod scene;
pub mod scripted;
