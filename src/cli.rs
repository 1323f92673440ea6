//! The `trials` command line, as a library function so that a program adding its own policy
//! plugins (see `examples/policy-crate`) gets the very same command.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, bail};
use clap::{CommandFactory, FromArgMatches, Parser};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::policy::CameraSpec;
use crate::report::{self, Failure};
use crate::scene::Scene;
use crate::trials::{
    self, AppExtension, ExplainOptions, Shard, Suite, TrialOptions, TrialResult, TrialSpec,
};
use crate::vocab::{FRAMES_KEPT, HEIGHT, RendererKind, WIDTH};

/// The models bundled in assets/models, flown when no `--policy` is given, each with the
/// mirror view, as the controlled comparison chose and flew them (assets/models/README.md).
pub const BUNDLED_POLICIES: [&str; 3] = [
    "3dcnn:assets/models/3dcnn@mirror",
    "cnn:assets/models/cnn@mirror",
    "dnn:assets/models/dnn@mirror",
];

/// Fly policies over maps, headless, and write the thesis's tables and figures.
#[derive(Parser, Debug)]
#[command(name = "trials", version)]
struct Args {
    /// Run without a window. Trials always run headless (MinimalPlugins, simulated time);
    /// the flag is accepted so scripts can say so.
    #[arg(long)]
    headless: bool,
    /// Scene files to fly, one column each in the report. Default: the four test maps,
    /// unless --suite is given (then only what is named flies).
    #[arg(long = "map", value_name = "SCENE.ron", num_args = 1..)]
    maps: Vec<PathBuf>,
    /// A suite of generated layouts: the generator scene SCENE flown on N layouts (default
    /// 100), one trial each, layout i drawn with generator seed `generator.seed + i` of the
    /// file. Its success is reported over layouts. Repeat for several; e.g.
    /// `--suite scenes/validation.ron`.
    #[arg(long = "suite", value_name = "SCENE.ron[:N]")]
    suites: Vec<SuiteArg>,
    /// Trials per policy and map; trial i starts with the jitter of seed SEED+i.
    #[arg(long, default_value_t = 10)]
    trials: u32,
    /// First seed of the start jitter.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Policy to fly, NAME or NAME:ARG (e.g. 3dcnn:runs/a); repeat for several. Default: the
    /// bundled models (3dcnn, cnn, dnn from assets/models). The expert always flies too, as
    /// the reference row.
    #[arg(long = "policy", value_name = "NAME[:ARG]")]
    policies: Vec<String>,
    /// Folder for results; must not exist or be empty (unless --resume). Default:
    /// results/run-<unix time>.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Finish an interrupted run in --out: its saved settings are used, finished trials are
    /// kept and only the missing ones run.
    #[arg(long)]
    resume: bool,
    /// Trials run in parallel, one per thread; results do not depend on it.
    #[arg(long, default_value_t = default_jobs())]
    jobs: usize,
    /// Renderer of the drone camera: `cpu` (ray caster of the scene's primitives, the
    /// headless default), `gpu` (Bevy render-to-texture; needs a build with
    /// `--features render`) or `none` (no camera, for policies that do not look).
    #[arg(long, value_enum, default_value_t = RendererArg::Cpu)]
    renderer: RendererArg,
    /// Fly a learned policy even if the camera differs from the one its training frames came
    /// from (renderer, size, clip length): a warning instead of an error.
    #[arg(long)]
    allow_camera_mismatch: bool,
    /// Write every camera frame as PNG, plus a contact sheet per trial, under
    /// DIR/<policy>__<map>__<trial>/.
    #[arg(long, value_name = "DIR")]
    dump_frames: Option<PathBuf>,
    /// Explain the decisions of the learned policies: their probabilities, a saliency map
    /// (the gradient of the chosen command's probability over the input frames) and each
    /// layer's activations, per trial in OUT/explain/<policy>__<map>__<trial>/; the report
    /// gains a replay page per trial, a failure gallery and a figure of the layers. Off by
    /// default: it adds a backward pass to every decision explained.
    #[arg(long)]
    explain: bool,
    /// With --explain: explain every N-th decision (1: all of them), and every decision of
    /// each failed trial's last 2 s.
    #[arg(long, value_name = "N", default_value_t = crate::policy::explained::EVERY,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..),
          requires = "explain")]
    explain_every: usize,
    /// Convolution kernels of the learned policies: `kestrel` (default; a causal 3D-CNN
    /// streams, computing only the newest frame) or `burn` (burn's own operations on the
    /// whole clip, the reference). Outcomes do not depend on it.
    #[arg(long, value_enum, default_value_t = crate::learn::kernels::Kernels::Kestrel)]
    kernels: crate::learn::kernels::Kernels,
    /// burn backend the learned policies decide on: `cpu` (default), `wgpu` or `cuda` (with
    /// their cargo features). Weights load on any of them.
    #[arg(long, value_enum, default_value_t)]
    backend: crate::learn::Backend,
    /// Fly only part INDEX of COUNT disjoint parts of the run (INDEX from 0: trial k of the
    /// suite when k mod COUNT = INDEX), e.g. `--shard $SLURM_ARRAY_TASK_ID/8`; `trials merge`
    /// builds the one report from the parts' folders.
    #[arg(long, value_name = "INDEX/COUNT")]
    shard: Option<Shard>,
}

