//! Play mode: a human flies the drone in a window. Leafwing turns keys and gamepad into
//! [`PlayAction`]s; the held turn becomes the command the human policy flies at 15 Hz; the
//! drone camera's frames are recorded with that command, in the same format as `record`.
//!
//! With a student (`play --student NAME:RUN`) it is human-gated DAgger: the learned policy
//! flies, and a held turn or take-over input hands the controls to the person until they
//! let go ([`Gate::Hand`]). The recording then labels only the takeover frames
//! ([`Labelled::Takeovers`]), and the HUD shows who flies and the student's probabilities.

use bevy::asset::RenderAssetUsages;
use bevy::core_pipeline::tonemapping::Tonemapping;
use bevy::ecs::system::RunSystemOnce;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat};
use bevy::render::view::Msaa;
use leafwing_input_manager::prelude::*;

use crate::components::camera::{CameraConfig, CameraWorld, DroneCamera, Frames};
use crate::components::drone::{Drone, HeadingCommand, heading};
use crate::components::episode::{Episode, EpisodeSeed, SimClock};
use crate::components::play::{ChaseCamera, FrameView, Hud, Pace, PlayAction, PlaySession};
use crate::components::policy::{Pilot, PolicyRegistry};
use crate::components::scene::{ObstacleIndex, Wall};
use crate::dataset::{EpisodeSummary, FlownBy, Labelled, Manifest, SessionWriter};
use crate::policy::human::Human;
use crate::policy::mixing::{Gate, Perturbations, Student};
use crate::policy::recorder::Recorder;
use crate::render::gpu::{Surface, SurfaceMaterialPlugin, spawn_surfaces};
use crate::scene::Scene;
use crate::vocab::{Command, HEIGHT, WIDTH, forward};

/// The windowed play mode on top of `SimPlugin` and `CameraPlugin`.
pub struct PlayPlugin;

impl Plugin for PlayPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins((
            InputManagerPlugin::<PlayAction>::default(),
            SurfaceMaterialPlugin,
        ))
        .add_systems(
            Startup,
            begin_play.after(crate::systems::camera::mount_cameras),
        )
        .init_resource::<Pace>()
        .add_systems(
            Update,
            (
                keep_pace,
                hold_turn_command,
                episode_flow,
                follow_drone,
                show_frame,
                update_hud,
            )
                .chain(),
        );
    }
}

