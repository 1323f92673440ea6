//! Headless trials: one episode per (policy, map, trial) on `MinimalPlugins`, time stepped
//! by hand, optionally in parallel; results written as they finish and summarised like the
//! thesis's Tables 7 and 8.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use serde::{Deserialize, Serialize};

use crate::SimPlugin;
use crate::components::camera::CameraConfig;
use crate::components::drone::Drone;
use crate::components::episode::{Episode, EpisodeSeed, TrajectoryPoint};
use crate::components::policy::{Pilot, PolicyError, PolicyRegistry};
use crate::scene::Scene;
use crate::systems::camera::CameraPlugin;
use crate::vocab::{Outcome, RendererKind};

/// Physics steps run per `App::update` in headless trials: one simulated second at 60 Hz.
/// Steps after an episode ends are no-ops, so this only trades latency for overhead.
pub const STEPS_PER_UPDATE: u32 = 60;

/// Adds plugins (user policies, say) to every trial app.
pub type AppExtension = dyn Fn(&mut App) + Send + Sync;

/// How trials see: the drone camera's renderer, and whether frames are dumped.
#[derive(Debug, Clone, Default)]
pub struct TrialOptions {
    /// Renderer of the drone camera; `None` flies without a camera (faster, for policies
    /// that do not look).
    pub renderer: Option<RendererKind>,
    /// When set, each trial writes its frames and a contact sheet to
    /// `DIR/<policy>__<map>__<trial>/`.
    pub dump_frames: Option<PathBuf>,
}

/// Builds the headless app of one episode: the scene spawned, the drone's start jittered by
/// `seed`, no policy attached yet. Each `update` runs [`STEPS_PER_UPDATE`] physics steps.
pub fn trial_app(
    scene: &Scene,
    seed: u64,
    camera: Option<CameraConfig>,
    extend: &AppExtension,
) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, SimPlugin::default()))
        .insert_resource(scene.clone())
        .insert_resource(EpisodeSeed(seed))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(STEPS_PER_UPDATE));
    if let Some(config) = camera {
        app.insert_resource(config).add_plugins(CameraPlugin);
    }
    extend(&mut app);
    // One update is one simulated second; the default 250 ms cap would drop steps.
    app.world_mut()
        .resource_mut::<Time<Virtual>>()
        .set_max_delta(Duration::from_secs(3600));
    app.finish();
    app.cleanup();
    // Runs Startup (spawns the scene) and no fixed step yet.
    app.update();
    app
}

/// Puts `policy` in charge of the app's drone.
pub fn attach_pilot(app: &mut App, policy: Box<dyn crate::policy::Policy>) {
    let world = app.world_mut();
    let drone = world
        .query_filtered::<Entity, With<Drone>>()
        .single(world)
        .expect("a trial app spawns exactly one drone");
    world.entity_mut(drone).insert(Pilot(policy));
}

/// Steps the app until the episode has an outcome; the scene's timeout bounds the loop.
pub fn run_episode(app: &mut App) -> Episode {
    while app.world().resource::<Episode>().is_running() {
        app.update();
    }
    app.world().resource::<Episode>().clone()
}

/// One trial to run.
#[derive(Debug, Clone)]
pub struct TrialSpec {
    /// The map.
    pub scene: Arc<Scene>,
    /// Trial number on this map, from 0.
    pub trial: u32,
    /// Seed of the start jitter.
    pub seed: u64,
    /// `NAME[:ARG]` as given to `--policy`.
    pub policy: String,
    /// Set on the trials of a [`Suite`]: the generator seed `scene`'s layout was drawn with
    /// (equal to `seed`). `None` on a map, whose trials all fly its one layout.
    pub layout_seed: Option<u64>,
}

impl TrialSpec {
    /// File-system-safe `<policy>__<map>__<trial>`, naming the trial's files.
    pub fn stem(&self) -> String {
        trial_stem(&self.policy, &self.scene.name, self.trial)
    }
}

