//! `dagger`: DAgger (Ross, Gordon & Bagnell 2011) as one command. Round 0 is behaviour
//! cloning: the teacher flies fresh training layouts (with recovery perturbations) and the
//! student is trained on its labels. In every later round the current student flies fresh
//! layouts, mixed with the teacher (β = BETA^round) and with the teacher taking over near a
//! collision; the teacher labels every frame, the data of all rounds so far is pooled, and
//! the student is retrained from the previous round's weights. Each round's data, model and
//! test-map trials report are kept; `rounds.csv` and `rounds.png` show success per round.
//!
//! An interrupted run resumes where it stopped with `--resume --out DIR`; `--resume --rounds N`
//! extends a run to N rounds, and `--scene` or `--round-iterations` with it change those of
//! the added rounds only (the bundled 3D-CNN's rounds 5–12 fly `scenes/dense.ron`). `--bc-data` and
//! `--bc-model` make an existing session and trained run round 0, so DAgger can start from a
//! behaviour-cloning run made with `record` and `train`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::data::dataset::Dataset;
use burn::prelude::Device;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use kestrel::learn::{LearnedPolicy, ModelConfig, ModelKind, Preset, TrainConfig, Trainer};
use kestrel::policy::mixing::{Perturbations, Student};
use kestrel::record::{RecordPlan, record_session};
use kestrel::scene::Scene;
use kestrel::systems::learned::with_learned_policies;
use kestrel::systems::policy::policy_registry;
use kestrel::trials::Shard;
use kestrel::vocab::{HEIGHT, HISTORY_LEN, RendererKind, WIDTH};

/// Train a student by DAgger: behaviour cloning, then rounds of student flights labelled by
/// the teacher.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Student network: 3dcnn, cnn or dnn.
    #[arg(long, value_enum)]
    model: Option<ModelKind>,
    /// Rounds after round 0 (behaviour cloning) [default: 3]; with --resume, extends the run
    /// to this many.
    #[arg(long)]
    rounds: Option<usize>,
    /// Simulated minutes recorded per round.
    #[arg(long, default_value_t = 10.0)]
    minutes: f64,
    /// Run folder: dagger.json, round-K/{data,model,trials}, rounds.csv, rounds.png.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Continue the run in --out with its saved settings (only --rounds, --scene and
    /// --round-iterations may change them, for the rounds they add).
    #[arg(long, conflicts_with_all = [
        "model", "minutes", "teacher", "beta", "takeover", "perturb_rate", "preset",
        "iterations", "seed", "trials", "bc_data", "bc_model", "sequence", "no_heading", "hidden", "yaw_rate", "maps",
    ])]
    resume: bool,
    /// The labelling pilot, NAME[:ARG].
    #[arg(long, default_value = "teacher")]
    teacher: String,
    /// Round k flies the teacher's own command on a tick with probability BETA^k.
    #[arg(long, default_value_t = 0.5)]
    beta: f32,
    /// The teacher takes over while the drone's body clearance is below this, metres.
    #[arg(long, default_value_t = 0.15)]
    takeover: f32,
    /// Recovery perturbations per simulated second in round 0 (later rounds have none: the
    /// student's own mistakes take their place).
    #[arg(long, default_value_t = 0.15)]
    perturb_rate: f32,
    /// Training preset of every round.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    preset: Preset,
    /// Training iterations of round 0; default: the preset's.
    #[arg(long)]
    iterations: Option<usize>,
    /// Training iterations of each later round (warm-started); default: half of round 0's.
    /// With --resume and a larger --rounds, those of the added rounds.
    #[arg(long)]
    round_iterations: Option<usize>,
    /// Scene whose generator makes the training layouts [default: scenes/train.ron]; with
    /// --resume and a larger --rounds, that of the added rounds.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// First layout seed; round k uses seeds from SEED + 100000·k.
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Trials per test map after each round.
    #[arg(long, default_value_t = 10)]
    trials: u32,
    /// Round 0's data: an existing session (from `record`) instead of recording one.
    #[arg(long, value_name = "DIR", requires = "bc_model")]
    bc_data: Option<PathBuf>,
    /// Round 0's student: an existing run (from `train`, on --bc-data) instead of training
    /// one.
    #[arg(long, value_name = "DIR", requires = "bc_data")]
    bc_model: Option<PathBuf>,
    /// 3D-CNN: sequence training with windows of N clips (see `train --sequence`); 0 trains
    /// on single clips.
    #[arg(long, value_name = "N", default_value_t = 0)]
    sequence: usize,
    /// Round 0's student (when trained here) decides from the frames alone, without the
    /// heading (see `train --no-heading`); later rounds keep what round 0's network reads.
    #[arg(long)]
    no_heading: bool,
    /// Round 0's student (when trained here) has a hidden layer of N units (see `train
    /// --hidden`); later rounds keep round 0's network.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        conflicts_with = "bc_model"
    )]
    hidden: usize,
    /// Round 0's student (when trained here) also reads the yaw rate (see `train
    /// --yaw-rate`); later rounds keep round 0's network.
    #[arg(long, conflicts_with_all = ["bc_model", "no_heading"])]
    yaw_rate: bool,
    /// Test maps flown after each round.
    #[arg(long = "map", value_name = "SCENE.ron", num_args = 1.., default_values = [
        "scenes/test_1.ron", "scenes/test_2.ron", "scenes/test_3.ron", "scenes/test_4.ron",
    ])]
    maps: Vec<PathBuf>,
}

