//! `bench [sim|learn|policies]`: headless simulation speed, in simulated seconds per
//! wall-clock second on one core (one trial at a time, single-threaded schedule), with and
//! without the camera, and the CPU renderer's frame rate (`sim`); training samples per second
//! and single-clip inference latency of each network and preset (`learn`); trials per hour of
//! the bundled policies (`policies`). No argument runs `sim` and `learn`. Results go in
//! BENCHMARKS.md.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use bevy::math::Vec3;
use kestrel::components::scene::Scene;
use kestrel::render::cpu::CpuRenderer;
use kestrel::render::{CameraPose, HEIGHT, HISTORY_LEN, RenderWorld, RendererKind, WIDTH};
use kestrel::trials::{self, TrialOptions, TrialResult};

/// Runs `specs` one after another; returns (simulated s, wall s).
fn time_trials(specs: &[trials::TrialSpec], options: &TrialOptions) -> (f64, f64) {
    let start = Instant::now();
    let results: Vec<TrialResult> = trials::run_trials(specs, 1, options, &|_| {}, |_, _| {})
        .into_iter()
        .map(|r| r.expect("built-in policies build"))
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

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        None => {
            simulation()?;
            learning(burn::prelude::Device::default(), false, false);
        }
        Some("sim") => simulation()?,
        Some("policies") => policies()?,
        Some("learn") => {
            // `--cpu-only` skips the paper-size input (minutes a step on slow backends).
            let cpu_only = args.iter().any(|a| a == "--cpu-only");
            // `--inference-only` times single-clip inference alone.
            let inference_only = args.iter().any(|a| a == "--inference-only");
            let mut backends: Vec<&str> = args[1..]
                .iter()
                .map(String::as_str)
                .filter(|a| !a.starts_with("--"))
                .collect();
            if backends.is_empty() {
                backends.push("default");
            }
            for backend in backends {
                learning(device(backend)?, cpu_only, inference_only);
            }
        }
        Some(other) => {
            anyhow::bail!(
                "unknown section `{other}`: use `sim`, `learn [BACKEND…] [--cpu-only] [--inference-only]`, `policies` or nothing"
            )
        }
    }
    Ok(())
}

