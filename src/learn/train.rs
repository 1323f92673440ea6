//! Training a network on recorded clips: presets, the seeded training loop, checkpoints that
//! resume, the loss log and the final evaluation.
//!
//! A run folder holds:
//! - `train.json` (the [`TrainConfig`]) and `config.json` (the [`ModelConfig`]),
//! - `split.json` (each episode's side, train, validation or test, and the sides its
//!   warm-start ancestors gave episodes it does not read: [`SplitFile`]),
//! - `loss.csv` (one row per iteration) and `loss.png`,
//! - `checkpoint/` (weights and optimizer state every `checkpoint_every` iterations),
//! - `validation.csv` (balanced accuracy on held-out validation episodes at every
//!   checkpoint); the best of these checkpoints becomes the run's model,
//! - after the last iteration: `model.bpk`, `eval.json`, `confusion_{train,test}.csv` and
//!   `confusion.png`.

use std::collections::{HashMap, HashSet};
use std::fs::{self, File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset;
use burn::nn::loss::CrossEntropyLossConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::data::{Clip, ClipBatcher, ClipDataset, DataError, Recordings, Role, SplitMode, Window};
use super::eval::{View, evaluate};
use super::model::{Compass, ModelConfig, Net};
use crate::vocab::Confusion;

/// Hyper-parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The thesis's Table 2: full 160 × 120 input, Adam lr 0.005, batch 50, 5000 iterations.
    Paper,
    /// Sized for a CPU: input shrunk 4× to 40 × 30, 1500 iterations and Adam lr 0.001 (at
    /// 0.005 the small-input CNN collapsed to always-straight); optimizer, batch and loss as
    /// `paper`. BENCHMARKS.md times both presets.
    Cpu,
}

impl Preset {
    /// Shrink factor of the camera image.
    pub fn downsample(self) -> usize {
        match self {
            Preset::Paper => 1,
            Preset::Cpu => 4,
        }
    }

    /// Training iterations (batches).
    pub fn iterations(self) -> usize {
        match self {
            Preset::Paper => 5000,
            Preset::Cpu => 1500,
        }
    }

    /// Adam learning rate.
    pub fn learning_rate(self) -> f64 {
        match self {
            Preset::Paper => 0.005,
            Preset::Cpu => 0.001,
        }
    }
}

/// How the Adam learning rate moves over a run's iterations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// The same rate at every iteration, as the thesis trained. The default.
    #[default]
    Constant,
    /// Cosine annealing (Loshchilov and Hutter 2017, without restarts): the rate at iteration
    /// i of N is lr · ½(1 + cos(π(i − 1)/N)), from lr at the first iteration towards 0 at
    /// the last, so the last checkpoints are taken with small steps.
    Cosine,
}

impl LrSchedule {
    /// The learning rate of iteration `iteration` (1-based) of `iterations`, for base rate
    /// `lr`.
    pub fn rate(self, lr: f64, iteration: usize, iterations: usize) -> f64 {
        match self {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine => {
                let done = iteration.saturating_sub(1) as f64 / iterations.max(1) as f64;
                lr * 0.5 * (1.0 + (std::f64::consts::PI * done.min(1.0)).cos())
            }
        }
    }
}

/// How training batches are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Sampling {
    /// Each clip draws a class uniformly, then a clip of that class: turns are seen as often
    /// as straight flight. The default.
    Balanced,
    /// Clips uniformly, so classes come as often as in the data.
    Uniform,
}

/// Everything that determines a training run; saved as `train.json`.
#[derive(Config, Debug)]
pub struct TrainConfig {
    /// The network.
    pub model: ModelConfig,
    /// The preset the other values came from.
    pub preset: Preset,
    /// Recording sessions read.
    pub sessions: Vec<PathBuf>,
    /// Adam learning rate (of the first iteration, under `lr_schedule`).
    #[config(default = 0.005)]
    pub learning_rate: f64,
    /// How the learning rate moves over the iterations.
    #[config(default = "LrSchedule::Constant")]
    pub lr_schedule: LrSchedule,
    /// Clips per batch.
    #[config(default = 50)]
    pub batch_size: usize,
    /// Batches to train on.
    pub iterations: usize,
    /// Seeds the weights and the batch order (and the frame split; the episode split depends
    /// on the episodes alone).
    #[config(default = 0)]
    pub seed: u64,
    /// How clips are split between training and test.
    #[config(default = "SplitMode::Episode")]
    pub split: SplitMode,
    /// Share of episodes (or clips, with `split: frame`) used for training: with the episode
    /// split, the share of the hash range that trains, so about this share of episodes.
    #[config(default = 0.7)]
    pub train_fraction: f64,
    /// Weight each class's loss by the inverse of its frequency in the training clips.
    #[config(default = false)]
    pub class_weights: bool,
    /// How batches are drawn.
    #[config(default = "Sampling::Balanced")]
    pub sampling: Sampling,
    /// Mirror each drawn clip left to right with probability 1/2, swapping left and right.
    #[config(default = true)]
    pub mirror: bool,
    /// Share of the held-out episodes (those not trained on) used for validation, which
    /// picks the best checkpoint; the rest is the test set.
    #[config(default = 0.5)]
    pub validation_fraction: f64,
    /// Largest number of validation clips evaluated at each checkpoint; 0 = all.
    #[config(default = 600)]
    pub validation_clips: usize,
    /// Weights (`model.bpk` of a run with the same model config) to start from instead of
    /// a seeded initialisation: a warm start, as DAgger retrains.
    #[config(default = "None")]
    pub init_from: Option<PathBuf>,
    /// Iterations between checkpoints.
    #[config(default = 100)]
    pub checkpoint_every: usize,
    /// Largest number of clips per side evaluated at the end, spread evenly; 0 = all.
    #[config(default = 3000)]
    pub eval_clips: usize,
    /// Sequence training (causal 3D-CNN only): each batch is `batch_size / sequence`
    /// windows (rounded up) of `sequence` consecutive clips, each window one forward pass,
    /// and the loss is class-weighted instead of balanced sampling. 0 trains on single clips.
    #[config(default = 0)]
    pub sequence: usize,
    /// Label each frame with the command recorded this many frames (at 15 Hz) later in its
    /// episode: a person's command follows what they saw by their reaction time, so the
    /// command issued 0.2–0.35 s after a frame is the one that frame called for. The last
    /// frames of an episode, which have no later command, are not trained on. 0 (the
    /// default) trains on the commands as recorded.
    #[config(default = 0)]
    pub label_lead: usize,
    /// Loss weight of a key clip, one whose command changed within the
    /// [`KEYFRAME_SPAN`] frames before it (Wen et al., ICML 2021, against a network copying
    /// its own last command from the frames' motion), against 1 for every other clip; the
    /// weighted mean is taken over the batch. 1 (the default) weighs every clip alike.
    #[config(default = 1.0)]
    pub keyframe_weight: f32,
    /// Loss weight of the pilot's aim ([`crate::dataset::Label::aim`]), which a network that
    /// learns it ([`ModelConfig::learns_aim`]) estimates beside the command: the squared
    /// error of aim / [`AIM_SCALE`](super::data::AIM_SCALE) over the batch's clips that have
    /// one, added to the cross-entropy. It tells the network where the pilot steers on frames
    /// where the command does not yet say. 0 (the default) trains on the commands alone.
    #[config(default = 0.0)]
    pub aim_weight: f32,
}

