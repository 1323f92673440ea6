//! The obstacle generator: seeded rejection sampling of a layout, after the structures
//! (barriers, pockets, fences) it may place first.

use bevy::math::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::passage::{GENERATOR_CLEARANCE, passable_among};
use super::structures::{Family, Site, Structure, turn_room, x_gap};
use super::{Generator, Obstacle, Scene, default_obstacle_height};

/// Xored into the generator's seed for the stream of the density draws.
const DENSITY_STREAM: u64 = 0xDE45_1700;
/// Xored into the generator's seed for the stream of the width draw.
const WIDTH_STREAM: u64 = 0x3D7B_0000_0000_0001;

/// Draws of one structure before the generator gives it up.
const STRUCTURE_ATTEMPTS: usize = 50;

impl Generator {
    /// Places the structures (see [`Generator::structures`]), then up to `count` random
    /// obstacles by seeded rejection sampling. A candidate is kept when it leaves `min_gap`
    /// to every wall, every obstacle so far, every structure (measured from the structure's
    /// footprint) and the start area. Dense settings may give fewer than `count`; the same
    /// seed always gives the same layout.
    pub fn generate(&self, scene: &Scene) -> Vec<Obstacle> {
        let (count, min_gap) = self.density();
        let structures: Vec<Obstacle> = self
            .structures(scene)
            .into_iter()
            .flat_map(|s| s.parts)
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut placed: Vec<Obstacle> = scene.obstacles.clone();
        let half = 0.5 * scene.width;
        let start = Vec2::new(scene.start.x, scene.start.z);
        let start_keepout = start_keepout(scene);
        let mut out = structures.clone();
        let mut random = 0;
        for _attempt in 0..count.saturating_mul(200) {
            if random == count {
                break;
            }
            let x = sample(&mut rng, self.x_range);
            let z = rng.random_range(-half..half);
            let shade = sample(&mut rng, self.shade_range);
            let candidate = if rng.random::<f32>() < self.box_fraction {
                Obstacle::Box {
                    x,
                    z,
                    size_x: sample(&mut rng, self.box_size_range),
                    size_z: sample(&mut rng, self.box_size_range),
                    yaw_deg: rng.random_range(0.0..180.0),
                    height: default_obstacle_height(),
                    shade,
                }
            } else {
                Obstacle::Cylinder {
                    x,
                    z,
                    radius: sample(&mut rng, self.radius_range),
                    height: default_obstacle_height(),
                    shade,
                }
            };
            let c = candidate.centre();
            let br = candidate.bounding_radius();
            let clear_of_walls = c.y.abs() + br + min_gap <= half;
            let clear_of_start = c.distance(start) >= br + start_keepout;
            let clear_of_others = placed
                .iter()
                .all(|o| c.distance(o.centre()) >= br + o.bounding_radius() + min_gap);
            let clear_of_structures = structures.iter().all(|s| s.gap_to(&candidate) >= min_gap);
            if clear_of_walls && clear_of_start && clear_of_others && clear_of_structures {
                placed.push(candidate.clone());
                out.push(candidate);
                random += 1;
            }
        }
        out
    }

