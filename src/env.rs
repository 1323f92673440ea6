//! Episodes driven one decision at a time from outside the simulation loop, for learners that
//! own their loop (the Gymnasium environment in `python/`).
//!
//! An [`Env`]'s episode runs on its own thread in the same app a trial builds
//! ([`crate::trials::trial_app`]). At each 15 Hz decision tick its pilot hands a [`Tick`]
//! over and waits for the command to fly, so a command sequence flies here exactly the
//! trajectory it flies when a Rust policy chooses it. [`step_all`] steps many environments at
//! once, each on its own thread, and [`advance_all`] also resets the ended ones meanwhile.

use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use bevy::ecs::system::RunSystemOnce;
use bevy::prelude::*;

use crate::SimSystems;
use crate::components::camera::{CameraConfig, DroneCamera, Frames};
use crate::components::drone::{Drone, heading};
use crate::components::episode::{Episode, SimClock};
use crate::learn::data::clip_frames;
use crate::policy::{CameraSpec, Observation, Policy, Pose};
use crate::scene::Scene;
use crate::trials::{AppExtension, attach_pilot, trial_app};
use crate::vocab::{
    Command, FRAMES_KEPT, Frame, FrameHistory, HEIGHT, HISTORY_LEN, Outcome, RendererKind, WIDTH,
};

/// Reward lost on a collision or on leaving the corridor, on top of the progress reward
/// (metres-equivalent).
pub const COLLISION_PENALTY: f32 = 10.0;

/// The state of an episode at a decision tick, or where it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    /// Simulated time since the episode began, seconds.
    pub time_s: f64,
    /// Where the drone is.
    pub pose: Pose,
    /// Yaw rate, radians per second (positive = turning left).
    pub yaw_rate: f32,
    /// The camera's latest frame; `None` when the drone has no camera. At the end of an
    /// episode: the last frame.
    pub frame: Option<Frame>,
    /// Distance between the drone's body and the nearest obstacle or wall now, metres.
    pub clearance: f32,
    /// Smallest clearance so far, metres.
    pub min_clearance: f32,
    /// Largest x the drone's centre has reached, metres (clamped to 0 – map length).
    pub farthest_x: f32,
    /// How the episode ended; `None` while it runs.
    pub outcome: Option<Outcome>,
}

/// What one [`Env::step`] returns, in Gymnasium's terms.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Progress along x since the previous tick, metres, less [`COLLISION_PENALTY`] on a
    /// collision or on leaving the corridor.
    pub reward: f32,
    /// The episode ended by collision, by leaving the corridor, or by success.
    pub terminated: bool,
    /// The episode ended by running out of time.
    pub truncated: bool,
}

/// Why an environment could not do what was asked.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// `step` before the first `reset`.
    #[error("the environment has no episode: call reset first")]
    NotReset,
    /// `step` after the episode ended.
    #[error("the episode has ended ({0}): call reset to start a new one")]
    Ended(&'static str),
    /// The policy asked for cannot fly with this environment's camera.
    #[error("{0}")]
    Camera(String),
    /// The simulation thread panicked.
    #[error("the simulation stopped: {0}")]
    Panicked(String),
}

/// One environment: a map, a camera, and at most one running episode.
pub struct Env {
    scene: Arc<Scene>,
    renderer: Option<RendererKind>,
    extend: Arc<AppExtension>,
    fresh_layouts: bool,
    sim: Option<Sim>,
    tick: Option<Tick>,
    frames: FrameHistory,
}

impl Env {
    /// An environment on `scene` whose drone camera uses `renderer` (`None`: no camera).
    pub fn new(scene: Scene, renderer: Option<RendererKind>) -> Self {
        Self {
            scene: Arc::new(scene),
            renderer,
            extend: Arc::new(|_: &mut App| {}),
            fresh_layouts: false,
            sim: None,
            tick: None,
            frames: FrameHistory::new(),
        }
    }

    /// Adds plugins to every episode's app, as trials' `extend` does (a user's systems, say;
    /// policies need none: [`Env::ask`] takes the policy itself).
    pub fn with_extension(mut self, extend: Arc<AppExtension>) -> Self {
        self.extend = extend;
        self
    }

    /// With `fresh`, a generator scene gets a new layout at every reset, drawn from the
    /// episode's seed as `record` does; without it (the default), every episode flies the
    /// file's layout, as trials do.
    pub fn with_fresh_layouts(mut self, fresh: bool) -> Self {
        self.fresh_layouts = fresh;
        self
    }

