//! What the report shows of explained trials (`trials --explain`): a replay page per trial,
//! linked from `index.html`, the failure gallery, and a figure of each network's layers.
//!
//! A replay page (`replay/<trial>.html`, from the template `assets/replay.html`) plays the
//! explained decisions back: the network's input frame with the saliency overlaid in red,
//! the three probabilities over time with a cursor, and the trajectory with the current
//! point; a slider scrubs, a button plays at real time. No server: the page reads
//! `explain/<trial>/input.png` and `saliency.png` beside it, opened from the file system.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::plot::{self, Tile};
use crate::policy::explained::TAIL_S;
use crate::trials::TrialResult;
use crate::vocab::Outcome;

/// `explain.json` as [`crate::policy::explained::write_explanations`] writes it.
#[derive(Debug, serde::Deserialize)]
struct ExplainFile {
    width: usize,
    height: usize,
    /// Absent in explanations written before the layers' figure.
    #[serde(default)]
    layers: Vec<(String, usize)>,
    decisions: Vec<Decision>,
}

#[derive(Debug, serde::Deserialize)]
struct Decision {
    t: f64,
    command: String,
    probabilities: [f32; 3],
    frame_shares: Vec<f32>,
}

/// One explained trial of the report: its result, its files' folder and `explain.json`.
struct ExplainedTrial<'a> {
    result: &'a TrialResult,
    stem: String,
    file: ExplainFile,
}

/// Drawn size of the input frame, pixels per network pixel, on a replay page.
const ZOOM: usize = 8;

/// Drawn size of the input frame, pixels per network pixel, in the failure gallery.
const GALLERY_ZOOM: usize = 4;

/// Tiles per row of a failure's contact sheet.
const GALLERY_COLUMNS: usize = 8;

/// The replay page's template: `{{TITLE}}`, `{{STEM}}` and `{{DATA}}` (the page's data as
/// JSON, [`PageData`]) are filled in.
const TEMPLATE: &str = include_str!("../assets/replay.html");

/// Writes, for the trials of `results` with explanations under `dir/explain/`: a replay
/// page each (`dir/replay/<trial>.html`), a contact sheet of the last [`TAIL_S`] of each
/// failed one (`dir/gallery/<trial>.png`), and returns the HTML for `index.html`: the
/// replays' links, the gallery, and each policy's layers figure (its first explained trial's
/// `layers.png`). Empty when no trial was explained (a report without `--explain`).
pub fn write_replays(dir: &Path, results: &[TrialResult]) -> Result<String, String> {
    let mut explained = Vec::new();
    for result in results {
        let stem = crate::trials::trial_stem(&result.policy, &result.map, result.trial);
        let json = dir.join("explain").join(&stem).join("explain.json");
        let Ok(text) = std::fs::read_to_string(&json) else {
            continue;
        };
        let file = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))?;
        explained.push(ExplainedTrial { result, stem, file });
    }
    if explained.is_empty() {
        return Ok(String::new());
    }
    let mut html = String::from("<h2>Replays of the explained trials (--explain)</h2>\n");
    for e in &explained {
        write_page(dir, e)?;
        let r = e.result;
        let _ = writeln!(
            html,
            "<p><a href=\"replay/{}.html\">{}</a>: {} ({} decisions explained)</p>",
            e.stem,
            escape(&trial_label(r)),
            r.outcome.as_str(),
            e.file.decisions.len()
        );
    }
    html += &gallery(dir, &explained)?;
    html += &layers(&explained);
    Ok(html)
}

/// What the replay page's script reads.
#[derive(Serialize)]
struct PageData<'a> {
    /// Input size, network pixels, and the zoom it is drawn at.
    width: usize,
    height: usize,
    zoom: usize,
    /// The trial's simulated duration, seconds: the time axis.
    end_s: f64,
    /// Size of the trajectory plot, pixels: x from 0 to [`MAP_M`] left to right, lateral
    /// position z downwards from the middle, [`MAP_SCALE`] pixels per metre.
    map: [f64; 2],
    /// The trajectory in the plot's pixels.
    path: Vec<[f64; 2]>,
    decisions: Vec<PageDecision<'a>>,
}

