//! The scene as the camera sees it for one episode: vertical prisms on a floor under a sky,
//! with the episode's randomization applied, and the one shading model (Lambert sun +
//! ambient, procedural textures) every renderer implements.

use bevy::math::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Obstacle, Scene, Surface, Texture};

/// The footprint of a prism in the floor plane (x, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// A circle.
    Circle {
        /// Centre, metres.
        centre: Vec2,
        /// Radius, metres.
        radius: f32,
    },
    /// A rectangle turned about the vertical.
    Rect {
        /// Centre, metres.
        centre: Vec2,
        /// Half extents along its own x and z axes, metres.
        half: Vec2,
        /// Its own x axis in world (x, z): (cos yaw, −sin yaw).
        axis: Vec2,
    },
}

impl Footprint {
    /// Distance from a floor point (x, z, metres) to the footprint's outline, metres:
    /// positive outside, negative inside.
    pub fn distance(&self, p: Vec2) -> f32 {
        match *self {
            Footprint::Circle { centre, radius } => p.distance(centre) - radius,
            Footprint::Rect { centre, half, axis } => {
                let d = p - centre;
                let outside = Vec2::new(d.dot(axis), d.perp_dot(axis)).abs() - half;
                outside.max(Vec2::ZERO).length() + outside.max_element().min(0.0)
            }
        }
    }
}

/// A vertical prism standing on the floor: an obstacle or a wall.
#[derive(Debug, Clone, PartialEq)]
pub struct Prism {
    /// True for obstacles, false for the side walls.
    pub obstacle: bool,
    /// Its footprint.
    pub footprint: Footprint,
    /// Height of its top above the floor, metres.
    pub height: f32,
    /// Base gray level, 0–1.
    pub shade: f32,
    /// Pattern on its faces.
    pub texture: Texture,
}

/// The scene as the camera sees it for one episode.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderWorld {
    /// Obstacles, then the two side walls.
    pub prisms: Vec<Prism>,
    /// The floor plane y = 0.
    pub floor: Surface,
    /// Gray level of the sky, 0–1.
    pub sky: f32,
    /// Unit vector towards the sun (world frame).
    pub sun: Vec3,
    /// Directional light strength, 0–1.
    pub sun_intensity: f32,
    /// Ambient light strength, 0–1.
    pub ambient: f32,
    /// Horizontal field of view, radians.
    pub hfov: f32,
    /// Per-frame brightness jitter half-width (gain around 1).
    pub brightness: f32,
    /// Per-pixel sensor noise standard deviation, gray levels.
    pub noise: f32,
}

/// Height of the side walls for a flight altitude, metres (also their collider height).
pub fn wall_height(altitude: f32) -> f32 {
    2.0 * altitude + 1.0
}

/// Wall thickness, metres; walls are solid, so only their inner faces matter.
pub const WALL_THICKNESS: f32 = 0.2;
/// Walls start this far behind the start line and end this far past the goal, metres.
pub const WALL_OVERHANG: f32 = 3.0;

/// Where the side walls begin along x, metres: [`WALL_OVERHANG`] behind the start line (or
/// the start, if that lies behind it).
pub fn walls_begin_x(scene: &Scene) -> f32 {
    scene.start.x.min(0.0) - WALL_OVERHANG
}

/// Whether a point (x, z, metres) lies inside the corridor: between the side walls' inner
/// faces, and not behind the walls' back ends. (Past the goal line an episode has already
/// succeeded.)
pub fn in_corridor(scene: &Scene, x: f32, z: f32) -> bool {
    x >= walls_begin_x(scene) && z.abs() <= 0.5 * scene.width
}

/// The two side walls of a scene as (centre x, centre z, half length, half thickness).
pub fn walls(scene: &Scene) -> [(f32, f32, f32, f32); 2] {
    let x0 = walls_begin_x(scene);
    let x1 = scene.length + WALL_OVERHANG;
    let z = 0.5 * scene.width + 0.5 * WALL_THICKNESS;
    let (cx, hx, hz) = (0.5 * (x0 + x1), 0.5 * (x1 - x0), 0.5 * WALL_THICKNESS);
    [(cx, -z, hx, hz), (cx, z, hx, hz)]
}

