//! Whether a layout leaves the drone a way through: the corridor from the start line to the
//! goal line rasterized in cells of [`CELL`], every cell whose centre lies too close to an
//! obstacle or a side wall blocked, then a flood fill from the start's cell.

use bevy::math::Vec2;

use super::{Obstacle, Scene};

/// Side of one raster cell, metres. A way through narrower than the drone's width plus
/// twice the clearance plus about one cell may be missed, never the other way round.
pub const CELL: f32 = 0.05;

/// Clearance the generator keeps on the way through when it places structures, metres
/// (between the drone's surface and any obstacle or wall).
pub const GENERATOR_CLEARANCE: f32 = 0.15;

/// Whether the drone (radius `scene.drone.radius`) can fly from its start to the goal line
/// keeping `clearance` metres from every obstacle of `scene.layout` and from both side walls,
/// within x from `start.x` to `length`.
pub fn passable(scene: &Scene, clearance: f32) -> bool {
    passable_among(scene, &scene.layout, clearance)
}

/// [`passable`] with `obstacles` in place of the scene's layout.
pub fn passable_among(scene: &Scene, obstacles: &[Obstacle], clearance: f32) -> bool {
    let grid = Grid::new(scene);
    let keep = scene.drone.radius + clearance;
    let mut blocked = vec![false; grid.nx * grid.nz];
    for j in 0..grid.nz {
        if grid.half - grid.centre(0, j).y.abs() < keep {
            (0..grid.nx).for_each(|i| blocked[grid.index(i, j)] = true);
        }
    }
    for o in obstacles {
        let (c, reach, footprint) = (o.centre(), o.bounding_radius() + keep, o.footprint());
        let (i0, i1) = grid.span(c.x - reach - grid.x0, c.x + reach - grid.x0, grid.nx);
        let (j0, j1) = grid.span(c.y - reach + grid.half, c.y + reach + grid.half, grid.nz);
        for i in i0..i1 {
            for j in j0..j1 {
                if footprint.distance(grid.centre(i, j)) < keep {
                    blocked[grid.index(i, j)] = true;
                }
            }
        }
    }
    let start_j = ((scene.start.z + grid.half) / CELL).floor().max(0.0) as usize;
    grid.reaches_goal(&mut blocked, grid.index(0, start_j.min(grid.nz - 1)))
}

/// The raster: `nx` cells along x from `x0`, `nz` across from −`half`.
struct Grid {
    x0: f32,
    half: f32,
    nx: usize,
    nz: usize,
}

impl Grid {
    fn new(scene: &Scene) -> Self {
        let cells = |metres: f32| ((metres / CELL).ceil() as usize).max(1);
        Self {
            x0: scene.start.x,
            half: 0.5 * scene.width,
            nx: cells(scene.length - scene.start.x),
            nz: cells(scene.width),
        }
    }

    fn index(&self, i: usize, j: usize) -> usize {
        i * self.nz + j
    }

    /// Centre of cell (i, j) in the floor plane (x, z), metres.
    fn centre(&self, i: usize, j: usize) -> Vec2 {
        Vec2::new(
            self.x0 + (i as f32 + 0.5) * CELL,
            -self.half + (j as f32 + 0.5) * CELL,
        )
    }

    /// The cells (first, past-the-last) whose centres may lie within `lo`–`hi` metres of the
    /// grid's edge, clipped to `n`.
    fn span(&self, lo: f32, hi: f32, n: usize) -> (usize, usize) {
        let lo = (lo / CELL).floor().max(0.0) as usize;
        let hi = ((hi / CELL).ceil().max(0.0) as usize).min(n);
        (lo.min(hi), hi)
    }

    /// Flood fill (4-connected) from `start` through unblocked cells; true when a cell of the
    /// last column, at the goal line, is reached. Marks visited cells as blocked.
    fn reaches_goal(&self, blocked: &mut [bool], start: usize) -> bool {
        if blocked[start] {
            return false;
        }
        blocked[start] = true;
        let mut todo = vec![start];
        while let Some(cell) = todo.pop() {
            let (i, j) = (cell / self.nz, cell % self.nz);
            if i + 1 == self.nx {
                return true;
            }
            let next = [
                (i > 0).then(|| cell - self.nz),
                Some(cell + self.nz),
                (j > 0).then(|| cell - 1),
                (j + 1 < self.nz).then(|| cell + 1),
            ];
            for n in next.into_iter().flatten() {
                if !blocked[n] {
                    blocked[n] = true;
                    todo.push(n);
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::scene::default_obstacle_height;

    fn corridor() -> Scene {
        Scene::parse(
            r#"(name: "c", length: 12.0, width: 6.0)"#,
            Path::new("mem.ron"),
        )
        .expect("a plain corridor is a valid scene")
    }

    fn slab(x: f32, z: f32, size_z: f32) -> Obstacle {
        Obstacle::Box {
            x,
            z,
            size_x: 0.3,
            size_z,
            yaw_deg: 0.0,
            height: default_obstacle_height(),
            shade: 0.3,
        }
    }

    #[test]
    fn an_empty_corridor_and_one_with_a_pole_are_passable() {
        let mut scene = corridor();
        assert!(passable(&scene, 0.15));
        scene.layout.push(Obstacle::Cylinder {
            x: 5.0,
            z: 0.0,
            radius: 0.5,
            height: 3.0,
            shade: 0.3,
        });
        assert!(passable(&scene, 0.15), "the pole leaves 2.5 m on each side");
    }

    #[test]
    fn a_wall_across_the_corridor_is_not_passable() {
        let mut scene = corridor();
        scene.layout.push(slab(5.0, 0.0, 6.0));
        assert!(!passable(&scene, 0.15));
    }

    #[test]
    fn a_gap_is_open_when_it_fits_the_drone_and_the_clearance_and_closed_otherwise() {
        // Walls from both sides leave a gap around z = 1: 0.8 m fits 2 × (0.2 + 0.15) m.
        let with_gap = |gap: f32| {
            let mut scene = corridor();
            let (left, right) = (1.0 - 0.5 * gap + 3.0, 3.0 - 1.0 - 0.5 * gap);
            scene.layout.push(slab(5.0, -3.0 + 0.5 * left, left));
            scene.layout.push(slab(5.0, 3.0 - 0.5 * right, right));
            scene
        };
        assert!(passable(&with_gap(0.8), 0.15));
        assert!(!passable(&with_gap(0.6), 0.15));
        assert!(
            passable(&with_gap(0.6), 0.05),
            "less clearance, the gap opens"
        );
    }

    #[test]
    fn a_turned_box_is_measured_by_its_faces() {
        // A 6 m box turned 30° spans z −2.59 to 0.59, leaving 2.4 m beside it; its bounding
        // circle (radius 3 m) would leave only 0.65 m.
        let mut scene = corridor();
        scene.layout.push(Obstacle::Box {
            x: 6.0,
            z: -1.0,
            size_x: 6.0,
            size_z: 0.2,
            yaw_deg: 30.0,
            height: 3.0,
            shade: 0.3,
        });
        assert!(passable(&scene, 0.15));
        let mut closed = scene.clone();
        closed.layout.push(slab(3.4, 1.75, 2.5));
        assert!(
            !passable(&closed, 0.15),
            "a slab from its end to the wall closes it"
        );
    }
}