impl TrainConfig {
    /// The learning rate of iteration `iteration` (1-based).
    pub fn learning_rate_at(&self, iteration: usize) -> f64 {
        self.lr_schedule
            .rate(self.learning_rate, iteration, self.iterations)
    }

    /// Reads a `train.json`, giving the fields that older files lack the values those runs
    /// used (see [`ModelConfig::read`]; `sequence: 0`, `label_lead: 0`, `lr_schedule:
    /// constant`, `keyframe_weight: 1`, `aim_weight: 0`).
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = fs::read_to_string(path).map_err(|e| e.to_string())?;
        let mut value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("not a training config: {e}"))?;
        if let Some(fields) = value.as_object_mut() {
            fields.entry("sequence").or_insert(serde_json::json!(0));
            fields.entry("label_lead").or_insert(serde_json::json!(0));
            fields
                .entry("keyframe_weight")
                .or_insert(serde_json::json!(1.0));
            fields.entry("aim_weight").or_insert(serde_json::json!(0.0));
            fields
                .entry("lr_schedule")
                .or_insert(serde_json::json!("constant"));
            if let Some(model) = fields.get_mut("model") {
                super::model::upgrade_model_config(model);
            }
        }
        serde_json::from_value(value).map_err(|e| format!("not a training config: {e}"))
    }
}

/// Refuses a key clip's loss weight ([`TrainConfig::keyframe_weight`]) that is not a
/// positive number, naming the flag.
pub fn check_keyframe_weight(weight: f32) -> Result<(), String> {
    if weight.is_finite() && weight > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "--keyframe-weight {weight}: a key clip's loss weight must be a positive number"
        ))
    }
}

/// Refuses an aim's loss weight ([`TrainConfig::aim_weight`]) that is negative or not a
/// number, naming the flag.
pub fn check_aim_weight(weight: f32) -> Result<(), String> {
    if weight.is_finite() && weight >= 0.0 {
        Ok(())
    } else {
        Err(format!(
            "--aim-weight {weight}: the aim's loss weight must be a number of at least 0"
        ))
    }
}

/// Why training could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The recordings.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Settings that cannot train together.
    #[error("{0}")]
    Settings(String),
    /// A run-folder file.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

fn file_error(path: &Path) -> impl FnOnce(String) -> TrainError + '_ {
    move |message| TrainError::File {
        path: path.to_owned(),
        message,
    }
}

/// One row of `loss.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossRow {
    /// 1-based iteration.
    pub iteration: usize,
    /// Mean cross-entropy of the batch.
    pub loss: f32,
    /// Share of the batch classified correctly, before the update.
    pub accuracy: f32,
}

/// What [`Trainer::run`] reports.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Evaluation {
    /// Model kind.
    pub model: String,
    /// Accuracy on the training clips evaluated.
    pub train_accuracy: f64,
    /// Accuracy on the test clips evaluated.
    pub test_accuracy: f64,
    /// Mean per-class recall on the test clips.
    pub test_balanced_accuracy: f64,
    /// Test recall of left, straight and right.
    pub test_recall: [f64; 3],
    /// Test accuracy of always flying straight (its balanced accuracy is 1/3).
    pub test_straight_baseline: f64,
    /// The checkpoint kept as the model: best validation balanced accuracy.
    pub best_iteration: usize,
    /// Validation balanced accuracy of that checkpoint (0 without validation episodes).
    pub validation_balanced_accuracy: f64,
    /// Confusion matrix on training clips, rows = true class.
    pub train_confusion: Confusion,
    /// Confusion matrix on test clips, rows = true class.
    pub test_confusion: Confusion,
    /// Episodes on each side.
    pub episodes: [usize; 2],
    /// Clips on each side.
    pub clips: [usize; 2],
    /// Training clips per class (left, straight, right).
    pub train_classes: [usize; 3],
    /// Training throughput, clips per wall second (forward + backward + update).
    pub samples_per_s: f64,
    /// The burn device that trained it (`train --backend`), as burn names it, e.g.
    /// `Device<Flex(Cpu)>`; empty in runs from before it was recorded.
    #[serde(default)]
    pub trained_on: String,
    /// The code that trained it ([`crate::vocab::code_version`]): the same settings and data
    /// train the same weights only with the same code. Empty in runs from before it was
    /// recorded.
    #[serde(default)]
    pub code: String,
    /// The CPU that trained it ([`crate::vocab::cpu_version`]): another machine may train
    /// other weights from the same settings, data and code. Empty in runs from before it was
    /// recorded.
    #[serde(default)]
    pub cpu: String,
}