    /// The corridor width of a layout when `width_range` is set, metres, drawn from a
    /// stream of its own.
    pub fn draw_width(&self) -> Option<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ WIDTH_STREAM);
        self.width_range.map(|range| sample(&mut rng, range))
    }

    /// The layout's obstacle count and smallest gap (metres), from `count_range` and
    /// `min_gap_range` when set. Density draws come from a stream of their own, so that
    /// scenes without ranges keep their layouts.
    fn density(&self) -> (usize, f32) {
        let mut density = ChaCha8Rng::seed_from_u64(self.seed ^ DENSITY_STREAM);
        let count = match self.count_range {
            Some((lo, hi)) if hi > lo => density.random_range(lo..=hi),
            Some((lo, _)) => lo,
            None => self.count,
        };
        let min_gap = self
            .min_gap_range
            .map_or(self.min_gap, |range| sample(&mut density, range));
        (count, min_gap)
    }

    /// The layout's structures, each family from a stream of its own: barriers, then
    /// pockets, then fences. A structure is kept when its extent along x lies `min_gap` (two
    /// barriers: `spacing`; two fences or barriers: the [`turn_room`] the drone needs to turn
    /// from a way past one to a way past the other) from every other's, its footprints leave `min_gap` to the start
    /// area and to the hand-placed obstacles, and the layout so far stays passable with
    /// [`GENERATOR_CLEARANCE`]; otherwise it is redrawn, a bounded number of times.
    /// `scene` is the layout's scene, its width already drawn.
    pub fn structures(&self, scene: &Scene) -> Vec<Structure> {
        let site = Site {
            scene,
            x_range: self.x_range,
            min_gap: self.density().1,
            shade_range: self.shade_range,
        };
        let mut placed = Vec::new();
        if let Some(family) = &self.barriers {
            self.place(family, &site, &mut placed);
        }
        if let Some(family) = &self.pockets {
            self.place(family, &site, &mut placed);
        }
        if let Some(family) = &self.clusters {
            self.place(family, &site, &mut placed);
        }
        placed
    }

    fn place<F: Family>(&self, family: &F, site: &Site, placed: &mut Vec<Structure>) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ F::STREAM);
        let (lo, hi) = family.count();
        for _ in 0..rng.random_range(lo..=hi) {
            for _attempt in 0..STRUCTURE_ATTEMPTS {
                let Some(structure) = family.draw(&mut rng, site) else {
                    continue;
                };
                if fits(&structure, placed, site) {
                    placed.push(structure);
                    break;
                }
            }
        }
    }
}

/// Whether `new` may join the `placed` structures (see [`Generator::structures`]).
fn fits(new: &Structure, placed: &[Structure], site: &Site) -> bool {
    let scene = site.scene;
    let spaced = placed.iter().all(|s| {
        // The drone must be able to turn from a way past one to a way past the other.
        let nearest = new
            .ways
            .iter()
            .flat_map(|a| s.ways.iter().map(move |b| (a - b).abs()))
            .reduce(f32::min);
        let room = nearest.map_or(0.0, |across| turn_room(scene, across));
        x_gap(new, s) >= site.min_gap.max(new.spacing.min(s.spacing)).max(room)
    });
    let start = Vec2::new(scene.start.x, scene.start.z);
    let keepout = start_keepout(scene) + site.min_gap;
    let clear = new.parts.iter().all(|p| {
        p.footprint().distance(start) >= keepout
            && scene.obstacles.iter().all(|o| p.gap_to(o) >= site.min_gap)
    });
    spaced && clear && {
        let mut obstacles = scene.obstacles.clone();
        obstacles.extend(placed.iter().chain([new]).flat_map(|s| s.parts.clone()));
        passable_among(scene, &obstacles, GENERATOR_CLEARANCE)
    }
}

/// Radius around the start that random obstacles keep clear of, metres.
fn start_keepout(scene: &Scene) -> f32 {
    scene.drone.radius + scene.start.jitter_z + 1.0
}

