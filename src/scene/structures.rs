//! Structures: walls across the corridor (barriers), U- and L-shaped pockets, and fences with
//! one way through. Each is a few axis-aligned boxes and cylinders drawn as one piece, from a
//! stream of its family's own; [`super::generate`] places them before the random obstacles.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::generate::sample;
use super::{Obstacle, Scene, default_obstacle_height, non_negative, positive, unit_interval};

/// The most structures of one family a layout may ask for.
pub const MAX_STRUCTURES: usize = 10;

/// Walls across the corridor: each one axis-aligned box, either attached to a side wall
/// (drawn with probability 1/2, the side drawn too) or free-standing with an opening on both
/// sides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Barriers {
    /// Barriers per layout, an inclusive range drawn per layout.
    pub count: (usize, usize),
    /// Share of the corridor's width one barrier blocks, drawn per barrier, 0–0.9.
    pub reach: (f32, f32),
    /// Extent along x, drawn per barrier, metres.
    pub thickness: (f32, f32),
    /// Smallest free distance along x between two barriers, metres.
    #[serde(deserialize_with = "non_negative")]
    pub spacing: f32,
    /// Narrowest opening a barrier leaves between its end and a side wall, metres; a longer
    /// draw is cut short or attached to a wall.
    #[serde(deserialize_with = "positive")]
    pub opening_min: f32,
}

impl Default for Barriers {
    fn default() -> Self {
        Self {
            count: (1, 3),
            reach: (0.45, 0.7),
            thickness: (0.2, 0.4),
            spacing: 3.0,
            opening_min: 1.2,
        }
    }
}

/// Traps opening towards the start: a back wall across x with two arms (a U) or one arm (an
/// L) pointing back along −x. The boxes of one pocket overlap, so it is one solid piece; it
/// keeps `min_gap` from the side walls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pockets {
    /// Pockets per layout, an inclusive range drawn per layout.
    pub count: (usize, usize),
    /// Inside depth, from the mouth to the back wall along x, metres.
    pub depth: (f32, f32),
    /// Inside width of the mouth across z, metres.
    pub mouth: (f32, f32),
    /// Thickness of the back wall and the arms, metres.
    pub thickness: (f32, f32),
    /// Share of pockets that are U-shaped; the rest are L-shaped, 0–1.
    #[serde(deserialize_with = "unit_interval")]
    pub u_fraction: f32,
}

impl Default for Pockets {
    fn default() -> Self {
        Self {
            count: (1, 2),
            depth: (1.0, 2.0),
            mouth: (1.2, 2.0),
            thickness: (0.2, 0.3),
            u_fraction: 0.5,
        }
    }
}

/// Fences: a row of cylinders and boxes across the whole corridor at one x with a single
/// way through. The other spaces between members (and between the end members and the walls)
/// are narrower than `slit.1`, below the drone's diameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Clusters {
    /// Fences per layout, an inclusive range drawn per layout.
    pub count: (usize, usize),
    /// Width of the way through, metres; at least the drone's diameter + 0.3.
    pub gap: (f32, f32),
    /// Member radius (a box member's half side), metres; members next to a wall or the gap
    /// may be cut smaller to fit.
    pub radius: (f32, f32),
    /// Free space between neighbouring members, metres; below the drone's diameter.
    pub slit: (f32, f32),
    /// Share of members that are boxes rather than cylinders, 0–1.
    #[serde(deserialize_with = "unit_interval")]
    pub box_fraction: f32,
}

impl Default for Clusters {
    fn default() -> Self {
        Self {
            count: (1, 2),
            gap: (1.0, 1.6),
            radius: (0.15, 0.35),
            slit: (0.0, 0.25),
            box_fraction: 0.3,
        }
    }
}

/// Which family a structure belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// One wall across the corridor.
    Barrier,
    /// A U or an L.
    Pocket,
    /// A fence with one way through.
    Fence,
}

/// One structure as drawn: its obstacles and where it lies along x.
#[derive(Debug, Clone, PartialEq)]
pub struct Structure {
    /// Its family.
    pub kind: Kind,
    /// Its obstacles.
    pub parts: Vec<Obstacle>,
    /// Its extent along x, (low, high) metres.
    pub x: (f32, f32),
    /// Free distance along x it asks of other structures, metres: a barrier's `spacing`, 0
    /// for other families. Two structures keep the smaller of their spacings between them,
    /// and at least the layout's `min_gap`.
    pub spacing: f32,
    /// The middles (z, metres) of the ways past it across the corridor: a fence's one way
    /// through, a barrier's openings beside it; none for a pocket, which blocks no corridor.
    pub ways: Vec<f32>,
}

