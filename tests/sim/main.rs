//! Integration tests of the headless simulator, in one binary (each test binary links Bevy).

mod common;

#[cfg(feature = "wgpu")]
mod backend;
mod camera;
mod causal;
mod cli;
mod dataset;
mod env;
mod episode;
mod explain;
mod faults;
mod heading;
mod imitation;
mod layering;
mod learn;
#[cfg(feature = "render")]
mod parity;
#[cfg(feature = "play")]
mod play;
mod policies;
mod render;
mod report;
mod scene;
mod shards;