/// The prism of one obstacle, drawn with `shade` and `texture`.
fn obstacle_prism(o: &Obstacle, shade: f32, texture: &Texture) -> Prism {
    let (Obstacle::Cylinder { height, .. } | Obstacle::Box { height, .. }) = *o;
    Prism {
        obstacle: true,
        footprint: o.footprint(),
        height,
        shade,
        texture: texture.clone(),
    }
}

/// The direction towards the sun (world frame, unit) at `azimuth_deg` and `elevation_deg`.
fn sun_direction(azimuth_deg: f32, elevation_deg: f32) -> Vec3 {
    let (azimuth, elevation) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    Vec3::new(
        elevation.cos() * azimuth.cos(),
        elevation.sin(),
        -elevation.cos() * azimuth.sin(),
    )
}

/// The prisms of the two side walls, drawn with `shade` and `texture`.
fn wall_prisms<'a>(
    scene: &'a Scene,
    shade: f32,
    texture: &'a Texture,
) -> impl Iterator<Item = Prism> + 'a {
    walls(scene).into_iter().map(move |(cx, cz, hx, hz)| Prism {
        obstacle: false,
        footprint: Footprint::Rect {
            centre: Vec2::new(cx, cz),
            half: Vec2::new(hx, hz),
            axis: Vec2::X,
        },
        height: wall_height(scene.altitude),
        shade,
        texture: texture.clone(),
    })
}

impl RenderWorld {
    /// The scene's appearance for the episode with `seed`: randomization knobs drawn once.
    pub fn new(scene: &Scene, seed: u64) -> Self {
        // A stream of its own, so that turning randomization on does not move the start.
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_CA3E_0000_0001);
        let r = &scene.randomization;
        let mut jitter = |value: f32, half: f32| {
            if half > 0.0 {
                value + rng.random_range(-half..=half)
            } else {
                value
            }
        };
        let l = &scene.lighting;
        let azimuth = jitter(l.sun_azimuth_deg, r.sun_azimuth_deg);
        let sun = sun_direction(azimuth, jitter(l.sun_elevation_deg, r.sun_elevation_deg));
        let sun_intensity = jitter(l.sun_intensity, r.sun_intensity).clamp(0.0, 1.0);
        let ambient = jitter(l.ambient, r.ambient).clamp(0.0, 1.0);
        let mut shade = |s: f32| jitter(s, r.shade).clamp(0.0, 1.0);
        let surfaces = &scene.surfaces;
        let floor_shade = shade(surfaces.floor.shade);
        let wall_shade = shade(surfaces.walls.shade);
        let sky = shade(surfaces.sky);
        let obstacle_shades: Vec<f32> = scene
            .layout
            .iter()
            .map(|o| match *o {
                Obstacle::Cylinder { shade: s, .. } | Obstacle::Box { shade: s, .. } => shade(s),
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_CA3E_0000_0002);
        let mut texture = |t: &Texture| scale_texture(t, r.texture, &mut rng);
        let floor = Surface {
            shade: floor_shade,
            texture: texture(&surfaces.floor.texture),
        };
        let wall_texture = texture(&surfaces.walls.texture);
        let obstacle_texture = texture(&surfaces.obstacles);
        let mut prisms: Vec<Prism> = scene
            .layout
            .iter()
            .zip(obstacle_shades)
            .map(|(o, shade)| obstacle_prism(o, shade, &obstacle_texture))
            .collect();
        prisms.extend(wall_prisms(scene, wall_shade, &wall_texture));
        Self {
            prisms,
            floor,
            sky,
            sun,
            sun_intensity,
            ambient,
            hfov: scene.camera.hfov_deg.to_radians(),
            brightness: r.brightness,
            noise: r.noise,
        }
    }

