//! The command-line flags of a network and of a training run, one definition each:
//! `train` flattens both, `dagger` the network's.

use std::path::PathBuf;

use anyhow::bail;
use clap::Parser;

use super::train::{LrSchedule, Sampling};
use super::{FcInput, ModelConfig, ModelKind, Preset, SplitMode, Temporal, TrainConfig};
use crate::vocab::{HEIGHT, HISTORY_LEN, RendererKind, WIDTH};

/// The network flags `train` and `dagger` share: which network, and what it reads. Flatten
/// it into a command's flags (`#[command(flatten)]`) and build the config with
/// [`NetworkArgs::config`].
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct NetworkArgs {
    /// Network: 3dcnn (15-frame clips), cnn or dnn (latest frame).
    #[arg(long, value_enum)]
    pub model: Option<ModelKind>,
    /// Override the preset's input shrink factor (1, 2, 4 or 8).
    #[arg(long)]
    pub downsample: Option<usize>,
    /// 3D-CNN: feed every time step of the last feature map to the fully connected layer
    /// (`all`, default: every frame reaches the decision) or only the latest (`latest`).
    #[arg(long, value_enum, default_value_t = FcInput::All)]
    pub fc_input: FcInput,
    /// 3D-CNN: `causal` (default) decides at frame t from frames t−14…t only, which allows
    /// --sequence and streaming flight; `same` is the thesis's padded network.
    #[arg(long, value_enum, default_value_t = Temporal::Causal)]
    pub temporal: Temporal,
    /// Decide from the frames alone. By default the decision also reads the drone's heading
    /// relative to the goal direction (a compass reading): the teacher steers back towards
    /// the goal, which few frames show (BENCHMARKS.md, "The heading the student lacked").
    #[arg(long)]
    pub no_heading: bool,
    /// Also read the drone's yaw rate beside the heading (a gyro reading: the heading's
    /// change since the previous frame, radians per second), so that the network can tell
    /// where a turn under way will carry it.
    #[arg(long, conflicts_with = "no_heading")]
    pub yaw_rate: bool,
    /// 3D-CNN and CNN: a hidden fully connected layer of N units (ReLU) between the
    /// convolutions and the logits, which the heading feeds too; 0 (default): the logits
    /// read the convolutions' features directly.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub hidden: usize,
    /// 3D-CNN: a clip's 15 frames are N frames apart, the newest last (1, default: 15
    /// consecutive frames, 1 s; 2: 29 frames, about 2 s; at most 3), for the same network
    /// and cost. Trains on clips (not with --sequence).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub frame_stride: usize,
    /// 3D-CNN and CNN: channels of the first two convolutions, the last two twice as many
    /// (8, default: the thesis's 8 and 16; at most 64). Wider costs more: at 16, training
    /// about 3× per sample and decisions about 3× (`bench learn --channels 8,16`).
    #[arg(long, value_name = "N", default_value_t = 8)]
    pub channels: usize,
}

impl NetworkArgs {
    /// The network kind `--model` names; an error without it.
    pub fn kind(&self) -> anyhow::Result<ModelKind> {
        match self.model {
            Some(kind) => Ok(kind),
            None => bail!("--model is required (3dcnn, cnn or dnn) unless --resume"),
        }
    }

    /// The network the flags describe, for frames of the CPU camera and `preset`'s input
    /// size unless `--downsample` says otherwise; an error names the two flags a config
    /// check can fault, with their values.
    pub fn config(&self, preset: Preset) -> anyhow::Result<ModelConfig> {
        let config = ModelConfig::new(self.kind()?, HISTORY_LEN, WIDTH, HEIGHT, RendererKind::Cpu)
            .with_downsample(self.downsample.unwrap_or(preset.downsample()))
            .with_fc_input(self.fc_input)
            .with_temporal(self.temporal)
            .with_reads_heading(!self.no_heading)
            .with_hidden(self.hidden)
            .with_reads_yaw_rate(self.yaw_rate)
            .with_frame_stride(self.frame_stride)
            .with_channels(self.channels);
        config.check().map_err(|e| {
            anyhow::anyhow!(
                "--hidden {} --downsample {} --frame-stride {} --channels {}: {e}",
                self.hidden,
                config.downsample,
                self.frame_stride,
                self.channels
            )
        })?;
        Ok(config)
    }

    /// Whether any flag beyond `--model` was given: something that shapes a network.
    pub fn shapes_network(&self) -> bool {
        let kind_only = Self {
            model: self.model,
            ..Self::defaults()
        };
        *self != kind_only
    }

    /// The flags' defaults: what an empty command line gives.
    fn defaults() -> Self {
        #[derive(Parser)]
        struct Only {
            #[command(flatten)]
            network: NetworkArgs,
        }
        Only::parse_from(["network"]).network
    }
}

