//! DAgger (Ross, Gordon & Bagnell 2011), the loop behind the `dagger` command. Round 0 is behaviour
//! cloning: the teacher flies fresh training layouts (with recovery perturbations) and the
//! student is trained on its labels. In every later round the current student flies fresh
//! layouts, mixed with the teacher (β = BETA^round) and with the teacher taking over near a
//! collision; the teacher labels every frame, the data of all rounds so far is pooled, and
//! the student is retrained from the previous round's weights. Each round's data, model and
//! trials report are kept. Each round's student flies the validation suite
//! (`scenes/validation.ron`, 100 generated layouts no recording uses); `rounds.csv` and
//! `rounds.png` show its success per round, and `chosen.json` names the round with the best
//! validation success, the one to keep. Test maps fly only when `--map` names them, and their
//! columns in `rounds.csv` are marked `report_only_`: no choice may read them (EVALUATION.md).
//!
//! With `--gate human`, the later rounds are human-gated DAgger (HG-DAgger, Kelly et al.
//! 2019) instead: the student flies every tick, the pilot takes over as a person watching
//! would ([`Gate::Person`]), and only the takeover frames are labels
//! ([`Labelled::Takeovers`]); with `--teacher human-sim` it runs headless, end to end.
//! `rounds.csv` counts the takeovers per simulated minute of each round.
//!
//! [`run`] resumes an interrupted run where it stopped: every finished step is kept.

mod flags;

pub use flags::DaggerArgs;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::data::dataset::Dataset;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::cli::{Flight, RunSettings, SuiteArg};
use crate::dataset::Labelled;
use crate::learn::{
    LearnedPolicy, LrSchedule, ModelConfig, ModelKind, Preset, TrainConfig, Trainer,
};
use crate::policy::mixing::{Gate, Perturbations, Student};
use crate::record::{RecordPlan, record_session};
use crate::scene::Scene;
use crate::systems::learned::with_learned_policies;
use crate::systems::policy::policy_registry;
use crate::trials::Shard;
use crate::vocab::{HEIGHT, HISTORY_LEN, RendererKind, WIDTH};

/// A DAgger run folder's settings file.
pub const SETTINGS_FILE: &str = "dagger.json";

/// Everything that determines a DAgger run; saved as `dagger.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Settings {
    /// The student network of round 0: the one it trains, or `bc_model`'s. Later rounds
    /// keep the network of the round before them.
    pub network: ModelConfig,
    /// Rounds after round 0 (behaviour cloning).
    pub rounds: usize,
    /// Simulated minutes recorded per round.
    pub minutes: f64,
    /// The labelling pilot, `NAME[:ARG]`.
    pub teacher: String,
    /// Round k flies the teacher's own command on a tick with probability `beta^k`
    /// (DAgger's gate only).
    pub beta: f32,
    /// Who hands the later rounds' ticks to the teacher.
    #[serde(default)]
    pub gate: Gating,
    /// The teacher takes over when the body clearance is below this, metres.
    pub takeover: f32,
    /// Recovery perturbations per simulated second in round 0.
    pub perturb_rate: f32,
    /// Training preset of every round.
    pub preset: Preset,
    /// Training iterations of round 0.
    pub iterations: usize,
    /// Training iterations of each later round (warm-started), unless `later` says otherwise.
    pub round_iterations: usize,
    /// Scene whose generator makes the training layouts, unless `later` says otherwise.
    pub scene: PathBuf,
    /// Rounds added by extending the run, with their own generator and iterations.
    #[serde(default)]
    pub later: Vec<LaterRounds>,
    /// First layout seed; round k uses seeds from `seed + 100000·k`.
    pub seed: u64,
    /// Trials per report-only map after each round.
    pub trials: u32,
    /// Report-only maps flown after each round.
    pub maps: Vec<PathBuf>,
    /// The validation suites flown after each round, the round chosen on their mean success
    /// (none in runs older than them).
    #[serde(default)]
    pub validation: Vec<SuiteArg>,
    /// Round 0's data: an existing session instead of recording one.
    #[serde(default)]
    pub bc_data: Option<PathBuf>,
    /// Round 0's student: an existing run instead of training one.
    #[serde(default)]
    pub bc_model: Option<PathBuf>,
    /// Sequence training's window (0: clips).
    #[serde(default)]
    pub sequence: usize,
    /// Every round's frames are labelled with the command this many frames later (see
    /// [`TrainConfig::label_lead`]; 0: as recorded).
    #[serde(default)]
    pub label_lead: usize,
    /// How each round's learning rate moves over its iterations (a warm-started round
    /// anneals again from the preset's rate; older runs: constant).
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    /// Every round's loss weight of a key clip (see [`TrainConfig::keyframe_weight`]; older
    /// runs: 1).
    #[serde(default = "one")]
    pub keyframe_weight: f32,
    /// Every round's loss weight of the teacher's aim (see [`TrainConfig::aim_weight`]; older
    /// runs: 0).
    #[serde(default)]
    pub aim_weight: f32,
}

