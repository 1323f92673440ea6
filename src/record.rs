//! Recording sessions headless: a pilot (with perturbations, or a student it labels for) flies
//! fresh generator layouts of a scene, and every frame goes into the dataset format of
//! DATASET.md. `record` and `dagger` both record through [`record_session`].

use std::path::Path;
use std::sync::{Arc, Mutex};

use crate::components::camera::CameraConfig;
use crate::dataset::{DatasetError, EpisodeSummary, Labelled, Manifest, SessionWriter};
use crate::policy::Policy;
use crate::policy::mixing::{Perturbations, Student};
use crate::policy::recorder::{Recorder, Tape};
use crate::scene::Scene;
use crate::trials::{Shard, attach_pilot, run_episode, trial_app};
use crate::vocab::{Outcome, RendererKind};

/// What to record.
pub struct RecordPlan<'a> {
    /// The scene; its generator is re-seeded for every episode.
    pub scene: &'a Scene,
    /// The scene file, for the manifest.
    pub scene_file: &'a Path,
    /// `NAME[:ARG]` of the pilot, for the manifest.
    pub pilot_name: &'a str,
    /// Simulated seconds to record; the episode that crosses the mark is finished.
    pub seconds: f64,
    /// Episode i uses layout seed and start seed `seed + i` (of a whole run; see `shard`).
    pub seed: u64,
    /// The part of a sharded recording this is: its episode i has seed
    /// `seed + i · count + index`, so the parts' layouts and starts are disjoint.
    pub shard: Shard,
    /// Recovery perturbations.
    pub perturbations: Perturbations,
    /// Which frames are labels (all, unless a person gates a student).
    pub labelled: Labelled,
    /// Go on with the interrupted session in the output folder (see
    /// [`SessionWriter::reopen`]) instead of starting a new one.
    pub resume: bool,
}

impl RecordPlan<'_> {
    /// The layout and start seed of this part's episode `i`.
    pub fn episode_seed(&self, i: u64) -> u64 {
        self.seed + i * self.shard.count as u64 + self.shard.index as u64
    }
}

/// What a recording produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordSummary {
    /// Episodes recorded.
    pub episodes: u64,
    /// Of which reached the goal.
    pub successes: u64,
    /// Simulated seconds recorded.
    pub seconds: f64,
}

/// Why a recording stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The dataset could not be written.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A pilot or student could not be built.
    #[error("{0}")]
    Policy(String),
    /// The session to resume was recorded with other settings.
    #[error("{0}")]
    Mismatch(String),
    /// An episode's seed lies in the range kept for evaluation suites.
    #[error(
        "episode seed {0} is {EVALUATION_SEEDS_FROM} or more: those layouts are kept for the \
         validation and test suites (EVALUATION.md); record with a lower --seed"
    )]
    EvaluationSeed(u64),
}

/// Layout seeds from this one on belong to evaluation suites (`scenes/validation.ron` draws
/// from 5 000 000 000): no recording, and so no training set, may use them.
pub const EVALUATION_SEEDS_FROM: u64 = 1_000_000_000;

