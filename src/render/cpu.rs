//! The CPU renderer: an exact ray caster of the scene's own primitives.
//!
//! The camera is level, so every pixel of an image column shares one horizontal direction:
//! each column casts one 2-D ray against the footprints of the prisms it can see, and its
//! pixels then fall into runs of rows that see one surface (the sky, a face, the floor),
//! found by bisection and shaded by loops that vectorize. Pixels are sampled at their
//! centres, like a rasterizer without anti-aliasing; the result is deterministic bit for bit,
//! the same on every CPU.

use bevy::math::{Vec2, Vec3};

use super::CameraPose;
use super::sensor::round_to_byte;
use crate::scene::Texture;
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
    /// Per prism, the first and last image column that can see it this frame.
    columns: Vec<(i32, i32)>,
}

/// Focal length in pixels for a horizontal field of view.
pub fn focal_px(hfov: f32) -> f32 {
    0.5 * WIDTH as f32 / (0.5 * hfov).tan()
}

impl CpuRenderer {
    /// Renders one [`WIDTH`] × [`HEIGHT`] gray image into `out` (row-major, top row first).
    ///
    /// Each pixel takes the same floating-point steps as shading it alone would (the
    /// reference renderer in tests/sim/render.rs), so the bytes are the same:
    /// - a column tests only the prisms whose bounding circle its ray can meet;
    /// - what is the same for a whole column (a face's light, its texture's horizontal term)
    ///   or frame (the light from above) is computed once;
    /// - a run of rows ends where a test that is monotone in the row flips (a ray passes
    ///   over a face at every steeper slope too), so bisection finds it;
    /// - the runs are shaded by branch-free loops, compiled for AVX2 where the CPU has it
    ///   (IEEE arithmetic, so the same bytes as the portable build).
    pub fn render(&mut self, world: &RenderWorld, camera: CameraPose, out: &mut [u8]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.render_avx2(world, camera, out) };
        }
        self.render_any(world, camera, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn render_avx2(&mut self, world: &RenderWorld, camera: CameraPose, out: &mut [u8]) {
        self.render_any(world, camera, out)
    }

    #[inline(always)]
    fn render_any(&mut self, world: &RenderWorld, camera: CameraPose, out: &mut [u8]) {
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
        self.cull(world, origin, forward, right, f);
        let mut gray = [0f32; HEIGHT];
        let mut slope = [0f32; HEIGHT];
        for col in 0..WIDTH {
            let a = (col as f32 + 0.5 - 0.5 * WIDTH as f32) / f;
            let len = (1.0 + a * a).sqrt();
            let dir = (forward + right * a) / len;
            self.cast_column(world, origin, dir, col as i32);
            for (s, r) in slope.iter_mut().zip(&rise) {
                *s = r / len;
            }
            let ray = Ray {
                world,
                origin,
                dir,
                eye_y,
                up,
            };
            ray.column(&self.hits, &slope, &mut gray);
            for (row, &g) in gray.iter().enumerate() {
                out[row * WIDTH + col] = to_byte(g);
            }
        }
    }

    /// Sets each prism's [`Self::columns`]: every column whose ray can meet the prism's
    /// bounding circle, with a margin, so that skipping the others never drops a hit.
    fn cull(&mut self, world: &RenderWorld, origin: Vec2, forward: Vec2, right: Vec2, f: f32) {
        self.columns.clear();
        self.columns.extend(world.prisms.iter().map(|prism| {
            let (centre, radius) = match prism.footprint {
                Footprint::Circle { centre, radius } => (centre, radius),
                Footprint::Rect { centre, half, .. } => (centre, half.length()),
            };
            let r = radius * 1.001 + 1e-3;
            let q = centre - origin;
            let (x, z) = (q.dot(forward), q.dot(right));
            if x < -r {
                return (1, 0); // wholly behind the eye
            }
            if x <= r {
                return (0, WIDTH as i32 - 1); // beside or around the eye
            }
            // Rays (1, a) in the camera's frame with (a x − z)² ≤ r² (1 + a²).
            let (qa, root) = (x * x - r * r, r * (x * x + z * z - r * r).sqrt());
            let column = |a: f32| a * f + 0.5 * WIDTH as f32 - 0.5;
            let lo = column((x * z - root) / qa).floor() as i32 - 1;
            let hi = column((x * z + root) / qa).ceil() as i32 + 1;
            (lo.max(0), hi.min(WIDTH as i32 - 1))
        }));
    }

    /// Collects the prisms the horizontal ray enters, nearest first, with each face's light.
    #[inline(always)]
    fn cast_column(&mut self, world: &RenderWorld, origin: Vec2, dir: Vec2, col: i32) {
        self.hits.clear();
        for (i, prism) in world.prisms.iter().enumerate() {
            let (lo, hi) = self.columns[i];
            if col < lo || col > hi {
                continue;
            }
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

/// What a pixel's ray below the horizon meets first.
enum Seen {
    Floor,
    /// The face of the column's hit with this index.
    Face(usize),
    /// A top, already shaded.
    Top,
}

impl Ray<'_> {
    /// Gray levels 0–1 of a column's rows, whose rays rise `slope` metres per horizontal
    /// metre, among the column's `hits`.
    ///
    /// Each run of rows that sees one surface is shaded at once, by branch-free loops that
    /// vectorize. Where a run ends is found by bisection: the tests below are monotone in
    /// the row, in floating point too.
    #[inline(always)]
    fn column(&self, hits: &[Hit], slope: &[f32; HEIGHT], gray: &mut [f32; HEIGHT]) {
        let (world, eye_y, half) = (self.world, self.eye_y, HEIGHT / 2);
        // Above the horizon, from the middle up (slopes rising): the nearest face whose
        // entry the ray passes below. A face is seen from where the face before it is
        // passed over up to where the ray first passes over it, and passed over above.
        let mut top = half; // rows 0..top are left
        for hit in hits {
            if top == 0 {
                break;
            }
            let height = world.prisms[hit.prism].height;
            let from = slope[..top].partition_point(|&s| eye_y + s * hit.s_in > height);
            self.faces(hit, &slope[from..top], &mut gray[from..top]);
            top = from;
        }
        gray[..top].fill(world.sky);
        // Below it: the floor, rows from the middle down coming nearer.
        let mut s_floor = [0f32; HEIGHT / 2];
        for (s, &slope) in s_floor.iter_mut().zip(&slope[half..]) {
            *s = eye_y / -slope;
        }
        let mut floor = [0f32; HEIGHT / 2];
        self.floor(&s_floor, &mut floor);
        match hits.first() {
            // The nearest prism is as tall as the eye: the rows meet its face while it is
            // nearer than the floor, then the floor.
            Some(hit) if eye_y > 0.0 && world.prisms[hit.prism].height >= eye_y => {
                let to = s_floor.partition_point(|&s| hit.s_in < s);
                self.faces(hit, &slope[half..half + to], &mut gray[half..half + to]);
                gray[half + to..].copy_from_slice(&floor[to..]);
            }
            _ => {
                for k in 0..half {
                    let row = half + k;
                    match self.below(hits, slope[row], s_floor[k], &mut gray[row]) {
                        Seen::Floor => gray[row] = floor[k],
                        Seen::Face(i) => {
                            self.faces(&hits[i], &slope[row..=row], &mut gray[row..=row])
                        }
                        Seen::Top => {}
                    }
                }
            }
        }
    }

    /// Gray levels 0–1 of the face `hit` for rays of each slope in `slopes` (metres of rise
    /// per horizontal metre), entering it at `eye_y + slope · s_in` metres up.
    #[inline(always)]
    fn faces(&self, hit: &Hit, slopes: &[f32], out: &mut [f32]) {
        let (shade, light) = (self.world.prisms[hit.prism].shade, hit.light);
        // Each arm fixes the variant, so that the loop's inlined `at` has no branch.
        match hit.column {
            TextureColumn::Flat => out.fill(shade * 1.0 * light),
            column @ TextureColumn::Checker { .. } => {
                self.face_rows(hit.s_in, column, shade, light, slopes, out)
            }
            column @ TextureColumn::Noise { .. } => {
                self.face_rows(hit.s_in, column, shade, light, slopes, out)
            }
        }
    }

    /// [`Self::faces`] for one texture column of a face entered `s_in` metres away.
    #[inline(always)]
    fn face_rows(
        &self,
        s_in: f32,
        column: TextureColumn,
        shade: f32,
        light: f32,
        slopes: &[f32],
        out: &mut [f32],
    ) {
        for (g, &slope) in out.iter_mut().zip(slopes) {
            *g = shade * column.at(self.eye_y + slope * s_in) * light;
        }
    }

    /// What the ray sees below the horizon at `slope` (< 0) metres of rise per horizontal
    /// metre, among the column's `hits`, the floor being `s_floor` metres away: a face, a
    /// top (its gray level 0–1 goes to `gray`), or the floor.
    #[inline(always)]
    fn below(&self, hits: &[Hit], slope: f32, s_floor: f32, gray: &mut f32) -> Seen {
        let world = self.world;
        for (i, hit) in hits.iter().enumerate() {
            if hit.s_in >= s_floor {
                break;
            }
            let prism = &world.prisms[hit.prism];
            if self.eye_y + slope * hit.s_in <= prism.height {
                return Seen::Face(i);
            }
            let s_top = (self.eye_y - prism.height) / -slope;
            if s_top < hit.s_out {
                let p = self.origin + self.dir * s_top;
                *gray = prism.shade * texture_factor(&prism.texture, p.x, p.y) * self.up;
                return Seen::Top;
            }
        }
        Seen::Floor
    }

    /// Gray level 0–1 of the floor at each horizontal distance of `s_floor`, metres.
    #[inline(always)]
    fn floor(&self, s_floor: &[f32; HEIGHT / 2], out: &mut [f32; HEIGHT / 2]) {
        let floor = &self.world.floor;
        // As in `faces`: each arm fixes the variant for the loop.
        match floor.texture {
            Texture::Flat => out.fill(floor.shade * 1.0 * self.up),
            Texture::Checker { size, contrast } => {
                self.floor_rows(&Texture::Checker { size, contrast }, s_floor, out)
            }
            Texture::Noise { scale, contrast } => {
                self.floor_rows(&Texture::Noise { scale, contrast }, s_floor, out)
            }
        }
    }

    /// [`Self::floor`] for one texture.
    #[inline(always)]
    fn floor_rows(&self, texture: &Texture, s_floor: &[f32; HEIGHT / 2], out: &mut [f32]) {
        let shade = self.world.floor.shade;
        for (g, &s) in out.iter_mut().zip(s_floor) {
            let p = self.origin + self.dir * s;
            *g = shade * texture_factor(texture, p.x, p.y) * self.up;
        }
    }
}

/// A gray level 0–1 as a byte: `(gray.clamp(0.0, 1.0) * 255.0).round() as u8` exactly.
#[inline(always)]
fn to_byte(gray: f32) -> u8 {
    round_to_byte(gray.clamp(0.0, 1.0) * 255.0)
}

/// Entry and exit of the ray `origin + s · dir` (s ≥ 0, `dir` unit) with a footprint.
#[inline]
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
#[inline]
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
#[inline]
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
    fn every_cpu_draws_the_same_bytes() {
        // `render` takes the AVX2 path where the CPU has it; the portable one must agree.
        // test_2, and train.ron with its randomized looks and the sensor's gain and noise.
        let shipped = &crate::shipped::SCENES;
        assert_eq!(
            [shipped[1].file, shipped[4].file],
            ["scenes/test_2.ron", "scenes/train.ron"]
        );
        let mut renderer = CpuRenderer::default();
        let (mut fast, mut portable) = (vec![0; WIDTH * HEIGHT], vec![0; WIDTH * HEIGHT]);
        for i in 0..80 {
            let shipped = &shipped[[1, 4][i % 2]];
            let scene = crate::scene::Scene::parse(shipped.text, shipped.file.as_ref()).unwrap();
            let world = RenderWorld::new(&scene, 12);
            let camera = CameraPose {
                position: Vec3::new(i as f32 * 0.6, [1.0, 0.4, 2.2][i % 3], 0.3),
                heading: (i as f32).sin(),
            };
            renderer.render(&world, camera, &mut fast);
            renderer.render_any(&world, camera, &mut portable);
            assert_eq!(fast, portable, "pose {i}");
            crate::render::sensor::apply_sensor(&world, 3, i as u64, &mut fast);
            crate::render::sensor::apply_sensor_any(&world, 3, i as u64, &mut portable);
            assert_eq!(fast, portable, "pose {i}, the sensor");
        }
    }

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
