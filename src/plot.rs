//! PNG figures with plotters: loss curves, confusion heatmaps, farthest-point box plots,
//! trajectories over a map and trajectory-point density.
//!
//! Text uses the bundled DejaVu Sans Mono (assets/fonts), so figures look the same on every
//! machine. Images are drawn into a buffer and written with `image`.

use std::error::Error;
use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf32;
use plotters::prelude::*;

use crate::vocab::{CLASSES, Confusion};

/// What drawing a figure returns.
pub type PlotResult = Result<(), Box<dyn Error>>;

const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/fonts/DejaVuSansMono.ttf");
        plotters::style::register_font(FONT, FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the bundled font is a valid TrueType file"));
    });
}

/// Draws into a white `width × height` canvas and writes it to `path` as PNG.
fn png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> PlotResult,
) -> PlotResult {
    register_font();
    let mut buffer = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    image::RgbImage::from_raw(width, height, buffer)
        .expect("the buffer holds width × height RGB pixels")
        .save(path)?;
    Ok(())
}

/// An image with two lines of text under it, for [`contact_sheet`].
#[derive(Debug, Clone)]
pub struct Tile {
    /// `width × height` RGB pixels, row-major.
    pub rgb: Vec<u8>,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The first line under the image.
    pub caption: String,
    /// The second line.
    pub detail: String,
}

/// Writes `tiles` (of one size) to `path` as a contact sheet, `columns` to a row, each with
/// its caption and detail under it.
pub fn contact_sheet(path: &Path, tiles: &[Tile], columns: usize) -> PlotResult {
    let Some(first) = tiles.first() else {
        return Err("a contact sheet of no tiles".into());
    };
    let (w, h) = (first.width, first.height);
    let (cell_w, cell_h) = (w + 8, h + 40);
    let rows = tiles.len().div_ceil(columns) as u32;
    let columns = columns.min(tiles.len()) as u32;
    png(path, (cell_w * columns, cell_h * rows), |root| {
        for (k, tile) in tiles.iter().enumerate() {
            let (x0, y0) = (
                (k as u32 % columns * cell_w + 4) as i32,
                (k as u32 / columns * cell_h + 4) as i32,
            );
            for (i, px) in tile.rgb.chunks(3).enumerate() {
                let (x, y) = ((i as u32 % w) as i32, (i as u32 / w) as i32);
                root.draw_pixel((x0 + x, y0 + y), &RGBColor(px[0], px[1], px[2]))?;
            }
            let style = (FONT, 13).into_text_style(root);
            root.draw_text(&tile.caption, &style, (x0, y0 + h as i32 + 3))?;
            root.draw_text(&tile.detail, &style, (x0, y0 + h as i32 + 18))?;
        }
        Ok(())
    })
}

/// Loss and batch accuracy against iteration, with a moving average over 50 iterations.
/// `rows` are (1-based iteration, mean cross-entropy, batch accuracy 0–1); `validation` are
/// (iteration, balanced accuracy 0–1).
// Long by design: one chart drawn in the order plotters layers it (area, axes, series,
// legend); the steps share the chart's coordinate types, which helpers would have to spell out.
pub fn loss_curve(
    path: &Path,
    title: &str,
    rows: &[(usize, f32, f32)],
    validation: &[(usize, f32)],
) -> PlotResult {
    png(path, (900, 500), |root| {
        let last = rows.last().map_or(1, |r| r.0).max(1) as f32;
        let top = rows.iter().map(|r| r.1).fold(1.0f32, f32::max).min(10.0) * 1.05;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 22))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .right_y_label_area_size(50)
            .build_cartesian_2d(0f32..last, 0f32..top)?
            .set_secondary_coord(0f32..last, 0f32..1f32);
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("cross-entropy")
            .label_style((FONT, 14))
            .draw()?;
        chart
            .configure_secondary_axes()
            .y_desc("batch accuracy")
            .label_style((FONT, 14))
            .draw()?;
        let smooth = |f: fn(&(usize, f32, f32)) -> f32| -> Vec<(f32, f32)> {
            rows.iter()
                .enumerate()
                .map(|(i, r)| {
                    let window = &rows[i.saturating_sub(49)..=i];
                    let mean = window.iter().map(f).sum::<f32>() / window.len() as f32;
                    (r.0 as f32, mean)
                })
                .collect()
        };
        chart.draw_series(LineSeries::new(
            rows.iter().map(|r| (r.0 as f32, r.1.min(top))),
            RGBColor(200, 200, 230),
        ))?;
        chart
            .draw_series(LineSeries::new(
                smooth(|r| r.1.min(10.0)),
                BLUE.stroke_width(2),
            ))?
            .label("loss (mean of 50)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_secondary_series(LineSeries::new(smooth(|r| r.2), RED.stroke_width(2)))?
            .label("accuracy (mean of 50)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        if !validation.is_empty() {
            let green = RGBColor(0, 140, 60);
            chart
                .draw_secondary_series(LineSeries::new(
                    validation.iter().map(|&(i, v)| (i as f32, v)),
                    green.stroke_width(2),
                ))?
                .label("validation balanced accuracy")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green));
            chart.draw_secondary_series(
                validation
                    .iter()
                    .map(|&(i, v)| Circle::new((i as f32, v), 3, green.filled())),
            )?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()?;
        Ok(())
    })
}