    /// The map (as loaded; a fresh layout is drawn from it at each reset).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The camera this environment's policies see through.
    pub fn camera(&self) -> CameraSpec {
        CameraSpec {
            renderer: self.renderer,
            width: WIDTH,
            height: HEIGHT,
            history: FRAMES_KEPT,
        }
    }

    /// Starts a new episode whose start jitter comes from `seed` (as a trial's does) and
    /// runs it to its first decision tick. Drops any running episode.
    pub fn reset(&mut self, seed: u64) -> Result<&Tick, EnvError> {
        self.begin_reset(seed);
        self.finish()?;
        Ok(self.tick.as_ref().expect("finish stores the tick"))
    }

    /// Flies `command` until the next decision tick or the end of the episode.
    pub fn step(&mut self, command: Command) -> Result<Step, EnvError> {
        self.send(Request::Fly(command))?;
        self.finish()
    }

    /// The current tick: after `reset` or the last `step`.
    pub fn tick(&self) -> Option<&Tick> {
        self.tick.as_ref()
    }

    /// The last [`HISTORY_LEN`] frames, oldest first, as one buffer of
    /// `HISTORY_LEN × HEIGHT × WIDTH` gray levels; early in an episode the oldest frame is
    /// repeated in front, as the learned policies pad their clips. Empty without a camera.
    pub fn frame_stack(&self) -> Vec<u8> {
        let held: Vec<&Frame> = self.frames.frames().collect();
        if held.is_empty() {
            return Vec::new();
        }
        clip_frames(held.len() - 1, HISTORY_LEN)
            .flat_map(|i| held[i].pixels.iter().copied())
            .collect()
    }

    /// Asks `policy` what it would fly now, on the very observation a trial would give it
    /// (privileged geometry included, for the scripted experts). Returns the command and the
    /// policy, whose state has advanced by one decision; flying it is up to the caller.
    pub fn ask(&mut self, policy: Box<dyn Policy>) -> Result<(Command, Box<dyn Policy>), EnvError> {
        policy
            .check_camera(&self.camera())
            .map_err(EnvError::Camera)?;
        self.send(Request::Ask(policy))?;
        match self.receive()? {
            Reply::Asked(command, policy) => Ok((command, policy)),
            Reply::Tick(_) => unreachable!("a waiting pilot answers a question with its answer"),
        }
    }

    fn begin_reset(&mut self, seed: u64) {
        self.sim = None;
        self.tick = None;
        self.frames = FrameHistory::new();
        let scene = if self.fresh_layouts && self.scene.generator.is_some() {
            Arc::new(self.scene.with_generator_seed(seed))
        } else {
            self.scene.clone()
        };
        self.sim = Some(Sim::spawn(scene, seed, self.renderer, self.extend.clone()));
    }

    fn send(&mut self, request: Request) -> Result<(), EnvError> {
        let tick = self.tick.as_ref().ok_or(EnvError::NotReset)?;
        if let Some(outcome) = tick.outcome {
            return Err(EnvError::Ended(outcome.as_str()));
        }
        let sim = self.sim.as_mut().ok_or(EnvError::NotReset)?;
        if sim
            .requests
            .as_ref()
            .is_none_or(|r| r.send(request).is_err())
        {
            return Err(EnvError::Panicked(sim.join()));
        }
        Ok(())
    }

    fn receive(&mut self) -> Result<Reply, EnvError> {
        let sim = self.sim.as_mut().ok_or(EnvError::NotReset)?;
        sim.replies
            .recv()
            .map_err(|_| EnvError::Panicked(sim.join()))
    }

    /// Waits for the next tick and scores the step that led to it.
    fn finish(&mut self) -> Result<Step, EnvError> {
        let Reply::Tick(tick) = self.receive()? else {
            unreachable!("a flying pilot replies with its next tick")
        };
        let previous_x = self.tick.as_ref().map_or(tick.pose.x, |t| t.pose.x);
        let failed = matches!(
            tick.outcome,
            Some(Outcome::Collision | Outcome::OutOfBounds)
        );
        let step = Step {
            reward: tick.pose.x - previous_x - if failed { COLLISION_PENALTY } else { 0.0 },
            terminated: matches!(
                tick.outcome,
                Some(Outcome::Collision | Outcome::OutOfBounds | Outcome::Success)
            ),
            truncated: tick.outcome == Some(Outcome::Timeout),
        };
        if let Some(frame) = tick.frame.as_ref().filter(|_| tick.outcome.is_none()) {
            self.frames.push(frame.clone());
        }
        if tick.outcome.is_some() {
            self.sim = None;
        }
        self.tick = Some(tick);
        Ok(step)
    }
}

