//! `train`: fit the 3D-CNN, CNN or DNN to recorded demonstrations with burn, then report
//! training and test accuracy and confusion matrices (the thesis's Tables 3–6).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::bail;
use burn::data::dataset::Dataset;
use burn::prelude::Device;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use kestrel::learn::flight::View;
use kestrel::learn::kernels::{Kernels, set_kernels};
use kestrel::learn::train::Sampling;
use kestrel::learn::{
    FcInput, LearnedPolicy, ModelConfig, ModelKind, Preset, SplitMode, Temporal, TrainConfig,
    Trainer,
};
use kestrel::vocab::{CLASSES, HEIGHT, HISTORY_LEN, RendererKind, WIDTH};

/// Train a policy network on recorded sessions.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Network: 3dcnn (15-frame clips), cnn or dnn (latest frame).
    #[arg(long, value_enum)]
    model: Option<ModelKind>,
    /// Recording session folder (from `record` or `play`); repeat to pool several.
    #[arg(long = "data", value_name = "DIR", num_args = 1..)]
    data: Vec<PathBuf>,
    /// Run folder for weights, logs and evaluation.
    #[arg(long, value_name = "DIR", required_unless_present = "evaluate")]
    out: Option<PathBuf>,
    /// Evaluate the trained run (or bundled model) in DIR on every clip of the --data
    /// sessions, all of them held out, and print its accuracy, balanced accuracy and recall
    /// beside always-straight; trains nothing and writes nothing.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "resume", "model"])]
    evaluate: Option<PathBuf>,
    /// With --evaluate: ask the networks about the clips as they are (`plain`) or also about
    /// their mirror image (`mirror`), as `--policy NAME:RUN@plain|@mirror` flies.
    #[arg(long, value_enum, default_value_t = View::default(), requires = "evaluate")]
    view: View,
    /// `cpu`: input shrunk 4× to 40×30, 1500 iterations, lr 0.001 (minutes on 2 cores);
    /// `paper`: the thesis's 160×120, 5000 iterations, lr 0.005 (the 3D-CNN in about 50 min
    /// on 2 cores with --sequence 25). Both: Adam, batch 50, cross-entropy.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    preset: Preset,
    /// Override the preset's iteration count.
    #[arg(long)]
    iterations: Option<usize>,
    /// Override the preset's input shrink factor (1, 2, 4 or 8).
    #[arg(long)]
    downsample: Option<usize>,
    /// Override the preset's Adam learning rate.
    #[arg(long)]
    learning_rate: Option<f64>,
    /// Clips per batch (the thesis: 50); with --sequence, ⌈N/sequence⌉ windows.
    #[arg(long, default_value_t = 50, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    batch_size: usize,
    /// Seed of the weights and the batch order (and of the frame split: the episode split is
    /// a function of the episodes alone, recorded in the run's split.json).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// `episode`: whole flights on one side (default); `frame`: random clips as the thesis
    /// did, which leaks neighbouring frames into the test set.
    #[arg(long, value_enum, default_value_t = SplitMode::Episode)]
    split: SplitMode,
    /// Weight each class's loss by its inverse frequency (on top of --sampling).
    #[arg(long)]
    class_weights: bool,
    /// `balanced`: every class drawn equally often (default); `uniform`: clips as recorded.
    #[arg(long, value_enum, default_value_t = Sampling::Balanced)]
    sampling: Sampling,
    /// Do not mirror clips (by default half the drawn clips are flipped left to right with
    /// left and right swapped).
    #[arg(long)]
    no_mirror: bool,
    /// 3D-CNN: feed every time step of the last feature map to the fully connected layer
    /// (`all`, default: every frame reaches the decision) or only the latest (`latest`).
    #[arg(long, value_enum, default_value_t = FcInput::All)]
    fc_input: FcInput,
    /// 3D-CNN: `causal` (default) decides at frame t from frames t−14…t only, which allows
    /// --sequence and streaming flight; `same` is the thesis's padded network.
    #[arg(long, value_enum, default_value_t = Temporal::Causal)]
    temporal: Temporal,
    /// Decide from the frames alone. By default the decision also reads the drone's heading
    /// relative to the goal direction (a compass reading): the teacher steers back towards
    /// the goal, which few frames show, and the heading lifts closed-loop success
    /// (BENCHMARKS.md).
    #[arg(long)]
    no_heading: bool,
    /// Also read the drone's yaw rate beside the heading (a gyro reading: the heading's
    /// change since the previous frame, radians per second), so that the network can tell
    /// where a turn under way will carry it.
    #[arg(long, conflicts_with = "no_heading")]
    yaw_rate: bool,
    /// 3D-CNN and CNN: a hidden fully connected layer of N units (ReLU) between the
    /// convolutions and the logits, which the heading feeds too; 0 (default): the logits
    /// read the convolutions' features directly.
    #[arg(long, value_name = "N", default_value_t = 0)]
    hidden: usize,
    /// Sequence training (causal 3D-CNN): windows of N consecutive clips, one forward pass
    /// each, ⌈batch/N⌉ windows per batch, class-weighted loss. 0 (default) trains on clips.
    #[arg(long, value_name = "N", default_value_t = 0)]
    sequence: usize,
    /// Convolution kernels on the CPU: `kestrel` (default, fast) or `burn` (burn's own, the
    /// reference).
    #[arg(long, value_enum, default_value_t = Kernels::Kestrel)]
    kernels: Kernels,
    /// Largest number of clips per side evaluated at the end (0 = all).
    #[arg(long, default_value_t = 3000)]
    eval_clips: usize,
    /// Continue the run in --out from its last checkpoint, with its saved settings.
    #[arg(long)]
    resume: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    kestrel::learn::keep_freed_memory();
    set_kernels(args.kernels);
    if let Some(run) = &args.evaluate {
        return evaluate(run, &args.data, args.eval_clips, args.view);
    }
    let out = args
        .out
        .clone()
        .expect("clap requires --out without --evaluate");
    let device = Device::default();
    let trainer = if args.resume {
        Trainer::resume(&out, device.clone())?
    } else {
        let Some(kind) = args.model else {
            bail!("--model is required (3dcnn, cnn or dnn) unless --resume");
        };
        if args.data.is_empty() {
            bail!("--data DIR is required: a session recorded with `record --headless`");
        }
        let model = ModelConfig::new(kind, HISTORY_LEN, WIDTH, HEIGHT, RendererKind::Cpu)
            .with_downsample(args.downsample.unwrap_or(args.preset.downsample()))
            .with_fc_input(args.fc_input)
            .with_temporal(args.temporal)
            .with_heading(!args.no_heading)
            .with_hidden(args.hidden)
            .with_yaw_rate(args.yaw_rate);
        model
            .check()
            .map_err(|e| anyhow::anyhow!("--hidden {}: {e}", args.hidden))?;
        let config = TrainConfig::new(
            model,
            args.preset,
            args.data.clone(),
            args.iterations.unwrap_or(args.preset.iterations()),
        )
        .with_learning_rate(args.learning_rate.unwrap_or(args.preset.learning_rate()))
        .with_seed(args.seed)
        .with_batch_size(args.batch_size)
        .with_split(args.split)
        .with_class_weights(args.class_weights)
        .with_sampling(args.sampling)
        .with_mirror(!args.no_mirror)
        .with_eval_clips(args.eval_clips)
        .with_sequence(args.sequence);
        Trainer::create(&out, config, device.clone())?
    };
    for line in &trainer.skipped {
        eprintln!("{line}");
    }
    let c = &trainer.config;
    let counts = trainer.train.class_counts();
    let total = counts.iter().sum::<usize>().max(1) as f64;
    println!(
        "{} on {:?}: {}×{} input, {} frame(s) per clip, {} iterations of {}, lr {}",
        c.model.kind.as_str(),
        device,
        c.model.width(),
        c.model.height(),
        c.model.frames_used(),
        c.iterations,
        c.batch_size,
        c.learning_rate
    );
    println!(
        "split by {:?}: {} training clips from {} episodes, {} validation clips from {} episodes, {} test clips from {} episodes",
        c.split,
        trainer.train.len(),
        trainer.train.episodes().len(),
        trainer.validation.len(),
        trainer.validation.episodes().len(),
        trainer.test.len(),
        trainer.test.episodes().len()
    );
    println!(
        "training class balance: {}{}",
        CLASSES
            .iter()
            .zip(counts)
            .map(|(n, k)| format!("{n} {:.1}%", 100.0 * k as f64 / total))
            .collect::<Vec<_>>()
            .join(", "),
        match (c.sampling, c.class_weights) {
            _ if c.sequence > 0 =>
                " (windows of consecutive clips, loss weighted by inverse frequency)",
            (Sampling::Balanced, _) => " (batches drawn class-balanced)",
            (Sampling::Uniform, true) => " (loss weighted by inverse frequency)",
            (Sampling::Uniform, false) => "",
        }
    );
    // Every command that wrote to this run, in order, so it can be reproduced.
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out.join("command.txt"))?;
    let argv: Vec<String> = std::env::args().skip(1).collect();
    writeln!(log, "cargo run --release --bin train -- {}", argv.join(" "))?;

    let bar = ProgressBar::new(c.iterations as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} it  {elapsed}/{duration}  {msg}")
            .expect("the template is valid"),
    );
    let mut recent: Vec<(f32, f32)> = Vec::new();
    let eval = trainer.run(|row| {
        if bar.position() == 0 {
            bar.set_position(row.iteration as u64 - 1);
            bar.reset_eta();
        }
        recent.push((row.loss, row.accuracy));
        if recent.len() > 50 {
            recent.remove(0);
        }
        let n = recent.len() as f32;
        bar.set_message(format!(
            "loss {:.3}  acc {:.1}%",
            recent.iter().map(|r| r.0).sum::<f32>() / n,
            100.0 * recent.iter().map(|r| r.1).sum::<f32>() / n
        ));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    println!(
        "\n{}: training accuracy {:.1}%, test accuracy {:.1}% (always-straight {:.1}%), test balanced accuracy {:.1}% (recall left {:.1}%, straight {:.1}%, right {:.1}%); kept iteration {} (validation balanced {:.1}%); {:.1} clips/s while training\n",
        eval.model,
        100.0 * eval.train_accuracy,
        100.0 * eval.test_accuracy,
        100.0 * eval.test_straight_baseline,
        100.0 * eval.test_balanced_accuracy,
        100.0 * eval.test_recall[0],
        100.0 * eval.test_recall[1],
        100.0 * eval.test_recall[2],
        eval.best_iteration,
        100.0 * eval.validation_balanced_accuracy,
        eval.samples_per_s
    );
    for (side, confusion) in [
        ("Training", &eval.train_confusion),
        ("Test", &eval.test_confusion),
    ] {
        println!(
            "{side} confusion matrix (rows: true class):\n{}",
            confusion.to_markdown()
        );
    }
    println!("Run: {}", out.display());
    Ok(())
}

/// `--evaluate RUN`: the run's network on every clip of `sessions`, all held out.
fn evaluate(run: &Path, sessions: &[PathBuf], max_clips: usize, view: View) -> anyhow::Result<()> {
    if sessions.is_empty() {
        bail!("--evaluate needs --data DIR: sessions the run never trained on");
    }
    let policy = LearnedPolicy::open(run)?.with_view(view);
    let (confusion, episodes) = policy.evaluate(sessions, max_clips)?;
    let ensemble = match policy.members() {
        1 => String::new(),
        n => format!(" (ensemble of {n})"),
    };
    let mirror = if view == View::Mirror {
        " (mirror view)"
    } else {
        ""
    };
    println!(
        "{}{ensemble}{mirror} of {} on {} clips of {episodes} held-out episodes: accuracy {:.1}% (always-straight {:.1}%), balanced accuracy {:.1}% (recall left {:.1}%, straight {:.1}%, right {:.1}%)",
        policy.config().kind.as_str(),
        run.display(),
        confusion.total(),
        100.0 * confusion.accuracy(),
        100.0 * confusion.straight_baseline(),
        100.0 * confusion.balanced_accuracy(),
        100.0 * confusion.recall(0),
        100.0 * confusion.recall(1),
        100.0 * confusion.recall(2),
    );
    println!(
        "Confusion matrix (rows: true class):\n{}",
        confusion.to_markdown()
    );
    Ok(())
}