/// What a structure is drawn for: the layout's corridor and the generator's ranges.
pub struct Site<'a> {
    /// The layout's scene, its `width` already drawn.
    pub scene: &'a Scene,
    /// Where structures may lie along x, metres.
    pub x_range: (f32, f32),
    /// The layout's smallest gap, metres.
    pub min_gap: f32,
    /// Gray levels, 0–1.
    pub shade_range: (f32, f32),
}

impl Site<'_> {
    fn half(&self) -> f32 {
        0.5 * self.scene.width
    }

    /// An extent along x of `length` metres drawn inside `x_range`, if it fits.
    fn draw_x(&self, rng: &mut ChaCha8Rng, length: f32) -> Option<(f32, f32)> {
        let (lo, hi) = self.x_range;
        (hi - length >= lo).then(|| {
            let x0 = sample(rng, (lo, hi - length));
            (x0, x0 + length)
        })
    }
}

/// A family of structures, drawn one at a time from its own stream.
pub trait Family {
    /// Xored into the generator's seed to seed the family's stream; distinct per family.
    const STREAM: u64;
    /// Structures per layout, an inclusive range.
    fn count(&self) -> (usize, usize);
    /// One structure, or `None` when this draw does not fit the site.
    fn draw(&self, rng: &mut ChaCha8Rng, site: &Site) -> Option<Structure>;
}

/// An axis-aligned box covering x0–x1 and z0–z1, metres.
fn slab((x0, x1): (f32, f32), (z0, z1): (f32, f32), shade: f32) -> Obstacle {
    Obstacle::Box {
        x: 0.5 * (x0 + x1),
        z: 0.5 * (z0 + z1),
        size_x: x1 - x0,
        size_z: z1 - z0,
        yaw_deg: 0.0,
        height: default_obstacle_height(),
        shade,
    }
}

impl Family for Barriers {
    const STREAM: u64 = 0xBA44_1E45_0000_0002;

    fn count(&self) -> (usize, usize) {
        self.count
    }

    fn draw(&self, rng: &mut ChaCha8Rng, site: &Site) -> Option<Structure> {
        let (width, half) = (site.scene.width, site.half());
        let attached = rng.random_bool(0.5);
        let right = rng.random_bool(0.5);
        let length = (sample(rng, self.reach) * width).min(width - self.opening_min);
        let thickness = sample(rng, self.thickness);
        let zs = if attached || length > width - 2.0 * self.opening_min {
            if right {
                (half - length, half)
            } else {
                (-half, -half + length)
            }
        } else {
            let z0 = sample(
                rng,
                (-half + self.opening_min, half - self.opening_min - length),
            );
            (z0, z0 + length)
        };
        let shade = sample(rng, site.shade_range);
        let x = site.draw_x(rng, thickness)?;
        let ways = [(-half, zs.0), (zs.1, half)]
            .into_iter()
            .filter(|(lo, hi)| hi - lo > 1e-3)
            .map(|(lo, hi)| 0.5 * (lo + hi))
            .collect();
        Some(Structure {
            kind: Kind::Barrier,
            parts: vec![slab(x, zs, shade)],
            x,
            spacing: self.spacing,
            ways,
        })
    }
}

impl Family for Pockets {
    const STREAM: u64 = 0x90C4_E745_0000_0003;

    fn count(&self) -> (usize, usize) {
        self.count
    }

