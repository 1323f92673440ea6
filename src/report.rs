//! The trials report folder: the thesis's Tables 7–8 with confidence intervals, box plots of
//! farthest points (Figures 24–25), trajectory plots (Figures 20–23), trajectory-point density
//! on a 0.8 m grid (Figures 27–31), and one `index.html` that shows all of it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::plot::{self, Density, FloorPlan, Outline};
use crate::replay::escape;
use crate::scene::Scene;
use crate::scene::view::{Footprint, RenderWorld};
use crate::trials::{Summary, TrialResult, file_stem};
use crate::vocab::Outcome;

/// Edge of a density cell, metres (the thesis's grid).
pub const DENSITY_CELL_M: f32 = 0.8;

/// A trial that produced no result, and why.
#[derive(Debug, Clone)]
pub struct Failure {
    /// `<policy>__<map>__<trial>`.
    pub trial: String,
    /// The error.
    pub message: String,
}

/// Short labels for policy specs: the name before `:` where that is unique, else the spec.
pub fn policy_labels(specs: &[String]) -> Vec<String> {
    let name = |s: &str| s.split(':').next().unwrap_or(s).to_owned();
    specs
        .iter()
        .map(|s| {
            let n = name(s);
            if specs.iter().filter(|o| name(o) == n).count() == 1 {
                n
            } else {
                s.clone()
            }
        })
        .collect()
}

/// The floor plan of a scene as the plots draw it: x along the map, lateral = −z so that
/// left of the flight direction is up.
pub fn floor_plan(scene: &Scene) -> FloorPlan {
    let world = RenderWorld::new(scene, 0);
    let obstacles = world
        .prisms
        .iter()
        .filter(|p| p.obstacle)
        .map(|p| match p.footprint {
            Footprint::Circle { centre, radius } => Outline::Circle(centre.x, -centre.y, radius),
            Footprint::Rect { centre, half, axis } => {
                let perp = bevy::math::Vec2::new(-axis.y, axis.x);
                let corner = |a: f32, b: f32| {
                    let c = centre + axis * (a * half.x) + perp * (b * half.y);
                    (c.x, -c.y)
                };
                Outline::Polygon(vec![
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ])
            }
        })
        .collect();
    FloorPlan {
        title: scene.name.clone(),
        x: (scene.start.x.min(0.0) - 0.5, scene.length + 0.5),
        half_width: 0.5 * scene.width,
        obstacles,
    }
}

/// Writes `summary.md`, `figures/*.png` and `index.html` into `dir`; returns the Markdown
/// summary. `scenes` are the maps and `suites` the generator scenes of the suites of
/// generated layouts, in column order; `specs` are the policy specs in row order. A suite's trials each fly
/// another layout, so it has farthest-point box plots but no trajectory or density plots.
pub fn write_report(
    dir: &Path,
    scenes: &[Arc<Scene>],
    suites: &[Arc<Scene>],
    specs: &[String],
    results: &[TrialResult],
    failures: &[Failure],
) -> Result<String, Box<dyn std::error::Error>> {
    let labels = policy_labels(specs);
    let label_of = |spec: &str| {
        specs
            .iter()
            .position(|s| s == spec)
            .map_or_else(|| spec.to_owned(), |i| labels[i].clone())
    };
    let relabelled: Vec<TrialResult> = results
        .iter()
        .map(|r| TrialResult {
            policy: label_of(&r.policy),
            ..r.clone()
        })
        .collect();
    let markdown = summary_markdown(&relabelled, &labels, specs, failures)?;
    std::fs::write(dir.join("summary.md"), &markdown)?;

    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures)?;
    let columns: Vec<&Arc<Scene>> = scenes.iter().chain(suites).collect();
    let maps: Vec<String> = columns.iter().map(|s| s.name.clone()).collect();
    let goal = columns.iter().map(|s| s.length).fold(0.0, f32::max);
    let of = |p: usize, m: usize| -> Vec<&TrialResult> {
        results
            .iter()
            .filter(|r| r.policy == specs[p] && r.map == maps[m])
            .collect()
    };
    plot::farthest_boxplots(
        &figures.join("farthest.png"),
        &maps,
        &labels,
        &|p, m| of(p, m).iter().map(|r| r.farthest_x).collect(),
        goal,
    )?;
    let mut html_maps = String::new();
    for (m, scene) in scenes.iter().enumerate() {
        let plan = floor_plan(scene);
        writeln!(html_maps, "<h3>{}</h3>", maps[m])?;
        for (p, label) in labels.iter().enumerate() {
            let rs = of(p, m);
            if !rs.is_empty() {
                html_maps += &map_figures(dir, &figures, &plan, &scene.name, label, &rs)?;
            }
        }
    }
    let replays = crate::replay::write_replays(dir, results)?;
    std::fs::write(
        dir.join("index.html"),
        index_html(&markdown, &html_maps, &replays),
    )?;
    Ok(markdown)
}

