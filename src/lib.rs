//! kestrel: a headless drone obstacle-avoidance simulator for imitation learning.
//!
//! [`SimPlugin`] is the engine-side core: scenes, the drone, physics, the clearance rule and
//! the policy loop, all in `FixedUpdate`, ordered by [`SimSystems`]. It runs on
//! `MinimalPlugins` and never links a renderer. [`trials`] runs whole episodes headless.

pub mod cli;
pub mod components;
pub mod dataset;
pub mod learn;
pub mod plot;
pub mod policy;
pub mod record;
pub mod render;
pub mod report;
pub mod systems;
pub mod trials;

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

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
    /// Sensors (the camera, later) at the decision rate.
    Sense,
    /// Policies choose a heading command at the decision rate.
    Decide,
    /// Heading dynamics turn the command into a velocity.
    Act,
    /// Trajectory sampling at the decision rate, with the command just chosen.
    Record,
}

/// `PARENT/NAME-<unix seconds>`: the default folder for a run's output, new each run.
pub fn timestamped_dir(parent: &str, name: &str) -> std::path::PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    std::path::Path::new(parent).join(format!("{name}-{secs}"))
}

/// The headless simulation core.
#[derive(Debug, Clone)]
pub struct SimPlugin {
    /// Physics steps per second; a multiple of [`DECISION_HZ`].
    pub physics_hz: u32,
}

/// Decisions, trajectory samples (and camera frames) per simulated second.
pub const DECISION_HZ: u32 = 15;

impl Default for SimPlugin {
    fn default() -> Self {
        Self { physics_hz: 60 }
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
                    SimSystems::Record,
                )
                    .chain(),
            )
            .add_plugins((
                systems::scene::plugin,
                systems::drone::plugin,
                systems::episode::plugin,
                systems::policy::plugin,
            ));
    }
}
