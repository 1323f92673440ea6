//! The GPU renderer (feature `render`): Bevy's renderer draws the scene's primitives as
//! meshes with one custom material whose shader (`gpu.wgsl`) implements the shading model
//! of [`super::RenderWorld`]; a camera renders into an `Image` that is read back to the CPU.
//!
//! It runs as its own headless Bevy app (no window, no pipelined rendering since the crate
//! leaves Bevy's `multi_threaded` feature off; on machines without a GPU, Vulkan comes from
//! Mesa lavapipe). [`GpuRenderer::render`] is synchronous: it moves the camera, steps the
//! render app and returns the first readback drawn from the new pose, so every frame is
//! paired with the state it shows. The readback latency (2 updates on lavapipe) is measured
//! when the renderer starts.

use std::sync::{Arc, Mutex};

use bevy::asset::embedded_asset;
use bevy::camera::{ClearColorConfig, RenderTarget};
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::gpu_readback::{Readback, ReadbackComplete};
use bevy::render::render_resource::{AsBindGroup, ShaderType, TextureFormat, TextureUsages};
use bevy::shader::ShaderRef;
use bevy::window::ExitCondition;

use super::CameraPose;
use crate::scene::Texture;
use crate::scene::view::{Footprint, RenderWorld};
use crate::vocab::{HEIGHT, WIDTH};

/// The shading parameters of one surface, laid out as `Surface` in `gpu.wgsl`.
#[derive(ShaderType, Debug, Clone, Copy, Default)]
struct SurfaceUniform {
    look: Vec4,
    shape: Vec4,
    frame: Vec4,
    sun: Vec4,
    ambient: Vec4,
}

/// The one material of the GPU scene.
#[derive(Asset, TypePath, AsBindGroup, Debug, Clone)]
struct SurfaceMaterial {
    #[uniform(0)]
    surface: SurfaceUniform,
}

impl Material for SurfaceMaterial {
    fn fragment_shader() -> ShaderRef {
        "embedded://kestrel/render/gpu.wgsl".into()
    }
}

/// Why the GPU renderer could not start.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No frame came back from the GPU.
    #[error(
        "the GPU renderer returned no frame after {0} updates (is a Vulkan driver installed? on machines without a GPU: Debian's mesa-vulkan-drivers and libvulkan1)"
    )]
    NoFrame(usize),
}

/// Updates to wait for a frame before giving up.
const MAX_UPDATES: usize = 20;

/// A headless Bevy render app holding one scene and one camera.
pub struct GpuRenderer {
    app: App,
    camera: Entity,
    latest: Arc<Mutex<Option<Vec<u8>>>>,
    /// Updates from moving the camera to the first frame that shows the move.
    latency: usize,
}

fn texture_params(texture: &Texture) -> (f32, f32, f32) {
    match *texture {
        Texture::Flat => (0.0, 1.0, 0.0),
        Texture::Checker { size, contrast } => (1.0, size, contrast),
        Texture::Noise { scale, contrast } => (2.0, scale, contrast),
    }
}

impl GpuRenderer {
    /// Starts the render app and uploads `world` as meshes.
    pub fn new(world: &RenderWorld) -> Result<Self, GpuError> {
        let mut app = App::new();
        let plugins = DefaultPlugins.build();
        // With the play feature, DefaultPlugins carry winit, which wants the main thread and
        // a display; this app never opens a window.
        #[cfg(feature = "play")]
        let plugins = plugins.disable::<bevy::winit::WinitPlugin>();
        app.add_plugins(
            plugins
                .set(WindowPlugin {
                    primary_window: None,
                    exit_condition: ExitCondition::DontExit,
                    close_when_requested: false,
                    ..default()
                })
                .set(RenderPlugin {
                    synchronous_pipeline_compilation: true,
                    ..default()
                })
                .disable::<bevy::log::LogPlugin>(),
        )
        .add_plugins(SurfaceMaterialPlugin);
        while app.plugins_state() == bevy::app::PluginsState::Adding {
            bevy::tasks::tick_global_task_pools_on_main_thread();
        }
        app.finish();
        app.cleanup();

        spawn_surfaces(app.world_mut(), world);
        let camera = spawn_camera(app.world_mut(), world);
        let latest = Arc::new(Mutex::new(None));
        let sink = latest.clone();
        let target = app
            .world()
            .get::<RenderTarget>(camera)
            .and_then(|t| match t {
                RenderTarget::Image(image) => Some(image.handle.clone()),
                _ => None,
            })
            .expect("the camera renders into an image");
        app.world_mut()
            .spawn((Name::new("readback"), Readback::texture(target)))
            .observe(move |event: On<ReadbackComplete>| {
                *sink.lock().expect("readback sink") = Some(event.event().data.clone());
            });
        let mut renderer = Self {
            app,
            camera,
            latest,
            latency: 1,
        };
        renderer.warm_up()?;
        Ok(renderer)
    }