/// `summary.md`: the tables, which policy each label is, and the trials without a result.
fn summary_markdown(
    results: &[TrialResult],
    labels: &[String],
    specs: &[String],
    failures: &[Failure],
) -> Result<String, std::fmt::Error> {
    let mut markdown = Summary::new(results).to_markdown();
    writeln!(markdown, "Policies:\n")?;
    for (label, spec) in labels.iter().zip(specs) {
        writeln!(markdown, "- `{label}`: `{spec}`")?;
    }
    if !failures.is_empty() {
        writeln!(
            markdown,
            "\n{} trial(s) produced no result:\n",
            failures.len()
        )?;
        for f in failures {
            writeln!(markdown, "- {}: {}", f.trial, f.message)?;
        }
    }
    Ok(markdown)
}

/// The trajectory plot and the density heat map of the trials `results` of the policy
/// `label` on the map `map` (drawn as `plan`), written into `figures`; returns their `<img>`
/// lines for the page in `dir`.
fn map_figures(
    dir: &Path,
    figures: &Path,
    plan: &FloorPlan,
    map: &str,
    label: &str,
    results: &[&TrialResult],
) -> Result<String, Box<dyn std::error::Error>> {
    let stem = format!("{}__{}", file_stem(label), file_stem(map));
    let plan = FloorPlan {
        title: format!("{label} on {map}"),
        ..plan.clone()
    };
    let paths: Vec<(Vec<(f32, f32)>, bool)> = results
        .iter()
        .map(|r| {
            let points = r.trajectory.iter().map(|t| (t.x, -t.z)).collect();
            (points, r.outcome == Outcome::Success)
        })
        .collect();
    let trajectories = figures.join(format!("trajectories__{stem}.png"));
    plot::trajectories(&trajectories, &plan, &paths)?;
    let density = Density::new(
        &plan,
        DENSITY_CELL_M,
        paths.iter().flat_map(|(points, _)| points.iter().copied()),
    );
    let heatmap = figures.join(format!("density__{stem}.png"));
    plot::density(&heatmap, &plan, &density)?;
    let mut html = String::new();
    for path in [trajectories, heatmap] {
        writeln!(
            html,
            "<img src=\"{}\" alt=\"{}\">",
            relative(dir, &path),
            label
        )?;
    }
    Ok(html)
}

fn relative(dir: &Path, path: &Path) -> String {
    path.strip_prefix(dir)
        .map(PathBuf::from)
        .unwrap_or_else(|_| path.to_owned())
        .display()
        .to_string()
}

/// A self-contained page: the Markdown tables turned into HTML tables, then the figures,
/// then what the report shows of explained trials (`replays`, HTML from
/// [`crate::replay::write_replays`]; may be empty).
fn index_html(markdown: &str, maps: &str, replays: &str) -> String {
    let mut body = String::new();
    let mut in_table = false;
    for line in markdown.lines() {
        if line.starts_with('|') {
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            if cells
                .iter()
                .all(|c| c.chars().all(|ch| ch == '-' || ch == ':'))
            {
                continue;
            }
            let tag = if in_table { "td" } else { "th" };
            if !in_table {
                body.push_str("<table>\n");
                in_table = true;
            }
            body.push_str("<tr>");
            for c in cells {
                let _ = write!(body, "<{tag}>{}</{tag}>", escape(c).replace('`', ""));
            }
            body.push_str("</tr>\n");
            continue;
        }
        if in_table {
            body.push_str("</table>\n");
            in_table = false;
        }
        if let Some(item) = line.strip_prefix("- ") {
            let _ = writeln!(body, "<p>• {}</p>", escape(item).replace('`', ""));
        } else if !line.is_empty() {
            let _ = writeln!(body, "<h3>{}</h3>", escape(line));
        }
    }
    if in_table {
        body.push_str("</table>\n");
    }
    format!(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>kestrel trials</title>\n\
         <style>body{{font-family:sans-serif;max-width:1250px;margin:auto}}\
         table{{border-collapse:collapse;margin:8px 0}}td,th{{border:1px solid #999;padding:4px 8px;text-align:right}}\
         img{{max-width:100%;display:block;margin:8px 0}}\
         img.layers{{width:100%;height:480px;image-rendering:pixelated}}</style></head><body>\n\
         <h1>kestrel trials</h1>\n{body}\n<h2>Farthest point reached</h2>\n\
         <img src=\"figures/farthest.png\" alt=\"farthest points\">\n\
         <h2>Trajectories and trajectory-point density ({DENSITY_CELL_M} m grid)</h2>\n{maps}\
         {replays}<p>Per-trial data: trials.csv and trials/*.json.</p>\n</body></html>\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_short_unless_names_repeat() {
        let specs = ["3dcnn:runs/a", "cnn:runs/b", "expert"].map(String::from);
        assert_eq!(policy_labels(&specs), ["3dcnn", "cnn", "expert"]);
        let specs = ["cnn:runs/a", "cnn:runs/b"].map(String::from);
        assert_eq!(policy_labels(&specs), specs.to_vec());
    }

    #[test]
    fn html_turns_markdown_tables_into_tables() {
        let html = index_html("Title\n\n| a | b |\n|---|---:|\n| 1 | <2> |\n", "", "");
        assert!(html.contains("<tr><th>a</th><th>b</th></tr>"), "{html}");
        assert!(
            html.contains("<tr><td>1</td><td>&lt;2&gt;</td></tr>"),
            "{html}"
        );
    }
}
