//! The shared vocabulary, the bottom of the crate: commands and their class names, the
//! confusion matrix over them, outcomes, renderer names and frames. Used by every layer
//! above; imports nothing of the crate.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

/// Decisions, trajectory samples (and camera frames) per simulated second.
pub const DECISION_HZ: u32 = 15;

/// One of the three incremental heading commands of the thesis. Left and Right turn the
/// heading at the drone's yaw rate for as long as they are held; Straight holds it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Command {
    /// Turn left (heading increases, towards −z).
    Left,
    /// Hold the heading.
    #[default]
    Straight,
    /// Turn right (heading decreases, towards +z).
    Right,
}

/// Class names in label order (left, straight, right), as datasets and reports write them.
pub const CLASSES: [&str; 3] = ["left", "straight", "right"];

impl Command {
    /// All commands in label order (left, straight, right), as datasets one-hot them.
    pub const ALL: [Command; 3] = [Command::Left, Command::Straight, Command::Right];

    /// Its class index: its position in [`Command::ALL`] (0 left, 1 straight, 2 right).
    pub fn index(self) -> usize {
        match self {
            Command::Left => 0,
            Command::Straight => 1,
            Command::Right => 2,
        }
    }

    /// +1 for Left, 0 for Straight, −1 for Right: the sign of the yaw rate it asks for.
    pub fn yaw_sign(self) -> f32 {
        match self {
            Command::Left => 1.0,
            Command::Straight => 0.0,
            Command::Right => -1.0,
        }
    }
}

/// Unit forward vector (x, z) of a heading in the floor plane; heading in radians, 0 facing
/// +x, positive towards −z.
pub fn forward(heading: f32) -> [f32; 2] {
    [heading.cos(), -heading.sin()]
}

/// A 3 × 3 confusion matrix: `counts[true][predicted]`, classes in label order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    /// Clip counts, rows = true class, columns = predicted class.
    pub counts: [[usize; 3]; 3],
}

impl Confusion {
    /// Counts one prediction.
    pub fn add(&mut self, truth: usize, predicted: usize) {
        self.counts[truth][predicted] += 1;
    }

    /// Clips counted.
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Share on the diagonal; 0 when empty.
    pub fn accuracy(&self) -> f64 {
        let right: usize = (0..3).map(|i| self.counts[i][i]).sum();
        right as f64 / self.total().max(1) as f64
    }

    /// Share of the clips of class `truth` predicted as that class (its recall); 0 when the
    /// class has no clips.
    pub fn recall(&self, truth: usize) -> f64 {
        self.row_shares(truth)[truth]
    }

    /// Mean recall over the classes present: the accuracy a class-balanced test set would
    /// give. Always-straight scores 1/3 on it whenever turns are present.
    pub fn balanced_accuracy(&self) -> f64 {
        let present: Vec<usize> = (0..3)
            .filter(|&t| self.counts[t].iter().sum::<usize>() > 0)
            .collect();
        present.iter().map(|&t| self.recall(t)).sum::<f64>() / present.len().max(1) as f64
    }

    /// Accuracy of always predicting `straight` on the same clips.
    pub fn straight_baseline(&self) -> f64 {
        self.counts[1].iter().sum::<usize>() as f64 / self.total().max(1) as f64
    }

    /// Row `truth` as shares of its clips (the thesis's tables are row-normalised).
    pub fn row_shares(&self, truth: usize) -> [f64; 3] {
        let n = self.counts[truth].iter().sum::<usize>().max(1) as f64;
        self.counts[truth].map(|c| c as f64 / n)
    }

    /// The scores in one phrase: accuracy beside always-straight's, balanced accuracy and each
    /// class's recall, in percent.
    pub fn scores(&self) -> String {
        format!(
            "accuracy {:.1}% (always-straight {:.1}%), balanced accuracy {:.1}% (recall left {:.1}%, straight {:.1}%, right {:.1}%)",
            100.0 * self.accuracy(),
            100.0 * self.straight_baseline(),
            100.0 * self.balanced_accuracy(),
            100.0 * self.recall(0),
            100.0 * self.recall(1),
            100.0 * self.recall(2),
        )
    }

    /// `true\predicted,left,straight,right` then one row per true class, counts.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("true\\predicted,left,straight,right\n");
        for (name, row) in CLASSES.iter().zip(&self.counts) {
            s.push_str(&format!("{name},{},{},{}\n", row[0], row[1], row[2]));
        }
        s
    }

    /// A Markdown table, counts with row shares in parentheses.
    pub fn to_markdown(&self) -> String {
        let mut s =
            String::from("| true \\ predicted | left | straight | right |\n|---|---|---|---|\n");
        for (t, name) in CLASSES.iter().enumerate() {
            let shares = self.row_shares(t);
            s.push_str(&format!("| {name} |"));
            for (count, share) in self.counts[t].iter().zip(shares) {
                s.push_str(&format!(" {count} ({:.1}%) |", 100.0 * share));
            }
            s.push('\n');
        }
        s
    }
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The drone crossed the goal line.
    Success,
    /// The drone came within the failure clearance (0.05 m) of an obstacle or wall.
    Collision,
    /// Neither happened within the scene's timeout.
    Timeout,
    /// The drone's centre left the corridor: behind the back ends of the side walls, or
    /// outside them. A failure, so that rounding the end of a wall is no way to the goal.
    OutOfBounds,
}

