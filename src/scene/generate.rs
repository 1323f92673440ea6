//! The obstacle generator: seeded rejection sampling of a layout.

use bevy::math::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Generator, Obstacle, Scene, default_obstacle_height};

impl Generator {
    /// Places up to `count` obstacles by seeded rejection sampling. A candidate is kept when
    /// it leaves `min_gap` to every wall, every obstacle so far and the start area. Dense
    /// settings may give fewer than `count`; the same seed always gives the same layout.
    pub fn generate(&self, scene: &Scene) -> Vec<Obstacle> {
        // Density draws come from a stream of their own, so that scenes without ranges keep
        // their layouts.
        let mut density = ChaCha8Rng::seed_from_u64(self.seed ^ 0xDE45_1700);
        let count = match self.count_range {
            Some((lo, hi)) if hi > lo => density.random_range(lo..=hi),
            Some((lo, _)) => lo,
            None => self.count,
        };
        let min_gap = self
            .min_gap_range
            .map_or(self.min_gap, |range| sample(&mut density, range));
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut placed: Vec<Obstacle> = scene.obstacles.clone();
        let half = 0.5 * scene.width;
        let start = Vec2::new(scene.start.x, scene.start.z);
        let start_keepout = scene.drone.radius + scene.start.jitter_z + 1.0;
        let mut out = Vec::with_capacity(count);
        for _attempt in 0..count.saturating_mul(200) {
            if out.len() == count {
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
            if clear_of_walls && clear_of_start && clear_of_others {
                placed.push(candidate.clone());
                out.push(candidate);
            }
        }
        out
    }
}

fn sample(rng: &mut ChaCha8Rng, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}
