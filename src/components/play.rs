//! Play mode data: the pilot's actions, their rebindable bindings, and the session state.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use bevy::prelude::*;
use leafwing_input_manager::prelude::*;
use serde::Deserialize;

use crate::dataset::SessionWriter;
use crate::policy::recorder::{Flying, Tape};
use crate::vocab::Command;

/// What the pilot can do. No turn held means Straight.
#[derive(Actionlike, PartialEq, Eq, Clone, Copy, Hash, Debug, Reflect)]
pub enum PlayAction {
    /// Hold to turn left.
    TurnLeft,
    /// Hold to turn right.
    TurnRight,
    /// With a student flying (`play --student`), hold to fly it yourself (Straight unless a
    /// turn is held too); a held turn takes over as well.
    TakeOver,
    /// Start or stop recording.
    ToggleRecording,
    /// Restart the episode from the start pose (new jitter).
    ResetEpisode,
    /// Restart on a fresh layout from the scene's generator.
    NewLayout,
    /// Freeze or resume simulated time.
    Pause,
    /// Leave, closing any recording cleanly.
    Quit,
}

/// One physical input in a bindings file.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum Binding {
    /// A keyboard key, by Bevy's `KeyCode` name.
    Key(KeyCode),
    /// A gamepad button, by Bevy's `GamepadButton` name.
    Pad(GamepadButton),
    /// The left stick pushed to one side.
    Stick(Side),
}

/// A side of the left stick's x axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Side {
    /// Pushed left.
    Left,
    /// Pushed right.
    Right,
}

/// `assets/bindings.ron`: inputs per action.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bindings {
    /// Inputs for [`PlayAction::TurnLeft`].
    pub turn_left: Vec<Binding>,
    /// Inputs for [`PlayAction::TurnRight`].
    pub turn_right: Vec<Binding>,
    /// Inputs for [`PlayAction::TakeOver`]; bindings files older than it get Shift and the
    /// gamepad's left trigger.
    #[serde(default = "default_take_over")]
    pub take_over: Vec<Binding>,
    /// Inputs for [`PlayAction::ToggleRecording`].
    pub toggle_recording: Vec<Binding>,
    /// Inputs for [`PlayAction::ResetEpisode`].
    pub reset_episode: Vec<Binding>,
    /// Inputs for [`PlayAction::NewLayout`].
    pub new_layout: Vec<Binding>,
    /// Inputs for [`PlayAction::Pause`].
    pub pause: Vec<Binding>,
    /// Inputs for [`PlayAction::Quit`].
    pub quit: Vec<Binding>,
}

fn default_take_over() -> Vec<Binding> {
    vec![
        Binding::Key(KeyCode::ShiftLeft),
        Binding::Key(KeyCode::ShiftRight),
        Binding::Pad(GamepadButton::LeftTrigger),
    ]
}

impl Bindings {
    /// Reads a bindings file, or where none of that path exists the shipped
    /// `assets/bindings.ron` it names ([`crate::shipped`]); errors name the file, line and
    /// column.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = match crate::shipped::bindings(path) {
            Some(text) => text.to_owned(),
            None => std::fs::read_to_string(path)
                .map_err(|e| format!("{}: cannot read bindings: {e}", path.display()))?,
        };
        ron::from_str(&text).map_err(|e| {
            format!(
                "{}:{}:{}: {}",
                path.display(),
                e.span.start.line,
                e.span.start.col,
                e.code
            )
        })
    }

    /// The leafwing input map of these bindings.
    pub fn input_map(&self) -> InputMap<PlayAction> {
        let mut map = InputMap::default();
        for (action, inputs) in [
            (PlayAction::TurnLeft, &self.turn_left),
            (PlayAction::TurnRight, &self.turn_right),
            (PlayAction::TakeOver, &self.take_over),
            (PlayAction::ToggleRecording, &self.toggle_recording),
            (PlayAction::ResetEpisode, &self.reset_episode),
            (PlayAction::NewLayout, &self.new_layout),
            (PlayAction::Pause, &self.pause),
            (PlayAction::Quit, &self.quit),
        ] {
            for input in inputs {
                match *input {
                    Binding::Key(key) => map.insert(action, key),
                    Binding::Pad(button) => map.insert(action, button),
                    Binding::Stick(Side::Left) => map.insert(
                        action,
                        GamepadControlDirection::negative(GamepadAxis::LeftStickX),
                    ),
                    Binding::Stick(Side::Right) => map.insert(
                        action,
                        GamepadControlDirection::positive(GamepadAxis::LeftStickX),
                    ),
                };
            }
        }
        map
    }
}

