//! Policies, free of any engine: an [`Observation`] goes in, a [`Command`] comes out.
//!
//! Nothing here imports Bevy or a learning framework, so a policy can be unit-tested,
//! trained or replayed on its own. The engine side (`systems::policy`) builds the
//! observation at each 15 Hz decision tick and applies the command.

pub mod expert;
pub mod explained;
pub mod human;
pub mod human_sim;
pub mod mixing;
mod plan;
pub mod recorder;
pub mod straight;
pub mod teacher;

use crate::vocab::{Command, FrameHistory, RendererKind};

/// The drone's pose in the floor plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position along the map, metres.
    pub x: f32,
    /// Position across the map, metres.
    pub z: f32,
    /// Heading, radians: 0 faces +x (the goal), positive is left of that.
    pub heading: f32,
}

/// Privileged access to the true geometry, for scripted experts only.
pub trait FreeSpace {
    /// Distance from the point (x, z, metres) at flight altitude to the nearest obstacle or
    /// wall surface, metres; 0 inside one.
    fn clearance(&self, at: [f32; 2]) -> f32;

    /// [`Self::clearance`] where it is below `within` metres; elsewhere any value at least
    /// `within` (infinity for the physics' geometry, which then stops searching early). For
    /// a question that only asks whether the clearance is below a bound.
    fn clearance_within(&self, at: [f32; 2], within: f32) -> f32 {
        let _ = within;
        self.clearance(at)
    }

    /// Distance along the horizontal ray at flight altitude from `from` (x, z, metres) in
    /// the unit direction `dir` to the first obstacle or wall surface, metres; `None` when
    /// nothing lies within `max` metres. What a camera pixel column at `from` would see.
    fn ray(&self, from: [f32; 2], dir: [f32; 2], max: f32) -> Option<f32>;
}

/// What a policy may look at when it decides.
pub struct Observation<'a> {
    /// Simulated time since the episode began, seconds.
    pub time_s: f64,
    /// Where the drone is.
    pub pose: Pose,
    /// The heading as the drone's compass reads it, radians: `pose.heading` plus the scene's
    /// compass errors (exactly `pose.heading` by default). What a learned policy reads.
    pub compass: f32,
    /// Current yaw rate, radians per second (positive = turning left).
    pub yaw_rate: f32,
    /// Forward speed, metres per second.
    pub speed: f32,
    /// Yaw rate while Left or Right is held, radians per second.
    pub max_yaw_rate: f32,
    /// Time constant of the yaw-rate lag, seconds.
    pub response_s: f32,
    /// The drone's body radius, metres; the camera sits this far ahead of its centre.
    pub radius: f32,
    /// The drone camera's horizontal field of view, radians.
    pub hfov: f32,
    /// Goal line position along x, metres.
    pub goal_x: f32,
    /// The side walls stand at z = ±half_width, metres.
    pub half_width: f32,
    /// The true geometry. Vision policies must not use it.
    pub free_space: &'a dyn FreeSpace,
    /// The camera's most recent frames, oldest first; empty when the drone has no camera.
    pub frames: &'a FrameHistory,
}

/// The drone camera a run will fly with, for policies that depend on what it delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraSpec {
    /// The renderer making the frames; `None` when the drone has no camera.
    pub renderer: Option<RendererKind>,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Frames kept in [`Observation::frames`].
    pub history: usize,
}

/// A decision rule called once per decision tick (15 Hz of simulated time).
///
/// ```
/// use kestrel::policy::{Observation, Policy};
/// use kestrel::vocab::Command;
///
/// /// Turns left whenever the heading points right of the goal, else flies straight.
/// struct BackToTheGoal;
///
/// impl Policy for BackToTheGoal {
///     fn decide(&mut self, observation: &Observation) -> Command {
///         if observation.pose.heading < 0.0 {
///             Command::Left
///         } else {
///             Command::Straight
///         }
///     }
/// }
/// ```
///
/// A plugin registers it under a name for `--policy` (see `examples/policy-crate`).
pub trait Policy: Send + Sync {
    /// Chooses the command to hold until the next tick.
    fn decide(&mut self, observation: &Observation) -> Command;

    /// Says why this policy cannot fly with `camera` (a model trained on other frames, say).
    /// Called once before a run; the default accepts any camera.
    fn check_camera(&self, _camera: &CameraSpec) -> Result<(), String> {
        Ok(())
    }

    /// The probabilities of Left, Straight and Right behind the last decision (0–1, summing
    /// to 1), for displays such as the play mode's HUD; `None` (the default) for a policy
    /// that has none.
    fn probabilities(&self) -> Option<[f32; 3]> {
        None
    }

    /// Where the last decision steered, relative to the drone's heading at it, radians
    /// (positive is left): for the teacher, the heading its plan chose, which moves before
    /// its command does. Recorded beside the command (`labels.csv`'s `aim`) for students
    /// that learn it too (`train --aim-weight`). `None` (the default) for a policy that
    /// plans no such target.
    fn aim(&self) -> Option<f32> {
        None
    }

    /// Asks why the decision just taken on `observation` was `command`: for a learned
    /// policy, its probabilities and the saliency of that command over its input
    /// ([`explained::Explanation`]). With `if_last`, only if the decision turns out to be
    /// among those of a failed flight's last [`explained::TAIL_S`] seconds (the policy keeps
    /// what it needs until then). Returns the explanations ready now: a policy may answer later,
    /// in batches, and [`Self::finish_explaining`] gives the rest. Asked only when
    /// explanations are wanted (`trials --explain`). The default: none.
    fn explain_decision(
        &mut self,
        _observation: &Observation,
        _command: Command,
        _if_last: bool,
    ) -> Vec<explained::Explanation> {
        Vec::new()
    }

    /// The explanations still owed at the end of a flight: those asked for and, if the
    /// flight `failed`, those asked `if_last` that are within [`explained::TAIL_S`] of the
    /// last decision asked about (the report's failure gallery shows them).
    fn finish_explaining(&mut self, _failed: bool) -> Vec<explained::Explanation> {
        Vec::new()
    }
}

/// An observation at the origin with the shipped drone and camera, for policy unit tests.
#[cfg(test)]
pub(crate) fn observe_at_origin(
    free_space: &dyn FreeSpace,
    time_s: f64,
    heading: f32,
) -> Observation<'_> {
    const NO_FRAMES: &FrameHistory = &FrameHistory::new();
    Observation {
        time_s,
        pose: Pose {
            x: 0.0,
            z: 0.0,
            heading,
        },
        compass: heading,
        yaw_rate: 0.0,
        speed: 1.5,
        max_yaw_rate: 1.0,
        response_s: 0.15,
        radius: 0.2,
        hfov: 90f32.to_radians(),
        goal_x: 24.0,
        half_width: 4.0,
        free_space,
        frames: NO_FRAMES,
    }
}