impl Evaluation {
    /// The figures as `train` prints them: accuracies, the checkpoint kept, the speed, and
    /// both confusion matrices.
    pub fn summary(&self) -> String {
        let mut text = format!(
            "{}: training accuracy {:.1}%, test accuracy {:.1}% (always-straight {:.1}%), test balanced accuracy {:.1}% (recall left {:.1}%, straight {:.1}%, right {:.1}%); kept iteration {} (validation balanced {:.1}%); {:.1} clips/s while training\n",
            self.model,
            100.0 * self.train_accuracy,
            100.0 * self.test_accuracy,
            100.0 * self.test_straight_baseline,
            100.0 * self.test_balanced_accuracy,
            100.0 * self.test_recall[0],
            100.0 * self.test_recall[1],
            100.0 * self.test_recall[2],
            self.best_iteration,
            100.0 * self.validation_balanced_accuracy,
            self.samples_per_s
        );
        for (side, confusion) in [
            ("Training", &self.train_confusion),
            ("Test", &self.test_confusion),
        ] {
            text += &format!(
                "\n{side} confusion matrix (rows: true class):\n{}",
                confusion.to_markdown()
            );
        }
        text
    }
}

/// The file in a run folder that records its split: [`SplitFile`] as JSON.
pub const SPLIT_FILE: &str = "split.json";

/// One episode's line in `split.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitEntry {
    /// The episode's [`EpisodeFrames::key`](super::data::EpisodeFrames::key).
    pub key: String,
    /// Its side in this run.
    pub role: Role,
    /// Where it was read, `SESSION/episodes/NAME`.
    pub origin: String,
}

/// `split.json`: each episode's side in a run, then the sides a warm start's ancestors gave
/// episodes this run does not read, so that a run warm-started from it keeps every side.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitFile {
    /// The run's episodes in reading order, then its ancestors' other episodes.
    pub episodes: Vec<SplitEntry>,
}

impl SplitFile {
    fn new(origins: &[(String, String)], roles: &[Role], before: Vec<SplitEntry>) -> Self {
        let mut episodes: Vec<SplitEntry> = origins
            .iter()
            .zip(roles)
            .map(|((key, origin), &role)| SplitEntry {
                key: key.clone(),
                role,
                origin: origin.clone(),
            })
            .collect();
        let ours: HashSet<String> = episodes.iter().map(|e| e.key.clone()).collect();
        episodes.extend(before.into_iter().filter(|e| !ours.contains(&e.key)));
        Self { episodes }
    }

    /// Reads a run folder's `split.json`.
    pub fn read(dir: &Path) -> Result<Self, String> {
        let path = dir.join(SPLIT_FILE);
        let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a split file: {e}", path.display()))
    }

    /// Keys of the episodes on `role`'s side, ancestors' included.
    pub fn keys(&self, role: Role) -> impl Iterator<Item = &str> {
        self.episodes
            .iter()
            .filter(move |e| e.role == role)
            .map(|e| e.key.as_str())
    }
}

/// The sides the warm start `init_from` (a run's `model.bpk`) and its ancestors gave their
/// episodes, from that run's `split.json`; with a note when the run has none (trained before
/// splits were recorded), whose sides are then unknown.
fn ancestors_split(init_from: Option<&Path>) -> (Vec<SplitEntry>, Option<String>) {
    let Some(dir) = init_from.and_then(Path::parent) else {
        return (Vec::new(), None);
    };
    match SplitFile::read(dir) {
        Ok(split) => (split.episodes, None),
        Err(e) => (
            Vec::new(),
            Some(format!(
                "warning: the warm start's split is unknown, so held-out figures may include \
                 episodes it trained on ({e})"
            )),
        ),
    }
}

/// `recordings` split as `config.split` says, and the split as `split.json` records it
/// (with the sides `before`, the warm start's ancestors', gave their episodes).
fn split(
    config: &TrainConfig,
    recordings: Recordings,
    before: Vec<SplitEntry>,
) -> (ClipDataset, ClipDataset, ClipDataset, SplitFile) {
    let before_roles: HashMap<String, Role> =
        before.iter().map(|e| (e.key.clone(), e.role)).collect();
    let shape = config.model.clip_shape();
    let origins: Vec<(String, String)> = recordings
        .episodes
        .iter()
        .map(|e| (e.key.clone(), e.origin.clone()))
        .collect();
    match config.split {
        SplitMode::Episode => {
            let s = recordings.split_episodes(
                config.train_fraction,
                config.validation_fraction,
                shape,
                &before_roles,
            );
            let split = SplitFile::new(&origins, &s.roles, before);
            (s.train, s.validation, s.test, split)
        }
        SplitMode::Frame => {
            // Clips of every episode train: all of them count as trained on.
            let (train, held_out) =
                recordings.split_frames(config.train_fraction, shape, config.seed);
            let (test, validation) = held_out.split_off(config.validation_fraction, config.seed);
            let roles = vec![Role::Train; origins.len()];
            let split = SplitFile::new(&origins, &roles, before);
            (train, validation, test, split)
        }
    }
}

/// What [`Trainer::train`] returns: the network kept, in memory, and its evaluation.
pub struct Trained {
    /// The best checkpoint's network, on the run's (non-autodiff) device.
    pub net: Net,
    /// What was written to `eval.json`.
    pub evaluation: Evaluation,
}

/// A training run in a folder, ready to start or resume.
pub struct Trainer {
    /// The run folder.
    pub dir: PathBuf,
    /// Its configuration.
    pub config: TrainConfig,
    /// Training clips.
    pub train: ClipDataset,
    /// Validation clips: held-out episodes that pick the best checkpoint.
    pub validation: ClipDataset,
    /// Test clips: held-out episodes never used for a choice.
    pub test: ClipDataset,
    /// Each episode's side, and its warm-start ancestors' sides: the run folder's
    /// `split.json`.
    pub split: SplitFile,
    /// Lines about skipped episodes (and a warm start whose split is unknown).
    pub skipped: Vec<String>,
    device: Device,
}

