//! Training a network on recorded clips: presets, the seeded training loop, checkpoints that
//! resume, the loss log and the final evaluation.
//!
//! A run folder holds:
//! - `train.json` (the [`TrainConfig`]) and `config.json` (the [`ModelConfig`]),
//! - `loss.csv` (one row per iteration) and `loss.png`,
//! - `checkpoint/` (weights and optimizer state every `checkpoint_every` iterations),
//! - after the last iteration: `model.bpk`, `eval.json`, `confusion_{train,test}.csv` and
//!   `confusion.png`.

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

use super::data::{ClipBatcher, ClipDataset, DataError, Recordings, SplitMode};
use super::eval::{Confusion, evaluate};
use super::model::{ModelConfig, Net};

/// Hyper-parameter sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The thesis's Table 2: full 160 × 120 input, Adam lr 0.005, batch 50, 5000 iterations.
    /// About 40 s a 3D-CNN step on a 2-core CPU: meant for GPU backends.
    Paper,
    /// Trains on a 2-core CPU in minutes: input shrunk 4× to 40 × 30, 600 iterations and
    /// Adam lr 0.001 (at 0.005 the small-input CNN collapsed to always-straight); optimizer,
    /// batch and loss as `paper`.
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
            Preset::Cpu => 600,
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

/// Everything that determines a training run; saved as `train.json`.
#[derive(Config, Debug)]
pub struct TrainConfig {
    /// The network.
    pub model: ModelConfig,
    /// The preset the other values came from.
    pub preset: Preset,
    /// Recording sessions read.
    pub sessions: Vec<PathBuf>,
    /// Adam learning rate.
    #[config(default = 0.005)]
    pub learning_rate: f64,
    /// Clips per batch.
    #[config(default = 50)]
    pub batch_size: usize,
    /// Batches to train on.
    pub iterations: usize,
    /// Seeds the weights, the split and the batch order.
    #[config(default = 0)]
    pub seed: u64,
    /// How clips are split between training and test.
    #[config(default = "SplitMode::Episode")]
    pub split: SplitMode,
    /// Share of episodes (or clips, with `split: frame`) used for training.
    #[config(default = 0.7)]
    pub train_fraction: f64,
    /// Weight each class's loss by the inverse of its frequency in the training clips.
    #[config(default = false)]
    pub class_weights: bool,
    /// Iterations between checkpoints.
    #[config(default = 100)]
    pub checkpoint_every: usize,
    /// Largest number of clips per side evaluated at the end, spread evenly; 0 = all.
    #[config(default = 3000)]
    pub eval_clips: usize,
}

/// Why training could not run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The recordings.
    #[error(transparent)]
    Data(#[from] DataError),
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
}

