//! `record`: demonstrations without a human. Flies a scripted pilot over fresh training
//! layouts headless and writes the dataset format of DATASET.md; `--stats DIR` reports a
//! dataset's class balance.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{Context, bail};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use kestrel::components::camera::CameraConfig;
use kestrel::components::scene::Scene;
use kestrel::dataset::{Dataset, EpisodeSummary, Manifest, SessionWriter, command_name};
use kestrel::policy::Command;
use kestrel::policy::recorder::{Perturbations, Recorder, Tape};
use kestrel::render::RendererKind;
use kestrel::systems::policy::builtin_registry;
use kestrel::trials::{attach_pilot, run_episode, trial_app};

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
    /// Dataset folder; must not exist or be empty. Default: data/expert-<unix time>.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if let Some(dir) = &args.stats {
        return stats(dir);
    }
    let scene = Scene::load(&args.scene)?;
    let registry = builtin_registry();
    registry.create(&args.policy)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| kestrel::timestamped_dir("data", &args.policy.replace([':', '/'], "_")));
    let manifest = Manifest::new(RendererKind::Cpu, &args.scene, &scene.name, &args.policy);
    let mut session = SessionWriter::create(&out, manifest)?;
    let target_s = args.minutes * 60.0;
    let bar = ProgressBar::new(target_s.ceil() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} simulated s  {elapsed} {msg}")
            .expect("the template is valid"),
    );
    let perturbations = Perturbations {
        rate_hz: args.perturb_rate,
        ..Perturbations::default()
    };
    let (mut recorded_s, mut episodes) = (0.0, 0u64);
    while recorded_s < target_s {
        let seed = args.seed + episodes;
        let layout = scene.with_generator_seed(seed);
        let tape = Arc::new(Mutex::new(Tape {
            writer: Some(session.begin_episode()?),
            error: None,
        }));
        let pilot = registry.create(&args.policy)?;
        let recorder = Recorder::new(pilot, tape.clone(), perturbations, seed);
        let mut app = trial_app(&layout, seed, Some(CameraConfig::default()), &|_| {});
        attach_pilot(&mut app, Box::new(recorder));
        let episode = run_episode(&mut app);
        drop(app);
        let mut tape = tape.lock().expect("the episode is over");
        if let Some(e) = tape.error.take() {
            bail!("recording episode {episodes}: {e}");
        }
        let writer = tape
            .writer
            .take()
            .expect("the recorder hands the writer back");
        let summary = session.end_episode(writer, |frames, expected_frames| EpisodeSummary {
            outcome: episode.outcome,
            frames,
            expected_frames,
            seed,
            layout_seed: layout.generator.as_ref().map(|g| g.seed),
            time_s: episode.time_s,
        })?;
        recorded_s += summary.time_s;
        episodes += 1;
        bar.set_position(recorded_s.min(target_s) as u64);
        let outcome = summary.outcome.map_or("stopped", |o| o.as_str());
        bar.set_message(format!("{episodes} episodes, last {outcome}"));
    }
    bar.finish_and_clear();
    let m = session.manifest();
    println!(
        "{}: {episodes} episodes, {:.1} simulated minutes, {} frames written of {} captured",
        out.display(),
        recorded_s / 60.0,
        m.frames_written,
        m.frames_expected
    );
    stats(&out)
}

fn stats(dir: &Path) -> anyhow::Result<()> {
    let data = Dataset::open(dir).with_context(|| format!("reading dataset {}", dir.display()))?;
    let complete = data.episodes.iter().filter(|e| e.is_complete()).count();
    let frames: usize = data.episodes.iter().map(|e| e.labels.len()).sum();
    let m = &data.manifest;
    println!(
        "{}: scene {} ({}), pilot {}, renderer {}, {}×{} at {} fps",
        dir.display(),
        m.scene_name,
        m.scene_file.display(),
        m.pilot,
        m.renderer.as_str(),
        m.width,
        m.height,
        m.fps
    );
    println!(
        "episodes: {} readable ({complete} complete), {} unreadable; frames: {frames} ({:.1} min); dropped: {}",
        data.episodes.len(),
        data.problems.len(),
        frames as f64 / m.fps as f64 / 60.0,
        m.frames_expected.saturating_sub(m.frames_written)
    );
    let counts = data.class_counts();
    println!("class balance:");
    for (command, n) in Command::ALL.iter().zip(counts) {
        println!(
            "  {:<9} {n:>8}  {:>5.1}%",
            command_name(*command),
            100.0 * n as f64 / frames.max(1) as f64
        );
    }
    for problem in &data.problems {
        println!("unreadable: {problem}");
    }
    Ok(())
}