/// `trials merge`: one report from the folders of a sharded run's parts.
#[derive(Parser, Debug)]
#[command(name = "trials merge", bin_name = "trials merge", version)]
struct MergeArgs {
    /// Folder for the merged report; must not exist or be empty.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The parts' folders (`trials --shard I/N --out PART`), all N of them, in any order.
    #[arg(value_name = "PART", required = true, num_args = 1..)]
    parts: Vec<PathBuf>,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum RendererArg {
    Cpu,
    Gpu,
    None,
}

/// The test maps: what `trials` flies when neither --map nor --suite is given.
pub const TEST_MAPS: [&str; 4] = [
    "scenes/test_1.ron",
    "scenes/test_2.ron",
    "scenes/test_3.ron",
    "scenes/test_4.ron",
];

/// The validation suites, one per obstacle family (EVALUATION.md): every choice is made on
/// them, and `dagger` flies them after each round unless `--validation` names others.
pub const VALIDATION_SUITES: [&str; 6] = [
    "scenes/validation.ron",
    "scenes/validation_barriers.ron",
    "scenes/validation_pockets.ron",
    "scenes/validation_poles.ron",
    "scenes/validation_widths.ron",
    "scenes/validation_clusters.ron",
];

/// Layouts of a `--suite` that names no count.
pub const DEFAULT_SUITE_LAYOUTS: u32 = 100;

/// `--suite SCENE.ron[:N]`: a generator scene and how many of its layouts to fly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SuiteArg {
    /// The generator scene.
    pub scene: PathBuf,
    /// Layouts flown, one trial each.
    pub layouts: u32,
}

impl std::str::FromStr for SuiteArg {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.rsplit_once(':') {
            Some((scene, n)) if !n.contains(['/', '\\']) => {
                let layouts: u32 = n.trim().parse().map_err(|_| {
                    format!("`{s}`: expected SCENE.ron or SCENE.ron:N with N a count of layouts")
                })?;
                if layouts == 0 {
                    return Err(format!("`{s}`: a suite needs at least one layout"));
                }
                Ok(Self {
                    scene: scene.into(),
                    layouts,
                })
            }
            _ => Ok(Self {
                scene: s.into(),
                layouts: DEFAULT_SUITE_LAYOUTS,
            }),
        }
    }
}

impl std::fmt::Display for SuiteArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.scene.display(), self.layouts)
    }
}

/// What a run folder's `run.json` keeps, so `--resume` flies the same suite.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    maps: Vec<PathBuf>,
    /// Suites of generated layouts; runs from before suites have none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    suites: Vec<SuiteArg>,
    trials: u32,
    seed: u64,
    policies: Vec<String>,
    renderer: RendererArg,
    /// The code that flew it ([`crate::vocab::code_version`]); empty in runs from before sharding.
    #[serde(default)]
    version: String,
    /// The part of the run this folder holds; absent for a whole run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    shard: Option<Shard>,
}