    /// Renders until the image is stable (the first frames come back before the shader and
    /// the render target are ready), then measures the readback latency: how many updates
    /// pass before a new pose shows in the frames that come back.
    fn warm_up(&mut self) -> Result<(), GpuError> {
        let ahead = CameraPose {
            position: Vec3::Y,
            heading: 0.0,
        };
        let (mut previous, mut frame) = (vec![0; WIDTH * HEIGHT], vec![0; WIDTH * HEIGHT]);
        let mut stable = false;
        for _ in 0..MAX_UPDATES {
            self.show(ahead);
            self.step(&mut frame);
            if frame == previous && frame.iter().any(|&p| p != 0) {
                stable = true;
                break;
            }
            std::mem::swap(&mut previous, &mut frame);
        }
        if !stable {
            return Err(GpuError::NoFrame(MAX_UPDATES));
        }
        // Look back along the map: the view changes completely.
        self.show(CameraPose {
            heading: std::f32::consts::PI,
            ..ahead
        });
        for updates in 1..=MAX_UPDATES {
            if self.step(&mut frame) && frame != previous {
                self.latency = updates;
                return Ok(());
            }
        }
        Err(GpuError::NoFrame(MAX_UPDATES))
    }

    /// Points the camera.
    fn show(&mut self, pose: CameraPose) {
        let f = crate::vocab::forward(pose.heading);
        let transform = Transform::from_translation(pose.position)
            .looking_to(Vec3::new(f[0], 0.0, f[1]), Vec3::Y);
        *self
            .app
            .world_mut()
            .get_mut::<Transform>(self.camera)
            .expect("the camera entity lives as long as the renderer") = transform;
    }

    /// Runs one update; copies the frame that came back during it, if one did, into `out`.
    fn step(&mut self, out: &mut [u8]) -> bool {
        self.app.update();
        let Some(data) = self.latest.lock().expect("readback sink").take() else {
            return false;
        };
        // Rows come back padded to 256 bytes; keep the red channel of each RGBA pixel.
        let row_bytes = data.len() / HEIGHT;
        for (row, chunk) in out.chunks_exact_mut(WIDTH).enumerate() {
            let src = &data[row * row_bytes..row * row_bytes + 4 * WIDTH];
            for (px, rgba) in chunk.iter_mut().zip(src.chunks_exact(4)) {
                *px = rgba[0];
            }
        }
        true
    }

    /// Renders the view from `pose` into `out` (160×120 gray, row-major, top row first).
    /// Frames that come back before the measured latency has passed show an earlier pose
    /// and are skipped.
    pub fn render(&mut self, pose: CameraPose, out: &mut [u8]) -> Result<(), GpuError> {
        assert_eq!(
            out.len(),
            WIDTH * HEIGHT,
            "output buffer is one 160×120 image"
        );
        self.show(pose);
        for updates in 1..=MAX_UPDATES {
            if self.step(out) && updates >= self.latency {
                return Ok(());
            }
        }
        Err(GpuError::NoFrame(MAX_UPDATES))
    }
}

/// Registers the material that draws scene surfaces with kestrel's shading model.
pub struct SurfaceMaterialPlugin;

impl Plugin for SurfaceMaterialPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(MaterialPlugin::<SurfaceMaterial>::default());
        embedded_asset!(app, "gpu.wgsl");
    }
}

/// Marks the mesh entities that draw a [`RenderWorld`].
#[derive(Component, Debug, Clone, Copy)]
pub struct Surface;

/// Spawns the floor and every prism of `world` as meshes with the surface material.
pub fn spawn_surfaces(ecs: &mut World, world: &RenderWorld) {
    for (i, (mesh, material, transform)) in surface_pieces(world).into_iter().enumerate() {
        let mesh = ecs.resource_mut::<Assets<Mesh>>().add(mesh);
        let material = ecs.resource_mut::<Assets<SurfaceMaterial>>().add(material);
        ecs.spawn((
            Name::new(format!("surface_{i}")),
            Surface,
            Mesh3d(mesh),
            MeshMaterial3d(material),
            transform,
        ));
    }
}

