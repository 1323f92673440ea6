//! `dagger`: DAgger as one command, the loop of [`kestrel::dagger`] (see its docs for the
//! rounds, the validation suite and `chosen.json`).
//!
//! An interrupted run resumes where it stopped with `--resume --out DIR`; `--resume --rounds N`
//! extends a run to N rounds, and `--scene` or `--round-iterations` with it change those of
//! the added rounds only (the bundled 3D-CNN's rounds 5–12 fly `scenes/dense.ron`). `--bc-data` and
//! `--bc-model` make an existing session and trained run round 0, so DAgger can start from a
//! behaviour-cloning run made with `record` and `train`.

use std::path::PathBuf;

use anyhow::bail;
use clap::Parser;

use kestrel::cli::SuiteArg;
use kestrel::dagger::{LaterRounds, SETTINGS_FILE, Settings};
use kestrel::learn::{LearnedPolicy, ModelKind, Preset};
use kestrel::scene::Scene;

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
        "validation",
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
    /// Trials per `--map` after each round.
    #[arg(long, default_value_t = 10)]
    trials: u32,
    /// The validation suite each round's student flies, SCENE.ron[:N] (N layouts, one trial
    /// each): the flights a round is chosen on.
    #[arg(
        long,
        value_name = "SCENE.ron[:N]",
        default_value = "scenes/validation.ron:100"
    )]
    validation: SuiteArg,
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
    /// Maps also flown after each round, for the report only (none by default): their
    /// columns in rounds.csv are marked `report_only_`, and no choice reads them. Test maps
    /// are flown once, after every choice (EVALUATION.md).
    #[arg(long = "map", value_name = "SCENE.ron", num_args = 1..)]
    maps: Vec<PathBuf>,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    kestrel::learn::keep_freed_memory();
    let settings = settings(&args)?;
    kestrel::dagger::run(&settings, &args.out)
}

/// The settings from the flags (a new run) or from `dagger.json` (`--resume`).
fn settings(args: &Args) -> anyhow::Result<Settings> {
    let path = args.out.join(SETTINGS_FILE);
    if args.resume {
        let mut settings = Settings::load(&args.out)?;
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
        validation: Some(args.validation.clone()),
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
    settings
        .round0_model()
        .check()
        .map_err(|e| anyhow::anyhow!("--hidden {}: {e}", settings.hidden))?;
    Scene::load(&settings.scene)?;
    let validation = Scene::load(&args.validation.scene)?;
    if validation.generator.is_none() {
        bail!(
            "--validation {}: scene `{}` has no generator to draw layouts from",
            args.validation.scene.display(),
            validation.name
        );
    }
    Ok(settings)
}
