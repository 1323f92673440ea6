//! `play`: fly the drone yourself in a window and record demonstrations, or watch a student
//! fly and take over when it goes wrong (`--student`, human-gated DAgger); feature `play`.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use anyhow::Context;
use bevy::prelude::*;
use bevy::window::WindowResolution;
use clap::Parser;

use kestrel::SimPlugin;
use kestrel::components::camera::CameraConfig;
use kestrel::components::episode::EpisodeSeed;
use kestrel::components::play::{Bindings, PlaySession};
use kestrel::policy::recorder::Tape;
use kestrel::scene::Scene;
use kestrel::systems::play::PlayPlugin;
use kestrel::vocab::{Command, RendererKind};

/// Fly the drone with keyboard or gamepad; R records frames with your commands.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Scene to fly.
    #[arg(long, default_value = "scenes/train.ron")]
    scene: PathBuf,
    /// Input bindings (see the file for the format).
    #[arg(long, default_value = "assets/bindings.ron")]
    bindings: PathBuf,
    /// Dataset folder for recordings; must not exist or be empty. Default:
    /// data/human-<unix time>.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// First seed of start jitter and layouts.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write every drone-camera frame as PNG under DIR/episode_NNNN/.
    #[arg(long, value_name = "DIR")]
    dump_frames: Option<PathBuf>,
    /// A learned policy that flies until you take over, NAME:RUN (e.g. `3dcnn:runs/a`, or
    /// `3dcnn:assets/models/3dcnn@mirror`): human-gated DAgger. Hold a turn, or the
    /// take-over input (Shift), to fly yourself until you let go; a recording then labels
    /// only your takeovers, and `train` or `dagger --bc-data` pool it like any session.
    #[arg(long, value_name = "NAME:RUN")]
    student: Option<String>,
    /// Renderer of the drone camera: `cpu` (the default, as in headless trials and expert
    /// recordings) or `gpu` (Bevy render-to-texture with readback).
    #[arg(long, value_enum, default_value_t = RendererArg::Cpu)]
    renderer: RendererArg,
    /// Leave after SECONDS of wall-clock time unpaused, as Esc does (closing any recording);
    /// on leaving, `play` prints whether it kept up with real time (frames shown, shown
    /// late, unshown and lost to lag).
    #[arg(long, value_name = "SECONDS")]
    quit_after: Option<f64>,
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum RendererArg {
    Cpu,
    Gpu,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let scene = Scene::load(&args.scene)?;
    let bindings = Bindings::load(&args.bindings).map_err(anyhow::Error::msg)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| kestrel::timestamped_dir("data", "human"));
    if out.exists()
        && std::fs::read_dir(&out)
            .context("reading --out")?
            .next()
            .is_some()
    {
        anyhow::bail!(
            "{}: dataset folder is not empty; choose another --out",
            out.display()
        );
    }
    if let Some(spec) = &args.student {
        // Refused before a window opens, naming the run: a missing or broken model.
        kestrel::systems::policy::policy_registry(
            &kestrel::systems::learned::with_learned_policies,
        )
        .create(spec)
        .with_context(|| format!("--student {spec}"))?;
    }
    App::new()
        .add_plugins(DefaultPlugins.set(WindowPlugin {
            primary_window: Some(Window {
                title: "kestrel play".into(),
                resolution: WindowResolution::new(1280, 720),
                ..default()
            }),
            ..default()
        }))
        .add_plugins(
            SimPlugin::default().with_camera(CameraConfig {
                renderer: match args.renderer {
                    RendererArg::Cpu => RendererKind::Cpu,
                    RendererArg::Gpu => RendererKind::Gpu,
                },
                dump_dir: args
                    .dump_frames
                    .as_ref()
                    .map(|root| root.join("episode_0000")),
            }),
        )
        .insert_resource(scene)
        .insert_resource(EpisodeSeed(args.seed))
        .add_plugins((kestrel::systems::learned::LearnedPoliciesPlugin, PlayPlugin))
        .insert_resource(session(&args, out))
        .add_systems(Startup, move |mut commands: Commands| {
            commands.spawn((Name::new("pilot_input"), bindings.input_map()));
        })
        .run();
    Ok(())
}

/// The play session of `args`, recording into `out`.
fn session(args: &Args, out: PathBuf) -> PlaySession {
    PlaySession {
        scene_file: args.scene.clone(),
        bindings_file: args.bindings.clone(),
        out,
        seed: args.seed,
        episodes: 0,
        layouts: 0,
        input: Arc::new(Mutex::new(Command::Straight)),
        student: args.student.clone(),
        taking_over: Arc::default(),
        flying: Arc::default(),
        tape: Arc::new(Mutex::new(Tape::default())),
        writer: None,
        frames_recorded: 0,
        last_outcome: None,
        dump_root: args.dump_frames.clone(),
        quit_after_s: args.quit_after,
    }
}
