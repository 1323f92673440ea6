//! The drone camera: a 160×120 grayscale pinhole camera on the drone's nose, captured at
//! exactly 15 Hz of simulated time.

use std::path::PathBuf;

use bevy::prelude::*;

use crate::scene::view::RenderWorld;
use crate::vocab::{FrameHistory, RendererKind};

/// The camera entity, a child of its drone. It looks along the drone's heading, level.
#[derive(Component, Debug, Clone)]
#[require(Frames)]
pub struct DroneCamera {
    /// How far ahead of the drone's centre the optical centre sits, metres.
    pub offset: f32,
    /// Which renderer draws its frames.
    pub renderer: RendererKind,
}

/// The camera's recent frames: the observation vision policies read.
#[derive(Component, Debug, Clone, Default, Deref, DerefMut)]
pub struct Frames(pub FrameHistory);

/// How cameras are set up in this run.
#[derive(Resource, Debug, Clone)]
pub struct CameraConfig {
    /// Renderer for every drone camera.
    pub renderer: RendererKind,
    /// When set, every frame is also written as `DIR/frame_NNNNNN.png`, with a contact
    /// sheet at the end of the episode.
    pub dump_dir: Option<PathBuf>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            renderer: RendererKind::Cpu,
            dump_dir: None,
        }
    }
}

/// The scene as cameras see it in this episode (randomization applied).
#[derive(Resource, Debug, Clone, Deref)]
pub struct CameraWorld(pub RenderWorld);