#[derive(Serialize)]
struct PageDecision<'a> {
    t: f64,
    c: &'a str,
    p: [f32; 3],
    f: &'a [f32],
    /// The drone at the decision, in the trajectory plot's pixels.
    x: f64,
    y: f64,
}

/// Length of the map the trajectory plot shows, metres (the thesis's 24 m).
const MAP_M: f64 = 24.0;
/// Pixels per metre of the trajectory plot.
const MAP_SCALE: f64 = 800.0 / MAP_M;
/// Height of the trajectory plot, pixels.
const MAP_HEIGHT: f64 = 300.0;

/// Writes `dir/replay/<trial>.html`.
fn write_page(dir: &Path, e: &ExplainedTrial) -> Result<(), String> {
    let r = e.result;
    let plot_point = |x: f32, z: f32| {
        [
            x as f64 * MAP_SCALE,
            MAP_HEIGHT / 2.0 + z as f64 * MAP_SCALE,
        ]
    };
    // The drone at each decision: the trajectory point nearest its time.
    let at = |t: f64| {
        r.trajectory
            .iter()
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
            .map_or([0.0, MAP_HEIGHT / 2.0], |p| plot_point(p.x, p.z))
    };
    let data = PageData {
        width: e.file.width,
        height: e.file.height,
        zoom: ZOOM,
        end_s: r.time_s,
        map: [MAP_M * MAP_SCALE, MAP_HEIGHT],
        path: r.trajectory.iter().map(|p| plot_point(p.x, p.z)).collect(),
        decisions: e
            .file
            .decisions
            .iter()
            .map(|d| {
                let [x, y] = at(d.t);
                PageDecision {
                    t: d.t,
                    c: &d.command,
                    p: d.probabilities,
                    f: &d.frame_shares,
                    x,
                    y,
                }
            })
            .collect(),
    };
    let json = serde_json::to_string(&data).expect("plain data serialises");
    let title = format!("{}: {}", trial_label(r), r.outcome.as_str());
    let page = TEMPLATE
        .replace("{{TITLE}}", &escape(&title))
        .replace("{{STEM}}", &e.stem)
        .replace("{{DATA}}", &json.replace("</", "<\\/"));
    let path = dir.join("replay").join(format!("{}.html", e.stem));
    std::fs::create_dir_all(dir.join("replay")).map_err(|e| e.to_string())?;
    std::fs::write(&path, page).map_err(|e| format!("{}: {e}", path.display()))
}

/// The replay page's pixel of input gray level `gray` under saliency `saliency` (0–255, of
/// the decision's peak): the gray plus the saliency in red, `#ff2020`, added and clamped.
pub fn overlay(gray: u8, saliency: u8) -> [u8; 3] {
    let tint = (saliency as u16 * 32).div_ceil(255);
    let add = |a: u16| (gray as u16 + a).min(255) as u8;
    [add(saliency as u16), add(tint), add(tint)]
}