/// `keyframe_weight` of the runs written before it.
fn one() -> f32 {
    1.0
}

/// Who flies the later rounds' ticks: DAgger's β mixing, or a person watching the student.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Gating {
    /// DAgger: the teacher flies a tick with probability β^round and takes over at once
    /// near a collision; it labels every frame.
    #[default]
    Dagger,
    /// HG-DAgger: the student flies until the teacher takes over as a person would (late,
    /// and for a while); only the takeover frames are labels.
    Human,
}

impl Gating {
    /// The default takeover clearance, metres: DAgger's teacher reacts at once, a person a
    /// reaction delay later, when the drone has flown some 0.45 m more at 1.5 m/s. A person's
    /// 0.5 m was chosen on the validation suites over 0.75 m: level there over six training
    /// seeds, at 12 % fewer of the person's minutes (BENCHMARKS.md, "The takeover clearance").
    pub fn default_takeover(self) -> f32 {
        match self {
            Gating::Dagger => 0.15,
            Gating::Human => 0.5,
        }
    }
}

/// From round `from_round` on, the layouts come from `scene` and each round trains
/// `round_iterations` iterations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LaterRounds {
    /// The first round it applies to.
    pub from_round: usize,
    /// The generator scene of those rounds.
    pub scene: PathBuf,
    /// Training iterations of each of those rounds.
    pub round_iterations: usize,
}

impl Settings {
    /// The scene whose generator makes round `round`'s layouts.
    pub fn scene(&self, round: usize) -> &Path {
        self.later_of(round)
            .map_or(&self.scene, |later| &later.scene)
    }

    /// Training iterations of round `round` (> 0).
    pub fn round_iterations(&self, round: usize) -> usize {
        self.later_of(round)
            .map_or(self.round_iterations, |later| later.round_iterations)
    }

    fn later_of(&self, round: usize) -> Option<&LaterRounds> {
        self.later.iter().rfind(|later| later.from_round <= round)
    }

    /// The probability that round `round` flies the teacher's command on a tick.
    pub fn beta(&self, round: usize) -> f32 {
        self.beta.powi(round as i32)
    }

    /// Round `round`'s β as `rounds.csv` writes it: empty for a human-gated round, where the
    /// student flies every tick the pilot does not take.
    pub fn beta_column(&self, round: usize) -> String {
        match self.gate {
            Gating::Human if round > 0 => String::new(),
            _ => format!("{}", self.beta(round)),
        }
    }

    /// The session of round `round`.
    pub fn data(&self, out: &Path, round: usize) -> PathBuf {
        match (&self.bc_data, round) {
            (Some(dir), 0) => dir.clone(),
            _ => round_dir(out, round).join("data"),
        }
    }

    /// The trained run of round `round`.
    pub fn model(&self, out: &Path, round: usize) -> PathBuf {
        match (&self.bc_model, round) {
            (Some(dir), 0) => dir.clone(),
            _ => round_dir(out, round).join("model"),
        }
    }

