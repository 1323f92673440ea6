//! CPU ↔ GPU parity (feature `render`, on Mesa lavapipe where there is no GPU): the two
//! renderers agree on every shipped scene, and GPU frames in the loop show their own tick.
//!
//! Run alone: `cargo test --features render parity`.

use std::sync::{Arc, Mutex};

use bevy::math::Vec3;
use kestrel::components::camera::CameraConfig;
use kestrel::policy::expert::Expert;
use kestrel::policy::{Observation, Policy};
use kestrel::render::CameraPose;
use kestrel::render::cpu::CpuRenderer;
use kestrel::render::parity::{compare, mean_abs_diff};
use kestrel::scene::view::RenderWorld;
use kestrel::trials::{attach_pilot, run_episode, trial_app};
use kestrel::vocab::{Command, HEIGHT, RendererKind, WIDTH};

use crate::common::{fly, shipped};

/// Camera poses along an expert flight: one per simulated second.
fn poses_along(scene: &kestrel::scene::Scene) -> Vec<CameraPose> {
    let episode = fly(scene, 0, Box::new(Expert::default()));
    episode
        .trajectory
        .iter()
        .step_by(15)
        .map(|p| {
            let f = kestrel::vocab::forward(p.heading);
            CameraPose {
                position: Vec3::new(p.x + 0.2 * f[0], scene.altitude, p.z + 0.2 * f[1]),
                heading: p.heading,
            }
        })
        .collect()
}

#[test]
fn parity_cpu_and_gpu_agree_on_every_shipped_scene() {
    for name in [
        "train.ron",
        "test_1.ron",
        "test_2.ron",
        "test_3.ron",
        "test_4.ron",
    ] {
        let scene = shipped(name);
        let poses = poses_along(&scene);
        let parity = compare(&RenderWorld::new(&scene, 0), &poses).expect("GPU renderer starts");
        println!("{name}: {parity:?}");
        assert!(parity.poses >= 10);
        // The goal is ≤ 6 gray levels; lavapipe measures ≈ 0.02, so hold a tighter line.
        assert!(parity.mean_abs_diff <= 2.0, "{name}: {parity:?}");
        assert!(parity.worst_pose_diff <= 6.0, "{name}: {parity:?}");
        assert!(parity.silhouette_mismatch <= 0.005, "{name}: {parity:?}");
    }
}

/// Keeps each decision's pose and newest frame.
struct Keeper(Arc<Mutex<Vec<(CameraPose, Vec<u8>, RendererKind)>>>);

impl Policy for Keeper {
    fn decide(&mut self, obs: &Observation) -> Command {
        let frame = obs
            .frames
            .latest()
            .expect("a frame precedes every decision");
        let f = kestrel::vocab::forward(obs.pose.heading);
        let pose = CameraPose {
            position: Vec3::new(
                obs.pose.x + obs.radius * f[0],
                1.0,
                obs.pose.z + obs.radius * f[1],
            ),
            heading: obs.pose.heading,
        };
        self.0
            .lock()
            .expect("log")
            .push((pose, frame.pixels.clone(), frame.renderer));
        // Weave, so that consecutive frames differ.
        if (obs.time_s * 2.0) as i64 % 2 == 0 {
            Command::Left
        } else {
            Command::Right
        }
    }
}

#[test]
fn parity_gpu_frames_in_the_loop_show_their_own_tick() {
    let scene = shipped("test_1.ron");
    let mut short = scene.clone();
    short.timeout_s = 3.0;
    let kept = Arc::new(Mutex::new(Vec::new()));
    let config = CameraConfig {
        renderer: RendererKind::Gpu,
        dump_dir: None,
    };
    let mut app = trial_app(&short, 0, Some(config), &|_| {});
    attach_pilot(&mut app, Box::new(Keeper(kept.clone())));
    run_episode(&mut app);
    let kept = kept.lock().expect("log");
    assert!(kept.len() >= 40);
    let world = RenderWorld::new(&short, 0);
    let mut cpu = CpuRenderer::default();
    let mut pixels = vec![0; WIDTH * HEIGHT];
    let (mut own, mut shifted) = (0.0, 0.0);
    for (i, (pose, gpu, renderer)) in kept.iter().enumerate() {
        assert_eq!(*renderer, RendererKind::Gpu);
        cpu.render(&world, *pose, &mut pixels);
        let same_tick = mean_abs_diff(&pixels, gpu);
        assert!(
            same_tick <= 6.0,
            "frame {i}: {same_tick} gray levels from its own pose"
        );
        if i > 0 {
            own += same_tick;
            shifted += mean_abs_diff(&pixels, &kept[i - 1].1);
        }
    }
    assert!(
        own < 0.5 * shifted,
        "frames match their own tick ({own}) far better than the previous one ({shifted})"
    );
}
