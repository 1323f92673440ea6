//! Demonstrations: [`Recorder`] is a policy wrapper that flies what its [`Mixer`] chooses
//! and writes every frame with the pilot's own choice as the label (and who flew it), so the
//! data shows recoveries as well as clean flight. When a person gates a student, only the
//! takeover frames carry the pilot's choice; the others carry the student's.

use std::sync::{Arc, Mutex};

use super::mixing::{Mixer, Perturbations, Student};
use super::{Observation, Policy};
use crate::dataset::{DatasetError, EpisodeWriter, FlownBy, Label};
use crate::vocab::Command;

/// What the recorder hands back after an episode.
#[derive(Debug, Default)]
pub struct Tape {
    /// The episode's writer, returned when the episode is over.
    pub writer: Option<EpisodeWriter>,
    /// The first write error, if any; later frames are counted as dropped.
    pub error: Option<DatasetError>,
}

/// Who flew the last tick, and the student's probabilities then: what a display shows.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Flying {
    /// Who chose the last command flown; `None` before the first tick.
    pub flown_by: Option<FlownBy>,
    /// The student's probabilities of Left, Straight and Right at the last tick, if any.
    pub probabilities: Option<[f32; 3]>,
}

/// Flies what its [`Mixer`] chooses and writes each frame with the pilot's label.
pub struct Recorder {
    pilot: Box<dyn Policy>,
    tape: Arc<Mutex<Tape>>,
    mixer: Mixer,
    monitor: Option<Arc<Mutex<Flying>>>,
}

impl Recorder {
    /// Records into `tape` (which must hold a writer); perturbations are seeded by `seed`.
    pub fn new(
        pilot: Box<dyn Policy>,
        tape: Arc<Mutex<Tape>>,
        perturbations: Perturbations,
        seed: u64,
    ) -> Self {
        Self {
            pilot,
            tape,
            mixer: Mixer::new(perturbations, seed),
            monitor: None,
        }
    }

    /// The same recorder, telling `monitor` who flies each tick.
    pub fn with_monitor(mut self, monitor: Arc<Mutex<Flying>>) -> Self {
        self.monitor = Some(monitor);
        self
    }

    /// The same recorder with `student` flying instead of the pilot.
    pub fn with_student(mut self, student: Student) -> Self {
        self.mixer = self.mixer.with_student(student);
        self
    }
}

impl Policy for Recorder {
    fn decide(&mut self, obs: &Observation) -> Command {
        let label = self.pilot.decide(obs);
        let clearance = obs.free_space.clearance([obs.pose.x, obs.pose.z]) - obs.radius;
        let (executed, flown_by) = self.mixer.choose(label, obs, clearance);
        if let Some(monitor) = &self.monitor {
            *monitor.lock().expect("the monitor is only ever copied") = Flying {
                flown_by: Some(flown_by),
                probabilities: self.mixer.student_probabilities(),
            };
        }
        // A person who watched gave no command: the frame keeps the student's as context.
        let label = if self.mixer.person_gated() && flown_by != FlownBy::Takeover {
            executed
        } else {
            label
        };
        let mut tape = self
            .tape
            .lock()
            .expect("the tape is only shared with its owner");
        let tape = &mut *tape;
        let (Some(writer), Some(frame)) = (tape.writer.as_mut(), obs.frames.latest()) else {
            return executed;
        };
        if tape.error.is_some() {
            writer.count_dropped();
            return executed;
        }
        let row = Label {
            index: writer.written(),
            t: frame.time_s,
            label,
            executed,
            x: obs.pose.x,
            z: obs.pose.z,
            heading: obs.pose.heading,
            flown_by: Some(flown_by),
            aim: self.pilot.aim(),
        };
        if let Err(e) = writer.append(&frame.pixels, &row) {
            tape.error = Some(e);
        }
        executed
    }
}
