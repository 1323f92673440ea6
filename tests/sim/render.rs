//! The CPU renderer against its reference: the renderer as it was before it was made fast
//! (issue 29), its textures and the sensor included, kept here unchanged in what it
//! computes. Every pixel must be the same byte, on every shipped scene, over many poses,
//! with randomization on and off and the sensor's gain and noise, and for every texture kind.

use bevy::math::{Vec2, Vec3};
use kestrel::render::CameraPose;
use kestrel::render::cpu::{CpuRenderer, focal_px};
use kestrel::render::sensor::apply_sensor;
use kestrel::scene::Texture;
use kestrel::scene::view::{Footprint, RenderWorld};
use kestrel::shipped::SCENES;
use kestrel::vocab::{HEIGHT, WIDTH};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::scene;

/// The reference: each column casts one 2-D ray against the prisms' footprints; each pixel
/// walks that column's hits, nearest first, until one is seen or the floor is.
fn reference(world: &RenderWorld, camera: CameraPose) -> Vec<u8> {
    let mut out = vec![0; WIDTH * HEIGHT];
    let f = focal_px(world.hfov);
    let (sin, cos) = camera.heading.sin_cos();
    let forward = Vec2::new(cos, -sin);
    let right = Vec2::new(sin, cos);
    let origin = Vec2::new(camera.position.x, camera.position.z);
    let eye_y = camera.position.y;
    for col in 0..WIDTH {
        let a = (col as f32 + 0.5 - 0.5 * WIDTH as f32) / f;
        let len = (1.0 + a * a).sqrt();
        let dir = (forward + right * a) / len;
        let mut hits: Vec<Hit> = (world.prisms.iter().enumerate())
            .filter_map(|(i, p)| intersect(&p.footprint, origin, dir, i))
            .collect();
        hits.sort_by(|p, q| p.s_in.total_cmp(&q.s_in));
        for row in 0..HEIGHT {
            let b = (0.5 * HEIGHT as f32 - row as f32 - 0.5) / f;
            let gray = shade_pixel(world, &hits, origin, dir, eye_y, b / len);
            out[row * WIDTH + col] = (gray.clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    }
    out
}

struct Hit {
    s_in: f32,
    s_out: f32,
    prism: usize,
    normal: Vec2,
    u: f32,
}

fn shade_pixel(
    world: &RenderWorld,
    hits: &[Hit],
    origin: Vec2,
    dir: Vec2,
    eye_y: f32,
    slope: f32,
) -> f32 {
    let s_floor = if slope < 0.0 {
        eye_y / -slope
    } else {
        f32::INFINITY
    };
    for hit in hits {
        if hit.s_in >= s_floor {
            break;
        }
        let prism = &world.prisms[hit.prism];
        let y_in = eye_y + slope * hit.s_in;
        if y_in <= prism.height {
            let albedo = prism.shade * texture_factor(&prism.texture, hit.u, y_in);
            return world.lit(albedo, Vec3::new(hit.normal.x, 0.0, hit.normal.y));
        }
        if slope < 0.0 {
            let s_top = (eye_y - prism.height) / -slope;
            if s_top < hit.s_out {
                let p = origin + dir * s_top;
                let albedo = prism.shade * texture_factor(&prism.texture, p.x, p.y);
                return world.lit(albedo, Vec3::Y);
            }
        }
    }
    if s_floor.is_finite() {
        let p = origin + dir * s_floor;
        let albedo = world.floor.shade * texture_factor(&world.floor.texture, p.x, p.y);
        world.lit(albedo, Vec3::Y)
    } else {
        world.sky
    }
}

/// Brightness factor of a texture at surface coordinates (u, v), metres.
fn texture_factor(texture: &Texture, u: f32, v: f32) -> f32 {
    match *texture {
        Texture::Flat => 1.0,
        Texture::Checker { size, contrast } => {
            let parity = ((u / size).floor() as i64 + (v / size).floor() as i64).rem_euclid(2);
            1.0 + contrast * (parity as f32 - 0.5)
        }
        Texture::Noise { scale, contrast } => {
            1.0 + contrast * (value_noise(u / scale, v / scale) - 0.5)
        }
    }
}

fn value_noise(u: f32, v: f32) -> f32 {
    let (iu, iv) = (u.floor(), v.floor());
    let (fu, fv) = (u - iu, v - iv);
    let (su, sv) = (fu * fu * (3.0 - 2.0 * fu), fv * fv * (3.0 - 2.0 * fv));
    let (a, b) = (iu as i32, iv as i32);
    let h = |x: i32, y: i32| lattice_hash(x, y);
    let top = h(a, b) + (h(a + 1, b) - h(a, b)) * su;
    let bottom = h(a, b + 1) + (h(a + 1, b + 1) - h(a, b + 1)) * su;
    top + (bottom - top) * sv
}

fn lattice_hash(x: i32, y: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8DA6_B343) ^ (y as u32).wrapping_mul(0xD816_3841);
    h ^= h >> 13;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    (h & 0xFFFF) as f32 / 65535.0
}

fn intersect(footprint: &Footprint, origin: Vec2, dir: Vec2, prism: usize) -> Option<Hit> {
    match *footprint {
        Footprint::Circle { centre, radius } => {
            let oc = origin - centre;
            let b = oc.dot(dir);
            let disc = b * b - (oc.length_squared() - radius * radius);
            if disc < 0.0 {
                return None;
            }
            let root = disc.sqrt();
            let (s_in, s_out) = ((-b - root).max(0.0), -b + root);
            if s_out < 0.0 {
                return None;
            }
            let normal = (origin + dir * s_in - centre) / radius;
            let u = radius * normal.y.atan2(normal.x);
            Some(Hit {
                s_in,
                s_out,
                prism,
                normal,
                u,
            })
        }
        Footprint::Rect { centre, half, axis } => {
            let axes = [axis, Vec2::new(-axis.y, axis.x)];
            let rel = origin - centre;
            let local_o = [rel.dot(axes[0]), rel.dot(axes[1])];
            let local_d = [dir.dot(axes[0]), dir.dot(axes[1])];
            let halves = [half.x, half.y];
            let (mut s_in, mut s_out, mut entry_axis) = (f32::NEG_INFINITY, f32::INFINITY, 0);
            for k in 0..2 {
                if local_d[k].abs() < 1e-9 {
                    if local_o[k].abs() > halves[k] {
                        return None;
                    }
                    continue;
                }
                let t1 = (-halves[k] - local_o[k]) / local_d[k];
                let t2 = (halves[k] - local_o[k]) / local_d[k];
                let (near, far) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
                if near > s_in {
                    s_in = near;
                    entry_axis = k;
                }
                s_out = s_out.min(far);
            }
            if s_in > s_out || s_out < 0.0 {
                return None;
            }
            let s_in = s_in.max(0.0);
            let normal = axes[entry_axis] * -local_d[entry_axis].signum();
            let other = 1 - entry_axis;
            let u = local_o[other] + local_d[other] * s_in;
            Some(Hit {
                s_in,
                s_out,
                prism,
                normal,
                u,
            })
        }
    }
}

/// The sensor as it was: a per-frame gain, then per pixel a sum of four uniforms.
fn reference_sensor(world: &RenderWorld, seed: u64, index: u64, pixels: &mut [u8]) {
    if world.brightness <= 0.0 && world.noise <= 0.0 {
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let gain = if world.brightness > 0.0 {
        1.0 + rng.random_range(-world.brightness..=world.brightness)
    } else {
        1.0
    };
    for p in pixels {
        let mut v = *p as f32 * gain;
        if world.noise > 0.0 {
            let u: f32 = (0..4).map(|_| rng.random::<f32>()).sum::<f32>() - 2.0;
            v += u * world.noise * 3f32.sqrt();
        }
        *p = v.round().clamp(0.0, 255.0) as u8;
    }
}

/// Poses along and across the map, turned both ways, at the scene's altitude and off it
/// (low, high, and inside the tallest obstacles' height band).
fn poses(length: f32, half_width: f32, altitude: f32, count: usize) -> Vec<CameraPose> {
    (0..count)
        .map(|i| {
            let t = i as f32 / count as f32;
            CameraPose {
                position: Vec3::new(
                    -1.0 + t * (length + 2.0),
                    [altitude, 0.3, 2.5, altitude * 1.7][i % 4],
                    (t * 37.0).sin() * 0.8 * half_width,
                ),
                heading: (i as f32 * 0.9).sin() * 1.4,
            }
        })
        .collect()
}

/// Renders `world` at `poses` both ways and says where the first difference is.
fn same_frames(label: &str, world: &RenderWorld, poses: &[CameraPose]) {
    let mut renderer = CpuRenderer::default();
    let mut fast = vec![0; WIDTH * HEIGHT];
    for (k, &pose) in poses.iter().enumerate() {
        renderer.render(world, pose, &mut fast);
        let mut want = reference(world, pose);
        if let Some(at) = (0..fast.len()).find(|&i| fast[i] != want[i]) {
            panic!(
                "{label}, pose {k} {pose:?}: pixel ({}, {}) is {} against {}",
                at % WIDTH,
                at / WIDTH,
                fast[at],
                want[at]
            );
        }
        // The sensor, against its reference too.
        let mut noisy = fast.clone();
        apply_sensor(world, 7, k as u64, &mut noisy);
        reference_sensor(world, 7, k as u64, &mut want);
        assert_eq!(noisy, want, "{label}, pose {k}: after the sensor");
        // Its gain alone.
        let gain_only = RenderWorld {
            noise: 0.0,
            ..world.clone()
        };
        let (mut gained, mut want) = (fast.clone(), fast.clone());
        apply_sensor(&gain_only, 7, k as u64, &mut gained);
        reference_sensor(&gain_only, 7, k as u64, &mut want);
        assert_eq!(gained, want, "{label}, pose {k}: after the sensor's gain");
    }
}

#[test]
fn the_fast_renderer_draws_every_shipped_scene_as_the_reference_does() {
    for shipped in SCENES {
        let scene = kestrel::scene::Scene::parse(shipped.text, shipped.file.as_ref()).unwrap();
        let half = 0.5 * scene.width;
        // Seed 0, and two seeds of the scene's randomization (train.ron's, with noise).
        for seed in [0, 11, 12] {
            let world = RenderWorld::new(&scene, seed);
            let poses = poses(scene.length, half, scene.altitude, 60);
            same_frames(&format!("{} seed {seed}", shipped.file), &world, &poses);
        }
    }
}

#[test]
fn the_fast_renderer_draws_every_texture_and_footprint_as_the_reference_does() {
    let (flat, noise, checker) = (
        "Flat",
        "Noise(scale: 0.4, contrast: 0.5)",
        "Checker(size: 0.3, contrast: 0.6)",
    );
    // Each texture on each surface once: the floor, the side walls and the obstacles.
    for (floor, walls, obstacles) in [
        (flat, noise, checker),
        (noise, checker, flat),
        (checker, flat, noise),
    ] {
        let text = format!(
            "(name: \"textures\", width: 6.0, \
             surfaces: (floor: (shade: 0.5, texture: {floor}), \
                        walls: (shade: 0.6, texture: {walls}), obstacles: {obstacles}), \
             obstacles: [ \
               Cylinder(x: 4.0, z: 1.0, radius: 0.4), \
               Box(x: 7.0, z: -1.2, size_x: 1.5, size_z: 0.6, yaw_deg: 30.0, height: 0.8), \
               Box(x: 10.0, z: 0.5, size_x: 0.9, size_z: 0.9, height: 3.5), \
               Cylinder(x: 13.0, z: -0.4, radius: 1.1, height: 0.6)])"
        );
        let scene = scene(&text);
        let world = RenderWorld::new(&scene, 0);
        same_frames(floor, &world, &poses(scene.length, 3.0, scene.altitude, 80));
    }
}
