//! `fuzz`: structured fuzzing of kestrel's readers on the stable toolchain. Each target
//! starts from its seed corpus in `fuzz/corpus/TARGET/`, mutates one file of a seed per
//! input (bit flips, byte edits, splices, truncation, JSON/RON-aware number swaps) and
//! feeds it to the reader a user's file would reach. A panic, an input slower than the
//! hang limit, or one growing the process past the memory limit is a crash: its files
//! are kept under `fuzz/crashes/TARGET-N/` and the run fails.
//!
//! `cargo run --release --bin fuzz -- all --seconds 30` (CI), or one target with
//! `--inputs 1000000`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use clap::{Parser, ValueEnum};
use kestrel::dataset::Dataset;
use kestrel::learn::{LearnedPolicy, ModelKind};
use kestrel::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Fuzz the scene, dataset, model and trials-resume readers.
#[derive(Parser, Debug)]
#[command(name = "fuzz", version)]
struct Args {
    /// What to fuzz.
    #[arg(value_enum)]
    target: Target,
    /// Stop after this many inputs per target.
    #[arg(long)]
    inputs: Option<u64>,
    /// Stop after this many seconds per target (default 10 when --inputs is absent).
    #[arg(long)]
    seconds: Option<f64>,
    /// Seed of the mutations; the same seed gives the same inputs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// An input taking longer than this is a hang, milliseconds.
    #[arg(long, default_value_t = 2000)]
    hang_ms: u64,
    /// The process growing past this resident size is a memory blow-up, MiB.
    #[arg(long, default_value_t = 2048)]
    memory_mib: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Target {
    /// `Scene::parse` and validation (`scenes/*.ron`).
    Scene,
    /// `Dataset::open` and every episode's frames (manifest, labels, frames).
    Dataset,
    /// `LearnedPolicy::load` (`config.json` + `model.bpk`).
    Model,
    /// The `trials --resume` readers (`run.json`, `trials/*.json`).
    Trials,
    /// Every target in turn.
    All,
}

const TARGETS: [Target; 4] = [
    Target::Scene,
    Target::Dataset,
    Target::Model,
    Target::Trials,
];

impl Target {
    fn name(self) -> &'static str {
        match self {
            Target::Scene => "scene",
            Target::Dataset => "dataset",
            Target::Model => "model",
            Target::Trials => "trials",
            Target::All => "all",
        }
    }
}

/// One seed: a folder's files (relative path, bytes), or one file for `scene`.
type Seed = Vec<(PathBuf, Vec<u8>)>;

fn files_under(dir: &Path, root: &Path, out: &mut Seed) -> anyhow::Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("{}", dir.display()))? {
        let path = entry?.path();
        if path.is_dir() {
            files_under(&path, root, out)?;
        } else {
            let rel = path.strip_prefix(root)?.to_owned();
            out.push((rel, std::fs::read(&path)?));
        }
    }
    out.sort();
    Ok(())
}

/// The seeds of a target: each entry of `fuzz/corpus/TARGET/` (a file, or a folder).
fn corpus(target: Target) -> anyhow::Result<Vec<Seed>> {
    let dir = Path::new("fuzz/corpus").join(target.name());
    let mut entries: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("{}: the seed corpus", dir.display()))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()?;
    entries.sort();
    let mut seeds = Vec::new();
    for path in entries {
        let mut seed = Seed::new();
        if path.is_dir() {
            files_under(&path, &path, &mut seed)?;
        } else {
            seed.push((PathBuf::from("input"), std::fs::read(&path)?));
        }
        seeds.push(seed);
    }
    if seeds.is_empty() {
        bail!("{}: no seeds", dir.display());
    }
    Ok(seeds)
}

/// Tokens worth splicing into text formats: numbers at the edges, structure, keywords.
const TOKENS: &[&str] = &[
    "0",
    "-1",
    "1e39",
    "-1e39",
    "NaN",
    "inf",
    "4294967295",
    "18446744073709551615",
    "1e-45",
    "0.0",
    "null",
    "true",
    "\"\"",
    "[]",
    "{}",
    "()",
    "Some(",
    "None",
    ",",
    ":",
    "\"",
    "[",
    "]",
    "(",
    ")",
    "{",
    "}",
];

