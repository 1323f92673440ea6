//! kestrel: a headless drone obstacle-avoidance simulator for imitation learning.
//!
//! [`SimPlugin`] is the engine-side core: scenes, the drone, physics, the clearance rule and
//! the policy loop, all in `FixedUpdate`, ordered by [`SimSystems`]. It runs on
//! `MinimalPlugins` and never links a renderer. [`trials`] runs whole episodes headless.
//!
//! Modules are layered; each imports only those before it in this list (a test reads this
//! line and every `crate::` path in `src/`):
//!
//! layers: vocab, shipped, scene, render, dataset, policy, plot, learn, components, systems, trials, env, replay, report, record, cli, dagger, prelude
//!
//! - [`vocab`]: the shared words (commands, class names, frames, outcomes, renderer names).
//! - [`shipped`]: the scenes and bundled models built into every binary, found by name.
//! - [`scene`]: the map format, its generator, and the scene as the camera sees it.
//! - [`render`]: the renderers and the sensor model.
//! - [`dataset`]: recorded sessions on disk.
//! - [`policy`]: the engine-free `Policy` trait and the scripted policies.
//! - [`plot`]: figures from plain numbers.
//! - [`learn`]: burn networks, training, evaluation, the learned policy.
//! - [`components`] and [`systems`]: the ECS pair per feature; this file's [`SimPlugin`] and
//!   [`SimSystems`] belong to the `systems` layer.
//! - [`trials`], [`env`], [`replay`], [`report`], [`record`], [`cli`], [`dagger`]: runs,
//!   episodes stepped from outside (Python), replay pages and reports, and the binaries'
//!   code, the DAgger loop last.
//!
//! A crate of one's own policies needs only kestrel: [`prelude`] has what a policy plugin
//! uses, and kestrel re-exports [`bevy`], [`burn`] and [`anyhow`] at the versions and
//! features it is built with (POLICIES.md, `examples/policy-crate`).
//!
//! `vocab`, `dataset`, `policy`, `plot` and `learn` import no Bevy; components import no
//! renderer.
//!
//! Plugins follow one rule: a feature inside the core is a `plugin(app)` function in its
//! `systems/` file, composed by [`SimPlugin`]; what a program adds or configures is a plugin
//! struct with builder options, e.g. `SimPlugin::default().with_camera(config)`,
//! [`systems::camera::CameraPlugin::new`], [`systems::learned::LearnedPoliciesPlugin`].

pub mod cli;
pub mod components;
pub mod dagger;
pub mod dataset;
pub mod env;
pub mod learn;
pub mod plot;
pub mod policy;
pub mod prelude;
pub mod record;
pub mod render;
pub mod replay;
pub mod report;
pub mod scene;
pub mod shipped;
pub mod systems;
pub mod trials;
pub mod vocab;

pub use anyhow;
pub use bevy;
pub use burn;

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use vocab::DECISION_HZ;

/// The order of one simulation step in `FixedUpdate`.
///
/// Physics integrates the velocity chosen in the previous step, then the episode is judged
/// on the new pose; on 15 Hz decision ticks the policy reads an observation, and its command
/// sets the velocity the next physics step integrates. Decision tick k happens at exactly
/// t = k / 15 s (k ≥ 1) of simulated time.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimSystems {
    /// rapier's sync, step and writeback.
    Physics,
    /// Clearance, goal and timeout rules; advances the simulation clock.
    Judge,
    /// Sensors at the decision rate: the camera captures its frame.
    Sense,
    /// Policies choose a heading command at the decision rate.
    Decide,
    /// Heading dynamics turn the command into a velocity.
    Act,
    /// Trajectory sampling at the decision rate, with the command just chosen (and the
    /// end-of-episode outputs). Dataset recording is a policy wrapper and runs in
    /// [`SimSystems::Decide`].
    Trajectory,
}

/// `PARENT/NAME-<unix seconds>`: the default folder for a run's output, new each run.
pub fn timestamped_dir(parent: &str, name: &str) -> std::path::PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    std::path::Path::new(parent).join(format!("{name}-{secs}"))
}

/// The headless simulation core: scene, drone, episode and policy, at 60 physics steps
/// per second, without a camera unless [`SimPlugin::with_camera`] adds one.
#[derive(Debug, Clone)]
pub struct SimPlugin {
    /// Physics steps per second; a multiple of [`DECISION_HZ`].
    pub physics_hz: u32,
    /// The drone camera, if any.
    pub camera: Option<components::camera::CameraConfig>,
}

impl Default for SimPlugin {
    fn default() -> Self {
        Self {
            physics_hz: 60,
            camera: None,
        }
    }
}

impl SimPlugin {
    /// The core with a drone camera configured by `config` (`None`: no camera).
    pub fn with_camera(
        mut self,
        config: impl Into<Option<components::camera::CameraConfig>>,
    ) -> Self {
        self.camera = config.into();
        self
    }
}

impl Plugin for SimPlugin {
    fn build(&self, app: &mut App) {
        assert!(
            self.physics_hz > 0 && self.physics_hz.is_multiple_of(DECISION_HZ),
            "physics_hz must be a positive multiple of {DECISION_HZ}, got {}",
            self.physics_hz
        );
        let dt = 1.0 / self.physics_hz as f64;
        // DefaultPlugins (play mode) bring their own; MinimalPlugins do not.
        if !app.is_plugin_added::<TransformPlugin>() {
            app.add_plugins(TransformPlugin);
        }
        app.insert_resource(Time::<Fixed>::from_seconds(dt))
            .insert_resource(TimestepMode::Fixed {
                dt: dt as f32,
                substeps: 1,
            })
            .insert_resource(components::episode::SimClock::new(
                self.physics_hz,
                DECISION_HZ,
            ))
            .add_plugins(RapierPhysicsPlugin::<NoUserData>::default().in_fixed_schedule())
            .configure_sets(
                FixedUpdate,
                (
                    PhysicsSet::SyncBackend,
                    PhysicsSet::StepSimulation,
                    PhysicsSet::Writeback,
                )
                    .in_set(SimSystems::Physics),
            )
            .configure_sets(
                FixedUpdate,
                (
                    SimSystems::Physics,
                    SimSystems::Judge,
                    SimSystems::Sense,
                    SimSystems::Decide,
                    SimSystems::Act,
                    SimSystems::Trajectory,
                )
                    .chain(),
            )
            .add_plugins((
                systems::scene::plugin,
                systems::drone::plugin,
                systems::episode::plugin,
                systems::policy::plugin,
            ));
        if let Some(config) = &self.camera {
            app.add_plugins(systems::camera::CameraPlugin::new(config.clone()));
        }
    }
}
