//! Clips for training: recorded sessions in memory, a burn `Dataset` of 15-frame clips, the
//! train/test split and the batcher.
//!
//! A clip is the `clip` frames ending at a labelled frame, never crossing into another
//! episode. The first frames of an episode have fewer predecessors; their clips are padded by
//! repeating the episode's first frame, which is also what the learned policy sees during the
//! first second of a flight.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::{Dataset, DatasetError as BurnDatasetError};
use burn::prelude::*;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::model::{
    ClipShape, Compass, ModelConfig, heading_feature_count, heading_features, yaw_rate,
};
use crate::dataset::{self, DatasetError};
use crate::vocab::RendererKind;

/// One episode's frames, shrunk to the network's input size, and its labels.
#[derive(Debug, Clone)]
pub struct EpisodeFrames {
    /// Gray levels, `labels.len()` frames of `width × height`, row-major.
    pub frames: Vec<u8>,
    /// Class index per frame, in [`Command::ALL`](crate::vocab::Command::ALL) order.
    pub labels: Vec<u8>,
    /// The drone's heading at each frame, radians (0 faces the goal, positive is left).
    pub headings: Vec<f32>,
    /// The pilot's aim at each frame ([`dataset::Label::aim`]), radians; `None` where it
    /// gave none.
    pub aims: Vec<Option<f32>>,
    /// Whether each frame's label may be trained on: all of them, except in a human-gated
    /// session ([`dataset::Labelled::Takeovers`]), where only the frames the pilot flew after
    /// taking over are; the rest are context for the clips that end at those.
    pub targets: Vec<bool>,
    /// What the episode flew, independent of where its files lie: the scene's name, the
    /// layout seed and the start seed (`SCENE/LAYOUT/START`); for an episode that did not
    /// end cleanly, the session's scene and pilot and the episode's folder. An episode's
    /// side of the split is a function of this alone (see [`Recordings::split_episodes`]),
    /// so flights of one layout and start always land on the same side.
    pub key: String,
    /// Where it was read: `SESSION/episodes/NAME`.
    pub origin: String,
}

impl EpisodeFrames {
    /// The compass at frame `f`: its heading, and the yaw rate since the frame before (0 at
    /// the first frame, as in flight).
    pub fn compass(&self, f: usize) -> Compass {
        Compass {
            heading: self.headings[f],
            yaw_rate: f
                .checked_sub(1)
                .map_or(0.0, |p| yaw_rate(self.headings[p], self.headings[f])),
        }
    }
}

/// Every readable episode of one or more recording sessions, in memory.
#[derive(Debug, Clone)]
pub struct Recordings {
    /// Episodes in session order, then recording order.
    pub episodes: Vec<EpisodeFrames>,
    /// The renderer that made every frame.
    pub renderer: RendererKind,
    /// Recorded image width, pixels.
    pub camera_width: usize,
    /// Recorded image height, pixels.
    pub camera_height: usize,
    /// Shrink factor applied on load.
    pub downsample: usize,
    /// What was skipped, one line each, naming the file.
    pub skipped: Vec<String>,
}