/// What [`advance_all`] does with one environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Advance {
    /// Fly this command until the next decision tick.
    Fly(Command),
    /// Start a new episode with this seed ([`Env::reset`]'s); its step scores nothing.
    Reset(u64),
    /// Leave it as it is.
    Stay,
}

/// Advances every environment as `advances` says, all at once, each on its own simulation
/// thread: an environment whose episode ended starts its next one while the others fly.
/// Gives each environment's step, or `None` where it stayed.
pub fn advance_all(envs: &mut [Env], advances: &[Advance]) -> Vec<Option<Result<Step, EnvError>>> {
    assert_eq!(envs.len(), advances.len(), "one advance per environment");
    let sent: Vec<Option<Result<(), EnvError>>> = envs
        .iter_mut()
        .zip(advances)
        .map(|(env, advance)| match *advance {
            Advance::Fly(c) => Some(env.send(Request::Fly(c))),
            Advance::Reset(seed) => {
                env.begin_reset(seed);
                Some(Ok(()))
            }
            Advance::Stay => None,
        })
        .collect();
    envs.iter_mut()
        .zip(sent)
        .map(|(env, sent)| sent.map(|sent| sent.and_then(|()| env.finish())))
        .collect()
}

/// Steps every environment given a command by it, all at once, each on its own simulation
/// thread; `None` leaves that environment as it is (and gives `None`).
pub fn step_all(
    envs: &mut [Env],
    commands: &[Option<Command>],
) -> Vec<Option<Result<Step, EnvError>>> {
    let advances: Vec<Advance> = commands
        .iter()
        .map(|c| c.map_or(Advance::Stay, Advance::Fly))
        .collect();
    advance_all(envs, &advances)
}

/// Resets every environment at once, environment i with `seeds[i]`.
pub fn reset_all(envs: &mut [Env], seeds: &[u64]) -> Vec<Result<(), EnvError>> {
    assert_eq!(envs.len(), seeds.len(), "one seed per environment");
    for (env, &seed) in envs.iter_mut().zip(seeds) {
        env.begin_reset(seed);
    }
    envs.iter_mut()
        .map(|env| env.finish().map(|_| ()))
        .collect()
}

enum Request {
    Fly(Command),
    Ask(Box<dyn Policy>),
}

enum Reply {
    Tick(Tick),
    Asked(Command, Box<dyn Policy>),
}

/// A running episode: its thread and both ends of the conversation with its pilot.
struct Sim {
    requests: Option<Sender<Request>>,
    replies: Receiver<Reply>,
    thread: Option<JoinHandle<()>>,
}

impl Sim {
    fn spawn(
        scene: Arc<Scene>,
        seed: u64,
        renderer: Option<RendererKind>,
        extend: Arc<AppExtension>,
    ) -> Self {
        let (requests, waiting) = channel();
        let (answer, replies) = channel();
        let thread = std::thread::Builder::new()
            .name("kestrel-env".into())
            .spawn(move || fly(&scene, seed, renderer, extend, waiting, answer))
            .expect("the OS can start a thread");
        Self {
            requests: Some(requests),
            replies,
            thread: Some(thread),
        }
    }

    /// Waits for the thread and returns its panic message.
    fn join(&mut self) -> String {
        self.requests = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Err(panic)) => panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic without a message".into()),
            _ => "the simulation thread ended".into(),
        }
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        // The pilot sees the closed channel, lets the episode go, and the thread returns.
        self.requests = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The tick being handed over, filled after the camera has captured.
#[derive(Resource, Clone, Default)]
struct Pending(Arc<Mutex<Option<Tick>>>);

/// Runs one episode: hands each tick to the caller, flies what comes back.
fn fly(
    scene: &Scene,
    seed: u64,
    renderer: Option<RendererKind>,
    extend: Arc<AppExtension>,
    requests: Receiver<Request>,
    replies: Sender<Reply>,
) {
    let pending = Pending::default();
    let camera = renderer.map(|renderer| CameraConfig {
        renderer,
        dump_dir: None,
    });
    let resource = pending.clone();
    let mut app = trial_app(scene, seed, camera, &move |app: &mut App| {
        extend(app);
        app.insert_resource(resource.clone()).add_systems(
            FixedUpdate,
            take_tick
                .after(SimSystems::Sense)
                .before(SimSystems::Decide)
                .run_if(crate::systems::episode::running),
        );
    });
    let left = Arc::new(std::sync::atomic::AtomicBool::new(false));
    attach_pilot(
        &mut app,
        Box::new(Handoff {
            pending: pending.0,
            requests: Mutex::new(requests),
            replies: replies.clone(),
            left: left.clone(),
        }),
    );
    let running = |app: &App| app.world().resource::<Episode>().is_running();
    while running(&app) && !left.load(std::sync::atomic::Ordering::Relaxed) {
        app.update();
    }
    if !running(&app) {
        let tick = app
            .world_mut()
            .run_system_once(
                |episode: Res<Episode>, scene: Res<Scene>, drones: Drones, cameras: Cameras| {
                    snapshot(&episode, &scene, &drones, &cameras)
                },
            )
            .expect("the snapshot's resources exist")
            .expect("a trial app has one drone");
        let _ = replies.send(Reply::Tick(tick));
    }
}