impl RunSettings {
    /// A whole run of `policies` (and the expert, the reference row, if they lack it) with
    /// the CPU camera: on `maps`, `trials` trials each with start seeds `seed..`, and on
    /// `suites`.
    pub fn new(
        mut policies: Vec<String>,
        maps: Vec<PathBuf>,
        trials: u32,
        seed: u64,
        suites: Vec<SuiteArg>,
    ) -> Self {
        if !policies.iter().any(|p| p == "expert") {
            policies.push("expert".to_owned());
        }
        Self {
            maps,
            suites,
            trials,
            seed,
            policies,
            renderer: RendererArg::Cpu,
            version: crate::vocab::code_version(),
            shard: None,
        }
    }

    /// The first setting in which `other` differs from this run (the shard aside), named.
    fn difference(&self, other: &RunSettings) -> Option<String> {
        let fields = [
            ("code version", self.version.clone(), other.version.clone()),
            (
                "maps",
                format!("{:?}", self.maps),
                format!("{:?}", other.maps),
            ),
            (
                "suites",
                format!("{:?}", self.suites),
                format!("{:?}", other.suites),
            ),
            ("trials", self.trials.to_string(), other.trials.to_string()),
            ("seed", self.seed.to_string(), other.seed.to_string()),
            (
                "policies",
                format!("{:?}", self.policies),
                format!("{:?}", other.policies),
            ),
            (
                "renderer",
                format!("{:?}", self.renderer),
                format!("{:?}", other.renderer),
            ),
        ];
        fields
            .into_iter()
            .find(|(_, a, b)| a != b)
            .map(|(name, a, b)| format!("{name}: {a} vs {b}"))
    }
}

/// Reads a run folder's `run.json` (the `--resume` reader); errors name the file.
pub fn read_run_settings(out: &Path) -> anyhow::Result<RunSettings> {
    let path = out.join("run.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: not a trials run to resume", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not a trials run file", path.display()))
}

fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs the `trials` command with the process's arguments; `extend` adds plugins (user
/// policies) to every trial app.
pub fn trials_main(extend: &AppExtension) -> anyhow::Result<()> {
    trials_with_args(std::env::args_os(), extend)
}

/// Runs the `trials` command with `argv` (program name first), as `dagger` does for each
/// round's report.
pub fn trials_with_args<I, T>(argv: I, extend: &AppExtension) -> anyhow::Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let argv: Vec<std::ffi::OsString> = argv.into_iter().map(Into::into).collect();
    if argv.get(1).is_some_and(|a| a == "merge") {
        return merge(MergeArgs::parse_from(&argv[1..]));
    }
    let registry = crate::systems::policy::policy_registry(extend);
    let mut listing = String::from("Policies:\n");
    for (name, description) in registry.entries() {
        listing.push_str(&format!("  {name:<10} {description}\n"));
    }
    listing.push_str("\nMaps: any scene file; the shipped ones are scenes/test_1.ron … test_4.ron (test maps)\nand scenes/train.ron (training layouts). Suites: scenes/validation.ron (the validation layouts\nthat every choice is made on; see EVALUATION.md).\n\nSharded runs: `trials --shard I/N --out PART` flies part I of N; `trials merge --out DIR PART...`\nbuilds the one report (see `trials merge --help`).");
    let matches = Args::command()
        .after_help(listing)
        .try_get_matches_from(argv)
        .unwrap_or_else(|e| e.exit());
    let args = Args::from_arg_matches(&matches)?;
    crate::learn::kernels::set_kernels(args.kernels);
    crate::learn::set_backend(args.backend)?;

    let (out, settings) = settings(&args)?;
    let flight = Flight {
        jobs: args.jobs,
        dump_frames: args.dump_frames.clone(),
        explain: args.explain.then_some(args.explain_every),
        allow_camera_mismatch: args.allow_camera_mismatch,
    };
    fly(&out, &settings, &flight, extend)
}

/// How [`fly`] flies a run, beside what `run.json` keeps.
#[derive(Debug, Clone)]
pub struct Flight {
    /// Trials run in parallel, one per thread (at least 1); results do not depend on it.
    pub jobs: usize,
    /// Where each trial writes its camera frames, if anywhere (`--dump-frames`).
    pub dump_frames: Option<PathBuf>,
    /// When set, each trial writes its learned policy's explanations under `OUT/explain/`,
    /// of every N-th decision and of a failed trial's last 2 s (`--explain --explain-every
    /// N`).
    pub explain: Option<usize>,
    /// Fly learned policies whose training camera differs, with a warning.
    pub allow_camera_mismatch: bool,
}