impl Trainer {
    /// Loads the recordings and prepares a new run in `dir`, which must not hold a run.
    /// `config.model`'s renderer and camera size are set from the recordings' manifests.
    pub fn create(dir: &Path, config: TrainConfig, device: Device) -> Result<Self, TrainError> {
        if dir.join("train.json").exists() {
            return Err(file_error(&dir.join("train.json"))(
                "a run is already here: pass --resume to continue it, or choose another --out"
                    .into(),
            ));
        }
        let trainer = Self::prepare(dir, config, device)?;
        fs::create_dir_all(dir).map_err(|e| file_error(dir)(e.to_string()))?;
        let path = dir.join("train.json");
        trainer
            .config
            .save(&path)
            .map_err(|e| file_error(&path)(e.to_string()))?;
        let path = dir.join("config.json");
        trainer
            .config
            .model
            .save(&path)
            .map_err(|e| file_error(&path)(e.to_string()))?;
        let path = dir.join(SPLIT_FILE);
        let json = serde_json::to_string_pretty(&trainer.split).expect("the split serializes");
        fs::write(&path, json).map_err(|e| file_error(&path)(e.to_string()))?;
        Ok(trainer)
    }

    /// Reopens the run in `dir` to continue from its last checkpoint.
    pub fn resume(dir: &Path, device: Device) -> Result<Self, TrainError> {
        let path = dir.join("train.json");
        let config = TrainConfig::read(&path).map_err(file_error(&path))?;
        Self::prepare(dir, config, device)
    }

    fn prepare(dir: &Path, mut config: TrainConfig, device: Device) -> Result<Self, TrainError> {
        config.model.check().map_err(TrainError::Settings)?;
        if config.sequence > 0 && !config.model.is_causal() {
            return Err(TrainError::Settings(
                "sequence training (--sequence) needs the causal 3D-CNN: --model 3dcnn \
                 --temporal causal"
                    .into(),
            ));
        }
        if config.sequence > 0 && config.model.frame_stride > 1 {
            return Err(TrainError::Settings(format!(
                "sequence training (--sequence) reads windows of consecutive clips; with \
                 --frame-stride {} train on clips (no --sequence)",
                config.model.frame_stride
            )));
        }
        check_keyframe_weight(config.keyframe_weight).map_err(TrainError::Settings)?;
        if config.sequence > 0 && config.keyframe_weight != 1.0 {
            return Err(TrainError::Settings(
                "--keyframe-weight weighs single clips; sequence training (--sequence) \
                 weighs by class instead"
                    .into(),
            ));
        }
        check_aim_weight(config.aim_weight).map_err(TrainError::Settings)?;
        if config.aim_weight > 0.0 && !config.model.learns_aim {
            return Err(TrainError::Settings(
                "--aim-weight: this network has no aim to learn (it was built without one: \
                 train it with --aim-weight from the start)"
                    .into(),
            ));
        }
        if config.aim_weight > 0.0 && config.sequence > 0 {
            return Err(TrainError::Settings(
                "--aim-weight trains on single clips; drop --sequence".into(),
            ));
        }
        if config.sequence > 0 && config.split != SplitMode::Episode {
            return Err(TrainError::Settings(
                "sequence training (--sequence) needs --split episode: a window would cross \
                 the split"
                    .into(),
            ));
        }
        let mut recordings = Recordings::load(&config.sessions, config.model.downsample)?;
        recordings.lead_labels(config.label_lead);
        config.model.renderer = recordings.renderer;
        config.model.camera_width = recordings.camera_width;
        config.model.camera_height = recordings.camera_height;
        let mut skipped = recordings.skipped.clone();
        let (before, ancestry_note) = ancestors_split(config.init_from.as_deref());
        skipped.extend(ancestry_note);
        let (train, validation, test, split) = split(&config, recordings, before);
        if train.is_empty() {
            return Err(TrainError::Data(DataError::Unusable {
                path: config.sessions[0].clone(),
                message: "no training clips".into(),
            }));
        }
        if config.aim_weight > 0.0 && train.aim_share() == 0.0 {
            return Err(TrainError::Data(DataError::Unusable {
                path: config.sessions[0].clone(),
                message: "--aim-weight: no training frame holds the pilot's aim (labels.csv's \
                          `aim`, recorded since format version 3 for pilots that plan one, \
                          such as the teacher)"
                    .into(),
            }));
        }
        Ok(Self {
            dir: dir.to_owned(),
            config,
            train,
            validation,
            test,
            split,
            skipped,
            device,
        })
    }

    /// What the run will do, as `train` prints it before training: the network and its
    /// input, the split, and the training classes.
    pub fn describe(&self) -> String {
        let c = &self.config;
        let counts = self.train.class_counts();
        let total = counts.iter().sum::<usize>().max(1) as f64;
        let classes = crate::vocab::CLASSES
            .iter()
            .zip(counts)
            .map(|(n, k)| format!("{n} {:.1}%", 100.0 * k as f64 / total))
            .collect::<Vec<_>>()
            .join(", ");
        let drawn = match (c.sampling, c.class_weights) {
            _ if c.sequence > 0 => {
                " (windows of consecutive clips, loss weighted by inverse frequency)"
            }
            (Sampling::Balanced, _) => " (batches drawn class-balanced)",
            (Sampling::Uniform, true) => " (loss weighted by inverse frequency)",
            (Sampling::Uniform, false) => "",
        };
        let lead = match c.label_lead {
            0 => String::new(),
            n => format!(", each frame labelled with the command {n} frames later"),
        };
        let schedule = match c.lr_schedule {
            LrSchedule::Constant => "",
            LrSchedule::Cosine => ", cosine to 0",
        };
        let key = if c.keyframe_weight == 1.0 {
            String::new()
        } else {
            format!(
                ", key clips ({:.1}% of the training clips) weighted ×{}",
                100.0 * self.train.key_share(),
                c.keyframe_weight
            )
        };
        let aim = if c.aim_weight > 0.0 {
            format!(
                ", the pilot's aim learnt too (weight {}; {:.1}% of the training clips have one)",
                c.aim_weight,
                100.0 * self.train.aim_share()
            )
        } else {
            String::new()
        };
        let apart = match c.model.frame_stride {
            1 => String::new(),
            n => format!(" {n} apart"),
        };
        let channels = match c.model.channels {
            8 => String::new(),
            n => format!(", convolutions of {n} and {} channels", 2 * n),
        };
        format!(
            "{} on {:?}: {}×{} input, {} frame(s) per clip{apart}{channels}, {} iterations of {}, lr {}{schedule}\n\
             split by {:?}: {} training clips from {} episodes, {} validation clips from {} episodes, {} test clips from {} episodes\n\
             training class balance: {classes}{drawn}{lead}{key}{aim}",
            c.model.kind.as_str(),
            self.device,
            c.model.width(),
            c.model.height(),
            c.model.frames_used(),
            c.iterations,
            c.batch_size,
            c.learning_rate,
            c.split,
            self.train.len(),
            self.train.episodes().len(),
            self.validation.len(),
            self.validation.episodes().len(),
            self.test.len(),
            self.test.episodes().len()
        )
    }

