//! Shared helpers: scenes from text and the headless app every test drives.

use std::path::Path;

use bevy::prelude::*;
use kestrel::components::episode::Episode;
use kestrel::policy::{Observation, Policy};
use kestrel::scene::Scene;
use kestrel::trials::{attach_pilot, run_episode, trial_app};
use kestrel::vocab::Command;

/// A scene from RON text, panicking with the parse error.
pub fn scene(text: &str) -> Scene {
    Scene::parse(text, Path::new("test.ron")).unwrap_or_else(|e| panic!("test scene: {e}"))
}

/// A shipped scene file.
pub fn shipped(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    Scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The headless trial app with `policy` flying the drone.
pub fn test_app(scene: &Scene, seed: u64, policy: Box<dyn Policy>) -> App {
    let mut app = trial_app(scene, seed, None, &|_| {});
    attach_pilot(&mut app, policy);
    app
}

/// Flies one whole episode.
pub fn fly(scene: &Scene, seed: u64, policy: Box<dyn Policy>) -> Episode {
    run_episode(&mut test_app(scene, seed, policy))
}

/// Holds one command for the whole episode.
pub struct Hold(pub Command);

impl Policy for Hold {
    fn decide(&mut self, _observation: &Observation) -> Command {
        self.0
    }
}

/// An empty corridor `width` metres wide with the start jitter off.
pub fn corridor(width: f32, extra: &str) -> Scene {
    scene(&format!(
        "(name: \"corridor\", width: {width}, start: (jitter_z: 0.0, jitter_yaw_deg: 0.0), {extra})"
    ))
}

/// A fresh, empty temporary folder path for one test (not created).
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("kestrel-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The output of a child process that must have succeeded; its stderr otherwise.
pub fn ok(out: std::process::Output) -> std::process::Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}