/// The failure gallery: for each failed trial, its decisions of the last [`TAIL_S`] before
/// the end as a contact sheet with the saliency overlaid (`dir/gallery/<trial>.png`), and
/// the HTML that shows them.
fn gallery(dir: &Path, explained: &[ExplainedTrial]) -> Result<String, String> {
    let mut html = String::new();
    for e in explained
        .iter()
        .filter(|e| e.result.outcome != Outcome::Success)
    {
        let (w, h) = (e.file.width, e.file.height);
        let read = |name: &str| {
            let png = dir.join("explain").join(&e.stem).join(name);
            image::open(&png)
                .map(|i| i.into_luma8())
                .map_err(|err| format!("{}: {err}", png.display()))
        };
        let strips = [read("input.png")?, read("saliency.png")?];
        let end = e.result.time_s;
        let tiles: Vec<Tile> = e
            .file
            .decisions
            .iter()
            .enumerate()
            .filter(|(_, d)| d.t >= end - TAIL_S)
            .map(|(k, d)| gallery_tile(&strips, (w, h), k, d))
            .collect();
        if tiles.is_empty() {
            continue;
        }
        let png = dir.join("gallery").join(format!("{}.png", e.stem));
        std::fs::create_dir_all(dir.join("gallery")).map_err(|err| err.to_string())?;
        plot::contact_sheet(&png, &tiles, GALLERY_COLUMNS)
            .map_err(|err| format!("{}: {err}", png.display()))?;
        let r = e.result;
        let _ = writeln!(
            html,
            "<h3>{}: {} at x = {:.2} m, {:.2} s</h3>\n\
             <img src=\"gallery/{stem}.png\" alt=\"the last {TAIL_S} s of {stem}\">",
            escape(&trial_label(r)),
            r.outcome.as_str(),
            r.farthest_x,
            r.time_s,
            stem = e.stem,
        );
    }
    if html.is_empty() {
        return Ok(html);
    }
    Ok(format!(
        "<h2>Failures: the last {TAIL_S} s of each failed trial</h2>\n<p>Each explained \
         decision: the network's input with the saliency of the flown command in red, the \
         time, the command, and the probabilities of left, straight and right.</p>\n{html}"
    ))
}

/// The gallery's tile of decision `k` (of `w × h` pixels): its input frame of
/// `strips[0]` with its saliency of `strips[1]` overlaid, zoomed, and its time, command
/// and probabilities.
fn gallery_tile(
    strips: &[image::GrayImage; 2],
    (w, h): (usize, usize),
    k: usize,
    d: &Decision,
) -> Tile {
    let mut rgb = Vec::with_capacity(w * h * 3 * GALLERY_ZOOM * GALLERY_ZOOM);
    for y in 0..h * GALLERY_ZOOM {
        for x in 0..w * GALLERY_ZOOM {
            let at = ((x / GALLERY_ZOOM) as u32, (k * h + y / GALLERY_ZOOM) as u32);
            rgb.extend(overlay(strips[0][at][0], strips[1][at][0]));
        }
    }
    let p = d.probabilities;
    Tile {
        rgb,
        width: (w * GALLERY_ZOOM) as u32,
        height: (h * GALLERY_ZOOM) as u32,
        caption: format!("{:.2} s {}", d.t, d.command),
        detail: format!("{:.2} {:.2} {:.2}", p[0], p[1], p[2]),
    }
}

/// Each policy's layers figure: the `layers.png` of its first explained trial.
fn layers(explained: &[ExplainedTrial]) -> String {
    let mut html = String::new();
    let mut seen: Vec<&str> = Vec::new();
    for e in explained {
        let policy = e.result.policy.as_str();
        if seen.contains(&policy) || e.file.layers.is_empty() {
            continue;
        }
        seen.push(policy);
        let rows: Vec<String> = e
            .file
            .layers
            .iter()
            .map(|(name, channels)| format!("{} ({channels})", escape(name)))
            .collect();
        let _ = writeln!(
            html,
            "<h3>{}</h3>\n<p>Rows, top to bottom, by layer: {}.</p>\n\
             <img class=\"layers\" src=\"explain/{stem}/layers.png\" alt=\"layers of {stem}\">",
            escape(&trial_label(e.result)),
            rows.join(", "),
            stem = e.stem,
        );
    }
    if html.is_empty() {
        return html;
    }
    format!(
        "<h2>What the layers saw</h2>\n<p>Each channel's mean activation (after its ReLU) \
         along one flight: a column per decision tick, left to right, showing the newest \
         explained decision; a row per channel, from black at its peak over the flight to \
         white at 0; the layers top to bottom, a gray row between them.</p>\n{html}"
    )
}

/// "POLICY on MAP, trial N": how the report names a trial.
fn trial_label(r: &TrialResult) -> String {
    format!("{} on {}, trial {}", r.policy, r.map, r.trial)
}

/// `text` safe inside HTML, in text and in attribute values (the report's pages use it).
pub(crate) fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