fn heat(share: f64) -> RGBColor {
    let s = share.clamp(0.0, 1.0);
    let mix = |a: f64, b: f64| (a + (b - a) * s) as u8;
    RGBColor(mix(255.0, 8.0), mix(255.0, 48.0), mix(255.0, 107.0))
}

/// One row-normalised 3 × 3 heatmap per labelled matrix, side by side, with counts and shares.
// Long by design: one chart drawn in the order plotters layers it (area, axes, series,
// legend); the steps share the chart's coordinate types, which helpers would have to spell out.
pub fn confusion_heatmaps(path: &Path, model: &str, matrices: &[(&str, &Confusion)]) -> PlotResult {
    let cell = 110i32;
    let panel = (cell * 3 + 140) as u32;
    png(
        path,
        (panel * matrices.len() as u32, (cell * 3 + 125) as u32),
        |root| {
            let panels = root.split_evenly((1, matrices.len()));
            for ((name, confusion), area) in matrices.iter().zip(panels) {
                let title = format!(
                    "{model} {name}: accuracy {:.1}%",
                    100.0 * confusion.accuracy()
                );
                area.draw_text(&title, &(FONT, 18).into_text_style(&area), (10, 8))?;
                let balance = format!(
                    "balanced {:.1}% (always-straight {:.1}% / 33.3%)",
                    100.0 * confusion.balanced_accuracy(),
                    100.0 * confusion.straight_baseline()
                );
                area.draw_text(&balance, &(FONT, 14).into_text_style(&area), (10, 30))?;
                let (x0, y0) = (110, 75);
                for (t, class) in CLASSES.iter().enumerate() {
                    let shares = confusion.row_shares(t);
                    let label = format!("{class:>8}");
                    area.draw_text(
                        &label,
                        &(FONT, 15).into_text_style(&area),
                        (10, y0 + t as i32 * cell + cell / 2 - 8),
                    )?;
                    for (p, (count, share)) in confusion.counts[t].iter().zip(shares).enumerate() {
                        let (x, y) = (x0 + p as i32 * cell, y0 + t as i32 * cell);
                        area.draw(&Rectangle::new(
                            [(x, y), (x + cell, y + cell)],
                            heat(share).filled(),
                        ))?;
                        area.draw(&Rectangle::new([(x, y), (x + cell, y + cell)], BLACK))?;
                        let ink = if share > 0.5 { WHITE } else { BLACK };
                        let style = (FONT, 15).into_text_style(&area).color(&ink);
                        area.draw_text(&count.to_string(), &style, (x + 12, y + cell / 2 - 18))?;
                        area.draw_text(
                            &format!("{:.1}%", 100.0 * share),
                            &style,
                            (x + 12, y + cell / 2 + 2),
                        )?;
                    }
                }
                for (p, class) in CLASSES.iter().enumerate() {
                    area.draw_text(
                        class,
                        &(FONT, 15).into_text_style(&area),
                        (x0 + p as i32 * cell + 12, y0 - 20),
                    )?;
                }
                area.draw_text(
                    "rows: true, columns: predicted",
                    &(FONT, 13).into_text_style(&area),
                    (x0, y0 + 3 * cell + 10),
                )?;
            }
            Ok(())
        },
    )
}