    /// The same geometry drawn as silhouettes: obstacles black, everything else white, no
    /// texture, no sun. Renderers agree on silhouettes when they agree on these images.
    pub fn silhouette(&self) -> Self {
        let mut world = self.clone();
        for prism in &mut world.prisms {
            prism.shade = if prism.obstacle { 0.0 } else { 1.0 };
            prism.texture = Texture::Flat;
        }
        world.floor = Surface {
            shade: 1.0,
            texture: Texture::Flat,
        };
        world.sky = 1.0;
        world.sun_intensity = 0.0;
        world.ambient = 1.0;
        world.brightness = 0.0;
        world.noise = 0.0;
        world
    }

    /// Gray level 0–1 of a lit surface point with albedo `albedo` and unit normal `normal`.
    #[inline(always)]
    pub fn lit(&self, albedo: f32, normal: Vec3) -> f32 {
        albedo * (self.ambient + self.sun_intensity * normal.dot(self.sun).max(0.0))
    }
}

fn scale_texture(t: &Texture, half: f32, rng: &mut ChaCha8Rng) -> Texture {
    if half <= 0.0 {
        return t.clone();
    }
    let mut f = || 1.0 + rng.random_range(-half..=half);
    match *t {
        Texture::Flat => Texture::Flat,
        Texture::Checker { size, contrast } => Texture::Checker {
            size: size * f(),
            contrast: (contrast * f()).clamp(0.0, 1.0),
        },
        Texture::Noise { scale, contrast } => Texture::Noise {
            scale: scale * f(),
            contrast: (contrast * f()).clamp(0.0, 1.0),
        },
    }
}

/// Brightness factor of a texture at surface coordinates (u, v), metres: 1 ± contrast / 2.
#[inline(always)]
pub fn texture_factor(texture: &Texture, u: f32, v: f32) -> f32 {
    TextureColumn::new(texture, u).at(v)
}

/// A texture along a line of constant `u` (a face's column of pixels), for
/// [`texture_factor`] at many `v`: what depends on `u` alone, once. Gives
/// `texture_factor(texture, u, v)` bit for bit.
#[derive(Debug, Clone, Copy)]
pub enum TextureColumn {
    /// No pattern.
    Flat,
    /// A checker.
    Checker {
        /// Side of one square, metres.
        size: f32,
        /// Relative brightness difference between squares, 0–1.
        contrast: f32,
        /// The parity of `(u / size).floor()`, 0 or 1: the column's half of each square's.
        parity_u: i32,
    },
    /// Value noise.
    Noise {
        /// Lattice spacing, metres.
        scale: f32,
        /// Relative brightness variation, 0–1.
        contrast: f32,
        /// The noise along the column, in lattice units.
        noise: NoiseColumn,
    },
}

impl TextureColumn {
    /// `texture` along the line at `u`, metres.
    #[inline(always)]
    pub fn new(texture: &Texture, u: f32) -> Self {
        match *texture {
            Texture::Flat => Self::Flat,
            Texture::Checker { size, contrast } => Self::Checker {
                size,
                contrast,
                parity_u: floor_parity(u / size),
            },
            Texture::Noise { scale, contrast } => Self::Noise {
                scale,
                contrast,
                noise: NoiseColumn::new(u / scale),
            },
        }
    }

    /// The brightness factor at `v`, metres, on this line.
    #[inline(always)]
    pub fn at(&self, v: f32) -> f32 {
        match *self {
            Self::Flat => 1.0,
            Self::Checker {
                size,
                contrast,
                parity_u,
            } => {
                let parity = (parity_u + floor_parity(v / size)) & 1;
                1.0 + contrast * (parity as f32 - 0.5)
            }
            Self::Noise {
                scale,
                contrast,
                noise,
            } => 1.0 + contrast * (noise.at(v / scale) - 0.5),
        }
    }
}

/// Smooth value noise in 0–1 on an integer lattice, along a line of constant `u` (lattice
/// units): the `u` terms once.
#[derive(Debug, Clone, Copy)]
pub struct NoiseColumn {
    /// The lattice column, and the smoothed fraction of `u` in it.
    a: i32,
    su: f32,
}