/// The flags of a training run beside its network: the preset and what overrides it, the
/// batches, the split and the final evaluation.
#[derive(clap::Args, Debug, Clone)]
pub struct TrainingArgs {
    /// `cpu`: input shrunk 4× to 40×30, 1500 iterations, lr 0.001 (fits a CPU);
    /// `paper`: the thesis's 160×120, 5000 iterations, lr 0.005 (BENCHMARKS.md has the
    /// times of both). Both: Adam, batch 50, cross-entropy.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    pub preset: Preset,
    /// Override the preset's iteration count.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Override the preset's Adam learning rate.
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// `constant` (default, as the thesis): the learning rate at every iteration; `cosine`:
    /// annealed from it towards 0 at the last iteration.
    #[arg(long, value_enum, default_value_t = LrSchedule::Constant)]
    pub lr_schedule: LrSchedule,
    /// Clips per batch (the thesis: 50); with --sequence, ⌈N/sequence⌉ windows.
    #[arg(long, default_value_t = 50, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub batch_size: usize,
    /// Seed of the weights and the batch order (and of the frame split: the episode split is
    /// a function of the episodes alone, recorded in the run's split.json).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// `episode`: whole flights on one side (default); `frame`: random clips as the thesis
    /// did, which leaks neighbouring frames into the test set.
    #[arg(long, value_enum, default_value_t = SplitMode::Episode)]
    pub split: SplitMode,
    /// Weight each class's loss by its inverse frequency (on top of --sampling).
    #[arg(long)]
    pub class_weights: bool,
    /// `balanced`: every class drawn equally often (default); `uniform`: clips as recorded.
    #[arg(long, value_enum, default_value_t = Sampling::Balanced)]
    pub sampling: Sampling,
    /// Do not mirror clips (by default half the drawn clips are flipped left to right with
    /// left and right swapped).
    #[arg(long)]
    pub no_mirror: bool,
    /// Sequence training (causal 3D-CNN): windows of N consecutive clips, one forward pass
    /// each, ⌈batch/N⌉ windows per batch, class-weighted loss. 0 (default) trains on clips.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub sequence: usize,
    /// Largest number of clips per side evaluated at the end (0 = all).
    #[arg(long, default_value_t = 3000)]
    pub eval_clips: usize,
    /// Label each frame with the command recorded N frames (15 Hz) later in its episode, to
    /// undo a person's reaction delay (4 frames ≈ 0.27 s); an episode's last N frames are
    /// not trained on. 0 (default): the commands as recorded.
    #[arg(long, value_name = "FRAMES", default_value_t = 0)]
    pub label_lead: usize,
    /// Loss weight of a key clip, one whose command changed in the 3 frames (0.2 s) before
    /// it, against 1 for the others: against copying the last command. 1 (default): all alike.
    #[arg(long, value_name = "W", default_value_t = 1.0)]
    pub keyframe_weight: f32,
    /// Also learn the pilot's aim (where the teacher steers, `labels.csv`'s `aim`) through
    /// one more unit of the hidden layer, its squared error weighted W beside the
    /// cross-entropy; flight ignores the unit. Needs --hidden. 0 (default): commands alone.
    #[arg(long, value_name = "W", default_value_t = 0.0)]
    pub aim_weight: f32,
}

impl TrainingArgs {
    /// The training config of a new run of `model` on `sessions`.
    pub fn config(&self, model: ModelConfig, sessions: &[PathBuf]) -> anyhow::Result<TrainConfig> {
        if sessions.is_empty() {
            bail!("--data DIR is required: a session recorded with `record --headless`");
        }
        let preset = self.preset;
        let model = learning_the_aim(model, self.aim_weight)?;
        let config = TrainConfig::new(
            model,
            preset,
            sessions.to_vec(),
            self.iterations.unwrap_or(preset.iterations()),
        )
        .with_learning_rate(self.learning_rate.unwrap_or(preset.learning_rate()))
        .with_lr_schedule(self.lr_schedule)
        .with_seed(self.seed)
        .with_batch_size(self.batch_size)
        .with_split(self.split)
        .with_class_weights(self.class_weights)
        .with_sampling(self.sampling)
        .with_mirror(!self.no_mirror)
        .with_eval_clips(self.eval_clips)
        .with_sequence(self.sequence)
        .with_label_lead(self.label_lead)
        .with_keyframe_weight(self.keyframe_weight)
        .with_aim_weight(self.aim_weight);
        Ok(config)
    }
}

/// `model` with the aim's unit when `aim_weight` (`--aim-weight`) is above 0; an error
/// naming the flag for a network without a hidden layer to read the aim from.
pub fn learning_the_aim(model: ModelConfig, aim_weight: f32) -> anyhow::Result<ModelConfig> {
    if aim_weight <= 0.0 {
        return Ok(model);
    }
    if model.hidden == 0 {
        bail!(
            "--aim-weight {aim_weight}: the aim is learnt from the hidden layer; add --hidden N \
             (the 3D-CNN or the CNN)"
        );
    }
    Ok(model.with_learns_aim(true))
}