impl Default for Flight {
    /// `trials`' defaults: a job per core, no frame dump, no camera mismatch.
    fn default() -> Self {
        Self {
            jobs: default_jobs(),
            dump_frames: None,
            explain: None,
            allow_camera_mismatch: false,
        }
    }
}

/// Flies the run `settings` into `out` (keeping the trials already there, as `--resume`
/// does), writes `run.json`, `trials.csv` and the report, and prints the summary: the
/// `trials` command after its flags are read, for programs such as `dagger`. `extend` adds
/// plugins (the learned policies, user policies) to every trial app.
pub fn fly(
    out: &Path,
    settings: &RunSettings,
    flight: &Flight,
    extend: &AppExtension,
) -> anyhow::Result<()> {
    let plan = RunPlan::new(settings)?;
    let renderer = renderer(settings.renderer, &plan.all_scenes())?;
    if renderer.is_none() && flight.dump_frames.is_some() {
        bail!("--dump-frames needs a camera: use --renderer cpu");
    }
    check_cameras(settings, flight, renderer, extend)?;
    write_run_settings(out, settings)?;

    if flight.explain.is_some() {
        // Explanations allocate as training does: keep the memory they free.
        crate::learn::keep_freed_memory();
    }
    let options = TrialOptions {
        renderer,
        dump_frames: flight.dump_frames.clone(),
        explain: flight.explain.map(|every| ExplainOptions {
            dir: out.join("explain"),
            every,
        }),
    };
    let shard = settings.shard.unwrap_or(Shard::WHOLE);
    let specs: Vec<TrialSpec> = plan
        .specs
        .iter()
        .enumerate()
        .filter(|(k, _)| shard.takes(*k))
        .map(|(_, spec)| spec.clone())
        .collect();
    let mut finished: Vec<Option<TrialResult>> =
        specs.iter().map(|s| read_finished(out, s)).collect();
    let todo: Vec<TrialSpec> = specs
        .iter()
        .zip(&finished)
        .filter(|(_, done)| done.is_none())
        .map(|(s, _)| s.clone())
        .collect();
    if specs.len() > todo.len() {
        println!(
            "resuming: {} of {} trials already finished",
            specs.len() - todo.len(),
            specs.len()
        );
    }
    let (results, failures) = fly_trials(out, &todo, flight, &options, extend)?;
    let mut fresh = results.into_iter();
    for slot in finished.iter_mut().filter(|s| s.is_none()) {
        *slot = fresh.next().and_then(Result::ok);
    }
    let done: Vec<TrialResult> = finished.into_iter().flatten().collect();
    write_tables(out, &plan, settings, &done, &failures)?;
    if done.len() < specs.len() {
        bail!(
            "{} of {} trials failed to run; fix the cause and finish with --resume --out {}",
            specs.len() - done.len(),
            specs.len(),
            out.display()
        );
    }
    Ok(())
}

/// Refuses a policy whose training camera is not the run's, unless the flight allows it
/// (then it warns).
fn check_cameras(
    settings: &RunSettings,
    flight: &Flight,
    renderer: Option<RendererKind>,
    extend: &AppExtension,
) -> anyhow::Result<()> {
    let registry = crate::systems::policy::policy_registry(extend);
    let camera = CameraSpec {
        renderer,
        width: WIDTH,
        height: HEIGHT,
        history: FRAMES_KEPT,
    };
    for spec in &settings.policies {
        let policy = registry.create(spec)?;
        if let Err(why) = policy.check_camera(&camera) {
            if flight.allow_camera_mismatch {
                eprintln!("warning: --policy {spec}: {why}");
            } else {
                bail!("--policy {spec}: {why} (--allow-camera-mismatch flies it anyway)");
            }
        }
    }
    Ok(())
}