/// Everything that determines a DAgger run; saved as `dagger.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Settings {
    model: ModelKind,
    rounds: usize,
    minutes: f64,
    teacher: String,
    beta: f32,
    takeover: f32,
    perturb_rate: f32,
    preset: Preset,
    iterations: usize,
    round_iterations: usize,
    scene: PathBuf,
    /// Rounds added by extending the run, with their own generator and iterations; runs
    /// saved before it have none.
    #[serde(default)]
    later: Vec<LaterRounds>,
    seed: u64,
    trials: u32,
    maps: Vec<PathBuf>,
    #[serde(default)]
    bc_data: Option<PathBuf>,
    #[serde(default)]
    bc_model: Option<PathBuf>,
    /// Sequence training's window (0: clips); runs saved before it read as 0.
    #[serde(default)]
    sequence: usize,
    /// Whether round 0's network reads the heading; runs saved before it read as false.
    #[serde(default)]
    heading: bool,
    /// Units of round 0's hidden layer (0: none); runs saved before it read as 0.
    #[serde(default)]
    hidden: usize,
    /// Whether round 0's network reads the yaw rate; runs saved before it read as false.
    #[serde(default)]
    yaw_rate: bool,
}

/// From round `from_round` on, the layouts come from `scene` and each round trains
/// `round_iterations` iterations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct LaterRounds {
    from_round: usize,
    scene: PathBuf,
    round_iterations: usize,
}

impl Settings {
    /// The scene whose generator makes round `round`'s layouts.
    fn scene(&self, round: usize) -> &Path {
        self.later_of(round)
            .map_or(&self.scene, |later| &later.scene)
    }

    /// Training iterations of round `round` (> 0).
    fn round_iterations(&self, round: usize) -> usize {
        self.later_of(round)
            .map_or(self.round_iterations, |later| later.round_iterations)
    }

    fn later_of(&self, round: usize) -> Option<&LaterRounds> {
        self.later.iter().rfind(|later| later.from_round <= round)
    }

    fn beta(&self, round: usize) -> f32 {
        self.beta.powi(round as i32)
    }

    /// The session of round `round`.
    fn data(&self, out: &Path, round: usize) -> PathBuf {
        match (&self.bc_data, round) {
            (Some(dir), 0) => dir.clone(),
            _ => round_dir(out, round).join("data"),
        }
    }