fn mutate(bytes: &[u8], rng: &mut ChaCha8Rng, donor: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let len = out.len();
        match rng.random_range(0..8) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                out[i] ^= 1 << rng.random_range(0..8);
            }
            1 if len > 0 => {
                let i = rng.random_range(0..len);
                out[i] = [0, 0xff, b'9', b'-', b'.', b'e'][rng.random_range(0..6)];
            }
            2 if len > 0 => {
                let i = rng.random_range(0..len);
                let n = rng.random_range(1..=16.min(len - i));
                out.drain(i..i + n);
            }
            3 => {
                let i = rng.random_range(0..=len);
                let token = TOKENS[rng.random_range(0..TOKENS.len())];
                out.splice(i..i, token.bytes());
            }
            4 if len > 0 => out.truncate(rng.random_range(0..len)),
            5 if !donor.is_empty() => {
                // A run from another seed.
                let a = rng.random_range(0..donor.len());
                let b = rng.random_range(a..donor.len().min(a + 64) + 1);
                let i = rng.random_range(0..=len);
                out.splice(i..i, donor[a..b].iter().copied());
            }
            6 => {
                // Replace a number with an edge value.
                let starts: Vec<usize> = (0..len)
                    .filter(|&i| {
                        out[i].is_ascii_digit() && (i == 0 || !out[i - 1].is_ascii_digit())
                    })
                    .collect();
                if let Some(&i) = starts.get(rng.random_range(0..starts.len().max(1))) {
                    let end = (i..len).find(|&j| !out[j].is_ascii_digit()).unwrap_or(len);
                    let token = TOKENS[rng.random_range(0..9)];
                    out.splice(i..end, token.bytes());
                }
            }
            _ if len > 1 => {
                // Duplicate a slice (grows lists and nesting).
                let a = rng.random_range(0..len);
                let b = rng.random_range(a..len.min(a + 256) + 1);
                let chunk = out[a..b].to_vec();
                out.splice(b..b, chunk);
            }
            _ => out.push(rng.random()),
        }
    }
    out
}

/// Feeds one input to the target's reader. Errors are fine; panics are what we look for.
fn run_one(target: Target, dir: &Path, files: &Seed) {
    match target {
        Target::Scene => {
            let text = String::from_utf8_lossy(&files[0].1);
            let _ = Scene::parse(&text, Path::new("fuzz.ron"));
        }
        _ => {
            let _ = std::fs::remove_dir_all(dir);
            for (rel, bytes) in files {
                let path = dir.join(rel);
                std::fs::create_dir_all(path.parent().expect("inside the folder"))
                    .expect("a scratch folder");
                std::fs::write(&path, bytes).expect("a scratch file");
            }
            match target {
                Target::Dataset => {
                    if let Ok(data) = Dataset::open(dir) {
                        for episode in &data.episodes {
                            let _ = episode.frames();
                        }
                    }
                }
                Target::Model => {
                    for kind in ModelKind::ALL {
                        let _ = LearnedPolicy::load(dir, kind);
                    }
                }
                Target::Trials => {
                    let _ = kestrel::cli::read_run_settings(dir);
                    let _ = kestrel::trials::read_results(dir);
                }
                Target::Scene | Target::All => unreachable!(),
            }
        }
    }
}

/// Resident memory of this process, MiB (Linux; 0 elsewhere).
fn resident_mib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
        .map_or(0, |kib| kib / 1024)
}

fn keep_crash(target: Target, files: &Seed, why: &str) -> anyhow::Result<PathBuf> {
    let root = Path::new("fuzz/crashes");
    let dir = (0..)
        .map(|n| root.join(format!("{}-{n}", target.name())))
        .find(|d| !d.exists())
        .expect("a free name");
    for (rel, bytes) in files {
        let path = dir.join(rel);
        std::fs::create_dir_all(path.parent().expect("inside the folder"))?;
        std::fs::write(&path, bytes)?;
    }
    std::fs::write(dir.join("WHY"), why)?;
    Ok(dir)
}