/// The play session: what is flown, recorded and shown.
#[derive(Resource)]
pub struct PlaySession {
    /// The scene file as loaded (its generator seed is changed by NewLayout).
    pub scene_file: PathBuf,
    /// The bindings file in use.
    pub bindings_file: PathBuf,
    /// Where recordings go.
    pub out: PathBuf,
    /// First seed; episode i starts with jitter seed `seed + i`.
    pub seed: u64,
    /// Episodes started so far.
    pub episodes: u64,
    /// Layouts drawn so far by NewLayout.
    pub layouts: u64,
    /// The command the pilot holds, read by the human policy.
    pub input: Arc<Mutex<Command>>,
    /// The learned policy that flies until the pilot takes over (`--student NAME:RUN`),
    /// built afresh for every episode; `None`: the pilot flies.
    pub student: Option<String>,
    /// Set while the pilot holds a turn or the take-over input.
    pub taking_over: Arc<AtomicBool>,
    /// Who flew the last tick, and the student's probabilities, for the HUD.
    pub flying: Arc<Mutex<Flying>>,
    /// The recorder's tape: a writer while recording.
    pub tape: Arc<Mutex<Tape>>,
    /// The dataset, created on the first recording.
    pub writer: Option<SessionWriter>,
    /// Frames written in this session.
    pub frames_recorded: u64,
    /// How the last episode ended, for the HUD.
    pub last_outcome: Option<String>,
    /// Root for `--dump-frames`, one sub-folder per episode.
    pub dump_root: Option<PathBuf>,
    /// Leave after this many seconds of wall-clock time unpaused (`--quit-after`), as Quit.
    pub quit_after_s: Option<f64>,
}

/// Whether the window keeps up with real time. Simulated time trails the wall clock when an
/// update takes longer than `Time<Virtual>`'s largest step (the simulation slows down), and
/// a camera frame is shown late when a newer one has come by the draw that shows it, and goes
/// unshown when the window falls a clip ([`HISTORY_LEN`](crate::vocab::HISTORY_LEN) frames)
/// or more behind it.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq)]
pub struct Pace {
    /// Wall-clock time while unpaused, seconds.
    pub wall_s: f64,
    /// Simulated time over the same updates, seconds.
    pub sim_s: f64,
    /// Updates whose wall-clock step was longer than the largest simulated step.
    pub late_updates: u64,
    /// Drone-camera frames shown in the window.
    pub shown: u64,
    /// Of those, frames shown when a newer one had already come (a draw late or more).
    pub shown_late: u64,
    /// Drone-camera frames never shown: the window had fallen a clip or more behind them.
    pub unshown: u64,
}

impl Pace {
    /// Camera frames the simulation did not make because it trailed the wall clock (15 per
    /// second of lag).
    pub fn frames_lost_to_lag(&self) -> u64 {
        ((self.wall_s - self.sim_s).max(0.0) * crate::vocab::DECISION_HZ as f64).round() as u64
    }
}

impl std::fmt::Display for Pace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "pace: {:.1} s wall, {:.1} s simulated, {} late updates; camera frames: {} shown ({} late), {} unshown, {} lost to lag",
            self.wall_s,
            self.sim_s,
            self.late_updates,
            self.shown,
            self.shown_late,
            self.unshown,
            self.frames_lost_to_lag()
        )
    }
}

/// Marks the chase camera of the 3D view.
#[derive(Component, Debug)]
pub struct ChaseCamera;

/// Marks the HUD text.
#[derive(Component, Debug)]
pub struct Hud;

/// The image node showing the drone camera's latest frame.
#[derive(Component, Debug)]
pub struct FrameView {
    /// The image the frames are copied into.
    pub image: Handle<Image>,
    /// Index of the frame shown.
    pub shown: Option<u64>,
}
