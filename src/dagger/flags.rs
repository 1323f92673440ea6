//! `dagger`'s command line as a library type, as [`crate::cli`] is `trials`': the flags, and
//! the [`Settings`] they give.

use std::path::PathBuf;

use anyhow::bail;

use super::{Gating, Settings};
use crate::cli::{SuiteArg, VALIDATION_SUITES};
use crate::learn::args::NetworkArgs;
use crate::learn::{LearnedPolicy, LrSchedule, ModelConfig, ModelKind, Preset};

/// `dagger`'s flags: a new run's settings, or the run to resume and extend.
#[derive(clap::Args, Debug, Clone)]
pub struct DaggerArgs {
    /// The student network of round 0, when it is trained here (see `train --help`); later
    /// rounds keep round 0's network. With --bc-model only --model is given: the network is
    /// that run's.
    #[command(flatten)]
    pub network: NetworkArgs,
    /// Rounds after round 0 (behaviour cloning) [default: 3]; with --resume, extends the run
    /// to this many.
    #[arg(long)]
    pub rounds: Option<usize>,
    /// Simulated minutes recorded per round.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Run folder: dagger.json, round-K/{data,model,trials}, rounds.csv, rounds.png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Continue the run in --out with its saved settings (only --rounds, --scene and
    /// --round-iterations may change them, for the rounds they add).
    #[arg(long, conflicts_with_all = [
        "model", "minutes", "teacher", "beta", "gate", "takeover", "perturb_rate", "preset",
        "iterations", "seed", "trials", "bc_data", "bc_model", "sequence", "no_heading", "hidden", "yaw_rate", "maps",
        "validation", "downsample", "fc_input", "temporal", "label_lead", "frame_stride", "lr_schedule",
        "keyframe_weight", "aim_weight", "channels",
    ])]
    pub resume: bool,
    /// The labelling pilot, NAME[:ARG].
    #[arg(long, default_value = "teacher")]
    pub teacher: String,
    /// Round k flies the teacher's own command on a tick with probability BETA^k (with
    /// `--gate dagger`).
    #[arg(long, default_value_t = 0.5)]
    pub beta: f32,
    /// Who flies the later rounds' ticks: `dagger` (β mixing; the teacher labels every
    /// frame) or `human` (HG-DAgger: the student flies until the teacher takes over as a
    /// person watching would, late and for at least 1 s; only those frames are labels). With
    /// `--teacher human-sim` the person is simulated.
    #[arg(long, value_enum, default_value_t = Gating::Dagger)]
    pub gate: Gating,
    /// The teacher takes over when the drone's body clearance is below this, metres
    /// [default: 0.15 with `--gate dagger`, 0.5 with `--gate human`].
    #[arg(long)]
    pub takeover: Option<f32>,
    /// Recovery perturbations per simulated second in round 0 (later rounds have none: the
    /// student's own mistakes take their place).
    #[arg(long, default_value_t = 0.15)]
    pub perturb_rate: f32,
    /// Training preset of every round.
    #[arg(long, value_enum, default_value_t = Preset::Cpu)]
    pub preset: Preset,
    /// Training iterations of round 0; default: the preset's.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Training iterations of each later round (warm-started); default: half of round 0's.
    /// With --resume and a larger --rounds, those of the added rounds.
    #[arg(long)]
    pub round_iterations: Option<usize>,
    /// Scene whose generator makes the training layouts [default: scenes/train.ron]; with
    /// --resume and a larger --rounds, that of the added rounds.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// First layout seed; round k uses seeds from SEED + 100000·k.
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// Trials per `--map` after each round.
    #[arg(long, default_value_t = 10)]
    pub trials: u32,
    /// A validation suite each round's student flies, SCENE.ron[:N] (N layouts, one trial
    /// each); repeat for several. The round is chosen on their mean success. Default: the
    /// shipped suites, `scenes/validation*.ron`, 100 layouts each.
    #[arg(long, value_name = "SCENE.ron[:N]", default_values = VALIDATION_SUITES)]
    pub validation: Vec<SuiteArg>,
    /// Round 0's data: an existing session (from `record`) instead of recording one.
    #[arg(long, value_name = "DIR", requires = "bc_model")]
    pub bc_data: Option<PathBuf>,
    /// Round 0's student: an existing run (from `train`, on --bc-data) instead of training
    /// one.
    #[arg(long, value_name = "DIR", requires = "bc_data")]
    pub bc_model: Option<PathBuf>,
    /// 3D-CNN: sequence training with windows of N clips (see `train --sequence`); 0 trains
    /// on single clips.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub sequence: usize,
    /// Label every round's frames with the command N frames (15 Hz) later, to undo a
    /// person's reaction delay (see `train --label-lead`); 0 (default): as recorded.
    #[arg(long, value_name = "FRAMES", default_value_t = 0)]
    pub label_lead: usize,
    /// `constant` (default): every round trains at the preset's learning rate; `cosine`:
    /// each round's rate is annealed from it towards 0 at its last iteration (see `train
    /// --lr-schedule`), a warm-started round starting again from the full rate.
    #[arg(long, value_enum, default_value_t = LrSchedule::Constant)]
    pub lr_schedule: LrSchedule,
    /// Every round's loss weight of a key clip, one whose command changed in the 3 frames
    /// before it (see `train --keyframe-weight`); 1 (default): all clips alike. Round 0 is
    /// trained with it too, unless it is `--bc-model`'s.
    #[arg(long, value_name = "W", default_value_t = 1.0)]
    pub keyframe_weight: f32,
    /// Every round also learns the teacher's aim, weighted W (see `train --aim-weight`); a
    /// round 0 trained here gets the aim's unit, and a --bc-model must have one. 0 (default):
    /// the commands alone.
    #[arg(long, value_name = "W", default_value_t = 0.0)]
    pub aim_weight: f32,
    /// Maps also flown after each round, for the report only (none by default): their
    /// columns in rounds.csv are marked `report_only_`, and no choice reads them. Test maps
    /// are flown once, after every choice (EVALUATION.md).
    #[arg(long = "map", value_name = "SCENE.ron", num_args = 1..)]
    pub maps: Vec<PathBuf>,
    /// burn backend that trains the rounds and flies the students: `cpu` (default), `wgpu`
    /// or `cuda` (with their cargo features). Each round's `eval.json` records it.
    #[arg(long, value_enum, default_value_t)]
    pub backend: crate::learn::Backend,
}