/// Why recordings could not be used for training.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The session's manifest is missing or corrupt.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Sessions that cannot be mixed, or nothing to learn from.
    #[error("{path}: {message}")]
    Unusable {
        /// The session folder.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// One recorded episode of the session `dir` (whose manifest is `m`), its frames shrunk by
/// `downsample`.
fn episode_frames(
    dir: &Path,
    m: &dataset::Manifest,
    episode: &dataset::EpisodeData,
    downsample: usize,
) -> Result<EpisodeFrames, DatasetError> {
    let frames = episode.frames()?;
    let key = match &episode.summary {
        Some(s) => format!(
            "{}/{}/{}",
            m.scene_name,
            s.layout_seed
                .map_or_else(|| "-".to_owned(), |l| l.to_string()),
            s.seed
        ),
        None => format!("{}/{}/unfinished {}", m.scene_name, m.pilot, episode.name),
    };
    Ok(EpisodeFrames {
        frames: shrink(&frames, m.width, m.height, downsample),
        labels: episode
            .labels
            .iter()
            .map(|l| l.label.index() as u8)
            .collect(),
        headings: episode.labels.iter().map(|l| l.heading).collect(),
        aims: episode.labels.iter().map(|l| l.aim).collect(),
        targets: episode
            .labels
            .iter()
            .map(|l| m.labelled.is_label(l.flown_by))
            .collect(),
        key,
        origin: dir
            .join("episodes")
            .join(&episode.name)
            .display()
            .to_string(),
    })
}

impl Recordings {
    /// Reads sessions, shrinking frames by `downsample` (box average). Episodes that cannot
    /// be read are listed in `skipped`; sessions made by different renderers or at different
    /// sizes are an error.
    pub fn load(sessions: &[PathBuf], downsample: usize) -> Result<Self, DataError> {
        let downsample = downsample.max(1);
        let mut out: Option<Recordings> = None;
        for dir in sessions {
            let data = dataset::Dataset::open(dir)?;
            let m = &data.manifest;
            let unusable = |message: String| DataError::Unusable {
                path: dir.clone(),
                message,
            };
            if m.width % downsample != 0 || m.height % downsample != 0 {
                return Err(unusable(format!(
                    "{}×{} frames do not shrink evenly by {downsample}",
                    m.width, m.height
                )));
            }
            let rec = out.get_or_insert_with(|| Recordings {
                episodes: Vec::new(),
                renderer: m.renderer,
                camera_width: m.width,
                camera_height: m.height,
                downsample,
                skipped: Vec::new(),
            });
            if (m.renderer, m.width, m.height)
                != (rec.renderer, rec.camera_width, rec.camera_height)
            {
                return Err(unusable(format!(
                    "frames are {}×{} from the {} renderer, but the first session's are {}×{} from {}",
                    m.width,
                    m.height,
                    m.renderer.as_str(),
                    rec.camera_width,
                    rec.camera_height,
                    rec.renderer.as_str()
                )));
            }
            rec.skipped
                .extend(data.problems.iter().map(|p| format!("skipped: {p}")));
            for episode in &data.episodes {
                if episode.labels.is_empty() {
                    continue;
                }
                match episode_frames(dir, m, episode, downsample) {
                    Ok(frames) => rec.episodes.push(frames),
                    Err(e) => rec.skipped.push(format!("skipped: {e}")),
                }
            }
        }
        match out {
            Some(rec) if !rec.episodes.is_empty() => Ok(rec),
            _ => Err(DataError::Unusable {
                path: sessions.first().cloned().unwrap_or_default(),
                message: "no readable frames: record some with `record --headless`".into(),
            }),
        }
    }

    /// Labels every frame with the command (and the aim) recorded `frames` frames later in
    /// its episode (and trains on it only if that later frame is a label); an episode's last
    /// `frames` frames have no later command and are not trained on. 0 changes nothing.
    pub fn lead_labels(&mut self, frames: usize) {
        if frames == 0 {
            return;
        }
        for episode in &mut self.episodes {
            let n = episode.labels.len();
            for t in 0..n {
                match t + frames {
                    later if later < n => {
                        episode.labels[t] = episode.labels[later];
                        episode.aims[t] = episode.aims[later];
                        episode.targets[t] = episode.targets[later];
                    }
                    _ => episode.targets[t] = false,
                }
            }
        }
    }

    /// Small sets: a side with no episode takes a free one (not inherited from `before`)
    /// where the hash order puts it: training the lowest-hashed, test the highest,
    /// validation the next.
    fn fill_empty_sides(&self, roles: &mut [Role], before: &HashMap<String, Role>) {
        let mut free: Vec<usize> = (0..roles.len())
            .filter(|&e| !before.contains_key(&self.episodes[e].key))
            .collect();
        free.sort_by(|&a, &b| {
            unit_hash(&self.episodes[a].key).total_cmp(&unit_hash(&self.episodes[b].key))
        });
        let n = free.len();
        let lacks = |roles: &[Role], side: Role| !roles.contains(&side);
        if n >= 2 && lacks(roles, Role::Train) {
            roles[free[0]] = Role::Train;
        }
        if n >= 2 && lacks(roles, Role::Test) {
            roles[free[n - 1]] = Role::Test;
        }
        if n >= 3 && lacks(roles, Role::Validation) {
            roles[free[n - 2]] = Role::Validation;
        }
    }

    /// Network input width, pixels.
    pub fn width(&self) -> usize {
        self.camera_width / self.downsample
    }

    /// Network input height, pixels.
    pub fn height(&self) -> usize {
        self.camera_height / self.downsample
    }

    /// Every (episode, labelled frame) of the episodes `take` accepts, in order: the items a
    /// [`ClipDataset`] holds. Frames that are not [`EpisodeFrames::targets`] are left out.
    fn items(&self, take: impl Fn(usize) -> bool) -> Vec<(u32, u32)> {
        (0..self.episodes.len())
            .filter(|&e| take(e))
            .flat_map(|e| {
                let targets = &self.episodes[e].targets;
                (0..targets.len())
                    .filter(|&f| targets[f])
                    .map(move |f| (e as u32, f as u32))
            })
            .collect()
    }

    /// Splits single clips at random into training and the rest, as the thesis did:
    /// neighbouring frames of one flight land on both sides. Seeded.
    pub fn split_frames(
        self,
        train_fraction: f64,
        shape: ClipShape,
        seed: u64,
    ) -> (ClipDataset, ClipDataset) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut items = self.items(|_| true);
        items.shuffle(&mut rng);
        let cut = ((items.len() as f64) * train_fraction).round() as usize;
        let test = items.split_off(cut.min(items.len()));
        let shared = Arc::new(self);
        let make = |items| ClipDataset {
            recordings: shared.clone(),
            items,
            shape,
        };
        (make(items), make(test))
    }

    /// Splits whole episodes into training, validation and test. An episode's side is a
    /// function of its [`EpisodeFrames::key`] alone: a hash of it, read as a number in
    /// [0, 1), below `train_fraction` trains, below `train_fraction + (1 − train_fraction) ·
    /// validation_fraction` validates, and the rest tests. So the split does not depend on
    /// the training seed or on which other sessions are read. An episode whose key is in
    /// `before` (the sides a warm start's ancestors gave their episodes) keeps that side, so
    /// one held out once stays held out in every later round and retraining, whatever the
    /// fractions. With few episodes, the lowest-hashed free one trains, the highest-hashed
    /// tests and the next validates, so each side gets one when there are three.
    pub fn split_episodes(
        self,
        train_fraction: f64,
        validation_fraction: f64,
        shape: ClipShape,
        before: &HashMap<String, Role>,
    ) -> EpisodeSplit {
        let held_from = train_fraction;
        let test_from = train_fraction + (1.0 - train_fraction) * validation_fraction;
        let mut roles: Vec<Role> = self
            .episodes
            .iter()
            .map(|e| {
                let u = unit_hash(&e.key);
                if let Some(&role) = before.get(&e.key) {
                    role
                } else if u < held_from {
                    Role::Train
                } else if u < test_from {
                    Role::Validation
                } else {
                    Role::Test
                }
            })
            .collect();
        self.fill_empty_sides(&mut roles, before);
        let (train, validation, test) = (
            self.items(|e| roles[e] == Role::Train),
            self.items(|e| roles[e] == Role::Validation),
            self.items(|e| roles[e] == Role::Test),
        );
        let shared = Arc::new(self);
        let make = |items| ClipDataset {
            recordings: shared.clone(),
            items,
            shape,
        };
        EpisodeSplit {
            train: make(train),
            validation: make(validation),
            test: make(test),
            roles,
        }
    }
}