    /// The trained run of round `round`.
    fn model(&self, out: &Path, round: usize) -> PathBuf {
        match (&self.bc_model, round) {
            (Some(dir), 0) => dir.clone(),
            _ => round_dir(out, round).join("model"),
        }
    }
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    kestrel::learn::keep_freed_memory();
    let settings = settings(&args)?;
    policy_registry(&with_learned_policies).create(&settings.teacher)?;
    for round in 0..=settings.rounds {
        let dir = round_dir(&args.out, round);
        println!(
            "== round {round} of {} (β = {:.3}, data {}): {}",
            settings.rounds,
            settings.beta(round),
            match (&settings.bc_data, round) {
                (Some(data), 0) => data.display().to_string(),
                _ => format!("from layouts of {}", settings.scene(round).display()),
            },
            dir.display()
        );
        record_round(&settings, &args.out, round)?;
        train_round(&settings, &args.out, round)?;
        trials_round(&settings, &args.out, round)?;
        write_rounds(&settings, &args.out)?;
    }
    println!("Rounds: {}", args.out.join("rounds.csv").display());
    Ok(())
}

/// The settings from the flags (a new run) or from `dagger.json` (`--resume`).
fn settings(args: &Args) -> anyhow::Result<Settings> {
    let path = args.out.join("dagger.json");
    if args.resume {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: not a dagger run to resume", path.display()))?;
        let mut settings: Settings = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a dagger settings file", path.display()))?;
        let rounds = args.rounds.unwrap_or(settings.rounds);
        if rounds < settings.rounds {
            bail!(
                "--rounds {rounds}: {} has {} rounds; a run can be extended, not shortened",
                path.display(),
                settings.rounds
            );
        }
        if rounds == settings.rounds {
            if args.scene.is_some() || args.round_iterations.is_some() {
                bail!(
                    "--scene and --round-iterations with --resume are those of added rounds: give a --rounds above {}",
                    settings.rounds
                );
            }
            return Ok(settings);
        }
        let added = settings.rounds + 1;
        let later = LaterRounds {
            from_round: added,
            scene: args
                .scene
                .clone()
                .unwrap_or_else(|| settings.scene(added).to_owned()),
            round_iterations: args
                .round_iterations
                .unwrap_or_else(|| settings.round_iterations(added)),
        };
        Scene::load(&later.scene)?;
        if later.scene != settings.scene(added)
            || later.round_iterations != settings.round_iterations(added)
        {
            settings.later.push(later);
        }
        settings.rounds = rounds;
        save_settings(&path, &settings)?;
        return Ok(settings);
    }
    let Some(model_kind) = args.model else {
        bail!("--model is required (3dcnn, cnn or dnn) unless --resume");
    };
    if args.out.exists() && std::fs::read_dir(&args.out)?.next().is_some() {
        bail!(
            "{}: run folder is not empty; choose another --out, or --resume to continue it",
            args.out.display()
        );
    }
    if !(0.0..=1.0).contains(&args.beta) {
        bail!("--beta {}: expected a number in 0–1", args.beta);
    }
    if args.minutes <= 0.0 {
        bail!("--minutes {}: expected a positive number", args.minutes);
    }
    let iterations = args.iterations.unwrap_or(args.preset.iterations());
    let settings = Settings {
        model: model_kind,
        rounds: args.rounds.unwrap_or(3),
        minutes: args.minutes,
        teacher: args.teacher.clone(),
        beta: args.beta,
        takeover: args.takeover,
        perturb_rate: args.perturb_rate,
        preset: args.preset,
        iterations,
        round_iterations: args.round_iterations.unwrap_or(iterations.div_ceil(2)),
        scene: args
            .scene
            .clone()
            .unwrap_or_else(|| "scenes/train.ron".into()),
        later: Vec::new(),
        seed: args.seed,
        trials: args.trials,
        maps: args.maps.clone(),
        bc_data: args.bc_data.clone(),
        bc_model: args.bc_model.clone(),
        sequence: args.sequence,
        heading: !args.no_heading,
        hidden: args.hidden,
        yaw_rate: args.yaw_rate,
    };
    if let Some(model) = &settings.bc_model {
        let members = LearnedPolicy::load(model, model_kind)?.members();
        if members > 1 {
            bail!(
                "--bc-model {}: an ensemble of {members} runs; DAgger warm-starts one network, \
                 so name one of its members",
                model.display()
            );
        }
    }
    round0_model(&settings)
        .check()
        .map_err(|e| anyhow::anyhow!("--hidden {}: {e}", settings.hidden))?;
    Scene::load(&settings.scene)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    save_settings(&path, &settings)?;
    Ok(settings)
}