/// A training run in a folder, ready to start or resume.
pub struct Trainer {
    /// The run folder.
    pub dir: PathBuf,
    /// Its configuration.
    pub config: TrainConfig,
    /// Training clips.
    pub train: ClipDataset,
    /// Test clips.
    pub test: ClipDataset,
    /// Lines about skipped episodes.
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
        Ok(trainer)
    }

    /// Reopens the run in `dir` to continue from its last checkpoint.
    pub fn resume(dir: &Path, device: Device) -> Result<Self, TrainError> {
        let path = dir.join("train.json");
        let config = TrainConfig::load(&path).map_err(|e| file_error(&path)(e.to_string()))?;
        Self::prepare(dir, config, device)
    }

    fn prepare(dir: &Path, mut config: TrainConfig, device: Device) -> Result<Self, TrainError> {
        let recordings = Recordings::load(&config.sessions, config.model.downsample)?;
        config.model.renderer = recordings.renderer;
        config.model.camera_width = recordings.camera_width;
        config.model.camera_height = recordings.camera_height;
        let skipped = recordings.skipped.clone();
        let (train, test) = recordings.split(
            config.split,
            config.train_fraction,
            config.model.frames_used(),
            config.seed,
        );
        if train.is_empty() {
            return Err(TrainError::Data(DataError::Unusable {
                path: config.sessions[0].clone(),
                message: "no training clips".into(),
            }));
        }
        Ok(Self {
            dir: dir.to_owned(),
            config,
            train,
            test,
            skipped,
            device,
        })
    }

    /// Trains to the last iteration (from the last checkpoint, if any), calling `progress`
    /// after every iteration, then evaluates and writes the results.
    pub fn run(&self, mut progress: impl FnMut(&LossRow)) -> Result<Evaluation, TrainError> {
        let config = &self.config;
        let device = self.device.clone().autodiff();
        let mut model = config.model.init_seeded(config.seed, &device);
        let mut optim = AdamConfig::new().init();
        let start = match read_checkpoint(&self.dir)? {
            Some(iteration) => {
                let ck = self.dir.join("checkpoint");
                let path = ck.join(format!("model-{iteration:06}.bpk"));
                model = model
                    .try_load_file(&path)
                    .map_err(|e| file_error(&path)(e.to_string()))?;
                let path = ck.join(format!("optim-{iteration:06}.bpk"));
                optim = optim
                    .load(&path)
                    .map_err(|e| file_error(&path)(e.to_string()))?;
                iteration
            }
            None => 0,
        };
        let loss_path = self.dir.join("loss.csv");
        let mut log = open_loss_log(&loss_path, start)?;
        let batcher = ClipBatcher::new(&config.model);
        let counts = self.train.class_counts();
        let weights = config.class_weights.then(|| class_weights(counts));
        let loss_fn = CrossEntropyLossConfig::new()
            .with_weights(weights)
            .init(&device);
        let began = std::time::Instant::now();
        for iteration in start + 1..=config.iterations {
            let batch = batcher.batch(
                batch_indices(config.seed, iteration, config.batch_size, self.train.len())
                    .into_iter()
                    .map(|i| self.train.clip(i))
                    .collect(),
                &device,
            );
            let logits = model.forward(batch.frames);
            let correct = logits
                .clone()
                .argmax(1)
                .squeeze_dim::<1>(1)
                .equal(batch.targets.clone())
                .int()
                .sum()
                .into_scalar::<i64>();
            let loss = loss_fn.forward(logits, batch.targets);
            let row = LossRow {
                iteration,
                loss: loss.clone().into_scalar::<f32>(),
                accuracy: correct as f32 / config.batch_size as f32,
            };
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(config.learning_rate, model, grads);
            writeln!(log, "{},{},{}", row.iteration, row.loss, row.accuracy)
                .and_then(|_| log.flush())
                .map_err(|e| file_error(&loss_path)(e.to_string()))?;
            progress(&row);
            if iteration % config.checkpoint_every == 0 || iteration == config.iterations {
                write_checkpoint(&self.dir, iteration, &model, &optim)?;
            }
        }
        let trained = config.iterations.saturating_sub(start);
        let samples_per_s = (trained * config.batch_size) as f64 / began.elapsed().as_secs_f64();

        let path = self.dir.join("model.bpk");
        model
            .clone()
            .save_file(&path)
            .map_err(|e| file_error(&path)(e.to_string()))?;
        let net = model.valid();
        let train_confusion = evaluate(&net, &self.train, batcher, config.eval_clips, &self.device);
        let test_confusion = evaluate(&net, &self.test, batcher, config.eval_clips, &self.device);
        let eval = Evaluation {
            model: config.model.kind.as_str().to_owned(),
            train_accuracy: train_confusion.accuracy(),
            test_accuracy: test_confusion.accuracy(),
            train_confusion,
            test_confusion,
            episodes: [self.train.episodes().len(), self.test.episodes().len()],
            clips: [self.train.len(), self.test.len()],
            train_classes: counts,
            samples_per_s,
        };
        self.write_results(&eval)?;
        Ok(eval)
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
        let title = format!("{} training", eval.model);
        crate::plot::loss_curve(&self.dir.join("loss.png"), &title, &rows)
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

/// The batch of iteration `iteration`: uniform draws, a pure function of the seed and the
/// iteration so a resumed run sees exactly the batches an uninterrupted one would.
fn batch_indices(seed: u64, iteration: usize, batch: usize, len: usize) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(iteration as u64);
    (0..batch).map(|_| rng.random_range(0..len)).collect()
}

/// Inverse-frequency weights, normalised so a balanced set gets 1 for every class.
fn class_weights(counts: [usize; 3]) -> Vec<f32> {
    let total: usize = counts.iter().sum();
    counts
        .iter()
        .map(|&n| total as f32 / (3.0 * n.max(1) as f32))
        .collect()
}

fn read_checkpoint(dir: &Path) -> Result<Option<usize>, TrainError> {
    let path = dir.join("checkpoint").join("state.json");
    if !path.exists() {
        return Ok(None);
    }
    let text = fs::read_to_string(&path).map_err(|e| file_error(&path)(e.to_string()))?;
    let state: CheckpointState =
        serde_json::from_str(&text).map_err(|e| file_error(&path)(e.to_string()))?;
    Ok(Some(state.iteration))
}

#[derive(Serialize, Deserialize)]
struct CheckpointState {
    iteration: usize,
}

/// Writes weights and optimizer state named by iteration, then points `state.json` at them
/// (atomically), then removes older ones: a crash at any moment leaves one whole checkpoint.
fn write_checkpoint(
    dir: &Path,
    iteration: usize,
    model: &Net,
    optim: &burn::optim::ModuleOptimizer,
) -> Result<(), TrainError> {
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
    let state = ck.join("state.json");
    let tmp = ck.join("state.json.tmp");
    fs::write(
        &tmp,
        serde_json::json!({ "iteration": iteration }).to_string(),
    )
    .and_then(|_| fs::rename(&tmp, &state))
    .map_err(|e| file_error(&state)(e.to_string()))?;
    let keep = [model_path, optim_path, state];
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
    fn batches_depend_only_on_seed_and_iteration() {
        assert_eq!(
            batch_indices(3, 17, 50, 1000),
            batch_indices(3, 17, 50, 1000)
        );
        assert_ne!(
            batch_indices(3, 17, 50, 1000),
            batch_indices(3, 18, 50, 1000)
        );
        assert!(batch_indices(3, 1, 500, 7).iter().all(|&i| i < 7));
    }

    #[test]
    fn class_weights_are_one_when_balanced_and_favour_rare_classes() {
        assert_eq!(class_weights([5, 5, 5]), vec![1.0, 1.0, 1.0]);
        let w = class_weights([10, 80, 10]);
        assert!(w[0] > 1.0 && w[1] < 1.0 && w[0] == w[2]);
    }
}