    /// Trains to the last iteration (from the last checkpoint, if any), calling `progress`
    /// after every iteration, then evaluates and writes the results.
    pub fn run(&self, progress: impl FnMut(&LossRow)) -> Result<Evaluation, TrainError> {
        self.train(progress).map(|trained| trained.evaluation)
    }

    /// [`Self::run`], also returning the network kept (the best checkpoint) as it is in
    /// memory, the one `model.bpk` holds.
    pub fn train(&self, mut progress: impl FnMut(&LossRow)) -> Result<Trained, TrainError> {
        let config = &self.config;
        let (mut session, mut model) = self.start()?;
        let began = std::time::Instant::now();
        for iteration in session.first_iteration()..=config.iterations {
            let row;
            (model, row) = session.step(model, iteration)?;
            progress(&row);
            if iteration % config.checkpoint_every == 0 || iteration == config.iterations {
                session.checkpoint(&model, iteration)?;
            }
        }
        let samples_per_s = session.samples as f64 / began.elapsed().as_secs_f64();
        self.finish(session, model, samples_per_s)
    }

    /// The network to train (seeded, warm-started, or at the last checkpoint, on the
    /// autodiff device) and the session around it: its optimizer and the logs opened where
    /// that checkpoint left them.
    fn start(&self) -> Result<(Session<'_>, Net), TrainError> {
        let config = &self.config;
        let device = self.device.clone().autodiff();
        let mut model = config.model.init_seeded(config.seed, &device);
        if let Some(path) = &config.init_from {
            model = model.try_load_file(path).map_err(|e| {
                file_error(path)(format!(
                    "cannot warm-start from it (weights of another model config?): {e}"
                ))
            })?;
        }
        let mut optim = AdamConfig::new().init();
        let state = read_checkpoint(&self.dir)?;
        if let Some(CheckpointState { iteration, .. }) = state {
            let ck = self.dir.join("checkpoint");
            let path = ck.join(format!("model-{iteration:06}.bpk"));
            model = model
                .try_load_file(&path)
                .map_err(|e| file_error(&path)(e.to_string()))?;
            let path = ck.join(format!("optim-{iteration:06}.bpk"));
            optim = optim
                .load(&path)
                .map_err(|e| file_error(&path)(e.to_string()))?;
        }
        let start = state.map_or(0, |s| s.iteration);
        let counts = self.train.class_counts();
        let weights = config.class_weights.then(|| class_weights(counts));
        let session = Session {
            trainer: self,
            optim,
            state,
            best_model: None,
            loss_log: open_loss_log(&self.dir.join("loss.csv"), start)?,
            validation_log: open_validation_log(&self.dir.join("validation.csv"), start)?,
            sampler: Sampler::new(config, &self.train),
            batcher: ClipBatcher::new(&config.model),
            loss_fn: CrossEntropyLossConfig::new()
                .with_weights(weights)
                .init(&device),
            class_weights: class_weights(counts),
            samples: 0,
            device,
        };
        Ok((session, model))
    }

    /// Keeps the best checkpoint as `model.bpk`, evaluates it on the training and test
    /// clips and writes the results.
    fn finish(
        &self,
        session: Session<'_>,
        last: Net,
        samples_per_s: f64,
    ) -> Result<Trained, TrainError> {
        let state = session
            .state
            .expect("the last iteration writes a checkpoint");
        let model = match session.best_model {
            Some(best) => best,
            None => {
                let best = self
                    .dir
                    .join("checkpoint")
                    .join(format!("best-{:06}.bpk", state.best_iteration));
                last.try_load_file(&best)
                    .map_err(|e| file_error(&best)(e.to_string()))?
            }
        };
        let path = self.dir.join("model.bpk");
        model
            .clone()
            .save_file(&path)
            .map_err(|e| file_error(&path)(e.to_string()))?;
        let net = model.valid();
        let eval = self.evaluate(&net, session.batcher, state, samples_per_s);
        self.write_results(&eval)?;
        Ok(Trained {
            net,
            evaluation: eval,
        })
    }

    /// The kept network `net` (the checkpoint `state` names as best) on the training and
    /// test clips.
    fn evaluate(
        &self,
        net: &Net,
        batcher: ClipBatcher,
        state: CheckpointState,
        samples_per_s: f64,
    ) -> Evaluation {
        let config = &self.config;
        let confusion = |data| {
            evaluate(
                &[net],
                View::Plain,
                data,
                batcher,
                config.eval_clips,
                &self.device,
            )
        };
        let train_confusion = confusion(&self.train);
        let test_confusion = confusion(&self.test);
        Evaluation {
            model: config.model.kind.as_str().to_owned(),
            train_accuracy: train_confusion.accuracy(),
            test_accuracy: test_confusion.accuracy(),
            test_balanced_accuracy: test_confusion.balanced_accuracy(),
            test_recall: [0, 1, 2].map(|c| test_confusion.recall(c)),
            test_straight_baseline: test_confusion.straight_baseline(),
            best_iteration: state.best_iteration,
            validation_balanced_accuracy: state.best_score,
            train_confusion,
            test_confusion,
            episodes: [self.train.episodes().len(), self.test.episodes().len()],
            clips: [self.train.len(), self.test.len()],
            train_classes: self.train.class_counts(),
            samples_per_s,
            trained_on: format!("{:?}", self.device),
            code: crate::vocab::code_version(),
            cpu: crate::vocab::cpu_version(),
        }
    }