/// Which part of a training run's data an episode is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Trained on.
    Train,
    /// Held out; picks the checkpoint.
    Validation,
    /// Held out; never used for a choice.
    Test,
}

/// The three sides of [`Recordings::split_episodes`].
#[derive(Debug, Clone)]
pub struct EpisodeSplit {
    /// Training clips.
    pub train: ClipDataset,
    /// Validation clips.
    pub validation: ClipDataset,
    /// Test clips.
    pub test: ClipDataset,
    /// Each episode's side, in [`Recordings::episodes`] order.
    pub roles: Vec<Role>,
}

/// A stable hash of `key` as a number in [0, 1): FNV-1a, then a SplitMix64 finaliser; the
/// same on every platform and Rust version, so a split never moves.
fn unit_hash(key: &str) -> f64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in key.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^= h >> 31;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// How clips are divided between training and test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SplitMode {
    /// Whole episodes on one side (the default: no frames of one flight on both sides).
    Episode,
    /// Single clips at random, as the thesis did (neighbouring frames leak across).
    Frame,
}

/// Box-average `frames` (whole frames of `width × height`) by an integer factor.
pub fn shrink(frames: &[u8], width: usize, height: usize, factor: usize) -> Vec<u8> {
    if factor == 1 {
        return frames.to_vec();
    }
    let (w, h) = (width / factor, height / factor);
    let area = (factor * factor) as u32;
    let mut out = Vec::with_capacity(frames.len() / (factor * factor));
    // Each band of `factor` rows is summed row by row into one row of block sums.
    let mut sums = vec![0u32; w];
    for frame in frames.chunks_exact(width * height) {
        for band in frame.chunks_exact(factor * width).take(h) {
            sums.fill(0);
            for row in band.chunks_exact(width) {
                for (sum, block) in sums.iter_mut().zip(row.chunks_exact(factor)) {
                    *sum += block.iter().map(|&p| p as u32).sum::<u32>();
                }
            }
            out.extend(sums.iter().map(|&sum| ((sum + area / 2) / area) as u8));
        }
    }
    out
}