/// A uniform draw in `lo..hi`, or `lo` when the range is empty.
pub(super) fn sample(rng: &mut ChaCha8Rng, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::passage::passable;
    use crate::scene::structures::Kind;

    /// FNV-1a over the bits of every number of a layout: stable across Rust releases.
    fn layout_hash(layout: &[Obstacle]) -> u64 {
        let mut h = 0xCBF2_9CE4_8422_2325_u64;
        let mut eat = |v: f32| {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01B3);
            }
        };
        for o in layout {
            match *o {
                Obstacle::Cylinder {
                    x,
                    z,
                    radius,
                    height,
                    shade,
                } => [0.0, x, z, radius, height, shade]
                    .into_iter()
                    .for_each(&mut eat),
                Obstacle::Box {
                    x,
                    z,
                    size_x,
                    size_z,
                    yaw_deg,
                    height,
                    shade,
                } => [1.0, x, z, size_x, size_z, yaw_deg, height, shade]
                    .into_iter()
                    .for_each(&mut eat),
            }
        }
        h
    }

    fn suite_hash(scene: &Scene, seeds: impl Iterator<Item = u64>) -> u64 {
        let mut all = Vec::new();
        for seed in seeds {
            all.extend(scene.with_generator_seed(seed).layout);
        }
        layout_hash(&all)
    }

    /// Hashes of today's layouts, computed before the structure families existed: the same
    /// settings must keep giving them bit for bit. (train.ron then had validation.ron's
    /// generator, so the validation pins covered it too.)
    #[test]
    fn settings_without_families_keep_their_layouts_bit_for_bit() {
        let pins = [
            ("scenes/validation.ron", 0, 0x3a9e_d546_3670_c93c),
            (
                "scenes/validation.ron",
                5_000_000_000,
                0xfc70_44f8_89fe_2568,
            ),
            ("scenes/dense.ron", 0, 0x0316_fcc7_b94a_5f54),
            ("scenes/dense.ron", 5_000_000_000, 0x8b21_470f_5879_40ba),
        ];
        for (file, first, pin) in pins {
            let scene = Scene::load(file).expect("shipped scenes load");
            let hash = suite_hash(&scene, first..first + 20);
            assert_eq!(hash, pin, "{file}, seeds {first}..+20: layouts changed");
        }
        let inline = r#"(name: "g", generator: Some((seed: 3, count: 25, min_gap: 0.8, box_fraction: 0.3)))"#;
        let scene = Scene::parse(inline, std::path::Path::new("mem.ron")).expect("valid");
        assert_eq!(
            suite_hash(&scene, 0..20),
            0x0d16_eceb_1bca_2165,
            "inline generator"
        );
    }

    /// Bounds of an axis-aligned obstacle in the floor plane: (x low, x high, z low, z high).
    fn bounds(o: &Obstacle) -> (f32, f32, f32, f32) {
        match *o {
            Obstacle::Box {
                x,
                z,
                size_x,
                size_z,
                yaw_deg,
                ..
            } => {
                assert_eq!(yaw_deg, 0.0, "structure boxes are axis-aligned");
                let (hx, hz) = (0.5 * size_x, 0.5 * size_z);
                (x - hx, x + hx, z - hz, z + hz)
            }
            Obstacle::Cylinder { x, z, radius, .. } => {
                (x - radius, x + radius, z - radius, z + radius)
            }
        }
    }

    /// Layouts of a shipped scene for `seeds`, checked for what every layout must satisfy,
    /// with their structures.
    fn checked_layouts(file: &str, seeds: std::ops::Range<u64>) -> Vec<(Scene, Vec<Structure>)> {
        let base = Scene::load(file).expect("shipped scenes load");
        seeds
            .map(|seed| {
                let scene = base.with_generator_seed(seed);
                assert_eq!(
                    scene.layout,
                    base.with_generator_seed(seed).layout,
                    "{file} {seed}: reproducible"
                );
                let (s, r) = (&scene.start, scene.drone.radius);
                let start = Vec2::new(s.x, s.z);
                for o in &scene.layout {
                    let d = o.footprint().distance(start);
                    assert!(
                        d >= r + s.jitter_z,
                        "{file} {seed}: {o:?} is {d} m from the start"
                    );
                }
                assert!(passable(&scene, 0.15), "{file} {seed}: no way through");
                let g = scene.generator.as_ref().expect("a generated scene");
                let structures = g.structures(&scene);
                let parts: Vec<Obstacle> =
                    structures.iter().flat_map(|s| s.parts.clone()).collect();
                assert_eq!(
                    parts[..],
                    scene.layout[..parts.len()],
                    "{file} {seed}: structures first"
                );
                (scene, structures)
            })
            .collect()
    }

    fn of_kind(structures: &[Structure], kind: Kind) -> impl Iterator<Item = &Structure> {
        structures.iter().filter(move |s| s.kind == kind)
    }

    #[test]
    fn barrier_layouts_have_barriers_across_the_width_with_wide_enough_openings() {
        let (mut attached, mut free, mut layouts_with_two) = (0, 0, 0);
        for (scene, structures) in checked_layouts("scenes/validation_barriers.ron", 0..200) {
            let half = 0.5 * scene.width;
            let barriers: Vec<_> = of_kind(&structures, Kind::Barrier).collect();
            layouts_with_two += usize::from(barriers.len() >= 2);
            for b in barriers {
                let (_, _, z0, z1) = bounds(&b.parts[0]);
                assert!(z1 - z0 >= 0.45 * scene.width - 1e-3, "reach {}", z1 - z0);
                let openings = [z0 + half, half - z1];
                if openings.iter().any(|&o| o < 1e-3) {
                    attached += 1;
                } else {
                    free += 1;
                }
                for o in openings {
                    assert!(!(1e-3..1.2 - 1e-3).contains(&o), "an opening of {o} m");
                }
            }
        }
        assert!(
            layouts_with_two >= 190,
            "{layouts_with_two} of 200 layouts with 2+ barriers"
        );
        assert!(
            attached > 100 && free > 100,
            "attached {attached}, free {free}"
        );
    }

    #[test]
    fn pocket_layouts_have_u_and_l_pockets_opening_towards_the_start() {
        let (mut u, mut l) = (0, 0);
        for (_, structures) in checked_layouts("scenes/validation_pockets.ron", 0..200) {
            for pocket in of_kind(&structures, Kind::Pocket) {
                let (back, arms) = pocket.parts.split_first().expect("a back wall");
                let (bx0, bx1, bz0, bz1) = bounds(back);
                for arm in arms {
                    let (ax0, ax1, az0, az1) = bounds(arm);
                    assert!(
                        ax0 < bx0 && ax1 >= bx1 - 1e-4,
                        "the arm runs back from the wall"
                    );
                    assert!(
                        az0 >= bz0 - 1e-4 && az1 <= bz1 + 1e-4,
                        "the arm touches the wall"
                    );
                }
                match arms.len() {
                    2 => u += 1,
                    1 => l += 1,
                    n => panic!("a pocket with {n} arms"),
                }
            }
        }
        assert!(u > 50 && l > 50, "U {u}, L {l}");
    }

    #[test]
    fn fences_leave_one_way_through_and_filling_it_closes_the_corridor() {
        let mut fences = 0;
        for (scene, structures) in checked_layouts("scenes/validation_clusters.ron", 0..200) {
            let all: Vec<_> = of_kind(&structures, Kind::Fence).collect();
            for (i, a) in all.iter().enumerate() {
                for b in &all[i + 1..] {
                    let across = (a.ways[0] - b.ways[0]).abs();
                    assert!(
                        x_gap(a, b) >= turn_room(&scene, across) - 1e-4,
                        "fences {:?} and {:?}: ways {across} m apart across, too close to turn",
                        a.x,
                        b.x
                    );
                }
            }
            let (half, diameter) = (0.5 * scene.width, 2.0 * scene.drone.radius);
            for fence in of_kind(&structures, Kind::Fence) {
                fences += 1;
                let mut spans: Vec<(f32, f32)> = fence
                    .parts
                    .iter()
                    .map(|p| (bounds(p).2, bounds(p).3))
                    .collect();
                spans.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut edges = vec![-half];
                for (z0, z1) in spans {
                    edges.extend([z0, z1]);
                }
                edges.push(half);
                let ways: Vec<(f32, f32)> = edges
                    .chunks(2)
                    .map(|e| (e[0], e[1]))
                    .filter(|(a, b)| b - a >= diameter)
                    .collect();
                assert_eq!(ways.len(), 1, "one way through: {ways:?}");
                let (a, b) = ways[0];
                assert!(
                    (1.0 - 1e-3..1.6 + 0.25).contains(&(b - a)),
                    "way {} m",
                    b - a
                );
                let mut filled = scene.clone();
                filled.layout.push(Obstacle::Box {
                    x: 0.5 * (fence.x.0 + fence.x.1),
                    z: 0.5 * (a + b),
                    size_x: fence.x.1 - fence.x.0,
                    size_z: b - a + 0.02,
                    yaw_deg: 0.0,
                    height: 3.0,
                    shade: 0.3,
                });
                assert!(
                    !passable(&filled, 0.15),
                    "the filled fence closes the corridor"
                );
            }
        }
        assert!(fences >= 400, "{fences} fences in 200 layouts");
    }

    #[test]
    fn pole_layouts_are_thin_cylinders_only() {
        let layouts = checked_layouts("scenes/validation_poles.ron", 0..200);
        let most = layouts
            .iter()
            .map(|(s, _)| s.layout.len())
            .max()
            .unwrap_or(0);
        assert!(most >= 30, "at most {most} poles");
        for (scene, _) in &layouts {
            for o in &scene.layout {
                let Obstacle::Cylinder { radius, .. } = *o else {
                    panic!("not a pole: {o:?}");
                };
                assert!((0.05..=0.14).contains(&radius), "radius {radius}");
            }
        }
    }

    #[test]
    fn width_layouts_draw_widths_across_4_to_10_m() {
        let widths: Vec<f32> = checked_layouts("scenes/validation_widths.ron", 0..200)
            .iter()
            .map(|(s, _)| s.width)
            .collect();
        assert!(
            widths.iter().all(|w| (4.0..=10.0).contains(w)),
            "{widths:?}"
        );
        let (lo, hi) = widths
            .iter()
            .fold((10.0_f32, 4.0_f32), |(a, b), &w| (a.min(w), b.max(w)));
        assert!(lo < 4.5 && hi > 9.5, "widths {lo} – {hi}");
    }

    #[test]
    fn train_layouts_mix_every_family_and_some_lack_each() {
        let layouts = checked_layouts("scenes/train.ron", 0..200);
        for kind in [Kind::Barrier, Kind::Pocket, Kind::Fence] {
            let with = layouts
                .iter()
                .filter(|(_, s)| of_kind(s, kind).next().is_some())
                .count();
            assert!(
                (40..=190).contains(&with),
                "{kind:?} in {with} of 200 layouts"
            );
        }
        let thin = layouts
            .iter()
            .flat_map(|(s, _)| &s.layout)
            .any(|o| matches!(*o, Obstacle::Cylinder { radius, .. } if radius < 0.1));
        assert!(thin, "thin poles appear");
        let widths: Vec<f32> = layouts.iter().map(|(s, _)| s.width).collect();
        assert!(
            widths.iter().any(|&w| w < 5.0) && widths.iter().any(|&w| w > 9.0),
            "{widths:?}"
        );
    }

    #[test]
    fn train_fences_layouts_hold_more_fences_than_train_layouts_and_mix_the_other_families() {
        let fences = |file| {
            checked_layouts(file, 0..200)
                .iter()
                .map(|(_, s)| of_kind(s, Kind::Fence).count())
                .collect::<Vec<_>>()
        };
        let (heavy, train) = (
            fences("scenes/train_fences.ron"),
            fences("scenes/train.ron"),
        );
        let with = |counts: &[usize]| counts.iter().filter(|&&c| c > 0).count();
        let total = |counts: &[usize]| counts.iter().sum::<usize>();
        // Fences are placed where they fit, so a few layouts end up without one.
        assert!(
            with(&heavy) >= 160 && with(&heavy) > with(&train) + 40,
            "layouts with a fence: {} of 200 (train.ron: {})",
            with(&heavy),
            with(&train)
        );
        assert!(
            2 * total(&heavy) >= 3 * total(&train) && heavy.iter().all(|&c| c <= 3),
            "fences: {} (train.ron: {}), {heavy:?}",
            total(&heavy),
            total(&train)
        );
        let layouts = checked_layouts("scenes/train_fences.ron", 0..200);
        for kind in [Kind::Barrier, Kind::Pocket] {
            let with = layouts
                .iter()
                .filter(|(_, s)| of_kind(s, kind).next().is_some())
                .count();
            assert!((40..=190).contains(&with), "{kind:?} in {with} of 200");
        }
    }

    #[test]
    fn a_layout_with_every_family_generates_in_well_under_50_ms() {
        let train = Scene::load("scenes/train.ron").expect("shipped scenes load");
        let started = std::time::Instant::now();
        for seed in 0..100 {
            std::hint::black_box(train.with_generator_seed(seed));
        }
        let each = started.elapsed() / 100;
        println!("a train.ron layout takes {each:?}");
        if !cfg!(debug_assertions) {
            assert!(each.as_millis() < 20, "{each:?} per layout");
        }
    }
}