    fn write_results(&self, eval: &Evaluation) -> Result<(), TrainError> {
        let path = self.dir.join("eval.json");
        let json = serde_json::to_string_pretty(eval).expect("an evaluation serializes");
        fs::write(&path, json).map_err(|e| file_error(&path)(e.to_string()))?;
        for (name, confusion) in [
            ("confusion_train.csv", &eval.train_confusion),
            ("confusion_test.csv", &eval.test_confusion),
        ] {
            let path = self.dir.join(name);
            fs::write(&path, confusion.to_csv()).map_err(|e| file_error(&path)(e.to_string()))?;
        }
        let rows = read_loss_log(&self.dir.join("loss.csv"))?;
        let validation = read_validation_log(&self.dir.join("validation.csv"))?;
        let title = format!("{} training", eval.model);
        let rows: Vec<_> = rows
            .iter()
            .map(|r| (r.iteration, r.loss, r.accuracy))
            .collect();
        crate::plot::loss_curve(&self.dir.join("loss.png"), &title, &rows, &validation)
            .map_err(|e| file_error(&self.dir.join("loss.png"))(e.to_string()))?;
        crate::plot::confusion_heatmaps(
            &self.dir.join("confusion.png"),
            &eval.model,
            &[
                ("train", &eval.train_confusion),
                ("test", &eval.test_confusion),
            ],
        )
        .map_err(|e| file_error(&self.dir.join("confusion.png"))(e.to_string()))
    }
}

/// A training run between iterations: the optimizer, the last and the best checkpoint,
/// and the open logs (the network itself passes through [`Session::step`]).
struct Session<'a> {
    trainer: &'a Trainer,
    optim: burn::optim::ModuleOptimizer,
    /// The last checkpoint written, if any.
    state: Option<CheckpointState>,
    /// The best checkpoint's weights while they are in memory (not after a resume).
    best_model: Option<Net>,
    loss_log: File,
    validation_log: File,
    sampler: Sampler<'a>,
    batcher: ClipBatcher,
    loss_fn: burn::nn::loss::CrossEntropyLoss,
    /// Inverse-frequency class weights: sequence training's, and `class_weights`' where key
    /// clips are weighted too.
    class_weights: Vec<f32>,
    /// Clips trained on in this process.
    samples: usize,
    device: Device,
}

impl Session<'_> {
    /// The loss weight of class `class` (1 without `class_weights`).
    fn class_weight(&self, class: usize) -> f32 {
        if self.trainer.config.class_weights {
            self.class_weights[class]
        } else {
            1.0
        }
    }

    /// The iteration after the last checkpoint.
    fn first_iteration(&self) -> usize {
        self.state.map_or(0, |s| s.iteration) + 1
    }

    /// Trains `model` on iteration `iteration`'s batch, one optimizer step, and logs its
    /// loss; returns the stepped model.
    fn step(&mut self, model: Net, iteration: usize) -> Result<(Net, LossRow), TrainError> {
        let (loss, correct, count) = match self.sampler.draw(iteration) {
            Batch::Windows(windows) => sequence_loss(
                &model,
                &windows,
                self.batcher,
                &self.class_weights,
                &self.device,
            ),
            Batch::Clips(clips) => {
                let count = clips.len();
                let weights = (self.trainer.config.keyframe_weight != 1.0).then(|| {
                    clips
                        .iter()
                        .map(|c| self.sampler.key_weight(c) * self.class_weight(c.label))
                        .collect::<Vec<f32>>()
                });
                let batch = self.batcher.batch(clips, &self.device);
                let weight = self.trainer.config.aim_weight;
                let (logits, aim) = if weight > 0.0 {
                    let (logits, estimate) =
                        model.logits_and_aim(batch.frames, batch.compass_features);
                    let estimate = estimate.expect("checked: the network learns the aim");
                    (logits, Some(aim_loss(estimate, batch.aims) * weight))
                } else {
                    (model.logits(batch.frames, batch.compass_features), None)
                };
                let correct = logits
                    .clone()
                    .argmax(1)
                    .squeeze_dim::<1>(1)
                    .equal(batch.targets.clone())
                    .int()
                    .sum()
                    .into_scalar::<i64>();
                let loss = match weights {
                    None => self.loss_fn.forward(logits, batch.targets),
                    Some(weights) => {
                        weighted_cross_entropy(logits, batch.targets, weights, &self.device)
                    }
                };
                let loss = match aim {
                    Some(aim) => loss + aim,
                    None => loss,
                };
                (loss, correct as usize, count)
            }
        };
        self.samples += count;
        let row = LossRow {
            iteration,
            loss: loss.clone().into_scalar::<f32>(),
            accuracy: correct as f32 / count.max(1) as f32,
        };
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let model = self.optim.step(
            self.trainer.config.learning_rate_at(iteration),
            model,
            grads,
        );
        writeln!(
            self.loss_log,
            "{},{},{}",
            row.iteration, row.loss, row.accuracy
        )
        .and_then(|_| self.loss_log.flush())
        .map_err(|e| file_error(&self.trainer.dir.join("loss.csv"))(e.to_string()))?;
        Ok((model, row))
    }

    /// Scores the network on the validation clips, logs the score and writes a checkpoint,
    /// keeping the best so far.
    fn checkpoint(&mut self, model: &Net, iteration: usize) -> Result<(), TrainError> {
        let trainer = self.trainer;
        let score = if trainer.validation.is_empty() {
            0.0
        } else {
            let net = model.valid();
            let confusion = evaluate(
                &[&net],
                View::Plain,
                &trainer.validation,
                self.batcher,
                trainer.config.validation_clips,
                &trainer.device,
            );
            confusion.balanced_accuracy()
        };
        writeln!(self.validation_log, "{iteration},{score}")
            .and_then(|_| self.validation_log.flush())
            .map_err(|e| file_error(&trainer.dir.join("validation.csv"))(e.to_string()))?;
        let best = match self.state {
            Some(s) if s.best_score >= score => (s.best_iteration, s.best_score),
            _ => (iteration, score),
        };
        let next = CheckpointState {
            iteration,
            best_iteration: best.0,
            best_score: best.1,
        };
        write_checkpoint(&trainer.dir, &next, model, &self.optim)?;
        if best.0 == iteration {
            self.best_model = Some(model.clone());
        }
        self.state = Some(next);
        Ok(())
    }
}

