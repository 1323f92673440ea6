//! `record`: demonstrations without a human. Flies a scripted pilot over fresh training
//! layouts headless and writes the dataset format of DATASET.md; `--stats DIR` reports a
//! dataset's class balance.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use kestrel::dataset::Dataset;
use kestrel::policy::mixing::Perturbations;
use kestrel::record::{RecordPlan, record_session};
use kestrel::scene::Scene;
use kestrel::systems::learned::with_learned_policies;
use kestrel::systems::policy::policy_registry;
use kestrel::trials::Shard;

/// Record demonstrations headless, or report on a dataset.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Run without a window (the only mode of this binary; accepted for scripts).
    #[arg(long)]
    headless: bool,
    /// Print the class balance and health of the dataset in DIR, then exit.
    #[arg(long, value_name = "DIR")]
    stats: Option<PathBuf>,
    /// The pilot, NAME or NAME:ARG.
    #[arg(long, default_value = "expert")]
    policy: String,
    /// Simulated minutes to record; the episode that crosses the mark is finished.
    #[arg(long, default_value_t = 10.0)]
    minutes: f64,
    /// Scene to fly; its generator is re-seeded for every episode.
    #[arg(long, default_value = "scenes/train.ron")]
    scene: PathBuf,
    /// First seed: episode i uses layout seed and start seed SEED+i.
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Mean recovery perturbations per simulated second (0 for none).
    #[arg(long, default_value_t = 0.15)]
    perturb_rate: f32,
    /// Dataset folder; must not exist or be empty (unless --resume). Default:
    /// data/<policy>-<unix time>.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Go on with an interrupted recording in --out, given the flags it was started with:
    /// its complete episodes are kept and the unfinished one is recorded again, so the
    /// session equals an uninterrupted one.
    #[arg(long, requires = "out")]
    resume: bool,
    /// Record part INDEX of COUNT (INDEX from 0) of a recording spread over machines: episode
    /// i of this part has seed SEED + i·COUNT + INDEX, so the parts' layouts and starts are
    /// disjoint; each part records --minutes. `train --data PART...` pools them.
    #[arg(long, value_name = "INDEX/COUNT", default_value = "0/1")]
    shard: Shard,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(dir) = &args.stats {
        return stats(dir);
    }
    let scene = Scene::load(&args.scene)?;
    let registry = policy_registry(&with_learned_policies);
    registry.create(&args.policy)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| kestrel::timestamped_dir("data", &args.policy.replace([':', '/'], "_")));
    let plan = RecordPlan {
        scene: &scene,
        scene_file: &args.scene,
        pilot_name: &args.policy,
        seconds: args.minutes * 60.0,
        seed: args.seed,
        shard: args.shard,
        perturbations: Perturbations {
            rate_hz: args.perturb_rate,
            ..Perturbations::default()
        },
        labelled: kestrel::dataset::Labelled::Every,
        resume: args.resume,
    };
    let bar = ProgressBar::new(plan.seconds.ceil() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} simulated s  {elapsed} {msg}")
            .expect("the template is valid"),
    );
    let pilot = || registry.create(&args.policy).map_err(|e| e.to_string());
    let summary = record_session(&plan, &out, &pilot, &|| Ok(None), |so_far, outcome| {
        bar.set_position(so_far.seconds.min(plan.seconds) as u64);
        let outcome = outcome.map_or("stopped", |o| o.as_str());
        bar.set_message(format!("{} episodes, last {outcome}", so_far.episodes));
    })
    .with_context(|| format!("recording into {}", out.display()))?;
    bar.finish_and_clear();
    let data = Dataset::open(&out)?;
    let m = &data.manifest;
    println!(
        "{}: {} episodes ({} reached the goal, {:.1}%), {:.1} simulated minutes, {} frames written of {} captured",
        out.display(),
        summary.episodes,
        summary.successes,
        100.0 * summary.successes as f64 / summary.episodes.max(1) as f64,
        summary.seconds / 60.0,
        m.frames_written,
        m.frames_expected
    );
    stats(&out)
}

fn stats(dir: &Path) -> anyhow::Result<()> {
    let data = Dataset::open(dir).with_context(|| format!("reading dataset {}", dir.display()))?;
    print!("{}", data.stats(dir));
    Ok(())
}