/// Indices of the `frames_used` consecutive frames ending at frame `end`, oldest first
/// ([`ClipShape::indices`] of a clip of consecutive frames).
pub fn clip_frames(end: usize, frames_used: usize) -> impl Iterator<Item = usize> {
    ClipShape::consecutive(frames_used).indices(end)
}

/// Frames back (at 15 Hz, 0.2 s: about the drone's 0.15 s response) within which a change
/// of the command makes a clip a key clip ([`ClipDataset::is_key`]).
pub const KEYFRAME_SPAN: usize = 3;

/// One training example.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    /// `frames_used` frames of `width × height` gray levels, oldest first.
    pub frames: Vec<u8>,
    /// Class index in [`Command::ALL`](crate::vocab::Command::ALL) order.
    pub label: usize,
    /// The drone's compass at the labelled frame.
    pub compass: Compass,
    /// The pilot's aim at the labelled frame, radians, if it gave one.
    pub aim: Option<f32>,
    /// Index of the episode in [`Recordings::episodes`].
    pub episode: usize,
    /// Frame index of the labelled (newest) frame in its episode.
    pub end: usize,
}

/// Clips ending at each labelled frame of a set of episodes (one side of a split).
#[derive(Debug, Clone)]
pub struct ClipDataset {
    recordings: Arc<Recordings>,
    items: Vec<(u32, u32)>,
    shape: ClipShape,
}

impl ClipDataset {
    /// Episode indices that have at least one clip here, sorted.
    pub fn episodes(&self) -> Vec<usize> {
        let mut e: Vec<usize> = self.items.iter().map(|&(e, _)| e as usize).collect();
        e.sort_unstable();
        e.dedup();
        e
    }

    /// Clips per class, in [`Command::ALL`](crate::vocab::Command::ALL) order.
    pub fn class_counts(&self) -> [usize; 3] {
        let mut counts = [0; 3];
        for &(e, f) in &self.items {
            counts[self.recordings.episodes[e as usize].labels[f as usize] as usize] += 1;
        }
        counts
    }