/// What one iteration trains on.
enum Batch {
    /// Single clips.
    Clips(Vec<Clip>),
    /// Windows of consecutive clips (sequence training).
    Windows(Vec<Window>),
}

/// Draws each iteration's batch: a pure function of the seed and the iteration, so a
/// resumed run sees exactly the batches an uninterrupted one would.
struct Sampler<'a> {
    config: &'a TrainConfig,
    data: &'a ClipDataset,
    /// The training clips of each class, for class-balanced draws.
    by_class: [Vec<usize>; 3],
    /// Network input width, pixels (mirroring flips rows of it).
    width: usize,
}

impl<'a> Sampler<'a> {
    fn new(config: &'a TrainConfig, data: &'a ClipDataset) -> Self {
        Self {
            config,
            data,
            by_class: data.class_indices(),
            width: config.model.width(),
        }
    }

    /// Iteration `iteration`'s batch: windows in sequence training, else clips.
    fn draw(&self, iteration: usize) -> Batch {
        if self.config.sequence > 0 {
            Batch::Windows(self.windows(iteration))
        } else {
            Batch::Clips(self.clips(iteration))
        }
    }

    /// A drawn clip's loss weight: `keyframe_weight` for a key clip, else 1.
    fn key_weight(&self, clip: &Clip) -> f32 {
        if self.data.is_key(clip.episode, clip.end) {
            self.config.keyframe_weight
        } else {
            1.0
        }
    }

    /// The seeded generator of iteration `iteration`.
    fn rng(&self, iteration: usize) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        rng.set_stream(iteration as u64);
        rng
    }

    /// The clips of iteration `iteration`, drawn as `config.sampling` says and mirrored
    /// half the time when `config.mirror`.
    fn clips(&self, iteration: usize) -> Vec<Clip> {
        let (config, data) = (self.config, self.data);
        let mut rng = self.rng(iteration);
        let present: Vec<&Vec<usize>> = self.by_class.iter().filter(|c| !c.is_empty()).collect();
        (0..config.batch_size)
            .map(|_| {
                let index = match config.sampling {
                    Sampling::Uniform => rng.random_range(0..data.len()),
                    Sampling::Balanced => {
                        let class = present[rng.random_range(0..present.len())];
                        class[rng.random_range(0..class.len())]
                    }
                };
                let clip = data.clip(index);
                if config.mirror && rng.random::<bool>() {
                    clip.mirrored(self.width)
                } else {
                    clip
                }
            })
            .collect()
    }

    /// The windows of iteration `iteration` in sequence training: ends drawn uniformly,
    /// each mirrored with probability 1/2 when `config.mirror`.
    fn windows(&self, iteration: usize) -> Vec<Window> {
        let (config, data) = (self.config, self.data);
        let mut rng = self.rng(iteration);
        (0..config.batch_size.div_ceil(config.sequence))
            .map(|_| {
                let window = data.window(rng.random_range(0..data.len()), config.sequence);
                if config.mirror && rng.random::<bool>() {
                    window.mirrored(self.width)
                } else {
                    window
                }
            })
            .collect()
    }
}

/// The mean squared error of the aim's `estimate` against the pilot's (`aims`: the scaled
/// aims and 1 where a clip has one, else 0, as [`super::data::ClipBatch::aims`]) over the
/// clips that have one; `[1]`.
fn aim_loss(estimate: Tensor<1>, (aims, has): (Tensor<1>, Tensor<1>)) -> Tensor<1> {
    let count = has.clone().sum().clamp_min(1.0);
    ((estimate - aims).powf_scalar(2.0) * has).sum() / count
}

/// The class-weighted cross-entropy of a causal network over `windows` (clips before an
/// episode's start left out), the correct decisions and the clips counted.
fn sequence_loss(
    model: &Net,
    windows: &[Window],
    batcher: ClipBatcher,
    weights: &[f32],
    device: &Device,
) -> (Tensor<1>, usize, usize) {
    let Net::CausalCnn3d(net) = model else {
        unreachable!("prepare() admits sequence training for the causal 3D-CNN only")
    };
    let steps = windows[0].labels.len();
    let frames_used = batcher.frames_used + steps - 1;
    let window_batcher = ClipBatcher {
        frames_used,
        ..batcher
    };
    let pixels: Vec<u8> = windows
        .iter()
        .flat_map(|w| w.frames.iter().copied())
        .collect();
    let frames = window_batcher.frames(&pixels, device);
    let labels: Vec<Option<usize>> = windows.iter().flat_map(|w| w.labels.clone()).collect();
    let n = labels.len();
    let targets: Vec<i64> = labels.iter().map(|l| l.unwrap_or(1) as i64).collect();
    let weight: Vec<f32> = labels
        .iter()
        .map(|l| l.map_or(0.0, |c| weights[c]))
        .collect();
    let targets = Tensor::<1, Int>::from_data(TensorData::new(targets, [n]), device);
    let compasses: Vec<Compass> = windows
        .iter()
        .flat_map(|w| w.compasses.iter().copied())
        .collect();
    let logits = model.head(
        net.forward_sequence(frames).reshape([n as i32, -1]),
        batcher.compass_features(&compasses, device),
    );
    let predicted: Vec<i64> = logits.clone().argmax(1).into_data().iter::<i64>().collect();
    let correct = labels
        .iter()
        .zip(&predicted)
        .filter(|(l, p)| l.is_some_and(|c| c as i64 == **p))
        .count();
    let count = labels.iter().filter(|l| l.is_some()).count();
    let loss = weighted_cross_entropy(logits, targets, weight, device);
    (loss, correct, count)
}

/// The cross-entropy of `logits` against `targets`, each clip's term weighted by `weight`,
/// divided by the weights' sum.
fn weighted_cross_entropy(
    logits: Tensor<2>,
    targets: Tensor<1, Int>,
    weight: Vec<f32>,
    device: &Device,
) -> Tensor<1> {
    let n = weight.len();
    let weight = Tensor::<1>::from_data(TensorData::new(weight, [n]), device);
    let log_p = burn::tensor::activation::log_softmax(logits, 1);
    let picked: Tensor<1> = log_p.gather(1, targets.unsqueeze_dim(1)).squeeze_dim(1);
    -(picked * weight.clone()).sum() / weight.sum()
}

