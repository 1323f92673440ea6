//! `bench [sim|learn|profile|policies]`: headless simulation speed, in simulated seconds per
//! wall-clock second on one core (one trial at a time, single-threaded schedule), with and
//! without the camera, and the CPU renderer's frame rate (`sim`); training samples per second
//! and decision latency of each network, preset and kernel (`learn`); where a 3D-CNN
//! training step goes (`profile`); trials per hour of the bundled policies (`policies`); the
//! Gymnasium-style step loop of `kestrel::env`, for the Python bindings to match (`env`). No
//! argument runs `sim` and `learn`. Results go in BENCHMARKS.md.

mod learn;

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use bevy::math::Vec3;
use clap::{Parser, Subcommand};
use kestrel::env::{Advance, Env};
use kestrel::render::CameraPose;
use kestrel::render::cpu::CpuRenderer;
use kestrel::scene::Scene;
use kestrel::scene::view::RenderWorld;
use kestrel::trials::{self, TrialOptions, TrialResult};
use kestrel::vocab::{Command, HEIGHT, RendererKind, WIDTH};

/// Runs `specs` one after another; returns (simulated s, wall s).
fn time_trials(specs: &[trials::TrialSpec], options: &TrialOptions) -> (f64, f64) {
    let start = Instant::now();
    let extend = kestrel::systems::learned::with_learned_policies;
    let results: Vec<TrialResult> = trials::run_trials(specs, 1, options, &extend, |_, _| {})
        .into_iter()
        .map(|r| r.expect("the bundled policies build"))
        .collect();
    let wall = start.elapsed().as_secs_f64();
    (results.iter().map(|r| r.time_s).sum(), wall)
}

fn report(label: &str, (sim, wall): (f64, f64)) {
    println!(
        "{label:<48} {sim:>8.1} sim s {wall:>7.3} wall s {:>7.0}× real time",
        sim / wall
    );
}

/// Speed of the simulator, the renderers, training and inference. Results go in
/// BENCHMARKS.md; compare rows of one run, on one machine.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// What to time; none runs `sim` and `learn`.
    #[command(subcommand)]
    section: Option<Section>,
}

#[derive(Subcommand, Debug)]
enum Section {
    /// Headless simulation speed with and without the camera, and the renderers' frame rates.
    Sim,
    /// The renderers' frame rates alone (the end of `sim`).
    Render,
    /// Training samples/s and decision latency of every network, preset, kernel and
    /// 3D-CNN form (clips, sequence windows, streaming).
    Learn {
        /// burn backends, as `train --backend` names them: `cpu` (or `flex`), `wgpu`, `cuda`
        /// (with their cargo features), and `ndarray` (with `--features ndarray`).
        #[arg(default_value = "cpu")]
        backends: Vec<String>,
        /// Only the `cpu` preset (40×30); the paper size takes minutes on slow kernels.
        #[arg(long)]
        cpu_only: bool,
        /// Time decisions only, no training.
        #[arg(long)]
        inference_only: bool,
        /// Only the rows of these kernels.
        #[arg(long, value_enum)]
        kernels: Option<kestrel::learn::kernels::Kernels>,
        /// The convolutional networks' rows once per channel count, comma-separated
        /// (`train --channels`; e.g. 8,16).
        #[arg(long, value_name = "N,...", value_delimiter = ',', default_value = "8")]
        channels: Vec<usize>,
    },
    /// Forward and backward time of each convolution of a causal 3D-CNN training step,
    /// burn's kernels beside kestrel's.
    Profile {
        /// Only the `cpu` preset (40×30).
        #[arg(long)]
        cpu_only: bool,
    },
    /// Trials per hour of the bundled policies and the expert.
    Policies,
    /// Steps per second of `kestrel::env` with the CPU camera on test_1, one environment and
    /// a batch of 2 stepped together: the loop `bench/python_env.py` runs from Python.
    Env {
        /// Steps per environment to time.
        #[arg(long, default_value_t = 3000)]
        steps: usize,
    },
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    kestrel::learn::keep_freed_memory();
    match args.section {
        None => {
            simulation()?;
            learn::learning(burn::prelude::Device::flex(), false, false, None, &[8]);
        }
        Some(Section::Sim) => simulation()?,
        Some(Section::Render) => renderer_rates(&test_maps()?)?,
        Some(Section::Policies) => policies()?,
        Some(Section::Env { steps }) => {
            for n in [1, 2] {
                env_steps(n, steps)?;
            }
        }
        Some(Section::Learn {
            backends,
            cpu_only,
            inference_only,
            kernels,
            channels,
        }) => {
            if let Some(c) = channels
                .iter()
                .find(|&&c| !(1..=kestrel::learn::MAX_CHANNELS).contains(&c))
            {
                anyhow::bail!("--channels: 1 to {}, not {c}", kestrel::learn::MAX_CHANNELS);
            }
            for backend in backends {
                let device = device(&backend)?;
                learn::learning(device, cpu_only, inference_only, kernels, &channels);
            }
        }
        Some(Section::Profile { cpu_only }) => {
            learn::profile(burn::prelude::Device::flex(), cpu_only)
        }
    }
    Ok(())
}