/// Series colours, one per policy.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Box-whisker plots of farthest points: one group per map, one box per policy (whiskers at
/// min and max, box at the quartiles, line at the median).
// Long by design: one chart drawn in the order plotters layers it (area, axes, series,
// legend); the steps share the chart's coordinate types, which helpers would have to spell out.
pub fn farthest_boxplots(
    path: &Path,
    maps: &[String],
    policies: &[String],
    values: &dyn Fn(usize, usize) -> Vec<f32>,
    goal_x: f32,
) -> PlotResult {
    png(path, (260 + 170 * maps.len() as u32, 520), |root| {
        let groups = maps.len() as f32;
        let mut chart = ChartBuilder::on(root)
            .caption("farthest point reached", (FONT, 22))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0f32..groups, 0f32..goal_x * 1.3)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("x, m")
            .label_style((FONT, 14))
            .draw()?;
        let width = 0.8 / policies.len().max(1) as f32;
        for (m, map) in maps.iter().enumerate() {
            chart.draw_series(std::iter::once(Text::new(
                map.clone(),
                (m as f32 + 0.3, -goal_x * 0.02),
                (FONT, 14),
            )))?;
            for (p, _) in policies.iter().enumerate() {
                let mut v = values(p, m);
                if v.is_empty() {
                    continue;
                }
                v.sort_by(f32::total_cmp);
                let q = |f: f32| v[((v.len() - 1) as f32 * f).round() as usize];
                let colour = PALETTE[p % PALETTE.len()];
                let (x0, x1) = (
                    m as f32 + 0.1 + p as f32 * width,
                    m as f32 + 0.1 + (p as f32 + 0.85) * width,
                );
                let xc = 0.5 * (x0 + x1);
                chart.draw_series([
                    PathElement::new(vec![(xc, q(0.0)), (xc, q(0.25))], colour),
                    PathElement::new(vec![(xc, q(0.75)), (xc, q(1.0))], colour),
                    PathElement::new(vec![(x0, q(0.0)), (x1, q(0.0))], colour),
                    PathElement::new(vec![(x0, q(1.0)), (x1, q(1.0))], colour),
                ])?;
                chart.draw_series([Rectangle::new(
                    [(x0, q(0.25)), (x1, q(0.75))],
                    colour.mix(0.35).filled(),
                )])?;
                chart.draw_series([Rectangle::new(
                    [(x0, q(0.25)), (x1, q(0.75))],
                    colour.stroke_width(2),
                )])?;
                // A box squeezed to a line (all trials alike) keeps its policy's colour.
                let median = if q(0.75) > q(0.25) {
                    BLACK.stroke_width(2)
                } else {
                    colour.stroke_width(4)
                };
                chart.draw_series([PathElement::new(vec![(x0, q(0.5)), (x1, q(0.5))], median)])?;
            }
        }
        for (p, policy) in policies.iter().enumerate() {
            let colour = PALETTE[p % PALETTE.len()];
            chart
                .draw_series(std::iter::empty::<Circle<(f32, f32), u32>>())?
                .label(policy.as_str())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 15, y + 5)], colour.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()?;
        Ok(())
    })
}

/// An obstacle's outline in the floor plane, metres (x along the map, z across).
#[derive(Debug, Clone, PartialEq)]
pub enum Outline {
    /// A circle at (x, z) with a radius.
    Circle(f32, f32, f32),
    /// A closed polygon.
    Polygon(Vec<(f32, f32)>),
}

/// The floor plan of a map: length along x, width across z, and its obstacles.
#[derive(Debug, Clone)]
pub struct FloorPlan {
    /// Title of the figure.
    pub title: String,
    /// x range drawn, metres.
    pub x: (f32, f32),
    /// Half the corridor width, metres.
    pub half_width: f32,
    /// Obstacles.
    pub obstacles: Vec<Outline>,
}

fn plan_size(plan: &FloorPlan) -> (u32, u32) {
    let scale = 1100.0 / (plan.x.1 - plan.x.0);
    (1200, (2.0 * plan.half_width * scale) as u32 + 110)
}

/// A chart in floor-plan metres.
type Plane<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf32, RangedCoordf32>>;

fn plan_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    plan: &FloorPlan,
    caption: &str,
) -> Result<Plane<'a, 'b>, Box<dyn Error>> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, (FONT, 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(plan.x.0..plan.x.1, -plan.half_width..plan.half_width)?;
    chart
        .configure_mesh()
        .x_desc("x, m")
        .y_desc("lateral, m (left +)")
        .label_style((FONT, 13))
        .draw()?;
    Ok(chart)
}

fn draw_obstacles(chart: &mut Plane, plan: &FloorPlan) -> PlotResult {
    let gray = RGBColor(90, 90, 90);
    for o in &plan.obstacles {
        let points: Vec<(f32, f32)> = match o {
            Outline::Circle(x, z, r) => (0..=24)
                .map(|i| {
                    let a = i as f32 / 24.0 * std::f32::consts::TAU;
                    (x + r * a.cos(), z + r * a.sin())
                })
                .collect(),
            Outline::Polygon(p) => p.clone(),
        };
        chart.draw_series([Polygon::new(points, gray.filled())])?;
    }
    Ok(())
}

