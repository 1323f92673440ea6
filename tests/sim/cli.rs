//! The `trials` binary as a user runs it: help, results folder, tables, and clean errors.

use std::process::Command;

use crate::common::temp_dir;

fn trials() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_trials"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

#[test]
fn help_lists_maps_trials_seed_policy_and_output() {
    let out = trials().arg("--help").output().expect("trials runs");
    let help = String::from_utf8_lossy(&out.stdout);
    for word in [
        "--map",
        "--trials",
        "--seed",
        "--policy",
        "--out",
        "--jobs",
        "--headless",
        "expert",
        "straight",
        "test_1.ron",
    ] {
        assert!(help.contains(word), "--help lacks {word}:\n{help}");
    }
}

#[test]
fn a_run_prints_both_tables_and_writes_per_trial_results() {
    let dir = temp_dir("run");
    let out = trials()
        .args([
            "--headless",
            "--map",
            "scenes/test_1.ron",
            "--trials",
            "2",
            "--policy",
            "straight",
            "--policy",
            "teacher:plan=0,range=3",
            "--out",
        ])
        .arg(&dir)
        .output()
        .expect("trials runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("Table 7") && stdout.contains("Table 8"),
        "{stdout}"
    );
    assert!(
        stdout.contains("| expert | 100% (2/2) ["),
        "expert row beside the others: {stdout}"
    );
    assert!(stdout.contains("| straight | 0% (0/2) ["), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("trials.csv")).expect("trials.csv");
    assert_eq!(
        csv.lines().count(),
        1 + 6,
        "header + 3 policies × 2 trials:\n{csv}"
    );
    // A spec with a comma is one quoted field: every row has the header's nine.
    assert!(
        csv.lines()
            .any(|l| l.starts_with("\"teacher:plan=0,range=3\",test_1,0,")),
        "{csv}"
    );
    let json =
        std::fs::read_to_string(dir.join("trials/straight__test_1__001.json")).expect("json");
    for key in [
        "\"map\"",
        "\"seed\"",
        "\"policy\"",
        "\"outcome\"",
        "\"farthest_x\"",
        "\"time_s\"",
        "\"min_clearance\"",
        "\"trajectory\"",
    ] {
        assert!(json.contains(key), "{key} missing");
    }
    // The folder now holds results: a second run must not overwrite them.
    let again = trials()
        .args(["--map", "scenes/test_1.ron", "--trials", "1", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("not empty"));
    assert_eq!(
        std::fs::read_to_string(dir.join("trials.csv")).expect("kept"),
        csv
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_malformed_scene_is_one_clear_error() {
    let dir = temp_dir("bad");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.ron");
    std::fs::write(
        &bad,
        "(\n  name: \"bad\",\n  obstacles: [Cylinder(x: 1.0 z: 2.0, radius: 0.3)],\n)",
    )
    .expect("write");
    let out = trials()
        .arg("--map")
        .arg(&bad)
        .args(["--out"])
        .arg(dir.join("out"))
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(&format!("{}:3:", bad.display())),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        !dir.join("out").exists(),
        "nothing is written for a bad scene"
    );
    let out = trials().args(["--policy", "nope"]).output().expect("runs");
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown policy `nope`"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn dump_frames_writes_every_frame_and_a_contact_sheet() {
    let dir = temp_dir("dump");
    let out = trials()
        .args([
            "--map",
            "scenes/test_1.ron",
            "--trials",
            "1",
            "--policy",
            "expert",
            "--dump-frames",
        ])
        .arg(dir.join("frames"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .expect("trials runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trial = dir.join("frames/expert__test_1__000");
    let frames = std::fs::read_dir(&trial).expect("frames folder").count() - 1;
    let json =
        std::fs::read_to_string(dir.join("out/trials/expert__test_1__000.json")).expect("json");
    let samples = json.matches("\"command\"").count();
    // One frame per decision tick; the trajectory has those plus the final sample.
    assert_eq!(frames + 1, samples, "{frames} frames for {samples} samples");
    assert!(json.contains("\"renderer\":\"cpu\""));
    let sheet = std::fs::read(trial.join("contact_sheet.png")).expect("contact sheet");
    assert_eq!(&sheet[1..4], b"PNG");
    let frame = std::fs::read(trial.join("frame_000000.png")).expect("first frame");
    assert_eq!(&frame[1..4], b"PNG");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_binary_answers_help_and_bench_names_a_bad_section() {
    for (name, exe) in [
        ("trials", env!("CARGO_BIN_EXE_trials")),
        ("record", env!("CARGO_BIN_EXE_record")),
        ("train", env!("CARGO_BIN_EXE_train")),
        ("dagger", env!("CARGO_BIN_EXE_dagger")),
        ("bench", env!("CARGO_BIN_EXE_bench")),
        ("fuzz", env!("CARGO_BIN_EXE_fuzz")),
    ] {
        let out = Command::new(exe).arg("--help").output().expect("runs");
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success() && help.contains("Usage"),
            "{name} --help:\n{help}"
        );
    }
    let out = Command::new(env!("CARGO_BIN_EXE_trials"))
        .args(["merge", "--help"])
        .output()
        .expect("trials runs");
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("Usage: trials merge --out <DIR> <PART>..."),
        "{help}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_bench"))
        .arg("frobnicate")
        .output()
        .expect("bench runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("frobnicate"), "{err}");
}

#[test]
fn a_suite_flies_one_trial_per_generated_layout_and_reports_success_over_layouts() {
    let dir = temp_dir("suite");
    let run = |dir: &std::path::Path, extra: &[&str]| {
        trials()
            .args(["--headless", "--policy", "straight", "--renderer", "none"])
            .args(extra)
            .arg("--out")
            .arg(dir)
            .output()
            .expect("trials runs")
    };
    let out = crate::common::ok(run(&dir, &["--suite", "scenes/validation.ron:4"]));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("one trial each: successes / layouts [95% Wilson interval over layouts]"),
        "{stdout}"
    );
    assert!(!stdout.contains("Table 7"), "no map was named: {stdout}");
    let results = kestrel::trials::read_results(&dir).expect("results");
    assert_eq!(results.len(), 8, "straight and the expert, 4 layouts each");
    let validation = crate::common::shipped("validation.ron");
    let first = validation.generator.as_ref().expect("a generator").seed;
    for r in &results {
        assert_eq!(r.map, "validation");
        assert_eq!(r.layout_seed, Some(first + r.trial as u64), "{r:?}");
        let flown = validation.with_generator_seed(first + r.trial as u64);
        let layout = r.layout.as_ref().expect("a suite's trial holds its layout");
        assert_eq!(
            (layout.width, &layout.obstacles),
            (flown.width, &flown.layout),
            "the trial holds the layout it flew"
        );
        assert!(!layout.obstacles.is_empty());
        assert_eq!(
            r.seed,
            first + r.trial as u64,
            "the start jitter of the same seed"
        );
    }
    let layouts: std::collections::HashSet<String> = (0..4)
        .map(|i| format!("{:?}", validation.with_generator_seed(first + i).layout))
        .collect();
    assert_eq!(layouts.len(), 4, "each trial flies its own layout");
    let summary = kestrel::trials::Summary::new(&results);
    let expert = summary
        .cell("expert", "validation")
        .expect("the expert's cell");
    assert_eq!(expert.trials(), 4);
    let (lo, hi) = expert.success_interval();
    assert_eq!(
        (lo, hi),
        kestrel::trials::wilson_interval(expert.successes, 4),
        "the interval is over the 4 layouts"
    );
    // Maps and suites together: both tables, and a resumed run keeps the suite.
    let both = temp_dir("suite-and-map");
    let out = crate::common::ok(run(
        &both,
        &[
            "--suite",
            "scenes/validation.ron:2",
            "--map",
            "scenes/test_1.ron",
            "--trials",
            "1",
        ],
    ));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("[95% Wilson interval over starts of one layout]")
            && stdout.contains("over layouts]"),
        "{stdout}"
    );
    let trial = both.join("trials/straight__validation__001.json");
    std::fs::remove_file(&trial).expect("a suite trial");
    crate::common::ok(
        trials()
            .args(["--headless", "--resume", "--out"])
            .arg(&both)
            .output()
            .expect("trials runs"),
    );
    assert!(trial.exists(), "the resumed run flies the missing layout");
    for r in kestrel::trials::read_results(&both).expect("results") {
        assert_eq!(
            r.layout.is_some(),
            r.map == "validation",
            "a suite's trials hold their layout, a map's do not: {}",
            r.map
        );
    }
    // A scene without a generator, or no layouts, is refused naming the file or the flag.
    for (suite, named) in [
        ("scenes/test_1.ron", "no generator"),
        ("scenes/validation.ron:0", "at least one layout"),
    ] {
        let out = run(&temp_dir("suite-bad"), &["--suite", suite]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success()
                && stderr.contains(suite.split(':').next().unwrap_or(suite))
                && stderr.contains(named),
            "{stderr}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&both).ok();
}

#[test]
fn recording_refuses_the_seeds_kept_for_the_evaluation_suites_and_writes_nothing() {
    let dir = temp_dir("record-eval-seed");
    let out = Command::new(env!("CARGO_BIN_EXE_record"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["--headless", "--policy", "expert", "--minutes", "0.1"])
        .args(["--seed", "5000000000", "--out"])
        .arg(&dir)
        .output()
        .expect("record runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("5000000000") && stderr.contains("validation"),
        "{stderr}"
    );
    assert!(!dir.exists(), "nothing written");
}

/// The tables of a `trials` printout: its lines from the success table's title to the line
/// before `Policies:`.
fn tables(printout: &str) -> Vec<&str> {
    printout
        .lines()
        .skip_while(|l| !l.starts_with("Success rate"))
        .take_while(|l| !l.starts_with("Policies:"))
        .collect()
}

#[test]
fn a_copied_binary_run_from_elsewhere_prints_the_readmes_tables() {
    // As `cargo install` leaves it: the binary alone, in a folder of its own, run from a
    // folder without the repository's scenes and models.
    let root = temp_dir("installed");
    let (bin, work) = (root.join("bin"), root.join("work"));
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::create_dir_all(&work).unwrap();
    let trials = bin.join("trials");
    std::fs::copy(env!("CARGO_BIN_EXE_trials"), &trials).unwrap();
    let out = Command::new(&trials)
        .args(["--headless", "--out", "report"])
        .current_dir(&work)
        .output()
        .expect("the copied trials runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let sample = tables(&readme);
    assert!(sample.len() > 10, "README.md has a sample printout");
    assert_eq!(
        tables(&stdout),
        sample,
        "README.md's sample is what the main job prints"
    );
    assert!(work.join("report/index.html").exists());

    // Shipped maps and models by name; an unknown name lists the shipped ones.
    let out = Command::new(&trials)
        .args(["--headless", "--map", "test_2", "--trials", "1"])
        .args(["--policy", "cnn:cnn@mirror", "--policy", "3dcnn:3dcnn"])
        .args(["--out", "named"])
        .current_dir(&work)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("| cnn | 100% (1/1)"), "{stdout}");
    // The bundled 3D-CNN, an ensemble, with its members' networks from the binary too.
    assert!(stdout.contains("| 3dcnn | 100% (1/1)"), "{stdout}");
    for (flags, names) in [
        (["--map", "test_9"], "test_1, test_2"),
        (["--policy", "cnn:mine"], "assets/models/3dcnn"),
    ] {
        let out = Command::new(&trials)
            .args(["--headless", "--trials", "1", "--out", "bad"])
            .args(flags)
            .current_dir(&work)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            stderr.contains(flags[1]) && stderr.contains(names),
            "{stderr}"
        );
    }
    std::fs::remove_dir_all(&root).ok();
}

/// `--backend` naming a GPU backend this build lacks stops every binary that takes it before
/// it writes anything, naming the cargo feature to build with; the CPU, the default, is
/// what a run records having trained on.
#[cfg(not(feature = "cuda"))]
#[test]
fn a_gpu_backend_this_build_lacks_is_a_clear_error_and_runs_record_their_backend() {
    let dir = temp_dir("no-cuda");
    let trials_args = [
        "--headless",
        "--trials",
        "1",
        "--policy",
        "cnn:assets/models/cnn",
    ];
    for (name, bin, args) in [
        ("trials", env!("CARGO_BIN_EXE_trials"), &trials_args[..]),
        (
            "train",
            env!("CARGO_BIN_EXE_train"),
            &["--data", "nowhere"][..],
        ),
        ("dagger", env!("CARGO_BIN_EXE_dagger"), &[][..]),
    ] {
        let out = dir.join(name);
        let result = Command::new(bin)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args)
            .args(["--backend", "cuda", "--out"])
            .arg(&out)
            .output()
            .expect("the binary runs");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{name}");
        assert!(
            stderr.contains("this build has no `cuda` backend: build with `--features cuda`"),
            "{name}: {stderr}"
        );
        assert!(!out.exists(), "{name} wrote {}", out.display());
    }
    let run = crate::learn::tiny_run(
        "cpu-backend",
        kestrel::learn::ModelKind::Dnn,
        kestrel::vocab::RendererKind::Cpu,
    );
    let eval = std::fs::read_to_string(run.join("eval.json")).expect("eval.json");
    assert!(
        eval.contains("\"trained_on\": \"Device<Flex(Cpu)>\""),
        "{eval}"
    );
    // The code that trained it, as a trial records the code that flew it.
    let code = format!("\"code\": \"{}\"", kestrel::vocab::code_version());
    assert!(eval.contains(&code), "{eval}");
    // And the CPU, whose instruction set decides the order of some of its sums.
    let cpu = format!("\"cpu\": \"{}\"", kestrel::vocab::cpu_version());
    assert!(eval.contains(&cpu) && !cpu.contains("unknown ("), "{eval}");
}
