//! The CPU renderer: an exact ray caster of the scene's own primitives.
//!
//! The camera is level, so every pixel of an image column shares one horizontal direction:
//! each column casts one 2-D ray against the prisms' footprints, and each pixel then only
//! walks that column's few hits and compares heights. Pixels are sampled at their centres,
//! like a rasterizer without anti-aliasing; the result is deterministic bit for bit.

use bevy::math::{Vec2, Vec3};

use super::CameraPose;
use crate::scene::view::{Footprint, RenderWorld, TextureColumn, texture_factor};
use crate::vocab::{HEIGHT, WIDTH};

/// Where a column's horizontal ray enters and leaves one prism.
#[derive(Debug, Clone, Copy)]
struct Hit {
    /// Horizontal distance of entry and exit, metres.
    s_in: f32,
    s_out: f32,
    /// Index into the world's prisms.
    prism: usize,
    /// Outward unit normal of the entered face, (x, z).
    normal: Vec2,
    /// Horizontal texture coordinate of the entry point on that face, metres.
    u: f32,
    /// The face's light, [`RenderWorld::lit`]'s factor for its normal, and its texture along
    /// this column (set by [`CpuRenderer::cast_column`]).
    light: f32,
    column: TextureColumn,
}

/// Reusable buffers for [`render`].
#[derive(Debug, Default, Clone)]
pub struct CpuRenderer {
    hits: Vec<Hit>,
}

/// Focal length in pixels for a horizontal field of view.
pub fn focal_px(hfov: f32) -> f32 {
    0.5 * WIDTH as f32 / (0.5 * hfov).tan()
}

impl CpuRenderer {
    /// Renders one [`WIDTH`] × [`HEIGHT`] gray image into `out` (row-major, top row first).
    ///
    /// Each pixel takes the same floating-point steps as shading it alone would (the
    /// reference renderer in tests/sim/render.rs), so the bytes are the same: what is the
    /// same for a whole column (a face's light, its texture's horizontal term, a value-noise
    /// lattice row's blend while the rows stay in it) or frame (the light from above) is
    /// computed once, and the rows above the horizon skip the hits a lower row already found
    /// hidden (a ray that passes over a face passes over it at every steeper slope too).
    pub fn render(&mut self, world: &RenderWorld, camera: CameraPose, out: &mut [u8]) {
        assert_eq!(
            out.len(),
            WIDTH * HEIGHT,
            "output buffer is one 160×120 image"
        );
        let f = focal_px(world.hfov);
        let (sin, cos) = camera.heading.sin_cos();
        let forward = Vec2::new(cos, -sin);
        let right = Vec2::new(sin, cos);
        let origin = Vec2::new(camera.position.x, camera.position.z);
        let eye_y = camera.position.y;
        let up = world.lit(1.0, Vec3::Y);
        let rise: [f32; HEIGHT] =
            std::array::from_fn(|row| (0.5 * HEIGHT as f32 - row as f32 - 0.5) / f);
        let to_byte = |gray: f32| (gray.clamp(0.0, 1.0) * 255.0).round() as u8;
        for col in 0..WIDTH {
            let a = (col as f32 + 0.5 - 0.5 * WIDTH as f32) / f;
            let len = (1.0 + a * a).sqrt();
            let dir = (forward + right * a) / len;
            self.cast_column(world, origin, dir);
            let ray = Ray {
                world,
                origin,
                dir,
                eye_y,
                up,
            };
            // Above the horizon (rows from the middle up, slopes rising): the nearest face
            // whose entry the ray passes below; the faces before `first` it passes over.
            let mut first = 0;
            for row in (0..HEIGHT / 2).rev() {
                let slope = rise[row] / len;
                let gray = loop {
                    let Some(hit) = self.hits.get_mut(first) else {
                        break world.sky;
                    };
                    let y_in = eye_y + slope * hit.s_in;
                    if y_in <= world.prisms[hit.prism].height {
                        break ray.face(hit, y_in);
                    }
                    first += 1;
                };
                out[row * WIDTH + col] = to_byte(gray);
            }
            for row in HEIGHT / 2..HEIGHT {
                let gray = ray.below(&mut self.hits, rise[row] / len);
                out[row * WIDTH + col] = to_byte(gray);
            }
        }
    }

    /// Collects the prisms the horizontal ray enters, nearest first, with each face's light.
    fn cast_column(&mut self, world: &RenderWorld, origin: Vec2, dir: Vec2) {
        self.hits.clear();
        for (i, prism) in world.prisms.iter().enumerate() {
            if let Some(mut hit) = intersect(&prism.footprint, origin, dir, i) {
                hit.light = world.lit(1.0, Vec3::new(hit.normal.x, 0.0, hit.normal.y));
                hit.column = TextureColumn::new(&prism.texture, hit.u);
                self.hits.push(hit);
            }
        }
        self.hits.sort_by(|p, q| p.s_in.total_cmp(&q.s_in));
    }
}