/// Trajectories over the floor plan: successes blue, failures red, with the failure point
/// marked.
pub fn trajectories(
    path: &Path,
    plan: &FloorPlan,
    paths: &[(Vec<(f32, f32)>, bool)],
) -> PlotResult {
    png(path, plan_size(plan), |root| {
        let ok = paths.iter().filter(|(_, s)| *s).count();
        let caption = format!(
            "{}: {ok}/{} reached the goal (blue), failures red",
            plan.title,
            paths.len()
        );
        let mut chart = plan_chart(root, plan, &caption)?;
        draw_obstacles(&mut chart, plan)?;
        for (points, success) in paths {
            let colour = if *success {
                BLUE.mix(0.7)
            } else {
                RED.mix(0.8)
            };
            chart.draw_series(LineSeries::new(
                points.iter().copied(),
                colour.stroke_width(2),
            ))?;
            if let (false, Some(&end)) = (*success, points.last()) {
                chart.draw_series([Cross::new(end, 5, RED.stroke_width(2))])?;
            }
        }
        Ok(())
    })
}

/// Cell counts on a regular grid over the floor plan, normalised to their maximum.
#[derive(Debug, Clone, PartialEq)]
pub struct Density {
    /// Cell edge, metres.
    pub cell: f32,
    /// Counts, `[row (z)][column (x)]`, rows from −half_width.
    pub counts: Vec<Vec<u32>>,
}

impl Density {
    /// Counts `points` (x, z) on a grid of `cell` metres over the plan.
    pub fn new(plan: &FloorPlan, cell: f32, points: impl Iterator<Item = (f32, f32)>) -> Self {
        let cols = ((plan.x.1 - plan.x.0) / cell).ceil() as usize;
        let rows = ((2.0 * plan.half_width) / cell).ceil() as usize;
        let mut counts = vec![vec![0u32; cols]; rows];
        for (x, z) in points {
            let c = ((x - plan.x.0) / cell).floor();
            let r = ((z + plan.half_width) / cell).floor();
            if c >= 0.0 && r >= 0.0 && (c as usize) < cols && (r as usize) < rows {
                counts[r as usize][c as usize] += 1;
            }
        }
        Self { cell, counts }
    }

    /// The largest cell count.
    pub fn max(&self) -> u32 {
        self.counts.iter().flatten().copied().max().unwrap_or(0)
    }
}

/// The density as a heatmap (share of the busiest cell), obstacles outlined on top.
pub fn density(path: &Path, plan: &FloorPlan, density: &Density) -> PlotResult {
    png(path, plan_size(plan), |root| {
        let caption = format!(
            "{}: trajectory points per {:.1} m cell, normalised",
            plan.title, density.cell
        );
        let mut chart = plan_chart(root, plan, &caption)?;
        let max = density.max().max(1) as f64;
        for (r, row) in density.counts.iter().enumerate() {
            for (c, &n) in row.iter().enumerate() {
                if n == 0 {
                    continue;
                }
                let x = plan.x.0 + c as f32 * density.cell;
                let z = -plan.half_width + r as f32 * density.cell;
                chart.draw_series([Rectangle::new(
                    [
                        (x, z),
                        (x + density.cell, (z + density.cell).min(plan.half_width)),
                    ],
                    heat(0.15 + 0.85 * n as f64 / max).filled(),
                )])?;
            }
        }
        draw_obstacles(&mut chart, plan)?;
        Ok(())
    })
}

/// Success rate per DAgger round, one line per map: `rows` holds (round, success 0–1 per map
/// in `maps` order).
pub fn rounds_curve(
    path: &Path,
    title: &str,
    maps: &[String],
    rows: &[(usize, Vec<f64>)],
) -> PlotResult {
    png(path, (900, 500), |root| {
        let last = rows.iter().map(|r| r.0).max().unwrap_or(0).max(1) as f32;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 22))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.2f32..last + 0.2, 0f32..1.05f32)?;
        chart
            .configure_mesh()
            .x_desc("round (0 = behaviour cloning)")
            .y_desc("success rate")
            .x_labels(rows.len().max(2))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style((FONT, 14))
            .draw()?;
        for (m, map) in maps.iter().enumerate() {
            let color = Palette99::pick(m).to_rgba();
            let points: Vec<(f32, f32)> = rows
                .iter()
                .map(|(round, rates)| (*round as f32, rates[m] as f32))
                .collect();
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))?
                .label(map.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((FONT, 14))
            .draw()?;
        Ok(())
    })
}