impl DaggerArgs {
    /// The flags in `args` (without the program name), read as `dagger` reads its command
    /// line; a bad or missing flag is an error with clap's message.
    pub fn parse(args: impl IntoIterator<Item = String>) -> Result<Self, String> {
        #[derive(clap::Parser)]
        #[command(name = "dagger")]
        struct Command {
            #[command(flatten)]
            args: DaggerArgs,
        }
        let argv = std::iter::once("dagger".to_owned()).chain(args);
        clap::Parser::try_parse_from(argv)
            .map(|c: Command| c.args)
            .map_err(|e| e.to_string())
    }

    /// The settings of the run the flags describe: a new one, or (`--resume`) the one in
    /// `--out`, extended to `--rounds`.
    pub fn settings(&self) -> anyhow::Result<Settings> {
        if self.resume {
            let settings = Settings::load(&self.out)?;
            let rounds = self.rounds.unwrap_or(settings.rounds);
            return settings.extended(&self.out, rounds, self.scene.clone(), self.round_iterations);
        }
        let kind = self.network.kind()?;
        if self.out.exists() && std::fs::read_dir(&self.out)?.next().is_some() {
            bail!(
                "{}: run folder is not empty; choose another --out, or --resume to continue it",
                self.out.display()
            );
        }
        let iterations = self.iterations.unwrap_or(self.preset.iterations());
        let settings = Settings {
            network: round0_network(self, kind)?,
            rounds: self.rounds.unwrap_or(3),
            minutes: self.minutes,
            teacher: self.teacher.clone(),
            beta: self.beta,
            gate: self.gate,
            takeover: self.takeover.unwrap_or(self.gate.default_takeover()),
            perturb_rate: self.perturb_rate,
            preset: self.preset,
            iterations,
            round_iterations: self.round_iterations.unwrap_or(iterations.div_ceil(2)),
            scene: self
                .scene
                .clone()
                .unwrap_or_else(|| "scenes/train.ron".into()),
            later: Vec::new(),
            seed: self.seed,
            trials: self.trials,
            maps: self.maps.clone(),
            validation: self.validation.clone(),
            bc_data: self.bc_data.clone(),
            bc_model: self.bc_model.clone(),
            sequence: self.sequence,
            label_lead: self.label_lead,
            lr_schedule: self.lr_schedule,
            keyframe_weight: self.keyframe_weight,
            aim_weight: self.aim_weight,
        };
        settings.check()?;
        Ok(settings)
    }
}

/// Round 0's network: the one the flags describe, or `--bc-model`'s (then the flags may name
/// only its kind).
fn round0_network(args: &DaggerArgs, kind: ModelKind) -> anyhow::Result<ModelConfig> {
    let Some(model) = &args.bc_model else {
        let network = args.network.config(args.preset)?;
        return crate::learn::args::learning_the_aim(network, args.aim_weight);
    };
    if args.network.shapes_network() {
        bail!(
            "--bc-model {}: round 0's network is that run's; give only --model with it",
            model.display()
        );
    }
    let policy = LearnedPolicy::load(model, kind)?;
    if policy.members() > 1 {
        bail!(
            "--bc-model {}: an ensemble of {} runs; DAgger warm-starts one network, so name \
             one of its members",
            model.display(),
            policy.members()
        );
    }
    if args.aim_weight > 0.0 && !policy.config().learns_aim {
        bail!(
            "--bc-model {}: --aim-weight {} trains the aim's unit, which that network lacks \
             (train it with --aim-weight)",
            model.display(),
            args.aim_weight
        );
    }
    Ok(policy.config().clone())
}