/// One column's ray from the eye, and what shading its pixels needs.
struct Ray<'a> {
    world: &'a RenderWorld,
    origin: Vec2,
    dir: Vec2,
    /// Eye height, metres.
    eye_y: f32,
    /// The light of a face looking up (tops and the floor).
    up: f32,
}

impl Ray<'_> {
    /// Gray level 0–1 of the face `hit` entered at height `y_in`.
    fn face(&self, hit: &mut Hit, y_in: f32) -> f32 {
        self.world.prisms[hit.prism].shade * hit.column.at(y_in) * hit.light
    }

    /// Gray level 0–1 seen below the horizon at `slope` (< 0) metres of rise per horizontal
    /// metre, among the column's `hits`: a face, a top, or the floor.
    fn below(&self, hits: &mut [Hit], slope: f32) -> f32 {
        let world = self.world;
        let s_floor = self.eye_y / -slope;
        for hit in hits.iter_mut() {
            if hit.s_in >= s_floor {
                break;
            }
            let prism = &world.prisms[hit.prism];
            let y_in = self.eye_y + slope * hit.s_in;
            if y_in <= prism.height {
                return self.face(hit, y_in);
            }
            let s_top = (self.eye_y - prism.height) / -slope;
            if s_top < hit.s_out {
                let p = self.origin + self.dir * s_top;
                return prism.shade * texture_factor(&prism.texture, p.x, p.y) * self.up;
            }
        }
        let p = self.origin + self.dir * s_floor;
        world.floor.shade * texture_factor(&world.floor.texture, p.x, p.y) * self.up
    }
}

/// Entry and exit of the ray `origin + s · dir` (s ≥ 0, `dir` unit) with a footprint.
fn intersect(footprint: &Footprint, origin: Vec2, dir: Vec2, prism: usize) -> Option<Hit> {
    match *footprint {
        Footprint::Circle { centre, radius } => {
            intersect_circle(centre, radius, origin, dir, prism)
        }
        Footprint::Rect { centre, half, axis } => {
            intersect_rect(centre, half, axis, origin, dir, prism)
        }
    }
}

/// [`intersect`] with a circle of `radius` about `centre`.
fn intersect_circle(
    centre: Vec2,
    radius: f32,
    origin: Vec2,
    dir: Vec2,
    prism: usize,
) -> Option<Hit> {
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
    Some(Hit {
        s_in,
        s_out,
        prism,
        normal,
        u: radius * normal.y.atan2(normal.x),
        light: 0.0,
        column: TextureColumn::Flat,
    })
}

/// [`intersect`] with a rectangle of half-sides `half` about `centre`, its first side along
/// the unit `axis` (the slab method).
fn intersect_rect(
    centre: Vec2,
    half: Vec2,
    axis: Vec2,
    origin: Vec2,
    dir: Vec2,
    prism: usize,
) -> Option<Hit> {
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
        light: 0.0,
        column: TextureColumn::Flat,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_circle_ahead_is_entered_at_its_near_side() {
        let hit = intersect(
            &Footprint::Circle {
                centre: Vec2::new(5.0, 0.0),
                radius: 1.0,
            },
            Vec2::ZERO,
            Vec2::X,
            0,
        )
        .expect("straight ahead");
        assert!((hit.s_in - 4.0).abs() < 1e-6 && (hit.s_out - 6.0).abs() < 1e-6);
        assert_eq!(hit.normal, Vec2::new(-1.0, 0.0));
    }

    #[test]
    fn a_turned_rectangle_is_entered_on_the_right_face() {
        // A 2 × 2 square at x = 5 turned 45°: its corner points at the camera.
        let yaw = 45f32.to_radians();
        let hit = intersect(
            &Footprint::Rect {
                centre: Vec2::new(5.0, 0.0),
                half: Vec2::ONE,
                axis: Vec2::new(yaw.cos(), -yaw.sin()),
            },
            Vec2::ZERO,
            Vec2::X,
            0,
        )
        .expect("straight ahead");
        assert!(
            (hit.s_in - (5.0 - 2f32.sqrt())).abs() < 1e-5,
            "{}",
            hit.s_in
        );
        assert!(
            hit.normal.x < 0.0,
            "the entered face looks back at the camera"
        );
        assert!(
            intersect(
                &Footprint::Rect {
                    centre: Vec2::new(5.0, 3.0),
                    half: Vec2::ONE,
                    axis: Vec2::X
                },
                Vec2::ZERO,
                Vec2::X,
                0
            )
            .is_none()
        );
    }
}