/// Inverse-frequency weights, normalised so a balanced set gets 1 for every class.
fn class_weights(counts: [usize; 3]) -> Vec<f32> {
    let total: usize = counts.iter().sum();
    counts
        .iter()
        .map(|&n| total as f32 / (3.0 * n.max(1) as f32))
        .collect()
}

fn read_checkpoint(dir: &Path) -> Result<Option<CheckpointState>, TrainError> {
    let path = dir.join("checkpoint").join("state.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = fs::read_to_string(&path).map_err(|e| file_error(&path)(e.to_string()))?;
    let state: CheckpointState =
        serde_json::from_str(&text).map_err(|e| file_error(&path)(e.to_string()))?;
    Ok(Some(state))
}

/// `checkpoint/state.json`: the last checkpoint and the best one so far.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct CheckpointState {
    iteration: usize,
    best_iteration: usize,
    best_score: f64,
}

/// Writes weights and optimizer state named by iteration, then points `state.json` at them
/// (atomically), then removes older ones: a crash at any moment leaves one whole checkpoint.
fn write_checkpoint(
    dir: &Path,
    state: &CheckpointState,
    model: &Net,
    optim: &burn::optim::ModuleOptimizer,
) -> Result<(), TrainError> {
    let iteration = state.iteration;
    let ck = dir.join("checkpoint");
    fs::create_dir_all(&ck).map_err(|e| file_error(&ck)(e.to_string()))?;
    let model_path = ck.join(format!("model-{iteration:06}.bpk"));
    model
        .clone()
        .save_file(&model_path)
        .map_err(|e| file_error(&model_path)(e.to_string()))?;
    let optim_path = ck.join(format!("optim-{iteration:06}.bpk"));
    optim
        .save(&optim_path)
        .map_err(|e| file_error(&optim_path)(e.to_string()))?;
    let best_path = ck.join(format!("best-{:06}.bpk", state.best_iteration));
    if state.best_iteration == iteration {
        fs::copy(&model_path, &best_path).map_err(|e| file_error(&best_path)(e.to_string()))?;
    }
    let state_path = ck.join("state.json");
    let tmp = ck.join("state.json.tmp");
    fs::write(
        &tmp,
        serde_json::to_string(state).expect("a checkpoint state serializes"),
    )
    .and_then(|_| fs::rename(&tmp, &state_path))
    .map_err(|e| file_error(&state_path)(e.to_string()))?;
    let keep = [model_path, optim_path, best_path, state_path];
    for entry in fs::read_dir(&ck).map_err(|e| file_error(&ck)(e.to_string()))? {
        let path = entry.map_err(|e| file_error(&ck)(e.to_string()))?.path();
        if !keep.contains(&path) {
            let _ = fs::remove_file(path);
        }
    }
    Ok(())
}

/// Opens `loss.csv` for appending after iteration `start`, dropping rows past it (written
/// after the checkpoint a resumed run restarts from).
fn open_loss_log(path: &Path, start: usize) -> Result<File, TrainError> {
    let kept: Vec<LossRow> = if start > 0 && path.exists() {
        read_loss_log(path)?
            .into_iter()
            .filter(|r| r.iteration <= start)
            .collect()
    } else {
        Vec::new()
    };
    let mut text = String::from("iteration,loss,accuracy\n");
    for r in &kept {
        text.push_str(&format!("{},{},{}\n", r.iteration, r.loss, r.accuracy));
    }
    fs::write(path, text).map_err(|e| file_error(path)(e.to_string()))?;
    OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(|e| file_error(path)(e.to_string()))
}

/// Opens `validation.csv` for appending after iteration `start`, dropping later rows.
fn open_validation_log(path: &Path, start: usize) -> Result<File, TrainError> {
    let kept: Vec<(usize, f32)> = if start > 0 && path.exists() {
        read_validation_log(path)?
            .into_iter()
            .filter(|r| r.0 <= start)
            .collect()
    } else {
        Vec::new()
    };
    let mut text = String::from("iteration,balanced_accuracy\n");
    for (i, v) in &kept {
        text.push_str(&format!("{i},{v}\n"));
    }
    fs::write(path, text).map_err(|e| file_error(path)(e.to_string()))?;
    OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(|e| file_error(path)(e.to_string()))
}

/// Reads `validation.csv`: (iteration, validation balanced accuracy) per checkpoint; empty
/// when the file is absent (runs from before validation existed).
pub fn read_validation_log(path: &Path) -> Result<Vec<(usize, f32)>, TrainError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = fs::read_to_string(path).map_err(|e| file_error(path)(e.to_string()))?;
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(n, line)| {
            let bad = || file_error(path)(format!("line {}: expected iteration,accuracy", n + 1));
            let (i, v) = line.split_once(',').ok_or_else(bad)?;
            Ok((i.parse().map_err(|_| bad())?, v.parse().map_err(|_| bad())?))
        })
        .collect()
}

/// Reads `loss.csv`.
pub fn read_loss_log(path: &Path) -> Result<Vec<LossRow>, TrainError> {
    let file = File::open(path).map_err(|e| file_error(path)(e.to_string()))?;
    let mut rows = Vec::new();
    for (n, line) in BufReader::new(file).lines().enumerate().skip(1) {
        let line = line.map_err(|e| file_error(path)(e.to_string()))?;
        let bad = || file_error(path)(format!("line {}: expected iteration,loss,accuracy", n + 1));
        let mut fields = line.split(',');
        let mut next = || fields.next().ok_or_else(bad);
        let (i, l, a) = (next()?, next()?, next()?);
        rows.push(LossRow {
            iteration: i.parse().map_err(|_| bad())?,
            loss: l.parse().map_err(|_| bad())?,
            accuracy: a.parse().map_err(|_| bad())?,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_weights_are_one_when_balanced_and_favour_rare_classes() {
        assert_eq!(class_weights([5, 5, 5]), vec![1.0, 1.0, 1.0]);
        let w = class_weights([10, 80, 10]);
        assert!(w[0] > 1.0 && w[1] < 1.0 && w[0] == w[2]);
    }
}
