//! Sharding: `trials --shard i/N` parts merged by `trials merge` equal the unsharded run byte
//! for byte; merges of parts of different runs or code are refused, naming both; `record
//! --shard` parts have disjoint layouts and seeds and train together.

use std::path::{Path, PathBuf};
use std::process::{Command as Process, Output};

use kestrel::dataset::Dataset;
use kestrel::learn::Recordings;

use crate::common::{ok, temp_dir};

fn trials(args: &[&str], out: &Path) -> Output {
    Process::new(env!("CARGO_BIN_EXE_trials"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("trials runs")
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("a folder") {
            let path = entry.expect("an entry").path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                out.push(path.strip_prefix(root).expect("under root").to_owned());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

const SUITE: [&str; 7] = [
    "--policy",
    "straight",
    "--trials",
    "4",
    "--map",
    "scenes/test_1.ron",
    "scenes/test_2.ron",
];

fn part(root: &Path, i: u32, extra: &[&str]) -> PathBuf {
    let dir = root.join(format!("part-{i}"));
    let shard = format!("{i}/3");
    let mut args = SUITE.to_vec();
    args.extend(["--shard", shard.as_str()]);
    args.extend(extra);
    ok(trials(&args, &dir));
    dir
}

fn merge(parts: &[&Path], out: &Path) -> Output {
    let mut args = vec!["merge"];
    args.extend(parts.iter().map(|p| p.to_str().expect("a UTF-8 path")));
    trials(&args, out)
}

#[test]
fn sharded_trials_merge_to_the_unsharded_report_byte_for_byte() {
    let root = temp_dir("shards-merge");
    let whole = root.join("whole");
    ok(trials(&SUITE, &whole));
    let parts: Vec<PathBuf> = (0..3).map(|i| part(&root, i, &[])).collect();
    // Disjoint parts that together are the suite: 2 policies × 2 maps × 4 trials.
    let counts: Vec<usize> = parts
        .iter()
        .map(|p| files(&p.join("trials")).len())
        .collect();
    assert_eq!(counts, [6, 5, 5]);
    let merged = root.join("merged");
    ok(merge(&[&parts[2], &parts[0], &parts[1]], &merged));
    let (a, b) = (files(&whole), files(&merged));
    assert_eq!(a, b, "the same files");
    assert!(a.len() > 16 + 4, "trials, tables and figures: {a:?}");
    for file in a {
        let (x, y) = (
            std::fs::read(whole.join(&file)).expect("a file"),
            std::fs::read(merged.join(&file)).expect("a file"),
        );
        assert!(x == y, "{} differs", file.display());
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn merges_of_parts_of_different_runs_or_code_are_refused_naming_both() {
    let root = temp_dir("shards-refused");
    let parts: Vec<PathBuf> = (0..3).map(|i| part(&root, i, &[])).collect();
    let out = root.join("merged");
    let refused = |parts: &[&Path]| -> String {
        let result = merge(parts, &out);
        assert!(!result.status.success(), "refused");
        assert!(!out.exists(), "nothing written");
        String::from_utf8_lossy(&result.stderr).into_owned()
    };
    // Other settings: another first seed.
    let other = part(&root.join("other"), 1, &["--seed", "5"]);
    let err = refused(&[&parts[0], &other, &parts[2]]);
    let named = |dir: &Path| err.contains(&dir.join("run.json").display().to_string());
    assert!(
        named(&parts[0]) && named(&other) && err.contains("seed: 0 vs 5"),
        "{err}"
    );
    // Another code version.
    let run = parts[2].join("run.json");
    let text = std::fs::read_to_string(&run).expect("run.json");
    let version = kestrel::vocab::code_version();
    assert!(text.contains(&version), "run.json records the code: {text}");
    std::fs::write(&run, text.replace(&version, "0.0.9 (0123456789ab)")).expect("edited");
    let err = refused(&[&parts[0], &parts[1], &parts[2]]);
    assert!(
        err.contains("code version") && err.contains("0.0.9"),
        "{err}"
    );
    std::fs::write(&run, text).expect("restored");
    // A part missing, or one given twice.
    let err = refused(&[&parts[0], &parts[2]]);
    assert!(err.contains("parts missing: 1/3"), "{err}");
    let err = refused(&[&parts[0], &parts[1], &parts[1]]);
    assert!(err.contains("both part 1/3"), "{err}");
    // A bad --shard is a clear error.
    let bad = trials(&["--shard", "3/3"], &root.join("bad"));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("`3/3` is not INDEX/COUNT"));
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn recording_shards_have_disjoint_layouts_and_seeds_and_train_together() {
    let root = temp_dir("shards-record");
    let record = |shard: &str| -> PathBuf {
        let dir = root.join(shard.replace('/', "-of-"));
        ok(Process::new(env!("CARGO_BIN_EXE_record"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "--policy",
                "expert",
                "--minutes",
                "0.5",
                "--shard",
                shard,
                "--out",
            ])
            .arg(&dir)
            .output()
            .expect("record runs"));
        dir
    };
    let (a, b) = (record("0/2"), record("1/2"));
    let seeds = |dir: &Path| -> Vec<(u64, Option<u64>)> {
        Dataset::open(dir)
            .expect("readable")
            .episodes
            .iter()
            .map(|e| {
                let s = e.summary.as_ref().expect("complete");
                (s.seed, s.layout_seed)
            })
            .collect()
    };
    let (sa, sb) = (seeds(&a), seeds(&b));
    assert!(sa.len() >= 2 && sb.len() >= 2, "{sa:?} {sb:?}");
    // Part i of 2 flies episodes 1000 + 2k + i of the unsharded seed sequence.
    for (k, (seed, layout)) in sa.iter().enumerate() {
        assert_eq!(
            (*seed, *layout),
            (1000 + 2 * k as u64, Some(1000 + 2 * k as u64))
        );
    }
    for (k, (seed, _)) in sb.iter().enumerate() {
        assert_eq!(*seed, 1001 + 2 * k as u64);
    }
    let pooled = Recordings::load(&[a, b], 4).expect("the parts train together");
    assert_eq!(pooled.episodes.len(), sa.len() + sb.len());
    std::fs::remove_dir_all(&root).ok();
}