/// Records `plan` into a new session folder `out` (or, with `plan.resume`, goes on with the
/// one there: episode i always has seed `plan.seed + i`, so the result equals an
/// uninterrupted recording). `pilot` builds the labelling pilot and
/// `student` the student flying in its place (if any) for the episode with the given seed;
/// `progress` is called after each episode with the running summary.
pub fn record_session(
    plan: &RecordPlan,
    out: &Path,
    pilot: &dyn Fn() -> Result<Box<dyn Policy>, String>,
    student: &dyn Fn() -> Result<Option<Student>, String>,
    mut progress: impl FnMut(&RecordSummary, Option<Outcome>),
) -> Result<RecordSummary, RecordError> {
    if plan.episode_seed(0) >= EVALUATION_SEEDS_FROM {
        return Err(RecordError::EvaluationSeed(plan.episode_seed(0)));
    }
    let manifest = Manifest {
        labelled: plan.labelled,
        ..Manifest::new(
            RendererKind::Cpu,
            plan.scene_file,
            &plan.scene.name,
            plan.pilot_name,
        )
    };
    let (mut session, done) = if plan.resume {
        // Check before changing anything: a refused resume leaves the session as it was.
        check_resumable(plan, out)?;
        SessionWriter::reopen(out)?
    } else {
        (SessionWriter::create(out, manifest)?, Vec::new())
    };
    let mut summary = RecordSummary {
        episodes: done.len() as u64,
        successes: done
            .iter()
            .filter(|e| e.outcome == Some(Outcome::Success))
            .count() as u64,
        seconds: done.iter().map(|e| e.time_s).sum(),
    };
    while summary.seconds < plan.seconds {
        let seed = plan.episode_seed(summary.episodes);
        if seed >= EVALUATION_SEEDS_FROM {
            return Err(RecordError::EvaluationSeed(seed));
        }
        let ended = record_episode(plan, &mut session, seed, pilot, student)?;
        summary.seconds += ended.time_s;
        summary.episodes += 1;
        summary.successes += u64::from(ended.outcome == Some(Outcome::Success));
        progress(&summary, ended.outcome);
    }
    Ok(summary)
}

/// Refuses to resume the session in `out` unless it was recorded by `plan`'s pilot on its
/// scene from its first seed.
fn check_resumable(plan: &RecordPlan, out: &Path) -> Result<(), RecordError> {
    let found = crate::dataset::Dataset::open(out)?;
    let (m, path) = (&found.manifest, out.join("manifest.json"));
    if m.pilot != plan.pilot_name || m.scene_name != plan.scene.name {
        return Err(RecordError::Mismatch(format!(
            "{}: recorded by `{}` on {}, not `{}` on {}: resume with the flags it was \
             started with",
            path.display(),
            m.pilot,
            m.scene_name,
            plan.pilot_name,
            plan.scene.name
        )));
    }
    let first = found.episodes.first().and_then(|e| e.summary.as_ref());
    if let Some(first) = first.filter(|e| e.seed != plan.episode_seed(0)) {
        return Err(RecordError::Mismatch(format!(
            "{}: its first episode has seed {}, not {} (--seed {}, --shard {})",
            path.display(),
            first.seed,
            plan.episode_seed(0),
            plan.seed,
            plan.shard
        )));
    }
    Ok(())
}

/// Flies and records the episode of `seed` into `session`: the layout of that seed, the
/// pilot labelling (and the student flying, if any); returns its summary.
fn record_episode(
    plan: &RecordPlan,
    session: &mut SessionWriter,
    seed: u64,
    pilot: &dyn Fn() -> Result<Box<dyn Policy>, String>,
    student: &dyn Fn() -> Result<Option<Student>, String>,
) -> Result<EpisodeSummary, RecordError> {
    let layout = plan.scene.with_generator_seed(seed);
    let tape = Arc::new(Mutex::new(Tape {
        writer: Some(session.begin_episode()?),
        error: None,
    }));
    let mut recorder = Recorder::new(
        pilot().map_err(RecordError::Policy)?,
        tape.clone(),
        plan.perturbations,
        seed,
    );
    if let Some(s) = student().map_err(RecordError::Policy)? {
        recorder = recorder.with_student(s);
    }
    let mut app = trial_app(&layout, seed, Some(CameraConfig::default()), &|_| {});
    attach_pilot(&mut app, Box::new(recorder));
    let episode = run_episode(&mut app);
    drop(app);
    let mut tape = tape.lock().expect("the episode is over");
    if let Some(e) = tape.error.take() {
        return Err(e.into());
    }
    let writer = tape
        .writer
        .take()
        .expect("the recorder hands the writer back");
    let ended = session.end_episode(writer, |frames, expected_frames| EpisodeSummary {
        outcome: episode.outcome,
        frames,
        expected_frames,
        seed,
        layout_seed: layout.generator.as_ref().map(|g| g.seed),
        time_s: episode.time_s,
    })?;
    Ok(ended)
}