    /// Whether the clip ending at frame `end` of episode `episode` is a key clip: its label
    /// differs from one of the [`KEYFRAME_SPAN`] labels before it in the episode, so the
    /// command has just changed there (Wen et al., ICML 2021).
    pub fn is_key(&self, episode: usize, end: usize) -> bool {
        let labels = &self.recordings.episodes[episode].labels;
        (end.saturating_sub(KEYFRAME_SPAN)..end).any(|f| labels[f] != labels[end])
    }

    /// The share of the clips whose labelled frame holds the pilot's aim, 0 when there are
    /// none.
    pub fn aim_share(&self) -> f64 {
        self.share(|e, f| self.recordings.episodes[e].aims[f].is_some())
    }

    /// The share of the clips that are key clips ([`Self::is_key`]), 0 when there are none.
    pub fn key_share(&self) -> f64 {
        self.share(|e, f| self.is_key(e, f))
    }

    /// The share of the clips whose (episode, labelled frame) satisfies `holds`, 0 when
    /// there are none.
    fn share(&self, holds: impl Fn(usize, usize) -> bool) -> f64 {
        let count = self
            .items
            .iter()
            .filter(|&&(e, f)| holds(e as usize, f as usize))
            .count();
        count as f64 / self.items.len().max(1) as f64
    }

    /// The clip at `index`; panics past the end (burn's contract).
    pub fn clip(&self, index: usize) -> Clip {
        let (e, end) = self.items[index];
        let episode = &self.recordings.episodes[e as usize];
        let size = self.recordings.width() * self.recordings.height();
        let mut frames = Vec::with_capacity(self.shape.frames * size);
        for f in self.shape.indices(end as usize) {
            frames.extend_from_slice(&episode.frames[f * size..(f + 1) * size]);
        }
        Clip {
            frames,
            label: episode.labels[end as usize] as usize,
            compass: episode.compass(end as usize),
            aim: episode.aims[end as usize],
            episode: e as usize,
            end: end as usize,
        }
    }
}

/// Consecutive clips of one episode as one input, for sequence training: a causal network
/// gives every clip's decision in one pass.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// `steps + frames − 1` frames, oldest first, padded with the episode's first.
    pub frames: Vec<u8>,
    /// The label of the clip ending at each of the last `steps` frames; `None` for a clip
    /// that would end before the episode's first frame, or at a frame that is no training
    /// label (it is not trained on).
    pub labels: Vec<Option<usize>>,
    /// The compass at the end of each of those clips (the first frame's before it).
    pub compasses: Vec<Compass>,
}

impl Window {
    /// The window seen in a mirror (see [`Clip::mirrored`]).
    pub fn mirrored(&self, width: usize) -> Window {
        Window {
            frames: mirror_frames(&self.frames, width),
            labels: self.labels.iter().map(|l| l.map(mirror_label)).collect(),
            compasses: self.compasses.iter().map(|h| h.mirrored()).collect(),
        }
    }
}

impl ClipDataset {
    /// The `steps` clips ending at the clip `index` ends with, as one [`Window`]: clip s
    /// of the window is the clip ending `steps − 1 − s` frames before it.
    pub fn window(&self, index: usize, steps: usize) -> Window {
        let (e, end) = self.items[index];
        let (episode, end) = (&self.recordings.episodes[e as usize], end as usize);
        let size = self.recordings.width() * self.recordings.height();
        let first = end as isize - steps as isize + 1;
        assert_eq!(
            self.shape.stride, 1,
            "a window holds clips of consecutive frames"
        );
        let reach = steps + self.shape.frames - 1;
        let mut frames = Vec::with_capacity(reach * size);
        for f in clip_frames(end, reach) {
            frames.extend_from_slice(&episode.frames[f * size..(f + 1) * size]);
        }
        let labels = (0..steps as isize)
            .map(|s| {
                let f = first + s;
                (f >= 0 && episode.targets[f as usize]).then(|| episode.labels[f as usize] as usize)
            })
            .collect();
        let compasses = (0..steps as isize)
            .map(|s| episode.compass((first + s).max(0) as usize))
            .collect();
        Window {
            frames,
            labels,
            compasses,
        }
    }