    /// The settings a run folder's `dagger.json` holds, older files read as
    /// [`upgrade_settings`] says.
    pub fn load(out: &Path) -> anyhow::Result<Self> {
        let path = out.join(SETTINGS_FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: not a dagger run to resume", path.display()))?;
        let mut value: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a dagger settings file", path.display()))?;
        upgrade_settings(&mut value);
        serde_json::from_value(value)
            .with_context(|| format!("{}: not a dagger settings file", path.display()))
    }

    /// Writes `dagger.json` into `out`.
    pub fn save(&self, out: &Path) -> anyhow::Result<()> {
        let path = out.join(SETTINGS_FILE);
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(
            &path,
            serde_json::to_string_pretty(self).expect("settings serialize"),
        )
        .with_context(|| format!("writing {}", path.display()))
    }

    /// The student network's kind.
    pub fn kind(&self) -> ModelKind {
        self.network.kind
    }

    /// Says what is wrong with a new run's settings, naming the flag: β outside 0–1, no
    /// minutes, a scene that does not load, a validation suite without a generator.
    pub fn check(&self) -> anyhow::Result<()> {
        if !(0.0..=1.0).contains(&self.beta) {
            bail!("--beta {}: expected a number in 0–1", self.beta);
        }
        if self.minutes <= 0.0 {
            bail!("--minutes {}: expected a positive number", self.minutes);
        }
        crate::learn::train::check_keyframe_weight(self.keyframe_weight)
            .map_err(anyhow::Error::msg)?;
        crate::learn::train::check_aim_weight(self.aim_weight).map_err(anyhow::Error::msg)?;
        Scene::load(&self.scene)?;
        for suite in &self.validation {
            let validation = Scene::load(&suite.scene)?;
            if validation.generator.is_none() {
                bail!(
                    "--validation {}: scene `{}` has no generator to draw layouts from",
                    suite.scene.display(),
                    validation.name
                );
            }
        }
        Ok(())
    }

    /// The run in `out` with these settings, extended to `rounds` rounds; the rounds added
    /// draw their layouts from `scene` and train `round_iterations` iterations where given,
    /// else as the last round did. A run can be extended, not shortened, and `scene` and
    /// `round_iterations` need rounds to add.
    pub fn extended(
        mut self,
        out: &Path,
        rounds: usize,
        scene: Option<PathBuf>,
        round_iterations: Option<usize>,
    ) -> anyhow::Result<Self> {
        let path = out.join(SETTINGS_FILE);
        if rounds < self.rounds {
            bail!(
                "--rounds {rounds}: {} has {} rounds; a run can be extended, not shortened",
                path.display(),
                self.rounds
            );
        }
        if rounds == self.rounds {
            if scene.is_some() || round_iterations.is_some() {
                bail!(
                    "--scene and --round-iterations with --resume are those of added rounds: give a --rounds above {}",
                    self.rounds
                );
            }
            return Ok(self);
        }
        let added = self.rounds + 1;
        let later = LaterRounds {
            from_round: added,
            scene: scene.unwrap_or_else(|| self.scene(added).to_owned()),
            round_iterations: round_iterations.unwrap_or_else(|| self.round_iterations(added)),
        };
        Scene::load(&later.scene)?;
        if later.scene != self.scene(added)
            || later.round_iterations != self.round_iterations(added)
        {
            self.later.push(later);
        }
        self.rounds = rounds;
        Ok(self)
    }
}

/// Brings a `dagger.json` written by an older kestrel up to today's fields. Its network
/// lacks what [`crate::learn::model::MODEL_CONFIG_HISTORY`] says older configs lack. Before the
/// settings held round 0's network, they held its kind as `model` and what it reads as
/// `heading`, `hidden` and `yaw_rate` (each absent, `false` or 0, in still older files);
/// round 0's network was then the causal 3D-CNN (or the CNN or DNN) with every time step
/// feeding the fully connected layer, on the preset's input. A file it cannot read is left
/// as it is, for the settings' own error.
pub fn upgrade_settings(settings: &mut serde_json::Value) {
    let Some(fields) = settings.as_object_mut() else {
        return;
    };
    // One validation suite (or none) before there were several.
    match fields.get("validation") {
        Some(serde_json::Value::Null) => {
            fields.remove("validation");
        }
        Some(suite @ serde_json::Value::Object(_)) => {
            let suites = serde_json::Value::Array(vec![suite.clone()]);
            fields.insert("validation".into(), suites);
        }
        _ => {}
    }
    // A network written before some of its fields: as older `config.json` files read.
    if let Some(network) = fields.get_mut("network") {
        crate::learn::model::upgrade_model_config(network);
        return;
    }
    let old = |name: &str| fields.get(name).cloned().unwrap_or_default();
    let (Ok(kind), Ok(preset)) = (
        serde_json::from_value::<ModelKind>(old("model")),
        serde_json::from_value::<Preset>(old("preset")),
    ) else {
        return;
    };
    let network = ModelConfig::new(kind, HISTORY_LEN, WIDTH, HEIGHT, RendererKind::Cpu)
        .with_downsample(preset.downsample())
        .with_fc_input(crate::learn::FcInput::All)
        .with_temporal(crate::learn::Temporal::Causal)
        .with_reads_heading(old("heading").as_bool().unwrap_or(false))
        .with_hidden(old("hidden").as_u64().unwrap_or(0) as usize)
        .with_reads_yaw_rate(old("yaw_rate").as_bool().unwrap_or(false));
    for name in ["model", "heading", "hidden", "yaw_rate"] {
        fields.remove(name);
    }
    fields.insert(
        "network".into(),
        serde_json::to_value(network).expect("a model config serializes"),
    );
}

/// Runs (or resumes) the DAgger run `settings` in `out`: every round not yet finished is
/// recorded, trained, flown and tallied, in order, and `dagger.json` is `settings`. Each step
/// of a round that finished is skipped, so an interrupted run resumes where it stopped.
pub fn run(settings: &Settings, out: &Path) -> anyhow::Result<()> {
    policy_registry(&with_learned_policies).create(&settings.teacher)?;
    settings.save(out)?;
    for round in 0..=settings.rounds {
        let dir = round_dir(out, round);
        println!(
            "== round {round} of {} ({}, data {}): {}",
            settings.rounds,
            match settings.beta_column(round) {
                b if b.is_empty() => "human-gated".to_owned(),
                b => format!("β = {b}"),
            },
            match (&settings.bc_data, round) {
                (Some(data), 0) => data.display().to_string(),
                _ => format!("from layouts of {}", settings.scene(round).display()),
            },
            dir.display()
        );
        run_round(settings, out, round)?;
    }
    println!("Rounds: {}", out.join("rounds.csv").display());
    Ok(())
}

/// Runs (or finishes) round `round` of the run `settings` in `out`: records its data,
/// trains its student, flies it on the validation suite (and the report-only maps), and
/// rewrites `rounds.csv`, `rounds.png` and `chosen.json`. Every step already finished is
/// kept; the rounds before it must be finished.
pub fn run_round(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<()> {
    record_round(settings, out, round)?;
    train_round(settings, out, round)?;
    trials_round(settings, out, round)?;
    write_rounds(settings, out)
}

/// The folder of round `round` in the run folder `out`.
pub fn round_dir(out: &Path, round: usize) -> PathBuf {
    out.join(format!("round-{round}"))
}

/// The policy spec of round `round`'s student.
fn student_spec(settings: &Settings, out: &Path, round: usize) -> String {
    format!(
        "{}:{}",
        settings.kind().as_str(),
        settings.model(out, round).display()
    )
}

/// Records round `round`'s data, unless it is complete. A half-written recording is
/// recorded again from its start: its seeds make it the same flights.
fn record_round(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<()> {
    let dir = round_dir(out, round);
    let data = settings.data(out, round);
    let done = dir.join("data.done");
    if done.exists() || (round == 0 && settings.bc_data.is_some()) {
        return Ok(());
    }
    if data.exists() {
        std::fs::remove_dir_all(&data)
            .with_context(|| format!("removing the unfinished {}", data.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let registry = policy_registry(&with_learned_policies);
    let scene = Scene::load(settings.scene(round))?;
    let plan = record_plan(settings, &scene, round);
    let previous = (round > 0).then(|| settings.model(out, round - 1));
    if let Some(model) = &previous {
        // Fail before recording anything if the student cannot fly.
        LearnedPolicy::load(model, settings.kind())?;
    }
    let student = || student(settings, previous.as_deref(), round);
    let pilot = || {
        registry
            .create(&settings.teacher)
            .map_err(|e| e.to_string())
    };
    let bar = ProgressBar::new(plan.seconds.ceil() as u64).with_style(
        ProgressStyle::with_template("recording {bar:40} {pos}/{len} simulated s  {elapsed} {msg}")
            .expect("the template is valid"),
    );
    let summary = record_session(&plan, &data, &pilot, &student, |so_far, _| {
        bar.set_position(so_far.seconds.min(plan.seconds) as u64);
        bar.set_message(format!(
            "{} episodes, {} reached the goal",
            so_far.episodes, so_far.successes
        ));
    })
    .with_context(|| format!("recording {}", data.display()))?;
    bar.finish_and_clear();
    println!(
        "recorded {}: {} episodes, {} reached the goal, {:.1} simulated minutes",
        data.display(),
        summary.episodes,
        summary.successes,
        summary.seconds / 60.0
    );
    std::fs::write(&done, "").with_context(|| format!("writing {}", done.display()))?;
    Ok(())
}

/// The student flying round `round` (none in round 0): the previous round's model, gated as
/// `settings` say.
fn student(
    settings: &Settings,
    previous: Option<&Path>,
    round: usize,
) -> Result<Option<Student>, String> {
    let Some(model) = previous else {
        return Ok(None);
    };
    let policy = LearnedPolicy::load(model, settings.kind()).map_err(|e| e.to_string())?;
    Ok(Some(Student {
        policy: Box::new(policy),
        gate: match settings.gate {
            Gating::Dagger => Gate::Mixed {
                beta: settings.beta(round),
            },
            Gating::Human => Gate::Person,
        },
        takeover_clearance: settings.takeover,
    }))
}

/// What round `round` records: `minutes` of the teacher (with recovery perturbations in
/// round 0) over layouts of `scene` from the round's first seed.
fn record_plan<'a>(settings: &'a Settings, scene: &'a Scene, round: usize) -> RecordPlan<'a> {
    RecordPlan {
        scene,
        scene_file: settings.scene(round),
        pilot_name: &settings.teacher,
        seconds: settings.minutes * 60.0,
        seed: settings.seed + 100_000 * round as u64,
        shard: Shard::WHOLE,
        labelled: match settings.gate {
            Gating::Human if round > 0 => Labelled::Takeovers,
            _ => Labelled::Every,
        },
        perturbations: Perturbations {
            rate_hz: if round == 0 {
                settings.perturb_rate
            } else {
                0.0
            },
            ..Perturbations::default()
        },
        resume: false,
    }
}

/// Trains round `round`'s student on the data of rounds 0..=round, warm-started from the
/// previous round's, unless it is trained; resumes a run stopped mid-training.
fn train_round(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<()> {
    let dir = settings.model(out, round);
    if dir.join("eval.json").exists() || (round == 0 && settings.bc_model.is_some()) {
        check_kind(settings, &dir)?;
        return Ok(());
    }
    let device = crate::learn::backend::device();
    let trainer = if dir.join("train.json").exists() {
        check_kind(settings, &dir)?;
        Trainer::resume(&dir, device)?
    } else {
        Trainer::create(&dir, round_config(settings, out, round)?, device)?
    };
    let c = &trainer.config;
    println!(
        "training {} on {} clips of rounds 0..={round} ({} iterations)",
        c.model.kind.as_str(),
        trainer.train.len(),
        c.iterations
    );
    let bar = ProgressBar::new(c.iterations as u64).with_style(
        ProgressStyle::with_template(
            "training  {bar:40} {pos}/{len} it  {elapsed}/{duration}  {msg}",
        )
        .expect("the template is valid"),
    );
    let eval = trainer.run(|row| {
        bar.set_position(row.iteration as u64);
        bar.set_message(format!("loss {:.3}", row.loss));
    })?;
    bar.finish_and_clear();
    println!(
        "trained {}: test balanced accuracy {:.1}% (recall left {:.1}%, right {:.1}%)",
        dir.display(),
        100.0 * eval.test_balanced_accuracy,
        100.0 * eval.test_recall[0],
        100.0 * eval.test_recall[2]
    );
    Ok(())
}

/// The training config of round `round`: on the data of rounds 0..=round, round 0's network
/// from scratch, a later round's warm-started from the round before, whose network it keeps
/// as it is (input size, FC input).
fn round_config(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<TrainConfig> {
    let sessions = (0..=round).map(|r| settings.data(out, r)).collect();
    let (model, iterations, init_from) = if round == 0 {
        (settings.network.clone(), settings.iterations, None)
    } else {
        let previous = settings.model(out, round - 1);
        let path = previous.join("config.json");
        let model =
            ModelConfig::read(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        (
            model,
            settings.round_iterations(round),
            Some(previous.join("model.bpk")),
        )
    };
    let sequence = if model.is_causal() {
        settings.sequence
    } else {
        0
    };
    Ok(
        TrainConfig::new(model, settings.preset, sessions, iterations)
            .with_learning_rate(settings.preset.learning_rate())
            .with_lr_schedule(settings.lr_schedule)
            .with_seed(settings.seed + round as u64)
            .with_init_from(init_from)
            .with_sequence(sequence)
            .with_label_lead(settings.label_lead)
            .with_keyframe_weight(settings.keyframe_weight)
            .with_aim_weight(settings.aim_weight),
    )
}

/// Refuses a round folder whose model is of another kind than this run's.
fn check_kind(settings: &Settings, dir: &Path) -> anyhow::Result<()> {
    let path = dir.join("config.json");
    let config =
        ModelConfig::read(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if config.kind != settings.kind() {
        bail!(
            "{}: this round's model is a `{}`, but the run in dagger.json trains a `{}`; \
             use another --out",
            path.display(),
            config.kind.as_str(),
            settings.kind().as_str()
        );
    }
    Ok(())
}

/// Flies round `round`'s student on the validation suite and the report-only maps
/// (resuming an interrupted report).
fn trials_round(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<()> {
    let dir = round_dir(out, round).join("trials");
    if dir.join("trials.csv").exists() {
        return Ok(());
    }
    let run = if dir.join("run.json").exists() {
        crate::cli::read_run_settings(&dir)?
    } else {
        RunSettings::new(
            vec![student_spec(settings, out, round)],
            settings.maps.clone(),
            settings.trials,
            0,
            settings.validation.clone(),
        )
    };
    crate::cli::fly(&dir, &run, &Flight::default(), &with_learned_policies)
}

/// `rounds.csv`, `rounds.png` and `chosen.json` from every round with a finished report.
fn write_rounds(settings: &Settings, out: &Path) -> anyhow::Result<()> {
    let (validation, columns) = round_columns(settings)?;
    let mut csv = String::from("round,beta,frames");
    for (name, mark) in &columns {
        write!(csv, ",{mark}{name}_success,{mark}{name}_farthest_m").expect("writing to a String");
    }
    csv.push_str(",labels,takeovers_per_min\n");
    let mut rows = Vec::new();
    let (mut frames, mut labels) = (0, 0);
    let mut chosen: Option<(usize, f64, f32)> = None;
    // Each round's student, found by kind: the folder may have moved since it flew.
    let kind = format!("{}:", settings.kind().as_str());
    for round in 0..=settings.rounds {
        let Some((summary, student)) = round_report(out, round, &kind)? else {
            break;
        };
        let data = crate::dataset::Dataset::open(&settings.data(out, round))?;
        let tally = Tally::of(&data);
        frames += tally.frames;
        labels += tally.labels;
        let student = &student;
        let mut rates = Vec::new();
        write!(csv, "{round},{},{frames}", settings.beta_column(round))
            .expect("writing to a String");
        for (name, _) in &columns {
            let (rate, far) = summary
                .cell(student, name)
                .map_or((0.0, 0.0), |c| (c.success_rate(), c.mean_farthest_x));
            write!(csv, ",{rate:.3},{far:.2}").expect("writing to a String");
            rates.push(rate);
        }
        writeln!(csv, ",{labels},{:.2}", tally.takeovers_per_min).expect("writing to a String");
        if let Some((rate, far)) = validation_score(&summary, student, &validation) {
            // Best mean success, then farthest point; a later round wins a tie (more data).
            if chosen.is_none_or(|(_, best, farthest)| (rate, far) >= (best, farthest)) {
                chosen = Some((round, rate, far));
            }
        }
        rows.push((round, rates));
    }
    let path = out.join("rounds.csv");
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    if let Some(chosen) = chosen {
        write_chosen(settings, out, &validation, chosen)?;
    }
    let names: Vec<String> = columns
        .into_iter()
        .map(|(name, mark)| format!("{mark}{name}"))
        .collect();
    let title = format!("DAgger: {} success per round", settings.kind().as_str());
    crate::plot::rounds_curve(&out.join("rounds.png"), &title, &names, &rows)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", out.join("rounds.png").display()))
}

/// What one round recorded: its frames, how many are labels, and its takeovers per
/// simulated minute of flight.
struct Tally {
    frames: usize,
    labels: usize,
    takeovers_per_min: f64,
}

impl Tally {
    fn of(data: &crate::dataset::Dataset) -> Self {
        let (mut frames, mut labels, mut takeovers) = (0, 0, 0);
        for e in &data.episodes {
            takeovers += crate::dataset::takeovers(&e.labels).0;
            labels += e
                .labels
                .iter()
                .filter(|l| data.manifest.labelled.is_label(l.flown_by))
                .count();
            frames += e.labels.len();
        }
        let minutes = frames as f64 / data.manifest.fps as f64 / 60.0;
        Tally {
            frames,
            labels,
            takeovers_per_min: takeovers as f64 / minutes.max(1e-9),
        }
    }
}

/// `student`'s mean success and mean farthest point (metres) over the validation suites,
/// each suite weighing the same; `None` when it did not fly them all.
fn validation_score(
    summary: &crate::trials::Summary,
    student: &str,
    validation: &[String],
) -> Option<(f64, f32)> {
    let cells: Vec<_> = validation
        .iter()
        .map(|name| summary.cell(student, name))
        .collect::<Option<_>>()?;
    let n = cells.len() as f64;
    let rate = cells.iter().map(|c| c.success_rate()).sum::<f64>() / n;
    let far = cells.iter().map(|c| c.mean_farthest_x as f64).sum::<f64>() / n;
    (!cells.is_empty()).then_some((rate, far as f32))
}

/// Round `round`'s finished report (none while it is not finished) and the label of its
/// student, the policy whose spec starts with `kind`.
fn round_report(
    out: &Path,
    round: usize,
    kind: &str,
) -> anyhow::Result<Option<(crate::trials::Summary, String)>> {
    let report = round_dir(out, round).join("trials");
    if !report.join("trials.csv").exists() {
        return Ok(None);
    }
    let summary = crate::trials::Summary::new(
        &crate::trials::read_results(&report).map_err(anyhow::Error::msg)?,
    );
    let Some(student) = summary
        .policies
        .iter()
        .find(|p| p.starts_with(kind))
        .cloned()
    else {
        bail!("{}: no trials of a {kind} student", report.display());
    };
    Ok(Some((summary, student)))
}

/// The names of the validation suites and of `rounds.csv`'s columns, each with its mark:
/// the validation suites' unmarked, the report-only maps' `report_only_` (runs from before
/// the validation suite flew the test maps as their only columns; those are report-only
/// too).
fn round_columns(settings: &Settings) -> anyhow::Result<(Vec<String>, Vec<(String, &str)>)> {
    let validation: Vec<String> = settings
        .validation
        .iter()
        .map(|suite| Scene::load(&suite.scene).map(|s| s.name))
        .collect::<Result<_, _>>()?;
    let maps: Vec<String> = settings
        .maps
        .iter()
        .map(|m| Scene::load(m).map(|s| s.name))
        .collect::<Result<_, _>>()?;
    let columns = validation
        .iter()
        .map(|v| (v.clone(), ""))
        .chain(maps.into_iter().map(|m| (m, "report_only_")))
        .collect();
    Ok((validation, columns))
}

/// `chosen.json`: the round `(round, mean validation success, mean farthest point)` chosen
/// on the validation suites `validation`.
fn write_chosen(
    settings: &Settings,
    out: &Path,
    validation: &[String],
    (round, rate, far): (usize, f64, f32),
) -> anyhow::Result<()> {
    let path = out.join("chosen.json");
    let json = serde_json::json!({
        "round": round,
        "model": settings.model(out, round),
        "validation_success": rate,
        "validation_mean_farthest_m": far,
        "chosen_on": validation,
    });
    std::fs::write(&path, serde_json::to_string_pretty(&json).expect("json"))
        .with_context(|| format!("writing {}", path.display()))?;
    println!(
        "chosen on {}: round {round} ({:.1}% of the layouts, mean over suites), {}",
        validation.join(", "),
        100.0 * rate,
        settings.model(out, round).display()
    );
    Ok(())
}