impl NoiseColumn {
    /// The column at `u` (lattice units).
    #[inline(always)]
    pub fn new(u: f32) -> Self {
        let iu = u.floor();
        let fu = u - iu;
        Self {
            a: iu as i32,
            su: fu * fu * (3.0 - 2.0 * fu),
        }
    }

    /// The noise at `v` (lattice units) on this column: no state and no branch, so that a
    /// loop over many `v` vectorizes.
    #[inline(always)]
    pub fn at(&self, v: f32) -> f32 {
        let iv = v.floor();
        let fv = v - iv;
        let sv = fv * fv * (3.0 - 2.0 * fv);
        let (a, b) = (self.a, saturating_i32(iv));
        let h = |x: i32, y: i32| lattice_hash(x, y);
        let top = h(a, b) + (h(a + 1, b) - h(a, b)) * self.su;
        let bottom = h(a, b + 1) + (h(a + 1, b + 1) - h(a, b + 1)) * self.su;
        top + (bottom - top) * sv
    }
}

/// `x as i32` (saturating, NaN to 0), written with selects so that a loop of it vectorizes
/// (the compiler turns the cast itself into scalar code).
#[inline(always)]
pub fn saturating_i32(x: f32) -> i32 {
    const BELOW_MAX: f32 = 2_147_483_520.0; // the largest f32 under 2³¹
    // SAFETY: clamped into i32's range (`max` and `min` drop a NaN).
    let inside: i32 = unsafe { x.max(i32::MIN as f32).min(BELOW_MAX).to_int_unchecked() };
    if x.is_nan() {
        0
    } else if x > BELOW_MAX {
        i32::MAX
    } else {
        inside
    }
}

/// `(x.floor() as i64).rem_euclid(2)`: 0 or 1, for every `x`. Floors from 2²⁴ up in size
/// are even; the cast saturates from 2⁶³ up to `i64::MAX`, which is odd.
#[inline(always)]
fn floor_parity(x: f32) -> i32 {
    const EVEN: f32 = 16_777_216.0; // 2²⁴
    let floor = x.floor();
    // SAFETY: clamped to ±2²⁴ (`max` and `min` drop a NaN). (A checked cast would not
    // vectorize.)
    #[expect(
        clippy::manual_clamp,
        reason = "clamp keeps a NaN; max and min drop it"
    )]
    let whole: i32 = unsafe { floor.max(-EVEN).min(EVEN).to_int_unchecked() };
    if floor.abs() < EVEN {
        whole & 1
    } else {
        (floor >= 9_223_372_036_854_775_808.0) as i32
    }
}

/// A fixed pseudo-random value in 0–1 per lattice point (integer hash, no state).
#[inline(always)]
fn lattice_hash(x: i32, y: i32) -> f32 {
    let mut h = (x as u32).wrapping_mul(0x8DA6_B343) ^ (y as u32).wrapping_mul(0xD816_3841);
    h ^= h >> 13;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^= h >> 12;
    (h & 0xFFFF) as f32 / 65535.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_parity_is_the_floor_modulo_2() {
        let mut values = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            16_777_216.0,
        ];
        values.extend([
            16_777_215.0f32,
            -16_777_215.0,
            33_554_434.0,
            -1e12,
            3e9,
            1e19,
            -1e19,
        ]);
        values.extend((-5000..5000).map(|i| i as f32 * 0.31));
        for x in values {
            let want = (x.floor() as i64).rem_euclid(2) as i32;
            assert_eq!(floor_parity(x), want, "{x:e}");
        }
    }

    #[test]
    fn saturating_i32_is_the_cast() {
        let mut values = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            2_147_483_520.0,
        ];
        values.extend([
            2_147_483_648.0f32,
            -2_147_483_648.0,
            -2_147_483_904.0,
            1e20,
            -1e20,
        ]);
        values.extend((-3000..3000).map(|i| i as f32 * 0.37));
        for x in values {
            assert_eq!(saturating_i32(x), x as i32, "{x:e}");
        }
    }
}