    /// Item indices of each class, in [`Command::ALL`](crate::vocab::Command::ALL) order:
    /// what class-balanced sampling draws from.
    pub fn class_indices(&self) -> [Vec<usize>; 3] {
        let mut out: [Vec<usize>; 3] = Default::default();
        for (i, &(e, f)) in self.items.iter().enumerate() {
            out[self.recordings.episodes[e as usize].labels[f as usize] as usize].push(i);
        }
        out
    }

    /// Splits off a share `fraction` of this set: whole episodes when every episode lies on
    /// one side of the split it came from, single clips otherwise. Seeded; at least one
    /// episode (or clip) stays on each side when there are two.
    pub fn split_off(self, fraction: f64, seed: u64) -> (ClipDataset, ClipDataset) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5A11_D000);
        let mut episodes = self.episodes();
        episodes.shuffle(&mut rng);
        let (keep, off): (Vec<(u32, u32)>, Vec<(u32, u32)>) = if episodes.len() >= 2 {
            let n = episodes.len();
            let cut = ((n as f64 * fraction).round() as usize).clamp(1, n - 1);
            let off = &episodes[..cut];
            self.items
                .iter()
                .partition(|&&(e, _)| !off.contains(&(e as usize)))
        } else {
            let mut items = self.items.clone();
            items.shuffle(&mut rng);
            let cut = ((items.len() as f64) * fraction).round() as usize;
            let off = items.split_off(items.len() - cut.min(items.len()));
            (items, off)
        };
        let make = |items| ClipDataset {
            recordings: self.recordings.clone(),
            items,
            shape: self.shape,
        };
        (make(keep), make(off))
    }
}

/// Frames of `width`-pixel rows, each row flipped left to right.
pub(crate) fn mirror_frames(frames: &[u8], width: usize) -> Vec<u8> {
    let mut out = frames.to_vec();
    for row in out.chunks_exact_mut(width) {
        row.reverse();
    }
    out
}

/// The class index of the mirror image of a command: left and right swap.
pub fn mirror_label(label: usize) -> usize {
    2 - label
}

impl Clip {
    /// The clip seen in a mirror: every frame flipped left to right, left and right labels
    /// swapped, the heading, the yaw rate and the aim negated. The scenes' geometry and the
    /// camera are symmetric across the heading, so a mirrored clip is a clip the pilot could
    /// have flown.
    pub fn mirrored(&self, width: usize) -> Clip {
        Clip {
            frames: mirror_frames(&self.frames, width),
            label: mirror_label(self.label),
            compass: self.compass.mirrored(),
            aim: self.aim.map(|a| -a),
            episode: self.episode,
            end: self.end,
        }
    }
}

impl Dataset<Clip> for ClipDataset {
    fn get(&self, index: usize) -> Result<Clip, BurnDatasetError> {
        Ok(self.clip(index))
    }

    fn len(&self) -> usize {
        self.items.len()
    }
}

/// A batch on a device.
#[derive(Debug, Clone)]
pub struct ClipBatch {
    /// `[batch, frames_used, height, width]`, gray levels scaled to 0–1.
    pub frames: Tensor<4>,
    /// `[batch]` class indices.
    pub targets: Tensor<1, Int>,
    /// `[batch, heading features]`: [`heading_features`] of each clip's compass.
    pub compass_features: Tensor<2>,
    /// `[batch]` each clip's aim over [`AIM_SCALE`] (0 where it has none), and `[batch]`
    /// 1 where it has one, else 0.
    pub aims: (Tensor<1>, Tensor<1>),
}

/// The aim a network learns is the pilot's over this, radians: half the camera's 90° field
/// of view, so that an aim at the image's edge is ±1.
pub const AIM_SCALE: f32 = std::f32::consts::FRAC_PI_4;

