//! A policy's decisions explained as it flies (`trials --explain`): after each decision the
//! policy is asked why ([`Policy::explain_decision`]); the answers are kept and written
//! beside the trial as `explain.json` (probabilities and each frame's share of the saliency
//! per decision) and `saliency.png` (where: one map per decision, stacked top to bottom).

use std::path::Path;
use std::sync::{Arc, Mutex};

use serde::Serialize;

use super::{CameraSpec, Observation, Policy};
use crate::vocab::Command;

/// One decision explained.
#[derive(Debug, Clone, PartialEq)]
pub struct Explanation {
    /// Simulated time of the decision, seconds (0 for a clip explained outside a flight).
    pub time_s: f64,
    /// Probabilities of left, straight, right, as the policy computes them: the mean over an
    /// ensemble's networks and, with the mirror view, over both views.
    pub probabilities: [f32; 3],
    /// The command explained: the most probable one unless another was asked for.
    pub command: Command,
    /// Frames of the input clip (the network's, oldest first: 15 for the 3D-CNN, else 1).
    pub frames: usize,
    /// Input height, pixels (the camera's, shrunk by the model's `downsample`).
    pub height: usize,
    /// Input width, pixels.
    pub width: usize,
    /// |∂p/∂x|: how much the explained command's probability moves per unit of each input
    /// pixel's gray level (0–1 scale), `frames × height × width`, row-major, top row first.
    pub saliency: Vec<f32>,
    /// The clip's newest frame as the network reads it, `height × width` gray levels.
    pub input: Vec<u8>,
}

impl Explanation {
    /// Each frame's share of the saliency, oldest first, summing to 1 (all 0 when the
    /// gradient is zero everywhere): which frames mattered.
    pub fn per_frame(&self) -> Vec<f32> {
        let sums: Vec<f32> = self
            .saliency
            .chunks(self.height * self.width)
            .map(|frame| frame.iter().sum())
            .collect();
        let total: f32 = sums.iter().sum();
        if total > 0.0 {
            sums.iter().map(|s| s / total).collect()
        } else {
            vec![0.0; sums.len()]
        }
    }

    /// The saliency summed over the clip's frames, `height × width`: where in the image.
    pub fn per_pixel(&self) -> Vec<f32> {
        let mut sum = vec![0.0; self.height * self.width];
        for frame in self.saliency.chunks(self.height * self.width) {
            for (s, v) in sum.iter_mut().zip(frame) {
                *s += v;
            }
        }
        sum
    }
}

/// The explanations of one flight's decisions, oldest first.
pub type ExplainLog = Arc<Mutex<Vec<Explanation>>>;

/// `inner`, flying as it does, its every explained decision appended to a log.
pub struct Explained {
    inner: Box<dyn Policy>,
    log: ExplainLog,
}

impl Explained {
    /// Wraps `inner`; its explanations go to `log`.
    pub fn new(inner: Box<dyn Policy>, log: ExplainLog) -> Self {
        Self { inner, log }
    }
}

impl Policy for Explained {
    fn decide(&mut self, observation: &Observation) -> Command {
        let command = self.inner.decide(observation);
        let ready = self.inner.explain_decision(observation, command);
        self.log
            .lock()
            .expect("the log is only ever appended to")
            .extend(ready);
        command
    }

    fn finish_explaining(&mut self) -> Vec<Explanation> {
        let rest = self.inner.finish_explaining();
        self.log
            .lock()
            .expect("the log is only ever appended to")
            .extend(rest);
        Vec::new()
    }

    fn check_camera(&self, camera: &CameraSpec) -> Result<(), String> {
        self.inner.check_camera(camera)
    }

    fn probabilities(&self) -> Option<[f32; 3]> {
        self.inner.probabilities()
    }
}

/// One decision in `explain.json`.
#[derive(Debug, Serialize)]
struct Decision {
    /// Simulated time, seconds.
    t: f64,
    command: &'static str,
    probabilities: [f32; 3],
    /// Each input frame's share of the saliency, oldest first.
    frame_shares: Vec<f32>,
    /// The largest value of the decision's map in `saliency.png`, which is drawn as 255.
    peak: f32,
}

/// `explain.json`.
#[derive(Debug, Serialize)]
struct ExplainFile {
    /// Size of each map in `saliency.png`, pixels: the network's input.
    width: usize,
    height: usize,
    /// Frames of each decision's clip.
    frames: usize,
    decisions: Vec<Decision>,
}

/// Writes `log` into `dir` (created): `explain.json`; `saliency.png` with one map per
/// decision ([`Explanation::per_pixel`], scaled to its own peak), top to bottom; and
/// `input.png`, the newest input frame of each decision, alike. Nothing is written for an
/// empty log.
pub fn write_explanations(dir: &Path, log: &[Explanation]) -> Result<(), String> {
    let Some(first) = log.first() else {
        return Ok(());
    };
    let (width, height) = (first.width, first.height);
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut strip = Vec::with_capacity(width * height * log.len());
    let mut inputs = Vec::with_capacity(width * height * log.len());
    let mut decisions = Vec::with_capacity(log.len());
    for e in log {
        let map = e.per_pixel();
        let peak = map.iter().copied().fold(0.0f32, f32::max);
        let scale = if peak > 0.0 { 255.0 / peak } else { 0.0 };
        strip.extend(map.iter().map(|v| (v * scale).round() as u8));
        inputs.extend_from_slice(&e.input);
        decisions.push(Decision {
            t: e.time_s,
            command: crate::dataset::command_name(e.command),
            probabilities: e.probabilities,
            frame_shares: e.per_frame(),
            peak,
        });
    }
    for (name, pixels) in [("saliency.png", strip), ("input.png", inputs)] {
        let png = dir.join(name);
        image::GrayImage::from_raw(width as u32, (height * log.len()) as u32, pixels)
            .expect("one image per decision")
            .save(&png)
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    let file = ExplainFile {
        width,
        height,
        frames: first.frames,
        decisions,
    };
    let json = dir.join("explain.json");
    let text = serde_json::to_string(&file).expect("plain data serialises");
    std::fs::write(&json, text).map_err(|e| format!("{}: {e}", json.display()))
}
