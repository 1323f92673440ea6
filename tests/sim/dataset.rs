//! Recorded demonstrations: the `record` binary writes the documented format, a killed
//! recording stays readable, and bad files get errors that name the file and record.

use std::path::Path;
use std::process::Command as Process;
use std::time::{Duration, Instant};

use kestrel::dataset::{Dataset, DatasetError, FRAME_BYTES};
use kestrel::vocab::{Command, RendererKind};

use crate::common::temp_dir;

fn record() -> Process {
    let mut cmd = Process::new(env!("CARGO_BIN_EXE_record"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

fn record_minutes(dir: &Path, minutes: &str, rate: &str) {
    record_pilot(dir, "expert", minutes, rate);
}

fn record_pilot(dir: &Path, pilot: &str, minutes: &str, rate: &str) {
    let out = record()
        .args([
            "--headless",
            "--policy",
            pilot,
            "--minutes",
            minutes,
            "--perturb-rate",
            rate,
            "--out",
        ])
        .arg(dir)
        .output()
        .expect("record runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn expert_recording_writes_complete_consistent_episodes() {
    let dir = temp_dir("data-clean");
    record_minutes(&dir, "0.6", "0.3");
    let data = Dataset::open(&dir).expect("readable");
    assert!(data.problems.is_empty(), "{:?}", data.problems);
    assert!(data.episodes.len() >= 2 && data.episodes.iter().all(|e| e.is_complete()));
    let m = &data.manifest;
    assert_eq!(
        (m.renderer, m.fps, m.width, m.height),
        (RendererKind::Cpu, 15, 160, 120)
    );
    assert_eq!(m.scene_file, Path::new("scenes/train.ron"));
    assert_eq!(m.frames_written, m.frames_expected, "no dropped frames");
    let mut frames = 0;
    for e in &data.episodes {
        let summary = e.summary.as_ref().expect("complete");
        assert_eq!(e.labels.len() as u64, summary.frames);
        let pixels = e.frames().expect("frames read");
        assert_eq!(pixels.len(), e.labels.len() * FRAME_BYTES);
        assert!(
            pixels.iter().any(|&p| p != pixels[0]),
            "frames hold an image"
        );
        for (k, label) in e.labels.iter().enumerate() {
            assert_eq!(
                label.t,
                (k + 1) as f64 / 15.0,
                "{}: frame {k} at 15 Hz",
                e.name
            );
        }
        assert!(
            e.labels.iter().all(|l| l.aim.is_none()),
            "the expert plans no aim to record"
        );
        frames += e.labels.len();
    }
    assert_eq!(frames as u64, m.frames_written);
    let layouts: Vec<_> = data
        .episodes
        .iter()
        .map(|e| e.summary.as_ref().and_then(|s| s.layout_seed))
        .collect();
    assert!(
        layouts.windows(2).all(|w| w[0] != w[1]),
        "fresh layout per episode: {layouts:?}"
    );
    let counts = data.class_counts();
    assert_eq!(counts.iter().sum::<usize>(), frames);
    assert!(
        counts.iter().all(|&n| n > 0),
        "all three commands occur: {counts:?}"
    );
    let recoveries = data
        .episodes
        .iter()
        .flat_map(|e| &e.labels)
        .filter(|l| l.label != l.executed)
        .count();
    assert!(recoveries > 0, "perturbations show in the data");
    let stats = record()
        .arg("--stats")
        .arg(&dir)
        .output()
        .expect("stats runs");
    let text = String::from_utf8_lossy(&stats.stdout);
    for word in ["class balance", "left", "straight", "right", "dropped: 0"] {
        assert!(text.contains(word), "--stats lacks {word}:\n{text}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn without_perturbations_every_frame_flies_its_label() {
    let dir = temp_dir("data-calm");
    record_minutes(&dir, "0.3", "0");
    let data = Dataset::open(&dir).expect("readable");
    assert!(
        data.episodes
            .iter()
            .flat_map(|e| &e.labels)
            .all(|l| l.label == l.executed)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_teacher_records_its_aim_which_leads_its_turns_and_older_sessions_read_without_one() {
    let dir = temp_dir("data-aim");
    record_pilot(&dir, "teacher", "0.5", "0");
    let data = Dataset::open(&dir).expect("readable");
    let labels: Vec<_> = data.episodes.iter().flat_map(|e| &e.labels).collect();
    let aims: Vec<f32> = labels
        .iter()
        .map(|l| l.aim.expect("an aim on every frame"))
        .collect();
    // The teacher steers within its camera's 90° field of view.
    assert!(aims.iter().all(|a| a.abs() <= 0.8), "{aims:?}");
    // A turn starts once the aim lies past the engage angle on its side (12°, less the
    // drone's own turn under way), so every turn starts towards where it aims.
    let starts: Vec<(Command, f32)> = data
        .episodes
        .iter()
        .flat_map(|e| e.labels.windows(2))
        .filter(|w| w[0].label == Command::Straight && w[1].label != Command::Straight)
        .map(|w| (w[1].label, w[1].aim.expect("aim")))
        .collect();
    assert!(starts.len() >= 3, "{} turns", starts.len());
    for (command, aim) in &starts {
        assert!(
            aim * command.yaw_sign() > 0.0,
            "{command:?} started with the aim at {aim}"
        );
    }
    // And the aim says where the teacher steers before its command does: straight frames
    // whose aim lies off the heading.
    assert!(
        labels
            .iter()
            .any(|l| l.label == Command::Straight && l.aim.is_some_and(|a| a.abs() > 0.1)),
        "the aim leads the turns"
    );
    // A version-2 session (no `aim` column) reads with no aim and everything else alike.
    let first = dir.join("episodes").join(&data.episodes[0].name);
    let csv = std::fs::read_to_string(first.join("labels.csv")).expect("labels");
    let v2: String = csv
        .lines()
        .map(|l| format!("{}\n", &l[..l.rfind(',').expect("a last column")]))
        .collect();
    std::fs::write(first.join("labels.csv"), &v2).expect("write");
    let old = Dataset::open(&dir).expect("readable");
    let (before, after) = (&data.episodes[0].labels, &old.episodes[0].labels);
    assert!(after.iter().all(|l| l.aim.is_none()));
    assert_eq!(
        before
            .iter()
            .map(|l| (l.index, l.label, l.executed, l.flown_by))
            .collect::<Vec<_>>(),
        after
            .iter()
            .map(|l| (l.index, l.label, l.executed, l.flown_by))
            .collect::<Vec<_>>()
    );
    // An aim that is not a number is named with its file and line.
    let bad = csv.replacen(&format!(",{}\n", aims[0]), ",north\n", 1);
    assert_ne!(bad, csv, "the first row's aim was replaced");
    std::fs::write(first.join("labels.csv"), bad).expect("write");
    let broken = Dataset::open(&dir).expect("the manifest is fine");
    let message = broken.problems[0].to_string();
    assert!(
        message.contains("labels.csv:2:") && message.contains("aim: `north`"),
        "{message}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_recording_leaves_a_readable_dataset() {
    let dir = temp_dir("data-killed");
    let mut child = record()
        .args(["--policy", "expert", "--minutes", "1000", "--out"])
        .arg(&dir)
        .spawn()
        .expect("record starts");
    let start = Instant::now();
    let episodes = dir.join("episodes");
    while std::fs::read_dir(&episodes).map_or(0, |d| d.count()) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "recording makes progress"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Aim the kill mid-episode, after a flush; it may still land between two episodes.
    let flushed = |name: &str| {
        let episode = episodes.join(name);
        !episode.join("episode.json").exists()
            && std::fs::read_to_string(episode.join("labels.csv"))
                .is_ok_and(|t| t.lines().count() > 1)
    };
    while !flushed(&format!(
        "{:06}",
        std::fs::read_dir(&episodes).unwrap().count() - 1
    )) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "an episode flushes"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let data = Dataset::open(&dir).expect("a killed recording is readable");
    assert!(data.problems.is_empty(), "{:?}", data.problems);
    let (complete, cut): (Vec<_>, Vec<_>) = data.episodes.iter().partition(|e| e.is_complete());
    assert!(complete.len() >= 2);
    assert!(cut.len() <= 1, "only the episode in flight is incomplete");
    let last = data.episodes.last().expect("episodes");
    assert!(
        cut.iter().all(|e| e.name == last.name),
        "and it is the last"
    );
    for e in &data.episodes {
        let pixels = e.frames().expect("frames read");
        assert_eq!(pixels.len(), e.labels.len() * FRAME_BYTES, "{}", e.name);
    }
    // The kill can also land while the episode in flight is being set up: before its files
    // exist, or with its header half written. It then reads as an empty, incomplete episode.
    let in_flight = episodes.join(&last.name);
    let header = std::fs::read_to_string(in_flight.join("labels.csv")).expect("labels");
    let header = header.lines().next().expect("a header").to_owned();
    let windows: [(&str, Option<&str>, bool); 3] = [
        ("no files yet", None, false),
        ("an empty labels.csv", Some(""), true),
        ("half a header", Some(&header[..header.len() / 2]), true),
    ];
    for (what, labels, frames) in windows {
        std::fs::remove_dir_all(&in_flight).expect("clear the episode");
        std::fs::create_dir(&in_flight).expect("recreate it");
        if let Some(text) = labels {
            std::fs::write(in_flight.join("labels.csv"), text).expect("write labels");
        }
        if frames {
            std::fs::write(in_flight.join("frames.u8"), []).expect("write frames");
        }
        let data = Dataset::open(&dir).expect("readable");
        assert!(data.problems.is_empty(), "{what}: {:?}", data.problems);
        let e = data.episodes.last().expect("the episode in flight");
        assert!(!e.is_complete() && e.labels.is_empty(), "{what}");
        assert!(e.frames().expect("no frames").is_empty(), "{what}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_files_are_named_and_the_rest_stays_readable() {
    let dir = temp_dir("data-bad");
    record_minutes(&dir, "0.6", "0.15");
    let first = dir.join("episodes/000000");
    let labels = first.join("labels.csv");
    let text = std::fs::read_to_string(&labels).expect("labels");
    let broken: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 4 {
                l.replacen("straight", "up", 1)
                    .replacen("left", "up", 1)
                    .replacen("right", "up", 1)
            } else {
                l.to_owned()
            }
        })
        .collect();
    std::fs::write(&labels, broken.join("\n") + "\n").expect("write");
    let second = dir.join("episodes/000001/frames.u8");
    let bytes = std::fs::read(&second).expect("frames");
    std::fs::write(&second, &bytes[..bytes.len() - 100]).expect("truncate");
    let data = Dataset::open(&dir).expect("the manifest is fine");
    assert_eq!(data.problems.len(), 2, "{:?}", data.problems);
    let messages: Vec<String> = data.problems.iter().map(|p| p.to_string()).collect();
    assert!(
        messages[0].contains("000000/labels.csv:5:") && messages[0].contains("`up`"),
        "{messages:?}"
    );
    assert!(
        messages[1].contains("000001/frames.u8") && messages[1].contains("extra bytes"),
        "{messages:?}"
    );
    assert_eq!(
        data.episodes.len(),
        data.manifest.episodes.len() - 2,
        "the other episodes read"
    );
    std::fs::remove_file(dir.join("manifest.json")).expect("remove");
    let err = Dataset::open(&dir).unwrap_err();
    assert!(
        matches!(err, DatasetError::Io { .. }) && err.to_string().contains("manifest.json"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn one_hot_follows_the_documented_class_order() {
    assert_eq!(kestrel::dataset::one_hot(Command::Left), [1.0, 0.0, 0.0]);
    assert_eq!(
        kestrel::dataset::one_hot(Command::Straight),
        [0.0, 1.0, 0.0]
    );
    assert_eq!(kestrel::dataset::one_hot(Command::Right), [0.0, 0.0, 1.0]);
}

#[test]
fn a_killed_recording_resumes_into_the_uninterrupted_session() {
    let root = temp_dir("data-resume");
    let (whole, cut) = (root.join("whole"), root.join("cut"));
    let flags = [
        "--policy",
        "expert",
        "--minutes",
        "1.2",
        "--perturb-rate",
        "0.3",
    ];
    let run = |dir: &Path, resume: bool| {
        let mut cmd = record();
        cmd.args(flags).arg("--out").arg(dir);
        if resume {
            cmd.arg("--resume");
        }
        let out = cmd.output().expect("record runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    run(&whole, false);
    let mut child = record()
        .args(flags)
        .arg("--out")
        .arg(&cut)
        .spawn()
        .expect("record starts");
    let start = Instant::now();
    while std::fs::read_dir(cut.join("episodes")).map_or(0, |d| d.count()) < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "recording makes progress"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("reaped");
    let before = Dataset::open(&cut).expect("a killed recording is readable");
    // Resuming with another pilot is refused, naming the manifest, and changes nothing.
    let out = record()
        .args([
            "--policy",
            "teacher",
            "--minutes",
            "1.2",
            "--resume",
            "--out",
        ])
        .arg(&cut)
        .output()
        .expect("record runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("manifest.json"),
        "{err}"
    );
    let after = Dataset::open(&cut).expect("still readable");
    assert_eq!(after.manifest, before.manifest);
    assert_eq!(after.episodes.len(), before.episodes.len());
    run(&cut, true);
    let (a, b) = (
        Dataset::open(&whole).expect("whole"),
        Dataset::open(&cut).expect("resumed"),
    );
    assert!(b.problems.is_empty() && b.episodes.iter().all(|e| e.is_complete()));
    assert_eq!(a.manifest.episodes, b.manifest.episodes);
    assert_eq!(a.manifest.frames_written, b.manifest.frames_written);
    for (x, y) in a.episodes.iter().zip(&b.episodes) {
        assert_eq!(x.summary, y.summary, "{}", x.name);
        assert_eq!(x.labels, y.labels, "{}", x.name);
        assert_eq!(
            x.frames().expect("frames"),
            y.frames().expect("frames"),
            "{}",
            x.name
        );
    }
    std::fs::remove_dir_all(&root).ok();
}