/// Spawns the 3D view, the HUD and the pilot of the first episode.
pub fn begin_play(world: &mut World) {
    let view = world.resource::<CameraWorld>().0.clone();
    spawn_surfaces(world, &view);
    world.spawn((
        Name::new("chase_camera"),
        ChaseCamera,
        Camera3d::default(),
        Camera {
            clear_color: ClearColorConfig::Custom(Color::linear_rgb(view.sky, view.sky, view.sky)),
            ..default()
        },
        Tonemapping::None,
        // With multisampling, lavapipe drew a fifth of the camera frames too late to show.
        Msaa::Off,
        Transform::from_xyz(-4.0, 3.0, 0.0).looking_at(Vec3::new(2.0, 1.0, 0.0), Vec3::Y),
    ));
    let image = Image::new_fill(
        Extent3d {
            width: WIDTH as u32,
            height: HEIGHT as u32,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        &[0, 0, 0, 255],
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::default(),
    );
    let image = world.resource_mut::<Assets<Image>>().add(image);
    world.spawn((
        Name::new("drone_camera_view"),
        FrameView {
            image: image.clone(),
            shown: None,
        },
        ImageNode::new(image),
        Node {
            position_type: PositionType::Absolute,
            right: px(12),
            top: px(12),
            width: px(2 * WIDTH),
            height: px(2 * HEIGHT),
            ..default()
        },
    ));
    world.spawn((
        Name::new("hud"),
        Hud,
        Text::new("kestrel"),
        TextFont {
            font_size: FontSize::Px(20.0),
            ..default()
        },
        TextColor(Color::srgb(0.05, 0.1, 0.6)),
        Node {
            position_type: PositionType::Absolute,
            left: px(12),
            top: px(12),
            ..default()
        },
    ));
    attach_human(world);
}

/// The human pilot, wrapped in a recorder without perturbations; with a student, the
/// student flies until the pilot takes over.
fn attach_human(world: &mut World) {
    let session = world.resource::<PlaySession>();
    let human = Human {
        input: session.input.clone(),
    };
    let mut recorder = Recorder::new(
        Box::new(human),
        session.tape.clone(),
        Perturbations {
            rate_hz: 0.0,
            ..Perturbations::default()
        },
        0,
    )
    .with_monitor(session.flying.clone());
    if let Some(spec) = &session.student {
        // `play` built it once before opening the window, so it builds again here.
        let policy = world
            .resource::<PolicyRegistry>()
            .create(spec)
            .expect("the student was checked at start");
        recorder = recorder.with_student(Student {
            policy,
            gate: Gate::Hand(session.taking_over.clone()),
            takeover_clearance: 0.0,
        });
    }
    let mut drones = world.query_filtered::<(Entity, &Drone), With<Drone>>();
    let (drone, radius) = drones
        .single(world)
        .map(|(e, d)| (e, d.radius))
        .expect("play spawns exactly one drone");
    let view = world.resource::<CameraWorld>().0.clone();
    let body = crate::render::gpu::drone_body(world, &view, radius);
    world.spawn((body, Transform::default(), ChildOf(drone)));
    world.entity_mut(drone).insert(Pilot(Box::new(recorder)));
}

/// Keeps the shared command equal to the turn the pilot holds, and the take-over flag set
/// while a turn or the take-over input is held.
pub fn hold_turn_command(session: Res<PlaySession>, actions: Query<&ActionState<PlayAction>>) {
    let Ok(actions) = actions.single() else {
        return;
    };
    let left = actions.pressed(&PlayAction::TurnLeft);
    let right = actions.pressed(&PlayAction::TurnRight);
    let take_over = left || right || actions.pressed(&PlayAction::TakeOver);
    session
        .taking_over
        .store(take_over, std::sync::atomic::Ordering::Relaxed);
    let command = match (left, right) {
        (true, false) => Command::Left,
        (false, true) => Command::Right,
        _ => Command::Straight,
    };
    *session
        .input
        .lock()
        .expect("the input command is only ever copied") = command;
}

/// Recording, pause, quit, and restarts on episode end, reset and new layout.
pub fn episode_flow(world: &mut World) {
    let mut actions = world.query::<&ActionState<PlayAction>>();
    let Ok(a) = actions.single(world) else {
        return;
    };
    let pressed = |action| a.just_pressed(&action);
    let (toggle, reset, layout, pause) = (
        pressed(PlayAction::ToggleRecording),
        pressed(PlayAction::ResetEpisode),
        pressed(PlayAction::NewLayout),
        pressed(PlayAction::Pause),
    );
    let time_up = world
        .resource::<PlaySession>()
        .quit_after_s
        .is_some_and(|limit| world.resource::<Pace>().wall_s >= limit);
    let quit = pressed(PlayAction::Quit) || time_up;
    if pause {
        let mut time = world.resource_mut::<Time<Virtual>>();
        if time.is_paused() {
            time.unpause();
        } else {
            time.pause();
        }
    }
    if toggle {
        if recording(world) {
            close_recording(world);
        } else {
            open_recording(world);
        }
    }
    if quit {
        close_recording(world);
        println!("{}", world.resource::<Pace>());
        world.write_message(AppExit::Success);
        return;
    }
    let ended = world.resource::<Episode>().outcome;
    if ended.is_some() || reset || layout {
        if let Some(outcome) = ended {
            world.resource_mut::<PlaySession>().last_outcome = Some(outcome.as_str().to_owned());
        }
        restart(world, layout);
    }
}

fn recording(world: &World) -> bool {
    let session = world.resource::<PlaySession>();
    let tape = session.tape.lock().expect("tape");
    tape.writer.is_some()
}

/// Starts recording the current episode from its next frame.
fn open_recording(world: &mut World) {
    let scene_name = world.resource::<Scene>().name.clone();
    let renderer = world.resource::<CameraConfig>().renderer;
    let mut session = world.resource_mut::<PlaySession>();
    if session.writer.is_none() {
        let mut manifest = Manifest::new(renderer, &session.scene_file, &scene_name, "human");
        manifest.bindings = Some(session.bindings_file.display().to_string());
        if session.student.is_some() {
            manifest.labelled = Labelled::Takeovers;
        }
        match SessionWriter::create(&session.out, manifest) {
            Ok(writer) => session.writer = Some(writer),
            Err(e) => {
                eprintln!("cannot start recording: {e}");
                return;
            }
        }
    }
    let writer = session.writer.as_mut().expect("created above");
    match writer.begin_episode() {
        Ok(episode) => session.tape.lock().expect("tape").writer = Some(episode),
        Err(e) => eprintln!("cannot start recording: {e}"),
    }
}

/// Ends the recorded episode, complete with how it ended (or `None` mid-flight).
fn close_recording(world: &mut World) {
    let episode = world.resource::<Episode>().clone();
    let seed = world.resource::<EpisodeSeed>().0;
    let layout_seed = world.resource::<Scene>().generator.as_ref().map(|g| g.seed);
    let mut session = world.resource_mut::<PlaySession>();
    let taken = {
        let mut tape = session.tape.lock().expect("tape");
        if let Some(e) = tape.error.take() {
            eprintln!("recording: {e}");
        }
        tape.writer.take()
    };
    let (Some(episode_writer), Some(mut writer)) = (taken, session.writer.take()) else {
        return;
    };
    let result = writer.end_episode(episode_writer, |frames, expected_frames| EpisodeSummary {
        outcome: episode.outcome,
        frames,
        expected_frames,
        seed,
        layout_seed,
        time_s: episode.time_s,
    });
    match result {
        Ok(summary) => session.frames_recorded += summary.frames,
        Err(e) => eprintln!("recording: {e}"),
    }
    session.writer = Some(writer);
}

/// Starts the next episode: fresh start jitter, and a fresh layout if asked.
fn restart(world: &mut World, new_layout: bool) {
    let was_recording = recording(world);
    close_recording(world);
    let doomed: Vec<Entity> = world
        .query_filtered::<Entity, Or<(With<Drone>, With<Wall>, With<ObstacleIndex>, With<Surface>)>>()
        .iter(world)
        .collect();
    for entity in doomed {
        world.despawn(entity);
    }
    let (seed, layout_seed, dump) = {
        let mut session = world.resource_mut::<PlaySession>();
        session.episodes += 1;
        if new_layout {
            session.layouts += 1;
        }
        let dump = session
            .dump_root
            .as_ref()
            .map(|root| root.join(format!("episode_{:04}", session.episodes)));
        (
            session.seed + session.episodes,
            session.seed + session.layouts,
            dump,
        )
    };
    if new_layout {
        let scene = world.resource::<Scene>().with_generator_seed(layout_seed);
        world.insert_resource(scene);
    }
    world.insert_resource(EpisodeSeed(seed));
    world.insert_resource(Episode::default());
    world.resource_mut::<SimClock>().step = 0;
    world.resource_mut::<CameraConfig>().dump_dir = dump;
    world.insert_resource(crate::systems::camera::ContactSheet::default());
    world
        .run_system_once(crate::systems::scene::spawn_scene)
        .expect("spawn_scene's resources exist in play");
    world
        .run_system_once(crate::systems::camera::mount_cameras)
        .expect("mount_cameras's resources exist in play");
    let view = world.resource::<CameraWorld>().0.clone();
    spawn_surfaces(world, &view);
    attach_human(world);
    if was_recording {
        open_recording(world);
    }
}

/// Keeps the chase camera behind and above the drone.
pub fn follow_drone(
    drones: Query<&Transform, (With<Drone>, Without<ChaseCamera>)>,
    mut cameras: Query<&mut Transform, With<ChaseCamera>>,
) {
    let (Ok(drone), Ok(mut camera)) = (drones.single(), cameras.single_mut()) else {
        return;
    };
    let [fx, fz] = forward(heading(drone));
    let ahead = Vec3::new(fx, 0.0, fz);
    let eye = drone.translation - ahead * 3.5 + Vec3::Y * 1.8;
    *camera = Transform::from_translation(eye).looking_at(drone.translation + ahead * 2.0, Vec3::Y);
}

/// Adds the update's wall-clock and simulated time to [`Pace`], unless paused.
pub fn keep_pace(real: Res<Time<Real>>, virt: Res<Time<Virtual>>, mut pace: ResMut<Pace>) {
    if virt.is_paused() {
        return;
    }
    pace.wall_s += real.delta_secs_f64();
    pace.sim_s += virt.delta_secs_f64();
    if real.delta() > virt.max_delta() {
        pace.late_updates += 1;
    }
}

/// Copies the next drone-camera frame into the on-screen image: one frame a draw, in order,
/// so that after a late draw the window shows the frames it missed on the next draws (about
/// 4 draws to a camera frame at 60 Hz) instead of skipping them. Counts in [`Pace`] the
/// frames shown, those shown after a newer one had come, and those skipped.
pub fn show_frame(
    cameras: Query<&Frames, With<DroneCamera>>,
    mut views: Query<&mut FrameView>,
    mut images: ResMut<Assets<Image>>,
    mut pace: ResMut<Pace>,
) {
    let (Ok(frames), Ok(mut view)) = (cameras.single(), views.single_mut()) else {
        return;
    };
    let Some((frame, skipped)) = frames.next_to_show(view.shown) else {
        return;
    };
    pace.unshown += skipped;
    pace.shown += 1;
    if frames
        .latest()
        .is_some_and(|newest| newest.index > frame.index)
    {
        pace.shown_late += 1;
    }
    view.shown = Some(frame.index);
    if let Some(mut image) = images.get_mut(&view.image)
        && let Some(data) = image.data.as_mut()
    {
        for (rgba, gray) in data.chunks_exact_mut(4).zip(&frame.pixels) {
            rgba[..3].fill(*gray);
        }
    }
}

/// Writes the HUD: command, recording, time, distance, frames recorded.
pub fn update_hud(
    session: Res<PlaySession>,
    episode: Res<Episode>,
    time: Res<Time<Virtual>>,
    config: Res<CameraConfig>,
    drones: Query<(&Transform, &HeadingCommand), With<Drone>>,
    mut hud: Query<&mut Text, With<Hud>>,
) {
    let (Ok((drone, command)), Ok(mut text)) = (drones.single(), hud.single_mut()) else {
        return;
    };
    let tape = session.tape.lock().expect("tape");
    let (rec, in_episode) = match &tape.writer {
        Some(w) => ("REC", w.written()),
        None => ("not recording", 0),
    };
    let command = crate::dataset::command_name(command.0).to_uppercase();
    let renderer = config.renderer.as_str();
    let flying = *session
        .flying
        .lock()
        .expect("the monitor is only ever copied");
    let who = match (&session.student, flying.flown_by) {
        (None, _) => String::new(),
        (Some(_), Some(FlownBy::Takeover)) => {
            "\nflying: YOU (takeover, recorded as a label)".into()
        }
        (Some(spec), _) => {
            let p = flying.probabilities.unwrap_or([0.0; 3]);
            format!(
                "\nflying: STUDENT {spec}\np left {:.2}  straight {:.2}  right {:.2}   (hold a turn or Shift to take over)",
                p[0], p[1], p[2]
            )
        }
    };
    text.0 = format!(
        "command {command}   [{rec}]{}{who}\nepisode {}  t {:.1} s  x {:.1} m\nframes recorded {}   camera {renderer}\nlast episode: {}\nArrows or A/D turn, R record, Backspace reset, N new layout, Space pause, Esc quit",
        if time.is_paused() { "  PAUSED" } else { "" },
        session.episodes,
        episode.time_s,
        drone.translation.x,
        session.frames_recorded + in_episode,
        session.last_outcome.as_deref().unwrap_or("–"),
    );
}