/// Trials per hour of each bundled policy and the expert, one trial at a time on one thread
/// (the learned policies' burn inference may use both cores), CPU camera, one trial per map.
fn policies() -> anyhow::Result<()> {
    let maps = (1..=4)
        .map(|i| Scene::load(format!("scenes/test_{i}.ron")).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
    let seeing = TrialOptions {
        renderer: Some(RendererKind::Cpu),
        dump_frames: None,
    };
    println!("policies on test_1..4, one trial each, CPU camera, one trial at a time");
    let mut specs: Vec<String> = kestrel::cli::BUNDLED_POLICIES.map(String::from).to_vec();
    specs.push("expert".into());
    for policy in specs {
        let suite = trials::suite(&maps, std::slice::from_ref(&policy), 1, 0);
        let (sim, wall) = time_trials(&suite, &seeing);
        println!(
            "{policy:<28} {sim:>7.1} sim s {wall:>7.2} wall s {:>7.1}× real time {:>8.0} trials/hour",
            sim / wall,
            suite.len() as f64 * 3600.0 / wall
        );
    }
    Ok(())
}

/// A burn device by backend name: `default`, `flex`, or `ndarray` (with `--features ndarray`).
fn device(name: &str) -> anyhow::Result<burn::prelude::Device> {
    use burn::prelude::Device;
    Ok(match name {
        "default" => Device::default(),
        "flex" => Device::flex(),
        #[cfg(feature = "ndarray")]
        "ndarray" => Device::ndarray(),
        other => anyhow::bail!(
            "backend `{other}`: this build has `default` and `flex` (and `ndarray` with \
             `--features ndarray`)"
        ),
    })
}

/// Training throughput and single-clip inference latency of each network and preset on
/// burn's default device (flex on this CPU), with random clips.
fn learning(device: burn::prelude::Device, cpu_only: bool, inference_only: bool) {
    use burn::data::dataloader::batcher::Batcher;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::prelude::*;
    use kestrel::learn::{Clip, ClipBatcher, ModelConfig, ModelKind, Preset};

    println!(
        "\nburn on {device:?}, {} rayon threads; batch 50, Adam; random 15-frame clips",
        rayon_threads()
    );
    let presets: &[Preset] = if cpu_only {
        &[Preset::Cpu]
    } else {
        &[Preset::Cpu, Preset::Paper]
    };
    for &preset in presets {
        for kind in ModelKind::ALL {
            let config = ModelConfig::new(kind, HISTORY_LEN, WIDTH, HEIGHT, RendererKind::Cpu)
                .with_downsample(preset.downsample());
            let batcher = ClipBatcher::new(&config);
            let clip = |i: usize| Clip {
                frames: (0..config.frames_used() * config.width() * config.height())
                    .map(|p| ((p * 31 + i * 17) % 251) as u8)
                    .collect(),
                label: i % 3,
                episode: 0,
                end: i,
            };
            let train = device.clone().autodiff();
            let mut model = config.init(&train);
            let mut optim = AdamConfig::new().init();
            let loss = burn::nn::loss::CrossEntropyLossConfig::new().init(&train);
            // The paper-size 3D-CNN takes tens of seconds a step here: time fewer.
            let steps = if inference_only {
                0
            } else if kind == ModelKind::Cnn3d && preset == Preset::Paper {
                2
            } else {
                6
            };
            let mut elapsed = 0.0;
            for step in (0..=steps).take_while(|_| !inference_only) {
                let batch = batcher.batch((0..50).map(|i| clip(i + step)).collect(), &train);
                let start = Instant::now();
                let l = loss.forward(model.forward(batch.frames), batch.targets);
                let grads = GradientsParams::from_grads(l.backward(), &model);
                model = optim.step(0.005, model, grads);
                // Step 0 warms up allocations and is not counted.
                if step > 0 {
                    elapsed += start.elapsed().as_secs_f64();
                }
            }
            let net = model.valid();
            let one = batcher.batch(vec![clip(0)], &device);
            let _ = net.forward(one.frames.clone()).into_data();
            let runs = 10;
            let start = Instant::now();
            for _ in 0..runs {
                let _ = net.forward(one.frames.clone()).into_data();
            }
            let latency_ms = 1e3 * start.elapsed().as_secs_f64() / runs as f64;
            let training = if inference_only {
                "         – samples/s training".to_owned()
            } else {
                format!("{:>9.1} samples/s training", (steps * 50) as f64 / elapsed)
            };
            println!(
                "{:<5} {:<5} {:>3}×{:<3} {training} {latency_ms:>9.2} ms/clip inference",
                kind.as_str(),
                format!("{preset:?}").to_lowercase(),
                config.width(),
                config.height(),
            );
        }
    }
}

fn rayon_threads() -> String {
    std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .to_string()
    })
}

/// Simulation speed with and without the camera, and the renderers' frame rates.
fn simulation() -> anyhow::Result<()> {
    println!("kestrel bench: one core, physics 60 Hz, decisions and frames 15 Hz");
    let blind = TrialOptions::default();
    let seeing = TrialOptions {
        renderer: Some(RendererKind::Cpu),
        dump_frames: None,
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

    let maps = (1..=4)
        .map(|i| Scene::load(format!("scenes/test_{i}.ron")).map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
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

    println!("\nCPU renderer, 160×120, one core, 97 poses along each map × 20 rounds");
    let mut renderer = CpuRenderer::default();
    let mut pixels = vec![0; WIDTH * HEIGHT];
    for scene in &maps {
        let world = RenderWorld::new(scene, 0);
        let poses: Vec<CameraPose> = (0..97)
            .map(|i| CameraPose {
                position: Vec3::new(i as f32 * 0.25, scene.altitude, 0.0),
                heading: (i as f32 * 0.7).sin() * 0.6,
            })
            .collect();
        let rounds = 20;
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
    Ok(())
}
