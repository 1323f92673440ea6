//! Fault injection: `train` and `trials` killed with SIGKILL at a random point resume to the
//! uninterrupted run's results; a full disk (a file-size limit on the child) gives a clear
//! error naming the file and leaves what was written readable. (`record` is killed and
//! resumed in `dataset.rs`.)

use std::path::Path;
use std::process::Command as Process;
use std::time::{Duration, Instant, SystemTime};

use kestrel::dataset::Dataset;
use kestrel::vocab::RendererKind;

use crate::common::{ok, temp_dir};
use crate::learn::synthetic_session;

fn binary(path: &str) -> Process {
    let mut cmd = Process::new(path);
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

/// A delay in `0..limit`, different in every run (the property must hold at any point); it
/// is printed so that a failure can be replayed.
fn random_delay(limit: Duration) -> Duration {
    let nanos = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos() as u64);
    let delay = limit.mul_f64((nanos % 1000) as f64 / 1000.0);
    eprintln!("killing after {delay:?}");
    delay
}

/// Runs `cmd` and sends it SIGKILL after `delay`; true when it was still running then.
fn kill_after(mut cmd: Process, delay: Duration) -> bool {
    let mut child = cmd.spawn().expect("the binary starts");
    let start = Instant::now();
    while start.elapsed() < delay {
        if child.try_wait().expect("waitable").is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    true
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_killed_training_resumes_to_the_uninterrupted_loss_column() {
    let root = temp_dir("fault-train");
    let data = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    let train = |out: &Path| {
        let mut cmd = binary(env!("CARGO_BIN_EXE_train"));
        cmd.args(["--model", "dnn", "--downsample", "1", "--iterations", "400"])
            .args(["--eval-clips", "100", "--data"])
            .arg(&data)
            .arg("--out")
            .arg(out);
        cmd
    };
    let whole = root.join("whole");
    let start = Instant::now();
    ok(train(&whole).output().expect("train runs"));
    let took = start.elapsed();
    let cut = root.join("cut");
    // Killed anywhere from the start to the end (before the first checkpoint too), resumed
    // until it finishes.
    let killed = kill_after(train(&cut), random_delay(took));
    let resumed = if cut.join("train.json").exists() {
        binary(env!("CARGO_BIN_EXE_train"))
            .args(["--resume", "--out"])
            .arg(&cut)
            .output()
            .expect("train runs")
    } else {
        train(&cut).output().expect("train runs")
    };
    ok(resumed);
    let losses = |dir: &Path| -> Vec<String> {
        read(&dir.join("loss.csv"))
            .lines()
            .map(|l| l.split(',').take(2).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(losses(&whole).len(), 401, "a header and 400 iterations");
    assert_eq!(losses(&cut), losses(&whole), "killed: {killed}");
    assert_eq!(
        read(&cut.join("validation.csv")),
        read(&whole.join("validation.csv"))
    );
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn killed_trials_resume_to_the_uninterrupted_report() {
    let root = temp_dir("fault-trials");
    let maps = [
        "scenes/test_1.ron",
        "scenes/test_2.ron",
        "scenes/test_3.ron",
    ];
    let trials = |out: &Path| {
        let mut cmd = binary(env!("CARGO_BIN_EXE_trials"));
        cmd.args(["--policy", "straight", "--trials", "5", "--jobs", "1"])
            .arg("--map")
            .args(maps)
            .arg("--out")
            .arg(out);
        cmd
    };
    let whole = root.join("whole");
    let start = Instant::now();
    ok(trials(&whole).output().expect("trials runs"));
    let took = start.elapsed();
    let cut = root.join("cut");
    let killed = kill_after(trials(&cut), random_delay(took));
    let mut resume = binary(env!("CARGO_BIN_EXE_trials"));
    resume.args(["--resume", "--out"]).arg(&cut);
    if !cut.join("run.json").exists() {
        // Killed before it wrote anything: start again.
        resume = trials(&cut);
    }
    ok(resume.output().expect("trials runs"));
    for file in ["summary.md", "trials.csv"] {
        assert_eq!(
            read(&cut.join(file)),
            read(&whole.join(file)),
            "{file} (killed: {killed})"
        );
    }
    std::fs::remove_dir_all(&root).ok();
}

/// `cmd` under a file-size limit of `kib` KiB, as on a disk that fills up: writes past it
/// fail (SIGXFSZ is ignored, so the write returns an error instead).
fn with_full_disk(cmd: &Process, kib: u32) -> Process {
    let mut full = Process::new("sh");
    full.current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("-c")
        .arg(format!("trap '' XFSZ; ulimit -f {kib}; exec \"$0\" \"$@\""))
        .arg(cmd.get_program())
        .args(cmd.get_args());
    full
}

#[test]
fn a_full_disk_is_a_clear_error_and_what_was_written_stays_readable() {
    let root = temp_dir("fault-disk");
    // Recording: each episode's frames file outgrows the limit.
    let data = root.join("data");
    let mut record = binary(env!("CARGO_BIN_EXE_record"));
    record
        .args(["--policy", "expert", "--minutes", "2", "--out"])
        .arg(&data);
    let out = with_full_disk(&record, 512).output().expect("record runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a full disk is an error");
    assert!(
        err.contains(&data.display().to_string()),
        "names the file: {err}"
    );
    let dataset = Dataset::open(&data).expect("what was written stays readable");
    assert!(!dataset.episodes.is_empty(), "{:?}", dataset.problems);
    for e in &dataset.episodes {
        e.frames().expect("frames read");
    }
    // Trials: the per-trial files fit, the report's figures do not.
    let report = root.join("report");
    let mut trials = binary(env!("CARGO_BIN_EXE_trials"));
    trials
        .args([
            "--policy",
            "expert",
            "--trials",
            "2",
            "--map",
            "scenes/test_1.ron",
        ])
        .arg("--out")
        .arg(&report);
    let out = with_full_disk(&trials, 64).output().expect("trials runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a full disk is an error");
    assert!(
        err.contains(&report.display().to_string()),
        "names the file: {err}"
    );
    let results = kestrel::trials::read_results(&report).expect("the trials stay readable");
    assert_eq!(results.len(), 2);
    std::fs::remove_dir_all(&root).ok();
}