/// The floor and every prism of `world`: mesh, material and pose.
fn surface_pieces(world: &RenderWorld) -> Vec<(Mesh, SurfaceMaterial, Transform)> {
    let light = (
        world.sun.extend(world.sun_intensity),
        Vec4::new(world.ambient, 0.0, 0.0, 0.0),
    );
    let uniform = |shade: f32, texture: &Texture, shape: Vec4, frame: Vec4| {
        let (kind, size, contrast) = texture_params(texture);
        SurfaceMaterial {
            surface: SurfaceUniform {
                look: Vec4::new(shade, kind, size, contrast),
                shape,
                frame,
                sun: light.0,
                ambient: light.1,
            },
        }
    };
    let mut pieces: Vec<(Mesh, SurfaceMaterial, Transform)> = vec![(
        Plane3d::default().mesh().size(4000.0, 4000.0).build(),
        uniform(
            world.floor.shade,
            &world.floor.texture,
            Vec4::ZERO,
            Vec4::ZERO,
        ),
        Transform::IDENTITY,
    )];
    for prism in &world.prisms {
        let h = prism.height;
        let frame = Vec4::new(0.0, 0.0, h, 0.0);
        pieces.push(match prism.footprint {
            Footprint::Circle { centre, radius } => (
                Cylinder::new(radius, h).mesh().resolution(96).build(),
                uniform(
                    prism.shade,
                    &prism.texture,
                    Vec4::new(1.0, centre.x, centre.y, radius),
                    frame,
                ),
                Transform::from_xyz(centre.x, 0.5 * h, centre.y),
            ),
            Footprint::Rect { centre, half, axis } => (
                Cuboid::new(2.0 * half.x, h, 2.0 * half.y).into(),
                uniform(
                    prism.shade,
                    &prism.texture,
                    Vec4::new(2.0, centre.x, centre.y, 0.0),
                    Vec4::new(axis.x, axis.y, h, 0.0),
                ),
                Transform::from_xyz(centre.x, 0.5 * h, centre.y)
                    .with_rotation(Quat::from_rotation_y((-axis.y).atan2(axis.x))),
            ),
        });
    }
    pieces
}

/// A dark sphere of `radius` metres that shows the drone in a 3D view, lit like the scene.
pub fn drone_body(ecs: &mut World, world: &RenderWorld, radius: f32) -> impl Bundle {
    let material = SurfaceMaterial {
        surface: SurfaceUniform {
            look: Vec4::new(0.12, 0.0, 1.0, 0.0),
            shape: Vec4::ZERO,
            frame: Vec4::ZERO,
            sun: world.sun.extend(world.sun_intensity),
            ambient: Vec4::new(world.ambient, 0.0, 0.0, 0.0),
        },
    };
    let mesh = ecs
        .resource_mut::<Assets<Mesh>>()
        .add(Sphere::new(radius).mesh().build());
    let material = ecs.resource_mut::<Assets<SurfaceMaterial>>().add(material);
    (
        Name::new("drone_body"),
        Mesh3d(mesh),
        MeshMaterial3d(material),
    )
}

/// Spawns the drone camera rendering into a 160×120 image that can be read back.
fn spawn_camera(ecs: &mut World, world: &RenderWorld) -> Entity {
    let mut image =
        Image::new_target_texture(WIDTH as u32, HEIGHT as u32, TextureFormat::Rgba8Unorm, None);
    image.texture_descriptor.usage |= TextureUsages::COPY_SRC;
    let target = ecs.resource_mut::<Assets<Image>>().add(image);
    let aspect = WIDTH as f32 / HEIGHT as f32;
    let vfov = 2.0 * ((0.5 * world.hfov).tan() / aspect).atan();
    let sky = world.sky;
    ecs.spawn((
        Name::new("gpu_drone_camera"),
        Camera3d::default(),
        Camera {
            clear_color: ClearColorConfig::Custom(Color::linear_rgb(sky, sky, sky)),
            ..default()
        },
        RenderTarget::Image(target.into()),
        Projection::Perspective(PerspectiveProjection {
            fov: vfov,
            aspect_ratio: aspect,
            near: 0.02,
            far: 2000.0,
            ..default()
        }),
        Tonemapping::None,
        DebandDither::Disabled,
        Msaa::Off,
        Transform::default(),
    ))
    .id()
}
