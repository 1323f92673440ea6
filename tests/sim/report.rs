//! Learned policies in the trials report: a tiny trained model flies through the plugin, the
//! report folder holds every table and figure, `--resume` skips finished trials, and one
//! failing trial does not stop the others.

use std::process::Command as Process;
use std::sync::Arc;

use bevy::prelude::*;
use kestrel::components::policy::PolicyRegistry;
use kestrel::learn::ModelKind;
use kestrel::policy::{Observation, Policy};
use kestrel::trials::{self, TrialError, TrialOptions};
use kestrel::vocab::{Command, RendererKind};

use crate::common::{shipped, temp_dir};
use crate::learn::tiny_run;

fn trials() -> Process {
    let mut cmd = Process::new(env!("CARGO_BIN_EXE_trials"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

fn run(mut cmd: Process) -> (bool, String) {
    let out = cmd.output().expect("trials runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn a_trained_model_flies_and_the_report_has_every_table_and_figure() {
    let model = tiny_run("report-model", ModelKind::Cnn, RendererKind::Cpu);
    let out = temp_dir("report");
    let policy = format!("cnn:{}", model.display());
    let mut cmd = trials();
    cmd.args([
        "--headless",
        "--map",
        "scenes/test_1.ron",
        "scenes/test_2.ron",
    ])
    .args(["--trials", "2", "--policy", &policy, "--out"])
    .arg(&out);
    let (ok, text) = run(cmd);
    assert!(ok, "{text}");
    assert!(
        text.contains("Table 7") && text.contains("Table 8"),
        "{text}"
    );
    assert!(
        text.contains("| cnn |") && text.contains("| expert |"),
        "{text}"
    );
    assert!(
        text.contains("[") && text.contains("Wilson"),
        "confidence intervals: {text}"
    );
    for file in [
        "summary.md",
        "index.html",
        "trials.csv",
        "run.json",
        "figures/farthest.png",
        "figures/trajectories__cnn__test_1.png",
        "figures/trajectories__expert__test_2.png",
        "figures/density__cnn__test_2.png",
        "figures/density__expert__test_1.png",
        "trials/cnn_",
    ] {
        let found = if let Some(prefix) = file.strip_prefix("trials/") {
            std::fs::read_dir(out.join("trials"))
                .expect("trials folder")
                .any(|e| e.unwrap().file_name().to_string_lossy().starts_with(prefix))
        } else {
            out.join(file).is_file()
        };
        assert!(found, "report lacks {file}");
    }
    let html = std::fs::read_to_string(out.join("index.html")).expect("index.html");
    for figure in [
        "figures/farthest.png",
        "figures/trajectories__cnn__test_1.png",
    ] {
        assert!(html.contains(figure), "index.html does not show {figure}");
    }
    assert!(
        html.contains("<table>") && html.contains("Table 7"),
        "{html}"
    );
    let csv = std::fs::read_to_string(out.join("trials.csv")).expect("csv");
    assert_eq!(
        csv.lines().count(),
        1 + 2 * 2 * 2,
        "header + 2 policies × 2 maps × 2:\n{csv}"
    );
    let png = image::open(out.join("figures/trajectories__cnn__test_1.png")).expect("a PNG");
    assert!(png.width() >= 600, "a figure a person can read");

    // Resume: lose two results, then only those two are flown again.
    let lost = out.join("trials").join(format!(
        "{}__test_2__001.json",
        policy.replace(|c: char| !c.is_ascii_alphanumeric() && c != '-', "_")
    ));
    std::fs::remove_file(&lost).expect("a result to lose");
    std::fs::remove_file(out.join("trials/expert__test_1__000.json")).expect("another");
    let mut cmd = trials();
    cmd.args(["--resume", "--out"]).arg(&out);
    let (ok, text) = run(cmd);
    assert!(ok, "{text}");
    assert!(
        text.contains("resuming: 6 of 8 trials already finished"),
        "{text}"
    );
    assert!(lost.exists(), "the lost trial was flown again");
    let again = std::fs::read_to_string(out.join("trials.csv")).expect("csv");
    assert_eq!(again.lines().count(), csv.lines().count(), "{again}");
}

#[test]
fn a_model_trained_on_other_frames_is_refused_unless_allowed() {
    let model = tiny_run("report-gpu-model", ModelKind::Dnn, RendererKind::Gpu);
    let policy = format!("dnn:{}", model.display());
    let base = |out: &std::path::Path| {
        let mut cmd = trials();
        cmd.args(["--headless", "--map", "scenes/test_1.ron", "--trials", "1"])
            .args(["--policy", &policy, "--out"])
            .arg(out);
        cmd
    };
    let out = temp_dir("report-mismatch");
    let (ok, text) = run(base(&out));
    assert!(!ok, "{text}");
    assert!(
        text.contains("trained on gpu frames") && text.contains("--allow-camera-mismatch"),
        "{text}"
    );
    assert!(!out.join("trials").exists(), "nothing flown");
    let mut cmd = base(&temp_dir("report-mismatch-allowed"));
    cmd.arg("--allow-camera-mismatch");
    let (ok, text) = run(cmd);
    assert!(ok, "{text}");
    assert!(
        text.contains("warning:") && text.contains("trained on gpu frames"),
        "{text}"
    );
}

#[test]
fn a_learned_policy_names_its_missing_run() {
    let mut cmd = trials();
    cmd.args([
        "--headless",
        "--trials",
        "1",
        "--policy",
        "3dcnn:runs/does-not-exist",
    ])
    .arg("--out")
    .arg(temp_dir("report-missing"));
    let (ok, text) = run(cmd);
    assert!(!ok);
    assert!(
        text.contains("runs/does-not-exist") && text.contains("no such run"),
        "{text}"
    );
}

/// Panics on its first decision.
struct Faulty;

impl Policy for Faulty {
    fn decide(&mut self, _observation: &Observation) -> Command {
        panic!("faulty policy gave up")
    }
}

#[test]
fn a_panicking_policy_costs_only_its_own_trials() {
    let scene = Arc::new(shipped("test_1.ron"));
    let specs = trials::suite(&[scene], &["faulty".into(), "straight".into()], 2, 0);
    let extend = |app: &mut App| {
        app.world_mut()
            .resource_mut::<PolicyRegistry>()
            .register("faulty", "panics", |_| Ok(Box::new(Faulty)));
    };
    let results = trials::run_trials(&specs, 2, &TrialOptions::default(), &extend, |_, _| {});
    for (spec, result) in specs.iter().zip(&results) {
        match (spec.policy.as_str(), result) {
            ("faulty", Err(TrialError::Panicked(message))) => {
                assert!(message.contains("faulty policy gave up"), "{message}")
            }
            ("straight", Ok(_)) => {}
            (policy, other) => panic!("{policy}: {other:?}"),
        }
    }
}
