//! Frame capture: on every 15 Hz decision tick, before policies decide, each drone camera
//! renders the pose of that tick; frames are stamped with their index and simulated time.

use bevy::prelude::*;

use crate::SimSystems;
use crate::components::camera::{CameraConfig, CameraWorld, DroneCamera, Frames};
use crate::components::drone::{Drone, heading};
use crate::components::episode::{EpisodeSeed, SimClock};
use crate::render::CameraPose;
use crate::render::cpu::CpuRenderer;
use crate::render::sensor::apply_sensor;
use crate::scene::Scene;
use crate::scene::view::RenderWorld;
use crate::vocab::{Frame, HEIGHT, RendererKind, WIDTH};

/// Adds a [`DroneCamera`] to every drone and captures its frames, as its [`CameraConfig`]
/// says (`CameraPlugin::default()`: the CPU renderer, no frame dump).
#[derive(Debug, Clone, Default)]
pub struct CameraPlugin {
    config: CameraConfig,
}

impl CameraPlugin {
    /// The camera configured by `config`.
    pub fn new(config: CameraConfig) -> Self {
        Self { config }
    }
}

impl Plugin for CameraPlugin {
    fn build(&self, app: &mut App) {
        #[cfg(feature = "render")]
        app.insert_non_send(GpuFrames::default());
        app.insert_resource(self.config.clone())
            .init_resource::<ContactSheet>()
            .add_systems(
                Startup,
                mount_cameras.after(crate::systems::scene::spawn_scene),
            )
            .add_systems(
                FixedUpdate,
                (
                    (capture_frames, dump_frames)
                        .chain()
                        .in_set(SimSystems::Sense)
                        .run_if(crate::systems::episode::running),
                    write_contact_sheet
                        .in_set(SimSystems::Trajectory)
                        .run_if(not(crate::systems::episode::running)),
                ),
            );
    }
}

/// Puts a camera on each drone's nose and fixes the episode's appearance.
pub fn mount_cameras(
    mut commands: Commands,
    scene: Res<Scene>,
    seed: Res<EpisodeSeed>,
    config: Res<CameraConfig>,
    drones: Query<(Entity, &Drone)>,
) {
    commands.insert_resource(CameraWorld(RenderWorld::new(&scene, seed.0)));
    for (entity, drone) in &drones {
        commands.spawn((
            Name::new("drone_camera"),
            DroneCamera {
                offset: drone.radius,
                renderer: config.renderer,
            },
            Transform::from_xyz(drone.radius, 0.0, 0.0),
            ChildOf(entity),
        ));
    }
}

/// The GPU renderer of this app's cameras, started on first use. It holds a Bevy app of
/// its own, which cannot leave its thread.
#[cfg(feature = "render")]
#[derive(Default)]
pub struct GpuFrames(Option<crate::render::gpu::GpuRenderer>);

#[cfg(feature = "render")]
impl GpuFrames {
    fn render(&mut self, view: &RenderWorld, pose: CameraPose, out: &mut [u8]) {
        self.0
            .get_or_insert_with(|| {
                crate::render::gpu::GpuRenderer::new(view)
                    .expect("trials check that the GPU renderer starts before running")
            })
            .render(pose, out)
            .expect("a started GPU renderer keeps returning frames");
    }
}

/// Where a camera on a drone with this transform looks from.
pub fn camera_pose(drone: &Transform, offset: f32) -> CameraPose {
    let h = heading(drone);
    let [fx, fz] = crate::vocab::forward(h);
    CameraPose {
        position: drone.translation + Vec3::new(fx, 0.0, fz) * offset,
        heading: h,
    }
}