/// The four test maps (`cli::TEST_MAPS`).
fn test_maps() -> anyhow::Result<Vec<Arc<Scene>>> {
    let load = |file: &&str| Scene::load(file).map(Arc::new);
    Ok(kestrel::cli::TEST_MAPS
        .iter()
        .map(load)
        .collect::<Result<_, _>>()?)
}

/// The CPU renderer's frames/s on one core: 97 poses along each test map × 20 rounds, then
/// `train.ron`'s randomized looks with the sensor's gain and noise (a fresh look per round);
/// with `--features render`, the GPU renderer beside it.
fn renderer_rates(maps: &[Arc<Scene>]) -> anyhow::Result<()> {
    println!("\nCPU renderer, 160×120, one core, 97 poses along each map × 20 rounds");
    let mut renderer = CpuRenderer::default();
    let mut pixels = vec![0; WIDTH * HEIGHT];
    let poses = |scene: &Scene| -> Vec<CameraPose> {
        (0..97)
            .map(|i| CameraPose {
                position: Vec3::new(i as f32 * 0.25, scene.altitude, 0.0),
                heading: (i as f32 * 0.7).sin() * 0.6,
            })
            .collect()
    };
    let rounds = 20;
    for scene in maps {
        let world = RenderWorld::new(scene, 0);
        let poses = poses(scene);
        let start = Instant::now();
        for _ in 0..rounds {
            for pose in &poses {
                renderer.render(&world, *pose, &mut pixels);
            }
        }
        let fps = (rounds * poses.len()) as f64 / start.elapsed().as_secs_f64();
        println!("{:<48} {fps:>8.0} frames/s", scene.name);
        #[cfg(feature = "render")]
        {
            let mut gpu = kestrel::render::gpu::GpuRenderer::new(&world)?;
            gpu.render(poses[0], &mut pixels)?;
            let start = Instant::now();
            for pose in &poses {
                gpu.render(*pose, &mut pixels)?;
            }
            let fps = poses.len() as f64 / start.elapsed().as_secs_f64();
            println!(
                "{:<48} {fps:>8.1} frames/s",
                format!("{} (GPU renderer, synchronous)", scene.name)
            );
        }
    }
    let train = Scene::load("scenes/train.ron")?;
    let poses = poses(&train);
    let start = Instant::now();
    for round in 0..rounds {
        let world = RenderWorld::new(&train, round as u64);
        for (k, pose) in poses.iter().enumerate() {
            renderer.render(&world, *pose, &mut pixels);
            kestrel::render::sensor::apply_sensor(&world, round as u64, k as u64, &mut pixels);
        }
    }
    let fps = (rounds * poses.len()) as f64 / start.elapsed().as_secs_f64();
    println!(
        "{:<48} {fps:>8.0} frames/s",
        "train, randomized looks, gain and noise"
    );
    Ok(())
}

/// Trials per hour of each bundled policy and the expert, one trial at a time on one thread
/// (the learned policies' burn inference may use both cores), CPU camera, one trial per map.
fn policies() -> anyhow::Result<()> {
    let maps = test_maps()?;
    let seeing = TrialOptions {
        renderer: Some(RendererKind::Cpu),
        ..TrialOptions::default()
    };
    println!("policies on test_1..4, one trial each, CPU camera, one trial at a time");
    let explain =
        std::env::temp_dir().join(format!("kestrel-bench-explain-{}", std::process::id()));
    let explaining = TrialOptions {
        explain: Some(kestrel::trials::ExplainOptions {
            dir: explain.clone(),
            every: kestrel::policy::explained::EVERY,
        }),
        ..seeing.clone()
    };
    let bundled = kestrel::cli::BUNDLED_POLICIES.map(String::from);
    let runs = bundled
        .iter()
        .map(|p| (p.clone(), &seeing, ""))
        .chain(std::iter::once(("expert".to_owned(), &seeing, "")))
        .chain(
            bundled
                .iter()
                .map(|p| (p.clone(), &explaining, " --explain")),
        );
    for (policy, options, flag) in runs {
        let suite = trials::suite(&maps, std::slice::from_ref(&policy), 1, 0);
        let (sim, wall) = time_trials(&suite, options);
        println!(
            "{:<38} {sim:>7.1} sim s {wall:>7.2} wall s {:>7.1}× real time {:>8.0} trials/hour",
            format!("{policy}{flag}"),
            sim / wall,
            suite.len() as f64 * 3600.0 / wall
        );
    }
    std::fs::remove_dir_all(&explain).ok();
    Ok(())
}

/// The actions both step loops fly, by step within the episode: mostly straight, with turns.
const PATTERN: [Command; 12] = {
    use Command::{Left, Right, Straight};
    [
        Straight, Straight, Straight, Straight, Straight, Straight, Straight, Straight, Left, Left,
        Right, Right,
    ]
};