impl Outcome {
    /// Lower-case name used in files and tables.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::Collision => "collision",
            Outcome::Timeout => "timeout",
            Outcome::OutOfBounds => "out_of_bounds",
        }
    }

    /// Every outcome.
    pub const ALL: [Outcome; 4] = [
        Outcome::Success,
        Outcome::Collision,
        Outcome::Timeout,
        Outcome::OutOfBounds,
    ];

    /// The outcome named `name` in files ([`Self::as_str`]).
    pub fn from_name(name: &str) -> Option<Outcome> {
        Outcome::ALL.into_iter().find(|o| o.as_str() == name)
    }
}

/// Image width, pixels (the thesis's 160×120).
pub const WIDTH: usize = 160;
/// Image height, pixels.
pub const HEIGHT: usize = 120;

/// Which renderer made a frame; recorded with every frame so that datasets and trials can
/// tell frames of different renderers apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RendererKind {
    /// The ray caster of scene primitives in `render::cpu`.
    Cpu,
    /// Bevy's GPU renderer, read back from a render target.
    Gpu,
}

impl RendererKind {
    /// Lower-case name for files and flags.
    pub fn as_str(self) -> &'static str {
        match self {
            RendererKind::Cpu => "cpu",
            RendererKind::Gpu => "gpu",
        }
    }
}

/// One captured camera image.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// 0 for the first frame of the episode, then 1, 2, ….
    pub index: u64,
    /// Simulated time the frame shows, seconds.
    pub time_s: f64,
    /// Gray levels, row-major, top row first, [`WIDTH`] × [`HEIGHT`].
    pub pixels: Vec<u8>,
    /// Which renderer made it.
    pub renderer: RendererKind,
}

/// The code a run was made with: the crate version and the commit it was built from.
pub fn code_version() -> String {
    format!("{} ({})", env!("CARGO_PKG_VERSION"), env!("KESTREL_COMMIT"))
}

/// The CPU this process runs on: its model name (from `/proc/cpuinfo`, "unknown" elsewhere)
/// and its widest vector instructions that kestrel's kernels choose at run time
/// (`avx512`, `avx2` or `none`). Training on the CPU sums some products in another order
/// without AVX-512 (see `learn::kernels`), so the same settings, data and code may train
/// other weights on another machine.
pub fn cpu_version() -> String {
    let name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find_map(|l| l.strip_prefix("model name")?.split_once(':'))
                .map(|(_, name)| name.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown".to_owned());
    format!("{name} ({})", vector_level())
}

/// The widest of the vector instruction sets kestrel's kernels dispatch on.
fn vector_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512";
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return "avx2";
        }
    }
    "none"
}

/// Frames per clip: the thesis's 15 (1 s at 15 Hz).
pub const HISTORY_LEN: usize = 15;

/// How many frames a [`FrameHistory`] keeps: a clip of [`HISTORY_LEN`] frames taken every
/// third frame (a strided 3D-CNN's widest clip, 2.8 s).
pub const FRAMES_KEPT: usize = 43;

/// The last [`FRAMES_KEPT`] frames of a camera, oldest first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameHistory {
    frames: VecDeque<Frame>,
}

impl FrameHistory {
    /// An empty history.
    pub const fn new() -> Self {
        Self {
            frames: VecDeque::new(),
        }
    }

    /// Adds the newest frame, dropping the oldest beyond [`FRAMES_KEPT`].
    pub fn push(&mut self, frame: Frame) {
        if self.frames.len() == FRAMES_KEPT {
            self.frames.pop_front();
        }
        self.frames.push_back(frame);
    }

    /// Frames held, oldest first.
    pub fn frames(&self) -> impl ExactSizeIterator<Item = &Frame> {
        self.frames.iter()
    }

    /// The most recent frame.
    pub fn latest(&self) -> Option<&Frame> {
        self.frames.back()
    }

    /// For a viewer that has shown frame `shown` of this episode (`None`: none yet): the next
    /// frame to show, the oldest after it among the newest [`HISTORY_LEN`] held, and how many
    /// frames between the two it skips. `None` when the newest frame is shown. Indices restart at 0 with each
    /// episode, so a `shown` at or past the newest frame's index means a new episode, unless
    /// it is the newest. A viewer that shows one frame a draw this way shows every frame as
    /// long as it falls fewer than [`HISTORY_LEN`] frames behind.
    pub fn next_to_show(&self, shown: Option<u64>) -> Option<(&Frame, u64)> {
        let newest = self.latest()?.index;
        let first_unseen = match shown {
            Some(index) if index == newest => return None,
            Some(index) if index < newest => index + 1,
            _ => 0,
        };
        // One episode's frames are consecutive, and the history ends with the newest; a
        // viewer is shown no frame older than a clip.
        let shown_from = self.frames.len().min(HISTORY_LEN) as u64;
        let oldest_held = newest.saturating_sub(shown_from - 1);
        let next = first_unseen.max(oldest_held);
        let frame = &self.frames[self.frames.len() - 1 - (newest - next) as usize];
        Some((frame, next - first_unseen))
    }

    /// Number of frames held (≤ [`FRAMES_KEPT`]).
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True before the first capture.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_commands_index_is_its_place_in_all() {
        for (i, command) in Command::ALL.into_iter().enumerate() {
            assert_eq!(command.index(), i, "{command:?}");
        }
    }
}