fn trial_stem(policy: &str, map: &str, trial: u32) -> String {
    format!("{}__{}__{trial:03}", file_stem(policy), file_stem(map))
}

/// What one trial produced: the thesis's per-trial measures and the 15 Hz trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Scene name.
    pub map: String,
    /// Trial number on this map, from 0.
    pub trial: u32,
    /// Seed of the start jitter.
    pub seed: u64,
    /// `NAME[:ARG]` of the policy.
    pub policy: String,
    /// Renderer of the drone camera, if it had one.
    pub renderer: Option<RendererKind>,
    /// How it ended.
    pub outcome: Outcome,
    /// Farthest point reached along the map, metres (clamped to 0 – map length).
    pub farthest_x: f32,
    /// Simulated duration, seconds.
    pub time_s: f64,
    /// Smallest clearance to any obstacle or wall, metres.
    pub min_clearance: f32,
    /// The generator seed of the layout flown, on a suite's trials; absent on a map's (and in
    /// results written before suites).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout_seed: Option<u64>,
    /// Pose and command at every decision tick, then at the end.
    pub trajectory: Vec<TrajectoryPoint>,
}

/// Why a trial produced no result.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The policy could not be built.
    #[error(transparent)]
    Policy(#[from] PolicyError),
    /// The policy (or the simulation) panicked mid-trial.
    #[error("trial stopped by a panic: {0}")]
    Panicked(String),
}

/// Runs one trial to its end.
pub fn run_trial(
    spec: &TrialSpec,
    options: &TrialOptions,
    extend: &AppExtension,
) -> Result<TrialResult, TrialError> {
    let camera = options.renderer.map(|renderer| CameraConfig {
        renderer,
        dump_dir: options
            .dump_frames
            .as_ref()
            .map(|root| root.join(spec.stem())),
    });
    let mut app = trial_app(&spec.scene, spec.seed, camera, extend);
    let policy = app
        .world()
        .resource::<PolicyRegistry>()
        .create(&spec.policy)?;
    attach_pilot(&mut app, policy);
    let episode = run_episode(&mut app);
    Ok(TrialResult {
        map: spec.scene.name.clone(),
        trial: spec.trial,
        seed: spec.seed,
        policy: spec.policy.clone(),
        renderer: options.renderer,
        outcome: episode
            .outcome
            .expect("run_episode returns only ended episodes"),
        farthest_x: episode.farthest_x.clamp(0.0, spec.scene.length),
        time_s: episode.time_s,
        min_clearance: episode.min_clearance,
        layout_seed: spec.layout_seed,
        trajectory: episode.trajectory,
    })
}

/// Runs every spec on `jobs` threads, each trial in its own app, and calls `on_done` on the
/// calling thread as each finishes. Returns results in the order of `specs`; they do not
/// depend on `jobs`.
pub fn run_trials(
    specs: &[TrialSpec],
    jobs: usize,
    options: &TrialOptions,
    extend: &AppExtension,
    mut on_done: impl FnMut(&TrialSpec, &Result<TrialResult, TrialError>),
) -> Vec<Result<TrialResult, TrialError>> {
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel();
    let mut slots: Vec<Option<Result<TrialResult, TrialError>>> =
        specs.iter().map(|_| None).collect();
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, specs.len().max(1)) {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(spec) = specs.get(i) else { break };
                    // A failing policy costs its own trial, not the suite.
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_trial(spec, options, extend)
                    }))
                    .unwrap_or_else(|panic| {
                        let message = panic
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_else(|| "unknown cause".into());
                        Err(TrialError::Panicked(message))
                    });
                    if tx.send((i, result)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (i, result) in rx {
            on_done(&specs[i], &result);
            slots[i] = Some(result);
        }
    });
    slots
        .into_iter()
        .map(|r| r.expect("every spec is run exactly once"))
        .collect()
}

