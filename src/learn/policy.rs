//! A trained run as a [`Policy`]: the camera's last frames in, the arg-max command out.

use std::path::{Path, PathBuf};

use burn::prelude::*;

use super::data::{ClipBatcher, clip_frames, shrink};
use super::model::{ModelConfig, ModelKind, Net};
use crate::policy::{CameraSpec, Command, Observation, Policy};

/// Why a run folder cannot fly.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A file is missing or unreadable.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The run holds another kind of network than asked for.
    #[error("{path}: this run is a `{found}` model, not `{wanted}`; use --policy {found}:{dir}")]
    Kind {
        /// config.json.
        path: PathBuf,
        /// Kind asked for.
        wanted: &'static str,
        /// Kind in the file.
        found: &'static str,
        /// The run folder.
        dir: String,
    },
}

/// A trained network and its config, loaded for inference on the CPU.
#[derive(Debug)]
pub struct LearnedPolicy {
    config: ModelConfig,
    net: Net,
    device: Device,
}

impl LearnedPolicy {
    /// Loads `dir/config.json` and `dir/model.bpk`; `kind` must match the config.
    pub fn load(dir: &Path, kind: ModelKind) -> Result<Self, RunError> {
        let path = dir.join("config.json");
        if !dir.is_dir() {
            return Err(RunError::File {
                path: dir.to_owned(),
                message: "no such run folder (train one with `train --out DIR`)".into(),
            });
        }
        let config = ModelConfig::load(&path).map_err(|e| RunError::File {
            path: path.clone(),
            message: e.to_string(),
        })?;
        if config.kind != kind {
            return Err(RunError::Kind {
                path,
                wanted: kind.as_str(),
                found: config.kind.as_str(),
                dir: dir.display().to_string(),
            });
        }
        let device = Device::flex();
        let weights = dir.join("model.bpk");
        let net = config
            .init(&device)
            .try_load_file(&weights)
            .map_err(|e| RunError::File {
                path: weights,
                message: format!("does not match config.json ({}): {e}", config.kind.as_str()),
            })?;
        Ok(Self {
            config,
            net,
            device,
        })
    }

    /// The loaded config.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Logits for one clip of camera frames (each `camera_width × camera_height`, oldest
    /// first, fewer than the clip length padded with the oldest).
    pub fn logits(&self, frames: &[&[u8]]) -> [f32; 3] {
        let c = &self.config;
        let pixels: Vec<u8> = clip_frames(frames.len() - 1, c.frames_used())
            .flat_map(|f| shrink(frames[f], c.camera_width, c.camera_height, c.downsample))
            .collect();
        let input = ClipBatcher::new(c).frames(&pixels, &self.device);
        let out = self.net.forward(input).into_data();
        let v: Vec<f32> = out.try_to_vec().expect("logits are f32");
        [v[0], v[1], v[2]]
    }
}

impl Policy for LearnedPolicy {
    fn decide(&mut self, observation: &Observation) -> Command {
        let frames: Vec<&[u8]> = observation
            .frames
            .frames()
            .map(|f| f.pixels.as_slice())
            .collect();
        if frames.is_empty() {
            return Command::Straight;
        }
        let logits = self.logits(&frames);
        let best = (0..3)
            .max_by(|&a, &b| logits[a].total_cmp(&logits[b]))
            .expect("three logits");
        Command::ALL[best]
    }

    fn check_camera(&self, camera: &CameraSpec) -> Result<(), String> {
        let c = &self.config;
        let Some(renderer) = camera.renderer else {
            return Err("a learned policy needs the camera: use --renderer cpu".into());
        };
        let mut problems = Vec::new();
        if renderer != c.renderer {
            problems.push(format!(
                "trained on {} frames, the trial's camera uses the {} renderer",
                c.renderer.as_str(),
                renderer.as_str()
            ));
        }
        if (camera.width, camera.height) != (c.camera_width, c.camera_height) {
            problems.push(format!(
                "trained on {}×{} frames, the camera gives {}×{}",
                c.camera_width, c.camera_height, camera.width, camera.height
            ));
        }
        if camera.history < c.frames_used() {
            problems.push(format!(
                "reads {}-frame clips, the camera keeps {} frames",
                c.frames_used(),
                camera.history
            ));
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems.join("; "))
        }
    }
}
