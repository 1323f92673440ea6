//! The policy × map tables of a run: success counts with Wilson intervals and farthest
//! points, as the thesis's Tables 7 and 8.

use std::fmt::Write as _;

use super::TrialResult;
use crate::vocab::Outcome;

/// Success counts and farthest points of one policy on one map.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Trials that reached the goal.
    pub successes: usize,
    /// Trials that ended in a collision.
    pub collisions: usize,
    /// Trials that timed out.
    pub timeouts: usize,
    /// Trials that left the corridor.
    pub out_of_bounds: usize,
    /// Mean farthest point, metres.
    pub mean_farthest_x: f32,
}

impl Cell {
    /// Trials in the cell.
    pub fn trials(&self) -> usize {
        self.successes + self.collisions + self.timeouts + self.out_of_bounds
    }

    /// Successes over trials, 0–1.
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.trials().max(1) as f64
    }

    /// 95% Wilson score interval of the success rate, 0–1: honest at 10 trials, where the
    /// normal approximation gives intervals outside 0–1. On a map it is an interval over
    /// starts of that one layout; on a suite, over layouts (one trial each).
    pub fn success_interval(&self) -> (f64, f64) {
        wilson_interval(self.successes, self.trials())
    }
}

/// 95% Wilson score interval for `successes` out of `n`, 0–1; (0, 1) when `n` is 0.
pub fn wilson_interval(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.959_964f64, n as f64, successes as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Policy × map table of a run, in first-seen order of policies and maps (a suite is one
/// column, like a map).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Row labels.
    pub policies: Vec<String>,
    /// Column labels: map and suite names.
    pub maps: Vec<String>,
    /// Per column: whether it is a suite of generated layouts (its trials carry a layout
    /// seed) rather than one map.
    pub suites: Vec<bool>,
    /// `cells[policy][map]`; `None` where no trial of that pair finished.
    pub cells: Vec<Vec<Option<Cell>>>,
}

impl Summary {
    /// Tallies finished trials.
    pub fn new(results: &[TrialResult]) -> Self {
        let mut policies: Vec<String> = Vec::new();
        let mut maps: Vec<String> = Vec::new();
        for r in results {
            if !policies.contains(&r.policy) {
                policies.push(r.policy.clone());
            }
            if !maps.contains(&r.map) {
                maps.push(r.map.clone());
            }
        }
        let suites = maps
            .iter()
            .map(|m| {
                results
                    .iter()
                    .any(|r| &r.map == m && r.layout_seed.is_some())
            })
            .collect();
        let cells = policies
            .iter()
            .map(|p| {
                maps.iter()
                    .map(|m| {
                        let rs: Vec<_> = results
                            .iter()
                            .filter(|r| &r.policy == p && &r.map == m)
                            .collect();
                        let count = |o| rs.iter().filter(|r| r.outcome == o).count();
                        (!rs.is_empty()).then(|| Cell {
                            successes: count(Outcome::Success),
                            collisions: count(Outcome::Collision),
                            timeouts: count(Outcome::Timeout),
                            out_of_bounds: count(Outcome::OutOfBounds),
                            mean_farthest_x: rs.iter().map(|r| r.farthest_x).sum::<f32>()
                                / rs.len() as f32,
                        })
                    })
                    .collect()
            })
            .collect();
        Self {
            policies,
            maps,
            suites,
            cells,
        }
    }

    /// The cell of `policy` on `map`, if any of its trials finished.
    pub fn cell(&self, policy: &str, map: &str) -> Option<&Cell> {
        let p = self.policies.iter().position(|x| x == policy)?;
        let m = self.maps.iter().position(|x| x == map)?;
        self.cells[p][m].as_ref()
    }

    /// The tables as Markdown. Maps: success rate (the thesis's Table 7) with intervals over
    /// starts of one layout, and mean farthest point (Table 8). Suites: success over
    /// layouts, and mean farthest point.
    pub fn to_markdown(&self) -> String {
        let maps: Vec<usize> = (0..self.maps.len()).filter(|&m| !self.suites[m]).collect();
        let suites: Vec<usize> = (0..self.maps.len()).filter(|&m| self.suites[m]).collect();
        let success = |c: &Cell| {
            let (lo, hi) = c.success_interval();
            format!(
                "{:.0}% ({}/{}) [{:.0}–{:.0}]",
                100.0 * c.success_rate(),
                c.successes,
                c.trials(),
                100.0 * lo,
                100.0 * hi
            )
        };
        let farthest = |c: &Cell| format!("{:.2}", c.mean_farthest_x);
        let mut out = String::new();
        if !maps.is_empty() {
            self.table(
                &mut out,
                "Success rate (thesis Table 7): successes / trials [95% Wilson interval over \
                 starts of one layout]",
                &maps,
                &success,
            );
            self.table(
                &mut out,
                "Mean farthest point along x, m (thesis Table 8)",
                &maps,
                &farthest,
            );
        }
        if !suites.is_empty() {
            self.table(
                &mut out,
                "Success on suites of generated layouts, one trial each: successes / layouts \
                 [95% Wilson interval over layouts]",
                &suites,
                &success,
            );
            self.table(
                &mut out,
                "Mean farthest point along x on the suites, m",
                &suites,
                &farthest,
            );
        }
        out
    }

    /// One Markdown table of `columns`, a row per policy, each cell written by `cell`.
    fn table(
        &self,
        out: &mut String,
        title: &str,
        columns: &[usize],
        cell: &dyn Fn(&Cell) -> String,
    ) {
        writeln!(out, "{title}\n").ok();
        write!(out, "| policy |").ok();
        for &m in columns {
            write!(out, " {} |", self.maps[m]).ok();
        }
        write!(out, "\n|---|").ok();
        for _ in columns {
            write!(out, "---:|").ok();
        }
        writeln!(out).ok();
        for (p, row) in self.policies.iter().zip(&self.cells) {
            write!(out, "| {p} |").ok();
            for &m in columns {
                let text = row[m].as_ref().map_or_else(|| "–".to_owned(), cell);
                write!(out, " {text} |").ok();
            }
            writeln!(out).ok();
        }
        writeln!(out).ok();
    }
}
