//! The cost-to-go field both scripted pilots plan with: Dijkstra from the goal line over a
//! grid of the floor plane, paths kept away from obstacles. The expert fills the grid's
//! clearances from the true geometry, the teacher from what its camera has seen.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::Observation;

/// A grid over the floor plane: cell (ix, iz) has its centre at (x0 + ix·cell, z0 + iz·cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Grid {
    /// Position of cell (0, 0) along the map, metres.
    pub x0: f32,
    /// Position of cell (0, 0) across the map, metres.
    pub z0: f32,
    /// Side of a cell, metres.
    pub cell: f32,
    /// Cells along x.
    pub nx: usize,
    /// Cells along z.
    pub nz: usize,
}

impl Grid {
    /// The episode's grid of `cell`-metre cells, laid out at its first decision: from a metre
    /// behind the start (or behind the drone, if it starts behind x = 0) to the goal line, and
    /// between the side walls.
    pub fn corridor(obs: &Observation, cell: f32) -> Self {
        let x0 = obs.pose.x.min(0.0) - 1.0;
        Self {
            x0,
            z0: -obs.half_width,
            cell,
            nx: ((obs.goal_x - x0) / cell).ceil() as usize + 1,
            nz: (2.0 * obs.half_width / cell).ceil() as usize + 1,
        }
    }

    /// The centre of cell `i` (row-major, x fastest), metres.
    pub fn centre(&self, i: usize) -> [f32; 2] {
        let (ix, iz) = (i % self.nx, i / self.nx);
        [
            self.x0 + ix as f32 * self.cell,
            self.z0 + iz as f32 * self.cell,
        ]
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.nx * self.nz
    }
}

/// How the plan trades path length against clearance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PlanCosts {
    /// Cells whose body clearance is below this are impassable, metres.
    pub plan_clearance: f32,
    /// A step costs its length times `1 + clearance_cost / body clearance` (metres).
    pub clearance_cost: f32,
}

/// Cost to reach the goal line from each cell of a [`Grid`], metres-equivalent.
#[derive(Debug, Clone)]
pub(crate) struct CostToGo {
    grid: Grid,
    cost: Vec<f32>,
}

impl CostToGo {
    /// Dijkstra from the grid's last column (the goal line) over the 8-connected cells whose
    /// body clearance (one per cell, metres) is at least `costs.plan_clearance`.
    pub fn search(grid: Grid, body_clearance: &[f32], costs: PlanCosts) -> Self {
        debug_assert_eq!(body_clearance.len(), grid.len());
        let Grid { nx, nz, cell, .. } = grid;
        let mut cost = vec![f32::INFINITY; nx * nz];
        let mut heap = BinaryHeap::new();
        for iz in 0..nz {
            let i = iz * nx + nx - 1;
            if body_clearance[i] >= costs.plan_clearance {
                cost[i] = 0.0;
                heap.push(Reverse((0u32, i)));
            }
        }
        while let Some(Reverse((bits, i))) = heap.pop() {
            let here = f32::from_bits(bits);
            if here > cost[i] {
                continue;
            }
            let (ix, iz) = ((i % nx) as isize, (i / nx) as isize);
            for (dx, dz) in [
                (-1, 0),
                (1, 0),
                (0, -1),
                (0, 1),
                (-1, -1),
                (-1, 1),
                (1, -1),
                (1, 1),
            ] {
                let (jx, jz) = (ix + dx, iz + dz);
                if jx < 0 || jz < 0 || jx >= nx as isize || jz >= nz as isize {
                    continue;
                }
                let j = jz as usize * nx + jx as usize;
                let clear = body_clearance[j];
                if clear < costs.plan_clearance {
                    continue;
                }
                let step = cell * ((dx * dx + dz * dz) as f32).sqrt();
                let next = here + step * (1.0 + costs.clearance_cost / clear);
                if next < cost[j] {
                    cost[j] = next;
                    // Non-negative floats order like their bit patterns.
                    heap.push(Reverse((next.to_bits(), j)));
                }
            }
        }
        Self { grid, cost }
    }

    /// Cost-to-go at a point, bilinear between finite neighbours; infinite off the grid or
    /// where every neighbour is impassable.
    pub fn at(&self, x: f32, z: f32) -> f32 {
        let g = &self.grid;
        let fx = (x - g.x0) / g.cell;
        let fz = (z - g.z0) / g.cell;
        if fx < 0.0 || fz < 0.0 {
            return f32::INFINITY;
        }
        let (ix, iz) = (fx.floor() as usize, fz.floor() as usize);
        let (tx, tz) = (fx - ix as f32, fz - iz as f32);
        let (mut sum, mut weight) = (0.0, 0.0);
        for (cx, cz, w) in [
            (ix, iz, (1.0 - tx) * (1.0 - tz)),
            (ix + 1, iz, tx * (1.0 - tz)),
            (ix, iz + 1, (1.0 - tx) * tz),
            (ix + 1, iz + 1, tx * tz),
        ] {
            if cx < g.nx && cz < g.nz {
                let c = self.cost[cz * g.nx + cx];
                if c.is_finite() {
                    sum += w * c;
                    weight += w;
                }
            }
        }
        if weight > 1e-6 {
            sum / weight
        } else {
            f32::INFINITY
        }
    }
}