/// `n` environments on test_1 stepped together for `steps` steps each, seeds 0, 1, 2, … in
/// order of episodes begun. One environment is reset as soon as its episode ends (Gymnasium's
/// `Env` loop); in a batch, an ended environment is reset in place of its next step, while
/// the others fly it (`VectorEnv`'s next-step autoreset, as `DroneVectorEnv` does it).
fn env_steps(n: usize, steps: usize) -> anyhow::Result<()> {
    let scene = Scene::load("scenes/test_1.ron")?;
    let mut envs: Vec<Env> = (0..n)
        .map(|_| Env::new(scene.clone(), Some(RendererKind::Cpu)))
        .collect();
    let start = Instant::now();
    kestrel::env::reset_all(&mut envs, &(0..n as u64).collect::<Vec<_>>())
        .into_iter()
        .collect::<Result<Vec<()>, _>>()?;
    let mut next_seed = n as u64;
    let mut in_episode = vec![0; n];
    let mut ended = vec![false; n];
    for _ in 0..steps {
        let mut advances = Vec::with_capacity(n);
        for i in 0..n {
            if ended[i] {
                advances.push(Advance::Reset(next_seed));
                next_seed += 1;
                (ended[i], in_episode[i]) = (false, 0);
            } else {
                advances.push(Advance::Fly(PATTERN[in_episode[i] % PATTERN.len()]));
            }
        }
        for (i, step) in kestrel::env::advance_all(&mut envs, &advances)
            .into_iter()
            .enumerate()
        {
            let step = step.expect("every environment advances")?;
            if matches!(advances[i], Advance::Reset(_)) {
                continue;
            }
            in_episode[i] += 1;
            if step.terminated || step.truncated {
                if n == 1 {
                    envs[i].reset(next_seed)?;
                    next_seed += 1;
                    in_episode[i] = 0;
                } else {
                    ended[i] = true;
                }
            }
        }
    }
    let wall = start.elapsed().as_secs_f64();
    println!(
        "{:<48} {:>8.0} steps/s ({next_seed} episodes begun)",
        format!("kestrel::env, CPU camera, test_1, {n} env(s)"),
        (n * steps) as f64 / wall,
    );
    Ok(())
}

/// A burn device by backend name: `train --backend`'s names, or `ndarray` (with `--features
/// ndarray`).
fn device(name: &str) -> anyhow::Result<burn::prelude::Device> {
    #[cfg(feature = "ndarray")]
    if name == "ndarray" {
        return Ok(burn::prelude::Device::ndarray());
    }
    // `flex` is what BENCHMARKS.md's older commands call the CPU.
    let name = if name == "flex" { "cpu" } else { name };
    let backend = <kestrel::learn::Backend as clap::ValueEnum>::from_str(name, false)
        .map_err(|_| anyhow::anyhow!("backend `{name}`: one of cpu, wgpu, cuda (or ndarray)"))?;
    Ok(backend.device()?)
}

/// Simulation speed with and without the camera, and the renderers' frame rates.
// Long by design: a benchmark reads best as the one sequence of set-ups and timings it
// prints, row by row.
fn simulation() -> anyhow::Result<()> {
    println!("kestrel bench: one core, physics 60 Hz, decisions and frames 15 Hz");
    let blind = TrialOptions::default();
    let seeing = TrialOptions {
        renderer: Some(RendererKind::Cpu),
        ..TrialOptions::default()
    };
    // The core loop alone: a 1 km empty corridor flown straight (≈ 667 s simulated).
    let corridor = Arc::new(Scene::parse(
        "(name: \"corridor\", length: 1000.0, timeout_s: 1000.0, \
         start: (jitter_z: 0.0, jitter_yaw_deg: 0.0))",
        Path::new("bench:corridor"),
    )?);
    let straight = trials::suite(&[corridor], &["straight".to_owned()], 3, 0);
    report(
        "straight, no camera, 1 km corridor, 3 trials",
        time_trials(&straight, &blind),
    );
    report(
        "straight, CPU camera, 1 km corridor, 3 trials",
        time_trials(&straight, &seeing),
    );

    let maps = test_maps()?;
    for (label, options) in [("no camera", &blind), ("CPU camera", &seeing)] {
        let mut all = (0.0, 0.0);
        for scene in &maps {
            let specs = trials::suite(std::slice::from_ref(scene), &["expert".to_owned()], 10, 0);
            let t = time_trials(&specs, options);
            all = (all.0 + t.0, all.1 + t.1);
            report(&format!("expert, {label}, {}, 10 trials", scene.name), t);
        }
        report(&format!("expert, {label}, all 4 maps, 40 trials"), all);
    }
    // The teacher plans over what it has seen at every decision; the expert plans once.
    for pilot in ["teacher", "teacher:plan=0,range=3,memory=1"] {
        let specs = trials::suite(&maps, &[pilot.to_owned()], 10, 0);
        report(
            &format!("{pilot}, no camera, all 4 maps, 40 trials"),
            time_trials(&specs, &blind),
        );
    }

    renderer_rates(&maps)?;
    Ok(())
}