fn save_settings(path: &Path, settings: &Settings) -> anyhow::Result<()> {
    std::fs::write(
        path,
        serde_json::to_string_pretty(settings).expect("settings serialize"),
    )
    .with_context(|| format!("writing {}", path.display()))
}

fn round_dir(out: &Path, round: usize) -> PathBuf {
    out.join(format!("round-{round}"))
}

/// The policy spec of round `round`'s student.
fn student_spec(settings: &Settings, out: &Path, round: usize) -> String {
    format!(
        "{}:{}",
        settings.model.as_str(),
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
    let plan = RecordPlan {
        scene: &scene,
        scene_file: settings.scene(round),
        pilot_name: &settings.teacher,
        seconds: settings.minutes * 60.0,
        seed: settings.seed + 100_000 * round as u64,
        shard: Shard::WHOLE,
        perturbations: Perturbations {
            rate_hz: if round == 0 {
                settings.perturb_rate
            } else {
                0.0
            },
            ..Perturbations::default()
        },
        resume: false,
    };
    let previous = (round > 0).then(|| settings.model(out, round - 1));
    if let Some(model) = &previous {
        // Fail before recording anything if the student cannot fly.
        LearnedPolicy::load(model, settings.model)?;
    }
    let student = || -> Result<Option<Student>, String> {
        let Some(model) = &previous else {
            return Ok(None);
        };
        let policy = LearnedPolicy::load(model, settings.model).map_err(|e| e.to_string())?;
        Ok(Some(Student {
            policy: Box::new(policy),
            beta: settings.beta(round),
            takeover_clearance: settings.takeover,
        }))
    };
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

/// The network round 0 trains when no `--bc-model` is given.
fn round0_model(settings: &Settings) -> ModelConfig {
    ModelConfig::new(
        settings.model,
        HISTORY_LEN,
        WIDTH,
        HEIGHT,
        RendererKind::Cpu,
    )
    .with_downsample(settings.preset.downsample())
    .with_fc_input(kestrel::learn::FcInput::All)
    .with_temporal(kestrel::learn::Temporal::Causal)
    .with_heading(settings.heading)
    .with_hidden(settings.hidden)
    .with_yaw_rate(settings.yaw_rate)
}

/// Trains round `round`'s student on the data of rounds 0..=round, warm-started from the
/// previous round's, unless it is trained; resumes a run stopped mid-training.
fn train_round(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<()> {
    let dir = settings.model(out, round);
    if dir.join("eval.json").exists() || (round == 0 && settings.bc_model.is_some()) {
        check_kind(settings, &dir)?;
        return Ok(());
    }
    let device = Device::default();
    let trainer = if dir.join("train.json").exists() {
        check_kind(settings, &dir)?;
        Trainer::resume(&dir, device)?
    } else {
        let sessions = (0..=round).map(|r| settings.data(out, r)).collect();
        // Later rounds keep the previous round's network as it is (input size, FC input).
        let (model, iterations, init_from) = if round == 0 {
            (round0_model(settings), settings.iterations, None)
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
        let config = TrainConfig::new(model, settings.preset, sessions, iterations)
            .with_learning_rate(settings.preset.learning_rate())
            .with_seed(settings.seed + round as u64)
            .with_init_from(init_from)
            .with_sequence(sequence);
        Trainer::create(&dir, config, device)?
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

/// Refuses a round folder whose model is of another kind than this run's.
fn check_kind(settings: &Settings, dir: &Path) -> anyhow::Result<()> {
    let path = dir.join("config.json");
    let config =
        ModelConfig::read(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if config.kind != settings.model {
        bail!(
            "{}: this round's model is a `{}`, but the run in dagger.json trains a `{}`; \
             use another --out",
            path.display(),
            config.kind.as_str(),
            settings.model.as_str()
        );
    }
    Ok(())
}

/// Flies round `round`'s student on the test maps (resuming an interrupted report).
fn trials_round(settings: &Settings, out: &Path, round: usize) -> anyhow::Result<()> {
    let dir = round_dir(out, round).join("trials");
    if dir.join("trials.csv").exists() {
        return Ok(());
    }
    let mut argv: Vec<String> = vec!["trials".into(), "--headless".into()];
    if dir.join("run.json").exists() {
        argv.push("--resume".into());
    } else {
        argv.extend(["--policy".into(), student_spec(settings, out, round)]);
        argv.extend(["--trials".into(), settings.trials.to_string()]);
        argv.push("--map".into());
        argv.extend(settings.maps.iter().map(|m| m.display().to_string()));
    }
    argv.extend(["--out".into(), dir.display().to_string()]);
    kestrel::cli::trials_with_args(argv, &with_learned_policies)
}

/// `rounds.csv` and `rounds.png` from every round with a finished report.
fn write_rounds(settings: &Settings, out: &Path) -> anyhow::Result<()> {
    let maps: Vec<String> = settings
        .maps
        .iter()
        .map(|m| Scene::load(m).map(|s| s.name))
        .collect::<Result<_, _>>()?;
    let mut csv = String::from("round,beta,frames");
    for map in &maps {
        write!(csv, ",{map}_success,{map}_farthest_m").expect("writing to a String");
    }
    csv.push('\n');
    let mut rows = Vec::new();
    let mut frames = 0;
    // Each round's student, found by kind: the folder may have moved since it flew.
    let kind = format!("{}:", settings.model.as_str());
    for round in 0..=settings.rounds {
        let dir = round_dir(out, round);
        let report = dir.join("trials");
        if !report.join("trials.csv").exists() {
            break;
        }
        let summary = kestrel::trials::Summary::new(
            &kestrel::trials::read_results(&report).map_err(anyhow::Error::msg)?,
        );
        frames += kestrel::dataset::Dataset::open(&settings.data(out, round))?
            .episodes
            .iter()
            .map(|e| e.labels.len())
            .sum::<usize>();
        let Some(student) = summary.policies.iter().find(|p| p.starts_with(&kind)) else {
            bail!("{}: no trials of a {kind} student", report.display());
        };
        let mut rates = Vec::new();
        write!(csv, "{round},{},{frames}", settings.beta(round)).expect("writing to a String");
        for map in &maps {
            let (rate, far) = summary
                .cell(student, map)
                .map_or((0.0, 0.0), |c| (c.success_rate(), c.mean_farthest_x));
            write!(csv, ",{rate:.3},{far:.2}").expect("writing to a String");
            rates.push(rate);
        }
        csv.push('\n');
        rows.push((round, rates));
    }
    let path = out.join("rounds.csv");
    std::fs::write(&path, csv).with_context(|| format!("writing {}", path.display()))?;
    let title = format!("DAgger: {} success per round", settings.model.as_str());
    kestrel::plot::rounds_curve(&out.join("rounds.png"), &title, &maps, &rows)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", out.join("rounds.png").display()))
}
