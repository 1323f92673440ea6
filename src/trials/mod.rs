//! Headless trials: one episode per (policy, map, trial) on `MinimalPlugins`, time stepped
//! by hand, optionally in parallel; results written as they finish and summarised like the
//! thesis's Tables 7 and 8.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use serde::{Deserialize, Serialize};

mod files;
mod shard;
mod summary;

pub(crate) use files::trial_stem;
pub use files::{file_stem, read_results, write_trial_json, write_trials_csv};
pub use shard::Shard;
pub use summary::{Cell, Summary, wilson_interval};

use crate::SimPlugin;
use crate::components::camera::CameraConfig;
use crate::components::drone::Drone;
use crate::components::episode::{Episode, EpisodeSeed, TrajectoryPoint};
use crate::components::policy::{Pilot, PolicyError, PolicyRegistry};
use crate::policy::explained::{ExplainLog, Explained, write_explanations};
use crate::scene::{Obstacle, Scene};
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
    /// When set, each trial of a policy that explains its decisions (a learned one) writes
    /// them to `DIR/<policy>__<map>__<trial>/` ([`crate::policy::explained`]).
    pub explain: Option<ExplainOptions>,
}

/// Where trials write their explanations, and which decisions they explain
/// (`trials --explain`).
#[derive(Debug, Clone)]
pub struct ExplainOptions {
    /// Each trial writes to `dir/<policy>__<map>__<trial>/`.
    pub dir: PathBuf,
    /// Every `every`-th decision is explained from the first (1: all), and every decision of
    /// a failed flight's last [`crate::policy::explained::TAIL_S`] seconds.
    pub every: usize,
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
    app.add_plugins((MinimalPlugins, SimPlugin::default().with_camera(camera)))
        .insert_resource(scene.clone())
        .insert_resource(EpisodeSeed(seed))
        .insert_resource(TimeUpdateStrategy::FixedTimesteps(STEPS_PER_UPDATE));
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
    /// The generated layout flown, on a suite's trials, so that a flight can be drawn and
    /// its collisions placed without the generator; absent on a map's (its scene file holds
    /// it) and in results written before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<Layout>,
    /// Pose and command at every decision tick, then at the end.
    pub trajectory: Vec<TrajectoryPoint>,
}

/// A generated layout as flown: the corridor's width (drawn per layout by a `width_range`)
/// and every obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// Distance between the side walls, metres.
    pub width: f32,
    /// The hand-placed obstacles, then the generated ones.
    pub obstacles: Vec<Obstacle>,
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
    /// Its explanations could not be written (`--explain`).
    #[error("writing explanations: {0}")]
    Explain(String),
}

/// Runs one trial to its end.
///
/// ```
/// use std::sync::Arc;
/// use kestrel::scene::Scene;
/// use kestrel::trials::{TrialOptions, TrialSpec, run_trial};
///
/// // The scripted expert on test_1 from start seed 0, without a camera.
/// let spec = TrialSpec {
///     scene: Arc::new(Scene::load("scenes/test_1.ron")?),
///     trial: 0,
///     seed: 0,
///     policy: "expert".into(),
///     layout_seed: None,
/// };
/// let result = run_trial(&spec, &TrialOptions::default(), &|_| {})?;
/// assert_eq!(result.outcome.as_str(), "success");
/// assert!(result.farthest_x >= 24.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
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
    let log = ExplainLog::default();
    let policy = match &options.explain {
        Some(explain) => Box::new(Explained::new(policy, log.clone(), explain.every)),
        None => policy,
    };
    attach_pilot(&mut app, policy);
    let episode = run_episode(&mut app);
    let outcome = episode
        .outcome
        .expect("run_episode returns only ended episodes");
    if let Some(ExplainOptions { dir: root, .. }) = &options.explain {
        let world = app.world_mut();
        for mut pilot in world.query::<&mut Pilot>().iter_mut(world) {
            pilot.0.finish_explaining(outcome != Outcome::Success);
        }
        let log = log.lock().expect("the flight is over");
        write_explanations(&root.join(spec.stem()), &log).map_err(TrialError::Explain)?;
    }
    Ok(TrialResult {
        map: spec.scene.name.clone(),
        trial: spec.trial,
        seed: spec.seed,
        policy: spec.policy.clone(),
        renderer: options.renderer,
        outcome,
        farthest_x: episode.farthest_x.clamp(0.0, spec.scene.length),
        time_s: episode.time_s,
        min_clearance: episode.min_clearance,
        layout_seed: spec.layout_seed,
        layout: spec.layout_seed.map(|_| Layout {
            width: spec.scene.width,
            obstacles: spec.scene.layout.clone(),
        }),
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
    let jobs = jobs.clamp(1, specs.len().max(1));
    // Each job decides on a rayon pool of its own, its share of the cores: a learned policy's
    // kernels then split their work within the job's threads, instead of handing each small
    // convolution to the global pool and waiting for it (and the results do not change:
    // the kernels' tasks write disjoint outputs).
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pool = || {
        rayon::ThreadPoolBuilder::new()
            .num_threads((cores / jobs).max(1))
            .build()
            .expect("a rayon pool starts")
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                pool().install(|| {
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
                })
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