/// The drones and their cameras, as [`snapshot`] reads them.
type Drones<'w, 's> = Query<'w, 's, (Entity, &'static Drone, &'static Transform)>;
type Cameras<'w, 's> = Query<'w, 's, (&'static ChildOf, &'static Frames), With<DroneCamera>>;

/// On decision ticks, after the camera: the tick the pilot hands over.
fn take_tick(
    clock: Res<SimClock>,
    pending: Res<Pending>,
    episode: Res<Episode>,
    scene: Res<Scene>,
    drones: Drones,
    cameras: Cameras,
) {
    if clock.is_decision_tick() {
        *pending.0.lock().expect("not poisoned") = snapshot(&episode, &scene, &drones, &cameras);
    }
}

/// The episode's state now; `None` without a drone.
fn snapshot(episode: &Episode, scene: &Scene, drones: &Drones, cameras: &Cameras) -> Option<Tick> {
    let (entity, drone, transform) = drones.iter().next()?;
    let frame = cameras
        .iter()
        .find(|(parent, _)| parent.parent() == entity)
        .and_then(|(_, frames)| frames.latest().cloned());
    Some(Tick {
        time_s: episode.time_s,
        pose: Pose {
            x: transform.translation.x,
            z: transform.translation.z,
            heading: heading(transform),
        },
        yaw_rate: drone.yaw_rate,
        frame,
        clearance: episode.clearance,
        min_clearance: episode.min_clearance,
        farthest_x: episode.farthest_x.clamp(0.0, scene.length),
        outcome: episode.outcome,
    })
}

/// How long a simulation thread that has handed over its tick keeps looking for the next
/// request before it sleeps. A step loop sends the next one within tens of microseconds, and
/// on a small VM putting a thread to sleep and waking it costs about as long as a step's
/// simulation: waiting awake (yielding to runnable threads) made 2 environments' steps
/// 1.16–1.31× faster from Rust and 1.08–1.46× from Python (BENCHMARKS.md). After it, the thread sleeps, so a
/// slow caller costs it at most this much CPU per step.
const AWAKE: std::time::Duration = std::time::Duration::from_micros(400);

/// The caller's next request, or `None` once the caller has gone.
fn next_request(requests: &Receiver<Request>) -> Option<Request> {
    let start = std::time::Instant::now();
    while start.elapsed() < AWAKE {
        match requests.try_recv() {
            Ok(request) => return Some(request),
            Err(std::sync::mpsc::TryRecvError::Disconnected) => return None,
            Err(std::sync::mpsc::TryRecvError::Empty) => std::thread::yield_now(),
        }
    }
    requests.recv().ok()
}

/// The pilot of an environment's drone: it flies whatever the caller sends.
struct Handoff {
    pending: Arc<Mutex<Option<Tick>>>,
    requests: Mutex<Receiver<Request>>,
    replies: Sender<Reply>,
    /// Set when the caller has gone; the episode is abandoned.
    left: Arc<std::sync::atomic::AtomicBool>,
}

impl Policy for Handoff {
    fn decide(&mut self, observation: &Observation) -> Command {
        let tick = self
            .pending
            .lock()
            .expect("not poisoned")
            .take()
            .expect("take_tick runs before Decide on every decision tick");
        let requests = self.requests.get_mut().expect("not poisoned");
        if self.replies.send(Reply::Tick(tick)).is_ok() {
            while let Some(request) = next_request(requests) {
                match request {
                    Request::Fly(command) => return command,
                    Request::Ask(mut policy) => {
                        let command = policy.decide(observation);
                        if self.replies.send(Reply::Asked(command, policy)).is_err() {
                            break;
                        }
                    }
                }
            }
        }
        self.left.store(true, std::sync::atomic::Ordering::Relaxed);
        Command::Straight
    }
}
