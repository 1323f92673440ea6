//! `bench`: headless simulation speed, in simulated seconds per wall-clock second on one
//! core (one trial at a time, single-threaded schedule). Results go in BENCHMARKS.md.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use kestrel::components::scene::Scene;
use kestrel::trials::{self, TrialResult};

/// Runs `specs` one after another; returns (simulated s, wall s).
fn time_trials(specs: &[trials::TrialSpec]) -> (f64, f64) {
    let start = Instant::now();
    let results: Vec<TrialResult> = trials::run_trials(specs, 1, &|_| {}, |_, _| {})
        .into_iter()
        .map(|r| r.expect("built-in policies build"))
        .collect();
    let wall = start.elapsed().as_secs_f64();
    (results.iter().map(|r| r.time_s).sum(), wall)
}

fn report(label: &str, (sim, wall): (f64, f64)) {
    println!(
        "{label:<44} {sim:>9.1} sim s {wall:>8.3} wall s {:>9.0}× real time",
        sim / wall
    );
}

fn main() -> anyhow::Result<()> {
    println!("kestrel bench: one core, no camera, physics 60 Hz, decisions 15 Hz");
    // The core loop alone: a 1 km empty corridor flown straight (≈ 667 s simulated).
    let corridor = Scene::parse(
        "(name: \"corridor\", length: 1000.0, timeout_s: 1000.0, start: (jitter_z: 0.0, jitter_yaw_deg: 0.0))",
        Path::new("bench:corridor"),
    )?;
    let straight = trials::suite(&[Arc::new(corridor)], &["straight".to_owned()], 3, 0);
    report(
        "straight, empty 1 km corridor, 3 trials",
        time_trials(&straight),
    );

    let mut all = (0.0, 0.0);
    for i in 1..=4 {
        let scene = Arc::new(Scene::load(format!("scenes/test_{i}.ron"))?);
        let specs = trials::suite(&[scene], &["expert".to_owned()], 10, 0);
        let t = time_trials(&specs);
        all = (all.0 + t.0, all.1 + t.1);
        report(&format!("expert, test_{i}, 10 trials"), t);
    }
    report("expert, all 4 test maps, 40 trials", all);
    Ok(())
}