/// Stacks clips into a [`ClipBatch`].
#[derive(Debug, Clone, Copy)]
pub struct ClipBatcher {
    /// Frames per clip the network reads.
    pub frames_used: usize,
    /// Network input width, pixels.
    pub width: usize,
    /// Network input height, pixels.
    pub height: usize,
    /// Whether the heading features include the yaw rate ([`ModelConfig::reads_yaw_rate`]).
    pub reads_yaw_rate: bool,
}

impl ClipBatcher {
    /// The batcher of the input `config`'s network reads.
    pub fn new(config: &ModelConfig) -> Self {
        Self {
            frames_used: config.frames_used(),
            width: config.width(),
            height: config.height(),
            reads_yaw_rate: config.reads_yaw_rate,
        }
    }

    /// Clips of gray levels, back to back, as the network's input: `[clips, frames_used,
    /// height, width]` scaled to 0–1. Training and flight both go through here.
    pub fn frames(&self, pixels: &[u8], device: &Device) -> Tensor<4> {
        let n = pixels.len() / (self.frames_used * self.height * self.width);
        let scaled: Vec<f32> = pixels.iter().map(|&p| p as f32 / 255.0).collect();
        Tensor::from_data(
            TensorData::new(scaled, [n, self.frames_used, self.height, self.width]),
            device,
        )
    }

    /// Compass readings as the network's heading input: `[n, features]`, where features
    /// is [`heading_feature_count`].
    pub fn compass_features(&self, compasses: &[Compass], device: &Device) -> Tensor<2> {
        let features: Vec<f32> = compasses
            .iter()
            .flat_map(|&h| heading_features(h, self.reads_yaw_rate))
            .collect();
        let shape = [compasses.len(), heading_feature_count(self.reads_yaw_rate)];
        Tensor::from_data(TensorData::new(features, shape), device)
    }
}

impl Batcher<Clip, ClipBatch> for ClipBatcher {
    fn batch(&self, items: Vec<Clip>, device: &Device) -> ClipBatch {
        let pixels: Vec<u8> = items
            .iter()
            .flat_map(|c| c.frames.iter().copied())
            .collect();
        let labels: Vec<i64> = items.iter().map(|c| c.label as i64).collect();
        let compasses: Vec<Compass> = items.iter().map(|c| c.compass).collect();
        let n = items.len();
        let aims: Vec<f32> = items
            .iter()
            .map(|c| c.aim.unwrap_or(0.0) / AIM_SCALE)
            .collect();
        let has: Vec<f32> = items
            .iter()
            .map(|c| f32::from(u8::from(c.aim.is_some())))
            .collect();
        ClipBatch {
            frames: self.frames(&pixels, device),
            targets: Tensor::from_data(TensorData::new(labels, [n]), device),
            compass_features: self.compass_features(&compasses, device),
            aims: (
                Tensor::from_data(TensorData::new(aims, [n]), device),
                Tensor::from_data(TensorData::new(has, [n]), device),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shrink_averages_each_block_with_rounding() {
        // Every block's mean, rounded half up, computed pixel by pixel.
        let reference = |frames: &[u8], width: usize, height: usize, f: usize| -> Vec<u8> {
            let mut out = Vec::new();
            for frame in frames.chunks_exact(width * height) {
                for y in 0..height / f {
                    for x in 0..width / f {
                        let sum: u32 = (0..f * f)
                            .map(|i| frame[(y * f + i / f) * width + x * f + i % f] as u32)
                            .sum();
                        out.push(((sum + (f * f) as u32 / 2) / (f * f) as u32) as u8);
                    }
                }
            }
            out
        };
        for (width, height, factor) in [(160, 120, 4), (160, 120, 2), (12, 9, 3), (8, 8, 1)] {
            let frames: Vec<u8> = (0..2 * width * height)
                .map(|i| (i * 7919 % 251) as u8)
                .collect();
            assert_eq!(
                shrink(&frames, width, height, factor),
                reference(&frames, width, height, factor),
                "{width}×{height} by {factor}"
            );
        }
    }
}
