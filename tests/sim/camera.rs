//! The drone camera: exact 15 Hz capture paired with the state it shows, projection of known
//! obstacles to the expected columns, determinism, randomization and frame dumps.

use std::sync::{Arc, Mutex};

use bevy::math::Vec3;
use kestrel::components::camera::CameraConfig;
use kestrel::policy::{Observation, Policy};
use kestrel::render::CameraPose;
use kestrel::render::cpu::{CpuRenderer, focal_px};
use kestrel::scene::view::RenderWorld;
use kestrel::trials::{attach_pilot, run_episode, trial_app};
use kestrel::vocab::{
    Command, FRAMES_KEPT, Frame, FrameHistory, HEIGHT, Outcome, RendererKind, WIDTH,
};

use crate::common::{corridor, scene, shipped};

/// What a policy saw at each decision: (its time, newest frame's index, time, renderer,
/// frames held, a checksum of the newest frame).
type Seen = Vec<(f64, u64, f64, RendererKind, usize, u64)>;

struct Watcher(Arc<Mutex<Seen>>);

impl Policy for Watcher {
    fn decide(&mut self, obs: &Observation) -> Command {
        let frame = obs
            .frames
            .latest()
            .expect("a frame precedes every decision");
        let sum = frame
            .pixels
            .iter()
            .enumerate()
            .map(|(i, &p)| (i as u64 + 1) * p as u64)
            .sum();
        let entry = (
            obs.time_s,
            frame.index,
            frame.time_s,
            frame.renderer,
            obs.frames.len(),
            sum,
        );
        self.0.lock().expect("test log").push(entry);
        Command::Left
    }
}

fn watch(scene: &kestrel::scene::Scene, seed: u64) -> Seen {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let mut app = trial_app(scene, seed, Some(CameraConfig::default()), &|_| {});
    attach_pilot(&mut app, Box::new(Watcher(seen.clone())));
    run_episode(&mut app);
    seen.lock().expect("test log").clone()
}

#[test]
fn frames_come_at_exactly_15_hz_each_paired_with_its_tick() {
    // Circling in a hall for 40 s: 599 decisions, each with a fresh frame.
    let seen = watch(&corridor(20.0, "timeout_s: 40.0"), 0);
    assert_eq!(seen.len(), 40 * 15 - 1);
    for (k, &(t, index, frame_t, renderer, held, _)) in seen.iter().enumerate() {
        assert_eq!(index, k as u64, "no frame skipped or doubled");
        assert_eq!(
            frame_t,
            (k + 1) as f64 / 15.0,
            "stamped with its simulated time"
        );
        assert_eq!(
            frame_t, t,
            "the frame shows the state the policy decides on"
        );
        assert_eq!(renderer, RendererKind::Cpu);
        assert_eq!(
            held,
            (k + 1).min(FRAMES_KEPT),
            "the history keeps the last {FRAMES_KEPT} frames"
        );
    }
}

#[test]
fn the_same_episode_gives_the_same_frames() {
    let scene = shipped("test_2.ron");
    let a = watch(&scene, 3);
    assert_eq!(a, watch(&scene, 3));
    assert_ne!(a, watch(&scene, 4), "another start, other frames");
}

/// A flat-shaded world: black obstacles, white sky, mid-gray floor and walls.
fn flat(obstacles: &str) -> kestrel::scene::Scene {
    scene(&format!(
        "(name: \"flat\", width: 40.0, start: (jitter_z: 0.0, jitter_yaw_deg: 0.0),
          lighting: (sun_intensity: 0.0, ambient: 1.0),
          surfaces: (floor: (shade: 0.5), walls: (shade: 0.5), obstacles: Flat, sky: 1.0),
          obstacles: [{obstacles}])"
    ))
}

/// Columns of the middle image row that show a black obstacle.
fn dark_columns(scene: &kestrel::scene::Scene, pose: CameraPose) -> Vec<usize> {
    let mut pixels = vec![0; WIDTH * HEIGHT];
    CpuRenderer::default().render(&RenderWorld::new(scene, 0), pose, &mut pixels);
    let row = HEIGHT / 2;
    (0..WIDTH)
        .filter(|&c| pixels[row * WIDTH + c] < 10)
        .collect()
}

/// Columns whose centre ray passes through a circle of `radius` whose centre is `ahead`
/// metres in front and `right` metres to the right of the camera.
fn expected_columns(ahead: f32, right: f32, radius: f32, hfov_deg: f32) -> Vec<usize> {
    let f = focal_px(hfov_deg.to_radians());
    (0..WIDTH)
        .filter(|&c| {
            let a = (c as f32 + 0.5 - WIDTH as f32 / 2.0) / f;
            // Distance from the circle's centre to the ray through (1, a).
            (right - a * ahead).abs() / (1.0 + a * a).sqrt() < radius
        })
        .collect()
}

#[test]
fn a_known_pole_lands_on_the_projected_columns() {
    let scene = flat("Cylinder(x: 6.0, z: 1.0, radius: 0.5, shade: 0.0)");
    let pose = CameraPose {
        position: Vec3::new(0.0, 1.0, 0.0),
        heading: 0.0,
    };
    let got = dark_columns(&scene, pose);
    let want = expected_columns(6.0, 1.0, 0.5, 90.0);
    assert!(want.len() > 8, "the pole spans several columns: {want:?}");
    assert_eq!(got, want);
    // Turned 20° left, the pole moves right in the image by the same geometry.
    let turned = CameraPose {
        heading: 20f32.to_radians(),
        ..pose
    };
    let (s, c) = 20f32.to_radians().sin_cos();
    let got = dark_columns(&scene, turned);
    assert_eq!(
        got,
        expected_columns(6.0 * c - 1.0 * s, 6.0 * s + 1.0 * c, 0.5, 90.0)
    );
    assert!(got[0] > want[0]);
}

