//! `trials`: fly policies over test maps headless and report the thesis's Tables 7 and 8.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, bail};
use bevy::prelude::*;
use clap::{CommandFactory, FromArgMatches, Parser};
use indicatif::{ProgressBar, ProgressStyle};

use kestrel::components::scene::Scene;
use kestrel::render::RendererKind;
use kestrel::systems::policy::builtin_registry;
use kestrel::trials::{self, Summary, TrialOptions, TrialResult};

/// Fly policies over maps, headless, and report success rates and farthest points.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Run without a window. Trials always run headless (MinimalPlugins, simulated time);
    /// the flag is accepted so scripts can say so.
    #[arg(long)]
    headless: bool,
    /// Scene files to fly, one column each in the report.
    #[arg(long = "map", value_name = "SCENE.ron", num_args = 1.., default_values = [
        "scenes/test_1.ron", "scenes/test_2.ron", "scenes/test_3.ron", "scenes/test_4.ron",
    ])]
    maps: Vec<PathBuf>,
    /// Trials per policy and map; trial i starts with the jitter of seed SEED+i.
    #[arg(long, default_value_t = 10)]
    trials: u32,
    /// First seed of the start jitter.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Policy to fly, NAME or NAME:ARG; repeat for several. The expert always flies too,
    /// as the reference row.
    #[arg(long = "policy", value_name = "NAME[:ARG]", default_values = ["expert"])]
    policies: Vec<String>,
    /// Folder for results; must not exist or be empty. Default: results/run-<unix time>.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Trials run in parallel, one per thread; results do not depend on it.
    #[arg(long, default_value_t = default_jobs())]
    jobs: usize,
    /// Renderer of the drone camera: `cpu` (ray caster of the scene's primitives, the
    /// headless default), `gpu` (Bevy render-to-texture; needs a build with
    /// `--features render`) or `none` (no camera, for policies that do not look).
    #[arg(long, value_enum, default_value_t = RendererArg::Cpu)]
    renderer: RendererArg,
    /// Write every camera frame as PNG, plus a contact sheet per trial, under
    /// DIR/<policy>__<map>__<trial>/.
    #[arg(long, value_name = "DIR")]
    dump_frames: Option<PathBuf>,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum RendererArg {
    Cpu,
    Gpu,
    None,
}

fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn main() -> anyhow::Result<()> {
    let registry = builtin_registry();
    let mut listing = String::from("Policies:\n");
    for (name, description) in registry.entries() {
        listing.push_str(&format!("  {name:<10} {description}\n"));
    }
    listing.push_str("\nMaps: any scene file; the shipped ones are scenes/test_1.ron … test_4.ron (test maps)\nand scenes/train.ron (training layouts).");
    let matches = Args::command().after_help(listing).get_matches();
    let mut args = Args::from_arg_matches(&matches)?;

    let scenes = args
        .maps
        .iter()
        .map(|p| Scene::load(p).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
    if !args.policies.iter().any(|p| p == "expert") {
        args.policies.insert(0, "expert".to_owned());
    }
    for spec in &args.policies {
        registry.create(spec)?;
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| kestrel::timestamped_dir("results", "run"));
    if out.exists() && std::fs::read_dir(&out)?.next().is_some() {
        bail!(
            "{}: results folder is not empty; choose another --out",
            out.display()
        );
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;

    let renderer = match args.renderer {
        RendererArg::Cpu => Some(RendererKind::Cpu),
        RendererArg::None => None,
        #[cfg(feature = "render")]
        RendererArg::Gpu => {
            // Fail here, once and clearly, rather than in every trial.
            kestrel::render::gpu::GpuRenderer::new(&kestrel::render::RenderWorld::new(
                &scenes[0], 0,
            ))?;
            Some(RendererKind::Gpu)
        }
        #[cfg(not(feature = "render"))]
        RendererArg::Gpu => bail!(
            "--renderer gpu: this build has no GPU renderer; rebuild with `--features render` \
             or use --renderer cpu (the same shading model)"
        ),
    };
    if renderer.is_none() && args.dump_frames.is_some() {
        bail!("--dump-frames needs a camera: use --renderer cpu");
    }
    let options = TrialOptions {
        renderer,
        dump_frames: args.dump_frames.clone(),
    };
    let specs = trials::suite(&scenes, &args.policies, args.trials, args.seed);
    let bar = ProgressBar::new(specs.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials  {elapsed} {msg}")
            .expect("the template is valid"),
    );
    let mut write_error = None;
    let results = trials::run_trials(&specs, args.jobs, &options, &|_| {}, |spec, result| {
        bar.inc(1);
        match result {
            Ok(r) => {
                bar.set_message(format!(
                    "{} {} #{}: {}",
                    r.policy,
                    r.map,
                    r.trial,
                    r.outcome.as_str()
                ));
                if let Err(e) = trials::write_trial_json(&out, r) {
                    write_error.get_or_insert(e);
                }
            }
            Err(e) => bar.println(format!(
                "{} {} #{}: {e}",
                spec.policy, spec.scene.name, spec.trial
            )),
        }
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        bail!("writing trial results to {}: {e}", out.display());
    }
    let done: Vec<TrialResult> = results.into_iter().filter_map(Result::ok).collect();
    trials::write_trials_csv(&out, &done)?;
    let report = Summary::new(&done).to_markdown();
    std::fs::write(out.join("summary.md"), &report)?;
    println!("{report}");
    println!("Results: {}", out.display());
    if done.len() < specs.len() {
        bail!(
            "{} of {} trials failed to run",
            specs.len() - done.len(),
            specs.len()
        );
    }
    Ok(())
}