/// The trials of a run on maps: every policy on every map, `trials` each, seeds `seed..`.
/// Trial i uses seed `seed + i` on every map and for every policy, so policies are compared
/// from the same starts.
pub fn suite(scenes: &[Arc<Scene>], policies: &[String], trials: u32, seed: u64) -> Vec<TrialSpec> {
    let mut specs = Vec::new();
    for policy in policies {
        for scene in scenes {
            for trial in 0..trials {
                specs.push(TrialSpec {
                    scene: scene.clone(),
                    trial,
                    seed: seed.wrapping_add(trial as u64),
                    policy: policy.clone(),
                    layout_seed: None,
                });
            }
        }
    }
    specs
}

/// A suite of generated layouts: a generator scene flown on `layouts` layouts, one trial
/// each. Layout i is drawn with generator seed `first_seed + i` (the scene's own
/// `generator.seed` is the first), and its trial starts with the jitter of the same seed, as
/// `record` draws an episode. Its success is a share of layouts, not of starts of one layout.
#[derive(Debug, Clone)]
pub struct Suite {
    /// The generator scene; its name names the suite in reports.
    pub scene: Arc<Scene>,
    /// Layouts flown.
    pub layouts: u32,
}

impl Suite {
    /// A suite of `layouts` layouts of `scene`, which must have a generator.
    pub fn new(scene: Arc<Scene>, layouts: u32) -> Result<Self, String> {
        if scene.generator.is_none() {
            return Err(format!(
                "scene `{}` has no generator: a suite draws its layouts from one",
                scene.name
            ));
        }
        Ok(Self { scene, layouts })
    }

    /// The generator seed of layout 0.
    pub fn first_seed(&self) -> u64 {
        self.scene
            .generator
            .as_ref()
            .expect("Suite::new checks for a generator")
            .seed
    }

    /// The generator seed (and start seed) of layout i.
    pub fn seed(&self, i: u32) -> u64 {
        self.first_seed().wrapping_add(i as u64)
    }

    /// Layout i of the suite, drawn.
    pub fn layout(&self, i: u32) -> Arc<Scene> {
        Arc::new(self.scene.with_generator_seed(self.seed(i)))
    }

    /// Every policy on every layout, one trial each, policies in the outer loop as
    /// [`suite`] orders them.
    pub fn trials(&self, policies: &[String]) -> Vec<TrialSpec> {
        let layouts: Vec<Arc<Scene>> = (0..self.layouts).map(|i| self.layout(i)).collect();
        let mut specs = Vec::new();
        for policy in policies {
            for (i, scene) in (0..).zip(&layouts) {
                specs.push(TrialSpec {
                    scene: scene.clone(),
                    trial: i,
                    seed: self.seed(i),
                    policy: policy.clone(),
                    layout_seed: Some(self.seed(i)),
                });
            }
        }
        specs
    }
}

/// The code a run was made with: the crate version and the commit it was built from.
pub fn code_version() -> String {
    format!("{} ({})", env!("CARGO_PKG_VERSION"), env!("KESTREL_COMMIT"))
}

/// One of `count` disjoint parts of a run (`--shard INDEX/COUNT`, INDEX from 0): the trials
/// (or recorded episodes) whose position k in the run has k mod COUNT = INDEX.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This part, 0 ≤ index < count.
    pub index: u32,
    /// Parts in all.
    pub count: u32,
}