    fn draw(&self, rng: &mut ChaCha8Rng, site: &Site) -> Option<Structure> {
        let t = sample(rng, self.thickness);
        let depth = sample(rng, self.depth);
        let mouth = sample(rng, self.mouth);
        let u = rng.random::<f32>() < self.u_fraction;
        let right = rng.random_bool(0.5);
        let shade = sample(rng, site.shade_range);
        let outer = 0.5 * mouth + t;
        let reach = site.half() - site.min_gap - outer;
        if reach < 0.0 {
            return None;
        }
        let zc = sample(rng, (-reach, reach));
        let (x0, x1) = site.draw_x(rng, depth + t)?;
        let back = slab((x1 - t, x1), (zc - outer, zc + outer), shade);
        // Arms run the full depth and through the back wall, so the pieces overlap.
        let arm = |side: f32| {
            let inner = zc + side * 0.5 * mouth;
            let outer = zc + side * outer;
            slab((x0, x1), (inner.min(outer), inner.max(outer)), shade)
        };
        let mut parts = vec![back];
        if u {
            parts.extend([arm(-1.0), arm(1.0)]);
        } else {
            parts.push(arm(if right { 1.0 } else { -1.0 }));
        }
        Some(Structure {
            kind: Kind::Pocket,
            parts,
            x: (x0, x1),
            spacing: 0.0,
            ways: Vec::new(),
        })
    }
}

/// The smallest member a fence cuts to fit, metres across.
const MIN_MEMBER: f32 = 0.1;

impl Family for Clusters {
    const STREAM: u64 = 0xC105_7E45_0000_0004;

    fn count(&self) -> (usize, usize) {
        self.count
    }

    fn draw(&self, rng: &mut ChaCha8Rng, site: &Site) -> Option<Structure> {
        let half = site.half();
        let gap = sample(rng, self.gap);
        let g0 = sample(rng, (-half, half - gap));
        let shade = sample(rng, site.shade_range);
        let x = site.draw_x(rng, 2.0 * self.radius.1)?;
        let mid = 0.5 * (x.0 + x.1);
        // Members are laid from the way through out to each wall, so its edges are exact.
        let mut parts = self.members(rng, mid, g0, -(half + g0), shade);
        parts.extend(self.members(rng, mid, g0 + gap, half - g0 - gap, shade));
        Some(Structure {
            kind: Kind::Fence,
            parts,
            x,
            spacing: 0.0,
            ways: vec![g0 + 0.5 * gap],
        })
    }
}

impl Clusters {
    /// Members at x = `x` closing the `span` metres from z = `from` towards a wall (negative
    /// `span`: towards −z). The first touches `from`; what is left at the wall is narrower
    /// than `slit.1`.
    fn members(
        &self,
        rng: &mut ChaCha8Rng,
        x: f32,
        from: f32,
        span: f32,
        shade: f32,
    ) -> Vec<Obstacle> {
        let (length, side) = (span.abs(), span.signum());
        let mut members = Vec::new();
        let mut covered = 0.0;
        while length - covered > self.slit.1 {
            let slit = if members.is_empty() {
                0.0
            } else {
                sample(rng, self.slit)
            };
            let across = (2.0 * sample(rng, self.radius))
                .min(length - covered - slit)
                .max(MIN_MEMBER);
            let near = (covered + slit).min(length - across).max(0.0);
            let z = from + side * (near + 0.5 * across);
            let member = if rng.random::<f32>() < self.box_fraction {
                let size_x = 2.0 * sample(rng, self.radius);
                slab(
                    (x - 0.5 * size_x, x + 0.5 * size_x),
                    (z - 0.5 * across, z + 0.5 * across),
                    shade,
                )
            } else {
                Obstacle::Cylinder {
                    x,
                    z,
                    radius: 0.5 * across,
                    height: default_obstacle_height(),
                    shade,
                }
            };
            members.push(member);
            covered = near + across;
        }
        members
    }
}

/// The free distance along x two structures that block the corridor (fences, barriers) need
/// between them when their nearest ways past lie `across` metres apart in z, metres: an S-bend of two turns at the drone's full yaw rate
/// (radius r = speed / yaw rate) covers 2r·sin θ along x for 1 − cos θ = across / 2r (2r
/// beyond 2r across, flown sideways), plus a metre before and after each way through to
/// line up with it.
pub fn turn_room(scene: &Scene, across: f32) -> f32 {
    let r = scene.drone.speed / scene.drone.yaw_rate_deg.to_radians();
    let bend = if across < 2.0 * r {
        let cos = 1.0 - across / (2.0 * r);
        2.0 * r * (1.0 - cos * cos).sqrt()
    } else {
        2.0 * r
    };
    bend + 2.0
}

/// The free distance along x between two structures' extents, metres (negative when they
/// overlap).
pub fn x_gap(a: &Structure, b: &Structure) -> f32 {
    a.x.0.max(b.x.0) - a.x.1.min(b.x.1)
}