/// Feeds `target` mutated inputs from its corpus until the time or input budget runs out;
/// returns the inputs tried. A panic or a hang keeps the input that caused it.
// Long by design: the watchdog thread, the loop and the crash handling share the input in
// flight; split, each would need the same five pieces of state.
fn fuzz(target: Target, args: &Args) -> anyhow::Result<u64> {
    let seeds = corpus(target)?;
    let scratch = std::env::temp_dir().join(format!(
        "kestrel-fuzz-{}-{}",
        target.name(),
        std::process::id()
    ));
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ target as u64);
    let limit = args
        .seconds
        .or(args.inputs.is_none().then_some(10.0))
        .map(Duration::from_secs_f64);
    let start = Instant::now();
    let mut count = 0u64;
    // A watchdog for inputs that never return: it keeps the input in flight and stops the run.
    let in_flight: Arc<Mutex<(Instant, Seed)>> =
        Arc::new(Mutex::new((Instant::now(), Seed::new())));
    let done = Arc::new(AtomicBool::new(false));
    let watchdog = {
        let (in_flight, done) = (in_flight.clone(), done.clone());
        let limit = Duration::from_millis(10 * args.hang_ms);
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let guard = in_flight.lock().unwrap_or_else(|e| e.into_inner());
                if guard.0.elapsed() > limit && !done.load(Ordering::Relaxed) {
                    let kept = keep_crash(target, &guard.1, "hang: never returned");
                    eprintln!(
                        "{}: an input never returned; kept in {kept:?}",
                        target.name()
                    );
                    std::process::exit(1);
                }
            }
        })
    };
    // The seeds themselves first, then mutants.
    let mut queue: Vec<Seed> = seeds.clone();
    loop {
        if args.inputs.is_some_and(|n| count >= n) || limit.is_some_and(|l| start.elapsed() >= l) {
            break;
        }
        let files = queue.pop().unwrap_or_else(|| {
            let mut files = seeds[rng.random_range(0..seeds.len())].clone();
            let donor = &seeds[rng.random_range(0..seeds.len())];
            let donor = &donor[rng.random_range(0..donor.len())].1;
            let which = rng.random_range(0..files.len());
            files[which].1 = mutate(&files[which].1, &mut rng, donor);
            files
        });
        let began = Instant::now();
        *in_flight.lock().unwrap_or_else(|e| e.into_inner()) = (began, files.clone());
        let outcome = std::panic::catch_unwind(|| run_one(target, &scratch, &files));
        let took = began.elapsed();
        let why = match outcome {
            Err(panic) => Some(format!(
                "panic: {}",
                panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default()
            )),
            Ok(()) if took > Duration::from_millis(args.hang_ms) => Some(format!("hang: {took:?}")),
            Ok(()) if resident_mib() > args.memory_mib => {
                Some(format!("memory: {} MiB resident", resident_mib()))
            }
            Ok(()) => None,
        };
        if let Some(why) = why {
            done.store(true, Ordering::Relaxed);
            let kept = keep_crash(target, &files, &why)?;
            let _ = std::fs::remove_dir_all(&scratch);
            bail!("{}: {why}; input kept in {}", target.name(), kept.display());
        }
        count += 1;
    }
    done.store(true, Ordering::Relaxed);
    watchdog.join().expect("the watchdog ends");
    let _ = std::fs::remove_dir_all(&scratch);
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{}: {count} inputs in {secs:.1} s ({:.0}/s), no crash",
        target.name(),
        count as f64 / secs.max(1e-9)
    );
    Ok(count)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    // Panics are caught and reported per input; their default message would flood stderr.
    std::panic::set_hook(Box::new(|_| {}));
    let targets: Vec<Target> = match args.target {
        Target::All => TARGETS.to_vec(),
        t => vec![t],
    };
    for target in targets {
        fuzz(target, &args)?;
    }
    Ok(())
}