/// Flies `todo` with a progress bar, writing each result into `out` as it finishes; returns
/// every trial's result, in `todo`'s order, and the trials that could not run.
fn fly_trials(
    out: &Path,
    todo: &[TrialSpec],
    flight: &Flight,
    options: &TrialOptions,
    extend: &AppExtension,
) -> anyhow::Result<(Vec<Result<TrialResult, trials::TrialError>>, Vec<Failure>)> {
    let bar = ProgressBar::new(todo.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials  {elapsed}/{duration} {msg}")
            .expect("the template is valid"),
    );
    let mut write_error = None;
    let mut failures = Vec::new();
    let results = trials::run_trials(todo, flight.jobs, options, extend, |spec, result| {
        bar.inc(1);
        match result {
            Ok(r) => {
                bar.set_message(format!(
                    "{} {} #{}: {}",
                    r.policy,
                    r.map,
                    r.trial,
                    r.outcome.as_str()
                ));
                if let Err(e) = trials::write_trial_json(out, r) {
                    write_error.get_or_insert(e);
                }
            }
            Err(e) => {
                bar.println(format!("{}: {e}", spec.stem()));
                failures.push(Failure {
                    trial: spec.stem(),
                    message: e.to_string(),
                });
            }
        }
    });
    bar.finish_and_clear();
    if let Some(e) = write_error {
        bail!("writing trial results to {}: {e}", out.display());
    }
    Ok((results, failures))
}

/// The maps, the suites and every trial of a run, maps first, in the order `--shard` and
/// `trials merge` number them.
struct RunPlan {
    scenes: Vec<Arc<Scene>>,
    suites: Vec<Suite>,
    specs: Vec<TrialSpec>,
}

impl RunPlan {
    fn new(settings: &RunSettings) -> anyhow::Result<Self> {
        let scenes = settings
            .maps
            .iter()
            .map(|p| Scene::load(p).map(Arc::new))
            .collect::<Result<Vec<_>, _>>()?;
        let suites = settings
            .suites
            .iter()
            .map(|s| {
                let scene = Arc::new(Scene::load(&s.scene)?);
                Suite::new(scene, s.layouts)
                    .map_err(|e| anyhow::anyhow!("--suite {}: {e}", s.scene.display()))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        let mut specs = trials::suite(&scenes, &settings.policies, settings.trials, settings.seed);
        for suite in &suites {
            specs.extend(suite.trials(&settings.policies));
        }
        Ok(Self {
            scenes,
            suites,
            specs,
        })
    }

    /// The maps, then each suite's generator scene.
    fn all_scenes(&self) -> Vec<Arc<Scene>> {
        let suites = self.suites.iter().map(|s| s.scene.clone());
        self.scenes.iter().cloned().chain(suites).collect()
    }
}

/// Writes `trials.csv` and the report of `done` into `out`, and prints the summary.
fn write_tables(
    out: &Path,
    plan: &RunPlan,
    settings: &RunSettings,
    done: &[TrialResult],
    failures: &[Failure],
) -> anyhow::Result<()> {
    trials::write_trials_csv(out, done)
        .with_context(|| format!("writing {}", out.join("trials.csv").display()))?;
    let suites: Vec<Arc<Scene>> = plan.suites.iter().map(|s| s.scene.clone()).collect();
    let summary = report::write_report(
        out,
        &plan.scenes,
        &suites,
        &settings.policies,
        done,
        failures,
    )
    .map_err(|e| anyhow::anyhow!("writing the report in {}: {e}", out.display()))?;
    println!("{summary}");
    println!("Report: {}", out.join("index.html").display());
    Ok(())
}

fn write_run_settings(out: &Path, settings: &RunSettings) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join("run.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(settings).expect("settings serialize"),
    )
    .with_context(|| format!("writing {}", path.display()))
}

fn ensure_empty(out: &Path) -> anyhow::Result<()> {
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        bail!(
            "{}: results folder is not empty; choose another --out, or --resume to finish it",
            out.display()
        );
    }
    Ok(())
}

/// `trials merge`: checks that the parts are all N parts of one run, made by one code
/// version with one set of settings, then writes the report the unsharded run would have.
/// The folder of each part of a sharded run, by part index: an error names parts of
/// different runs or splits, a part given twice, and the parts missing.
fn parts_in_order(parts: &[(PathBuf, RunSettings)]) -> anyhow::Result<Vec<&PathBuf>> {
    let (first_dir, first) = &parts[0];
    for (dir, settings) in &parts[1..] {
        if let Some(what) = first.difference(settings) {
            bail!(
                "{} and {} are not parts of one run ({what})",
                first_dir.join("run.json").display(),
                dir.join("run.json").display()
            );
        }
    }
    let count = first.shard.map_or(1, |s| s.count);
    let mut by_index: Vec<Option<&PathBuf>> = vec![None; count as usize];
    for (dir, settings) in parts {
        let shard = settings.shard.unwrap_or(Shard::WHOLE);
        if shard.count != count {
            bail!(
                "{} is part {shard} but {} is part {} of another split",
                dir.join("run.json").display(),
                first_dir.join("run.json").display(),
                first.shard.unwrap_or(Shard::WHOLE)
            );
        }
        if let Some(other) = by_index[shard.index as usize].replace(dir) {
            bail!(
                "{} and {} are both part {shard}",
                other.display(),
                dir.display()
            );
        }
    }
    let missing: Vec<String> = (0..count)
        .filter(|&i| by_index[i as usize].is_none())
        .map(|i| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        bail!(
            "parts missing: {} (fly them with --shard)",
            missing.join(", ")
        );
    }
    Ok(by_index.into_iter().flatten().collect())
}

fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let parts: Vec<(PathBuf, RunSettings)> = args
        .parts
        .iter()
        .map(|dir| read_run_settings(dir).map(|s| (dir.clone(), s)))
        .collect::<Result<_, _>>()?;
    let by_index = parts_in_order(&parts)?;
    let (_, first) = &parts[0];
    let count = by_index.len() as u32;
    ensure_empty(&args.out)?;
    let plan = RunPlan::new(first)?;
    let mut done = Vec::with_capacity(plan.specs.len());
    for (k, spec) in plan.specs.iter().enumerate() {
        let dir = by_index[k % count as usize];
        let result = read_finished(dir, spec).with_context(|| {
            format!(
                "{} lacks trial {}; finish it with `trials --resume --out {}`",
                dir.display(),
                spec.stem(),
                dir.display()
            )
        })?;
        done.push(result);
    }
    let settings = RunSettings {
        shard: None,
        ..first.clone()
    };
    write_run_settings(&args.out, &settings)?;
    for result in &done {
        trials::write_trial_json(&args.out, result)
            .with_context(|| format!("writing trial results to {}", args.out.display()))?;
    }
    write_tables(&args.out, &plan, &settings, &done, &[])
}

/// The results folder and the suite to fly: from the flags, or from `run.json` on resume.
fn settings(args: &Args) -> anyhow::Result<(PathBuf, RunSettings)> {
    if args.resume {
        let Some(out) = args.out.clone() else {
            bail!("--resume needs --out DIR: the folder of the run to finish");
        };
        let settings = read_run_settings(&out)?;
        return Ok((out, settings));
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::timestamped_dir("results", "run"));
    ensure_empty(&out)?;
    let mut policies = args.policies.clone();
    if policies.is_empty() {
        policies.extend(BUNDLED_POLICIES.map(String::from));
    }
    let maps = if args.maps.is_empty() && args.suites.is_empty() {
        TEST_MAPS.map(PathBuf::from).to_vec()
    } else {
        args.maps.clone()
    };
    let settings = RunSettings {
        renderer: args.renderer,
        shard: args.shard,
        ..RunSettings::new(policies, maps, args.trials, args.seed, args.suites.clone())
    };
    Ok((out, settings))
}

fn renderer(arg: RendererArg, scenes: &[Arc<Scene>]) -> anyhow::Result<Option<RendererKind>> {
    Ok(match arg {
        RendererArg::Cpu => Some(RendererKind::Cpu),
        RendererArg::None => None,
        #[cfg(feature = "render")]
        RendererArg::Gpu => {
            // Fail here, once and clearly, rather than in every trial.
            crate::render::gpu::GpuRenderer::new(&crate::scene::view::RenderWorld::new(
                &scenes[0], 0,
            ))?;
            Some(RendererKind::Gpu)
        }
        #[cfg(not(feature = "render"))]
        RendererArg::Gpu => {
            let _ = scenes;
            bail!(
                "--renderer gpu: this build has no GPU renderer; rebuild with `--features render` \
                 or use --renderer cpu (the same shading model)"
            )
        }
    })
}

/// A trial's result from an earlier, interrupted run, if it finished.
fn read_finished(out: &Path, spec: &TrialSpec) -> Option<TrialResult> {
    let path = out.join("trials").join(format!("{}.json", spec.stem()));
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<TrialResult>(&text)
        .ok()
        .filter(|r| r.policy == spec.policy && r.seed == spec.seed && r.map == spec.scene.name)
}