/// Renders every camera on decision ticks. GPU cameras render synchronously too, so every
/// frame shows this tick's pose.
pub fn capture_frames(
    clock: Res<SimClock>,
    view: Res<CameraWorld>,
    seed: Res<EpisodeSeed>,
    mut cpu: Local<CpuRenderer>,
    #[cfg(feature = "render")] mut gpu: NonSendMut<GpuFrames>,
    drones: Query<&Transform, With<Drone>>,
    mut cameras: Query<(&DroneCamera, &ChildOf, &mut Frames)>,
) {
    if !clock.is_decision_tick() {
        return;
    }
    for (camera, parent, mut frames) in &mut cameras {
        let Ok(drone) = drones.get(parent.parent()) else {
            continue;
        };
        let index = clock.step / clock.steps_per_decision as u64 - 1;
        let pose = camera_pose(drone, camera.offset);
        let mut pixels = vec![0; WIDTH * HEIGHT];
        match camera.renderer {
            RendererKind::Cpu => cpu.render(&view, pose, &mut pixels),
            #[cfg(feature = "render")]
            RendererKind::Gpu => gpu.render(&view, pose, &mut pixels),
            #[cfg(not(feature = "render"))]
            RendererKind::Gpu => panic!("a GPU drone camera needs kestrel's `render` feature"),
        }
        apply_sensor(&view, seed.0, index, &mut pixels);
        frames.push(Frame {
            index,
            time_s: clock.time_s(),
            pixels,
            renderer: camera.renderer,
        });
    }
}

/// Frames kept for the contact sheet: one per simulated second.
#[derive(Resource, Debug, Default)]
pub struct ContactSheet {
    tiles: Vec<Vec<u8>>,
    written: bool,
}

/// Writes each camera's newest frame as PNG when dumping is on.
pub fn dump_frames(
    config: Res<CameraConfig>,
    clock: Res<SimClock>,
    mut sheet: ResMut<ContactSheet>,
    cameras: Query<&Frames, With<DroneCamera>>,
) {
    let Some(dir) = &config.dump_dir else {
        return;
    };
    if !clock.is_decision_tick() {
        return;
    }
    for frame in cameras.iter().filter_map(|frames| frames.latest()) {
        let path = dir.join(format!("frame_{:06}.png", frame.index));
        if let Err(e) = save_gray(&path, WIDTH, HEIGHT, &frame.pixels) {
            eprintln!("{}: cannot write frame: {e}", path.display());
        }
        if frame.index.is_multiple_of(crate::vocab::DECISION_HZ as u64) {
            sheet.tiles.push(frame.pixels.clone());
        }
    }
}

/// Tiles per row of a contact sheet.
const SHEET_COLUMNS: usize = 6;

/// Writes `contact_sheet.png` (one frame per simulated second) once the episode is over.
pub fn write_contact_sheet(config: Res<CameraConfig>, mut sheet: ResMut<ContactSheet>) {
    let Some(dir) = &config.dump_dir else {
        return;
    };
    if sheet.written || sheet.tiles.is_empty() {
        return;
    }
    sheet.written = true;
    let (pad, n) = (4, sheet.tiles.len());
    let cols = SHEET_COLUMNS.min(n);
    let rows = n.div_ceil(cols);
    let (w, h) = (cols * (WIDTH + pad) + pad, rows * (HEIGHT + pad) + pad);
    let mut canvas = vec![255u8; w * h];
    for (i, tile) in sheet.tiles.iter().enumerate() {
        let (x0, y0) = (
            pad + (i % cols) * (WIDTH + pad),
            pad + (i / cols) * (HEIGHT + pad),
        );
        for row in 0..HEIGHT {
            let dst = (y0 + row) * w + x0;
            canvas[dst..dst + WIDTH].copy_from_slice(&tile[row * WIDTH..(row + 1) * WIDTH]);
        }
    }
    let path = dir.join("contact_sheet.png");
    if let Err(e) = save_gray(&path, w, h, &canvas) {
        eprintln!("{}: cannot write contact sheet: {e}", path.display());
    }
}

/// Writes an 8-bit grayscale PNG, creating its folder.
pub fn save_gray(
    path: &std::path::Path,
    width: usize,
    height: usize,
    pixels: &[u8],
) -> image::ImageResult<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(image::ImageError::IoError)?;
    }
    image::save_buffer(
        path,
        pixels,
        width as u32,
        height as u32,
        image::ExtendedColorType::L8,
    )
}