impl Shard {
    /// The whole run, in one part.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Whether position `k` of the run belongs to this part.
    pub fn takes(self, k: usize) -> bool {
        k % self.count as usize == self.index as usize
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not INDEX/COUNT with 0 ≤ INDEX < COUNT (e.g. 0/3)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// File-system-safe form of a policy spec such as `3dcnn:runs/a`: every character but ASCII
/// letters, digits and `-` becomes `_`.
pub fn file_stem(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes one trial as `DIR/trials/<policy>__<map>__<trial>.json`, atomically.
pub fn write_trial_json(dir: &Path, result: &TrialResult) -> std::io::Result<PathBuf> {
    let folder = dir.join("trials");
    std::fs::create_dir_all(&folder)?;
    let path = folder.join(format!(
        "{}.json",
        trial_stem(&result.policy, &result.map, result.trial)
    ));
    let json = serde_json::to_string(result).map_err(std::io::Error::other)?;
    // Whole or absent, so an interrupted run resumes from whole results only.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, json)?;
    std::fs::rename(&tmp, &path)?;
    Ok(path)
}

/// Every trial result of a run folder, `DIR/trials/*.json`, in file-name order. A file
/// that does not parse is an error naming it.
pub fn read_results(dir: &Path) -> Result<Vec<TrialResult>, String> {
    let folder = dir.join("trials");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&folder)
        .map_err(|e| format!("{}: {e}", folder.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    paths
        .iter()
        .map(|path| {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            serde_json::from_str(&text)
                .map_err(|e| format!("{}: not a trial result: {e}", path.display()))
        })
        .collect()
}

/// One row per trial, without the trajectory: `DIR/trials.csv`.
pub fn write_trials_csv(dir: &Path, results: &[TrialResult]) -> std::io::Result<()> {
    let mut csv = String::from(
        "policy,map,trial,seed,renderer,outcome,farthest_x_m,time_s,min_clearance_m\n",
    );
    for r in results {
        writeln!(
            csv,
            "{},{},{},{},{},{},{:.3},{:.4},{:.4}",
            r.policy,
            r.map,
            r.trial,
            r.seed,
            r.renderer.map_or("none", RendererKind::as_str),
            r.outcome.as_str(),
            r.farthest_x,
            r.time_s,
            r.min_clearance
        )
        .expect("writing to a String cannot fail");
    }
    std::fs::write(dir.join("trials.csv"), csv)
}

/// Success counts and farthest points of one policy on one map.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Trials that reached the goal.
    pub successes: usize,
    /// Trials that ended in a collision.
    pub collisions: usize,
    /// Trials that timed out.
    pub timeouts: usize,
    /// Trials that left the corridor.
    pub out_of_bounds: usize,
    /// Mean farthest point, metres.
    pub mean_farthest_x: f32,
}

impl Cell {
    /// Trials in the cell.
    pub fn trials(&self) -> usize {
        self.successes + self.collisions + self.timeouts + self.out_of_bounds
    }

    /// Successes over trials, 0–1.
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.trials().max(1) as f64
    }

    /// 95% Wilson score interval of the success rate, 0–1: honest at 10 trials, where the
    /// normal approximation gives intervals outside 0–1. On a map it is an interval over
    /// starts of that one layout; on a suite, over layouts (one trial each).
    pub fn success_interval(&self) -> (f64, f64) {
        wilson_interval(self.successes, self.trials())
    }
}

/// 95% Wilson score interval for `successes` out of `n`, 0–1; (0, 1) when `n` is 0.
pub fn wilson_interval(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.959_964f64, n as f64, successes as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Policy × map table of a run, in first-seen order of policies and maps (a suite is one
/// column, like a map).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Row labels.
    pub policies: Vec<String>,
    /// Column labels: map and suite names.
    pub maps: Vec<String>,
    /// Per column: whether it is a suite of generated layouts (its trials carry a layout
    /// seed) rather than one map.
    pub suites: Vec<bool>,
    /// `cells[policy][map]`; `None` where no trial of that pair finished.
    pub cells: Vec<Vec<Option<Cell>>>,
}

impl Summary {
    /// Tallies finished trials.
    pub fn new(results: &[TrialResult]) -> Self {
        let mut policies: Vec<String> = Vec::new();
        let mut maps: Vec<String> = Vec::new();
        for r in results {
            if !policies.contains(&r.policy) {
                policies.push(r.policy.clone());
            }
            if !maps.contains(&r.map) {
                maps.push(r.map.clone());
            }
        }
        let suites = maps
            .iter()
            .map(|m| {
                results
                    .iter()
                    .any(|r| &r.map == m && r.layout_seed.is_some())
            })
            .collect();
        let cells = policies
            .iter()
            .map(|p| {
                maps.iter()
                    .map(|m| {
                        let rs: Vec<_> = results
                            .iter()
                            .filter(|r| &r.policy == p && &r.map == m)
                            .collect();
                        let count = |o| rs.iter().filter(|r| r.outcome == o).count();
                        (!rs.is_empty()).then(|| Cell {
                            successes: count(Outcome::Success),
                            collisions: count(Outcome::Collision),
                            timeouts: count(Outcome::Timeout),
                            out_of_bounds: count(Outcome::OutOfBounds),
                            mean_farthest_x: rs.iter().map(|r| r.farthest_x).sum::<f32>()
                                / rs.len() as f32,
                        })
                    })
                    .collect()
            })
            .collect();
        Self {
            policies,
            maps,
            suites,
            cells,
        }
    }

    /// The cell of `policy` on `map`, if any of its trials finished.
    pub fn cell(&self, policy: &str, map: &str) -> Option<&Cell> {
        let p = self.policies.iter().position(|x| x == policy)?;
        let m = self.maps.iter().position(|x| x == map)?;
        self.cells[p][m].as_ref()
    }

    /// The tables as Markdown. Maps: success rate (the thesis's Table 7) with intervals over
    /// starts of one layout, and mean farthest point (Table 8). Suites: success over
    /// layouts, and mean farthest point.
    pub fn to_markdown(&self) -> String {
        let maps: Vec<usize> = (0..self.maps.len()).filter(|&m| !self.suites[m]).collect();
        let suites: Vec<usize> = (0..self.maps.len()).filter(|&m| self.suites[m]).collect();
        let success = |c: &Cell| {
            let (lo, hi) = c.success_interval();
            format!(
                "{:.0}% ({}/{}) [{:.0}–{:.0}]",
                100.0 * c.success_rate(),
                c.successes,
                c.trials(),
                100.0 * lo,
                100.0 * hi
            )
        };
        let farthest = |c: &Cell| format!("{:.2}", c.mean_farthest_x);
        let mut out = String::new();
        if !maps.is_empty() {
            self.table(
                &mut out,
                "Success rate (thesis Table 7): successes / trials [95% Wilson interval over \
                 starts of one layout]",
                &maps,
                &success,
            );
            self.table(
                &mut out,
                "Mean farthest point along x, m (thesis Table 8)",
                &maps,
                &farthest,
            );
        }
        if !suites.is_empty() {
            self.table(
                &mut out,
                "Success on suites of generated layouts, one trial each: successes / layouts \
                 [95% Wilson interval over layouts]",
                &suites,
                &success,
            );
            self.table(
                &mut out,
                "Mean farthest point along x on the suites, m",
                &suites,
                &farthest,
            );
        }
        out
    }

    /// One Markdown table of `columns`, a row per policy, each cell written by `cell`.
    fn table(
        &self,
        out: &mut String,
        title: &str,
        columns: &[usize],
        cell: &dyn Fn(&Cell) -> String,
    ) {
        writeln!(out, "{title}\n").ok();
        write!(out, "| policy |").ok();
        for &m in columns {
            write!(out, " {} |", self.maps[m]).ok();
        }
        write!(out, "\n|---|").ok();
        for _ in columns {
            write!(out, "---:|").ok();
        }
        writeln!(out).ok();
        for (p, row) in self.policies.iter().zip(&self.cells) {
            write!(out, "| {p} |").ok();
            for &m in columns {
                let text = row[m].as_ref().map_or_else(|| "–".to_owned(), cell);
                write!(out, " {text} |").ok();
            }
            writeln!(out).ok();
        }
        writeln!(out).ok();
    }
}
