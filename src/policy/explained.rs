//! A policy's decisions explained as it flies (`trials --explain`): after each decision the
//! policy is asked why ([`Policy::explain_decision`]); the answers are kept and written
//! beside the trial as `explain.json` (probabilities and each frame's share of the saliency
//! per decision), `saliency.png` (where: one map per decision, stacked top to bottom),
//! `input.png` (what: the input frame of each decision, alike) and `layers.png` (the layers'
//! activations along the flight).

use std::path::Path;
use std::sync::{Arc, Mutex};

use serde::Serialize;

use super::{CameraSpec, Observation, Policy};
use crate::vocab::{Command, DECISION_HZ};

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
    /// The layers of [`Self::activations`], input end first: name and channels (units of a
    /// fully connected layer).
    pub layers: Vec<(&'static str, usize)>,
    /// Each layer's mean activation per channel over the clip (after its ReLU; the first
    /// network's, plain view), the layers one after another: what the layers saw.
    pub activations: Vec<f32>,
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

/// The explanations of one flight's decisions, oldest first once the flight is over.
pub type ExplainLog = Arc<Mutex<Vec<Explanation>>>;

/// The end of a failed flight explained decision by decision whatever `every` is, seconds:
/// where the failure is decided (the report's failure gallery shows it).
pub const TAIL_S: f64 = 2.0;

/// `trials --explain`'s default: every 4th decision (3.75 Hz), and all of a failed flight's
/// last [`TAIL_S`].
pub const EVERY: usize = 4;

/// `inner`, flying as it does, its explained decisions appended to a log: every `every`-th
/// decision from the first, and every decision of a failed flight's last [`TAIL_S`].
pub struct Explained {
    inner: Box<dyn Policy>,
    log: ExplainLog,
    every: usize,
    decisions: usize,
}

impl Explained {
    /// Wraps `inner`; its explanations of every `every`-th decision (at least 1) and of a
    /// failed flight's last [`TAIL_S`] go to `log`.
    pub fn new(inner: Box<dyn Policy>, log: ExplainLog, every: usize) -> Self {
        Self {
            inner,
            log,
            every: every.max(1),
            decisions: 0,
        }
    }

    fn append(&self, explanations: Vec<Explanation>) {
        self.log
            .lock()
            .expect("the log is only ever appended to")
            .extend(explanations);
    }
}

impl Policy for Explained {
    fn decide(&mut self, observation: &Observation) -> Command {
        let command = self.inner.decide(observation);
        let if_last = !self.decisions.is_multiple_of(self.every);
        self.decisions += 1;
        let ready = self.inner.explain_decision(observation, command, if_last);
        self.append(ready);
        command
    }

    fn finish_explaining(&mut self, failed: bool) -> Vec<Explanation> {
        let rest = self.inner.finish_explaining(failed);
        let mut log = self.log.lock().expect("the log is only ever appended to");
        log.extend(rest);
        log.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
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
    /// The rows of `layers.png`, top first: each layer's name and channels.
    layers: Vec<(&'static str, usize)>,
    decisions: Vec<Decision>,
}

/// Height of a channel's row in `layers.png`, pixels; layers are a row apart.
const LAYER_ROW: usize = 3;

/// `layers.png`: one column per decision tick from the first explained decision to the
/// last, showing the newest explained decision at that time; one row of [`LAYER_ROW`] pixels
/// per channel, the layers top to bottom with a gray row between them; black where a
/// channel is at its peak over the flight, white where it is 0.
fn layers_image(log: &[Explanation]) -> image::GrayImage {
    let layers = &log[0].layers;
    let channels: usize = layers.iter().map(|(_, c)| c).sum();
    let peaks: Vec<f32> = (0..channels)
        .map(|c| log.iter().map(|e| e.activations[c]).fold(0.0, f32::max))
        .collect();
    let tick = |e: &Explanation| (e.time_s * DECISION_HZ as f64).round() as i64;
    let first = tick(&log[0]);
    let columns = (tick(&log[log.len() - 1]) - first + 1) as usize;
    let height = (channels + layers.len() - 1) * LAYER_ROW;
    // The top row of each channel: its layer's earlier channels and layers, a row each.
    let tops: Vec<usize> = (layers.iter().enumerate())
        .flat_map(|(layer, (_, count))| std::iter::repeat_n(layer, *count))
        .enumerate()
        .map(|(c, layer)| (c + layer) * LAYER_ROW)
        .collect();
    let mut image = image::GrayImage::from_pixel(columns as u32, height as u32, image::Luma([160]));
    let mut shown = 0;
    for x in 0..columns {
        while shown + 1 < log.len() && tick(&log[shown + 1]) - first <= x as i64 {
            shown += 1;
        }
        for (c, top) in tops.iter().enumerate() {
            let share = if peaks[c] > 0.0 {
                log[shown].activations[c] / peaks[c]
            } else {
                0.0
            };
            let ink = image::Luma([(255.0 * (1.0 - share)).round() as u8]);
            for y in *top..top + LAYER_ROW {
                image.put_pixel(x as u32, y as u32, ink);
            }
        }
    }
    image
}

/// Writes `log` into `dir` (created): `explain.json`; `saliency.png` with one map per
/// decision ([`Explanation::per_pixel`], scaled to its own peak), top to bottom;
/// `input.png`, the newest input frame of each decision, alike; and `layers.png`, the
/// layers' activations along the flight. Nothing is written for an empty log.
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
    let strips = [("saliency.png", strip), ("input.png", inputs)].map(|(name, pixels)| {
        let image = image::GrayImage::from_raw(width as u32, (height * log.len()) as u32, pixels);
        (name, image.expect("one image per decision"))
    });
    for (name, image) in strips
        .into_iter()
        .chain([("layers.png", layers_image(log))])
    {
        let png = dir.join(name);
        image
            .save(&png)
            .map_err(|e| format!("{}: {e}", png.display()))?;
    }
    let file = ExplainFile {
        width,
        height,
        frames: first.frames,
        layers: first.layers.clone(),
        decisions,
    };
    let json = dir.join("explain.json");
    let text = serde_json::to_string(&file).expect("plain data serialises");
    std::fs::write(&json, text).map_err(|e| format!("{}: {e}", json.display()))
}
