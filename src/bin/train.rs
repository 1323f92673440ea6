//! `train`: fit the 3D-CNN, CNN or DNN to recorded demonstrations with burn, then report
//! training and test accuracy and confusion matrices (the thesis's Tables 3–6).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::bail;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use kestrel::learn::args::{NetworkArgs, TrainingArgs};
use kestrel::learn::flight::View;
use kestrel::learn::kernels::{Kernels, set_kernels};
use kestrel::learn::{Backend, LearnedPolicy, Trainer, set_backend};

/// Train a policy network on recorded sessions.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    #[command(flatten)]
    network: NetworkArgs,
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
    #[command(flatten)]
    training: TrainingArgs,
    /// Convolution kernels on the CPU: `kestrel` (default, fast) or `burn` (burn's own, the
    /// reference).
    #[arg(long, value_enum, default_value_t = Kernels::Kestrel)]
    kernels: Kernels,
    /// burn backend that trains: `cpu` (default: flex, with the kernels above), `wgpu` or
    /// `cuda` (with their cargo features; README, "GPU backends"). `eval.json` records the
    /// device (`trained_on`); the weights load on any backend.
    #[arg(long, value_enum, default_value_t)]
    backend: Backend,
    /// Continue the run in --out from its last checkpoint, with its saved settings.
    #[arg(long)]
    resume: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    kestrel::learn::keep_freed_memory();
    set_kernels(args.kernels);
    set_backend(args.backend)?;
    if let Some(run) = &args.evaluate {
        return evaluate(run, &args.data, args.training.eval_clips, args.view);
    }
    let out = args
        .out
        .clone()
        .expect("clap requires --out without --evaluate");
    let device = args.backend.device()?;
    let trainer = if args.resume {
        Trainer::resume(&out, device)?
    } else {
        let model = args.network.config(args.training.preset)?;
        Trainer::create(&out, args.training.config(model, &args.data)?, device)?
    };
    for line in &trainer.skipped {
        eprintln!("{line}");
    }
    println!("{}", trainer.describe());
    // Every command that wrote to this run, in order, so it can be reproduced.
    let mut log = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(out.join("command.txt"))?;
    let argv: Vec<String> = std::env::args().skip(1).collect();
    writeln!(log, "cargo run --release --bin train -- {}", argv.join(" "))?;
    let bar = ProgressBar::new(trainer.config.iterations as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} it  {elapsed}/{duration}  {msg}")
            .expect("the template is valid"),
    );
    let mut recent = std::collections::VecDeque::new();
    let eval = trainer.run(|row| {
        if bar.position() == 0 {
            bar.set_position(row.iteration as u64 - 1);
            bar.reset_eta();
        }
        recent.push_back((row.loss, row.accuracy));
        if recent.len() > 50 {
            recent.pop_front();
        }
        let n = recent.len() as f32;
        let (loss, accuracy) = recent
            .iter()
            .fold((0.0, 0.0), |(l, a), r| (l + r.0 / n, a + r.1 / n));
        bar.set_message(format!("loss {loss:.3}  acc {:.1}%", 100.0 * accuracy));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    println!("\n{}", eval.summary());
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
        "{}{ensemble}{mirror} of {} on {} clips of {episodes} held-out episodes: {}",
        policy.config().kind.as_str(),
        run.display(),
        confusion.total(),
        confusion.scores()
    );
    println!(
        "Confusion matrix (rows: true class):\n{}",
        confusion.to_markdown()
    );
    Ok(())
}