#[test]
fn the_horizon_is_the_middle_row_and_the_same_pose_gives_the_same_bytes() {
    let scene = flat("");
    let pose = CameraPose {
        position: Vec3::new(0.0, 1.0, 0.0),
        heading: 0.0,
    };
    let mut a = vec![0; WIDTH * HEIGHT];
    let mut b = vec![1; WIDTH * HEIGHT];
    let world = RenderWorld::new(&scene, 0);
    CpuRenderer::default().render(&world, pose, &mut a);
    CpuRenderer::default().render(&world, pose, &mut b);
    assert_eq!(a, b);
    let centre = WIDTH / 2;
    assert_eq!(
        a[(HEIGHT / 2 - 1) * WIDTH + centre],
        255,
        "sky above the horizon"
    );
    assert_eq!(a[(HEIGHT / 2) * WIDTH + centre], 128, "floor below it");
}

#[test]
fn randomization_is_off_by_default_and_seeded_when_on() {
    let render = |scene: &kestrel::scene::Scene, seed| {
        let mut pixels = vec![0; WIDTH * HEIGHT];
        let pose = CameraPose {
            position: Vec3::new(2.0, 1.0, 0.0),
            heading: 0.1,
        };
        CpuRenderer::default().render(&RenderWorld::new(scene, seed), pose, &mut pixels);
        kestrel::render::sensor::apply_sensor(&RenderWorld::new(scene, seed), seed, 0, &mut pixels);
        pixels
    };
    let plain = shipped("test_1.ron");
    assert_eq!(
        render(&plain, 1),
        render(&plain, 2),
        "shipped test maps are not randomized"
    );
    let mut wild = plain.clone();
    wild.randomization = kestrel::scene::Randomization {
        sun_azimuth_deg: 90.0,
        sun_intensity: 0.3,
        shade: 0.2,
        texture: 0.3,
        brightness: 0.1,
        noise: 3.0,
        ..Default::default()
    };
    assert_eq!(render(&wild, 1), render(&wild, 1), "one seed, one image");
    assert_ne!(render(&wild, 1), render(&wild, 2));
    let mean = |p: &[u8]| p.iter().map(|&v| v as f64).sum::<f64>() / p.len() as f64;
    let diff = (mean(&render(&wild, 1)) - mean(&render(&wild, 2))).abs();
    assert!(
        diff > 0.5,
        "lighting and shades change the image: mean differs by {diff}"
    );
}

#[test]
fn a_camera_does_not_change_how_the_drone_flies() {
    let scene = shipped("test_3.ron");
    let blind = crate::common::fly(
        &scene,
        5,
        Box::new(kestrel::policy::expert::Expert::default()),
    );
    let mut app = trial_app(&scene, 5, Some(CameraConfig::default()), &|_| {});
    attach_pilot(
        &mut app,
        Box::new(kestrel::policy::expert::Expert::default()),
    );
    let seeing = run_episode(&mut app);
    assert_eq!(seeing.outcome, Some(Outcome::Success));
    assert_eq!(blind, seeing);
}

#[test]
fn a_viewer_behind_the_camera_shows_every_frame_in_order() {
    let frame = |index: u64| Frame {
        index,
        time_s: index as f64 / 15.0,
        pixels: Vec::new(),
        renderer: RendererKind::Cpu,
    };
    let next = |history: &FrameHistory, shown| {
        history
            .next_to_show(shown)
            .map(|(frame, skipped)| (frame.index, skipped))
    };
    let mut history = FrameHistory::new();
    assert_eq!(next(&history, None), None, "nothing captured");
    // A viewer drawing once per frame, then stalling for 5 frames, then drawing four times
    // a frame (60 Hz against 15 Hz): it shows every frame, in order, and catches up.
    let mut shown = None;
    let mut seen = Vec::new();
    for index in 0..40 {
        history.push(frame(index));
        let draws = match index {
            10..15 => 0,
            _ => 4,
        };
        for _ in 0..draws {
            if let Some((index, skipped)) = next(&history, shown) {
                assert_eq!(skipped, 0);
                seen.push(index);
                shown = Some(index);
            }
        }
    }
    assert_eq!(seen, (0..40).collect::<Vec<_>>());
    assert_eq!(next(&history, Some(39)), None, "the newest is shown");
    // Fallen further behind than the camera holds: the oldest held, the rest counted.
    assert_eq!(next(&history, Some(20)), Some((25, 4)));
    assert_eq!(next(&history, Some(30)), Some((31, 0)));
    // A new episode restarts the indices: its first frame comes next.
    history.push(frame(0));
    assert_eq!(next(&history, Some(39)), Some((0, 0)));
    history.push(frame(1));
    assert_eq!(next(&history, Some(39)), Some((0, 0)));
    assert_eq!(next(&history, Some(0)), Some((1, 0)));
    assert_eq!(next(&history, None), Some((0, 0)));
}
