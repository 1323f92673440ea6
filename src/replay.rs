//! Replay pages: one static HTML page per explained trial (`trials --explain`), linked from
//! the report's `index.html`. It plays the decisions back: the network's input frame with
//! the saliency overlaid in red, the three probabilities over time with a cursor, and the
//! trajectory with the current point; a slider scrubs, a button plays at 15 decisions per
//! second. No server: the page reads `explain/<trial>/input.png` and `saliency.png` beside
//! it, opened from the file system.

use std::fmt::Write as _;
use std::path::Path;

use crate::trials::TrialResult;

/// `explain.json` as [`crate::policy::explained::write_explanations`] writes it.
#[derive(Debug, serde::Deserialize)]
struct ExplainFile {
    width: usize,
    height: usize,
    decisions: Vec<Decision>,
}

#[derive(Debug, serde::Deserialize)]
struct Decision {
    t: f64,
    command: String,
    probabilities: [f32; 3],
    frame_shares: Vec<f32>,
}

/// Drawn size of the input frame, pixels per network pixel.
const ZOOM: usize = 8;

/// Writes `dir/replay/<trial>.html` for every trial of `results` with explanations under
/// `dir/explain/`; returns the HTML list of links for `index.html`, empty when there are
/// none (a report without `--explain`).
pub fn write_replays(dir: &Path, results: &[TrialResult]) -> Result<String, String> {
    let mut links = String::new();
    for r in results {
        let stem = crate::trials::trial_stem(&r.policy, &r.map, r.trial);
        let json = dir.join("explain").join(&stem).join("explain.json");
        let Ok(text) = std::fs::read_to_string(&json) else {
            continue;
        };
        let file: ExplainFile =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))?;
        let page = dir.join("replay").join(format!("{stem}.html"));
        std::fs::create_dir_all(dir.join("replay")).map_err(|e| e.to_string())?;
        std::fs::write(&page, replay_html(&stem, r, &file))
            .map_err(|e| format!("{}: {e}", page.display()))?;
        let _ = writeln!(
            links,
            "<p><a href=\"replay/{stem}.html\">{} on {}, trial {}</a>: {} ({} decisions)</p>",
            escape(&r.policy),
            escape(&r.map),
            r.trial,
            r.outcome.as_str(),
            file.decisions.len()
        );
    }
    Ok(links)
}

/// The page of one trial.
fn replay_html(stem: &str, r: &TrialResult, file: &ExplainFile) -> String {
    let n = file.decisions.len();
    let (w, h) = (file.width * ZOOM, file.height * ZOOM);
    // Probabilities over the decisions: 800 × 120 px, one polyline per command.
    let (pw, ph) = (800.0, 120.0);
    let x_of = |k: usize| pw * k as f64 / (n.max(2) - 1) as f64;
    let lines: Vec<String> = (0..3)
        .map(|c| {
            file.decisions
                .iter()
                .enumerate()
                .map(|(k, d)| {
                    format!(
                        "{:.1},{:.1}",
                        x_of(k),
                        ph * (1.0 - d.probabilities[c] as f64)
                    )
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    // The trajectory at each decision: the point of the same tick.
    let at = |t: f64| {
        r.trajectory
            .iter()
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
            .map_or((0.0, 0.0), |p| (p.x, p.z))
    };
    let (mw, mh, scale) = (800.0, 300.0, 800.0 / 24.0);
    let map_point = |x: f32, z: f32| (x as f64 * scale, mh / 2.0 + z as f64 * scale);
    let path: Vec<String> = r
        .trajectory
        .iter()
        .map(|p| {
            let (x, y) = map_point(p.x, p.z);
            format!("{x:.1},{y:.1}")
        })
        .collect();
    let data: Vec<String> = file
        .decisions
        .iter()
        .map(|d| {
            let (x, z) = at(d.t);
            let (mx, my) = map_point(x, z);
            let shares: Vec<String> = d.frame_shares.iter().map(|s| format!("{s:.3}")).collect();
            format!(
                "{{t:{:.3},c:\"{}\",p:[{:.3},{:.3},{:.3}],f:[{}],x:{mx:.1},y:{my:.1}}}",
                d.t,
                d.command,
                d.probabilities[0],
                d.probabilities[1],
                d.probabilities[2],
                shares.join(",")
            )
        })
        .collect();
    let (fw, fh) = (file.width, file.height);
    format!(
        r##"<!doctype html>
<html><head><meta charset="utf-8"><title>replay: {stem}</title>
<style>body{{font-family:sans-serif;max-width:1250px;margin:auto}} svg{{display:block;margin:8px 0;background:#f4f4f4}}
canvas{{image-rendering:pixelated;border:1px solid #999}}</style></head><body>
<h1>{policy} on {map}, trial {trial}: {outcome}</h1>
<p>The network's input (newest frame) with the saliency of the flown command in red:
|&part;p/&part;x|, each decision scaled to its own peak. Frame shares: which of the clip's
frames mattered, oldest first.</p>
<canvas id="view" width="{w}" height="{h}"></canvas>
<p><button id="play">play</button> <input id="scrub" type="range" min="0" max="{last}" value="0" style="width:600px">
<span id="label"></span></p>
<p id="shares"></p>
<svg id="probs" width="{pw}" height="{ph}">
<polyline points="{left}" fill="none" stroke="#1f77b4"/><polyline points="{straight}" fill="none" stroke="#555"/>
<polyline points="{right}" fill="none" stroke="#d62728"/><line id="cursor" x1="0" x2="0" y1="0" y2="{ph}" stroke="#000"/></svg>
<p>Probabilities over time: left (blue), straight (gray), right (red).</p>
<svg id="map" width="{mw}" height="{mh}"><polyline points="{path}" fill="none" stroke="#1f77b4"/>
<circle id="dot" r="5" fill="#d62728"/></svg>
<p>The trajectory, x from 0 to 24 m left to right, with the drone at the current decision.</p>
<img id="input" src="../explain/{stem}/input.png" hidden><img id="saliency" src="../explain/{stem}/saliency.png" hidden>
<script>
const D = [{data}];
const W = {fw}, H = {fh}, Z = {zoom};
const view = document.getElementById('view'), ctx = view.getContext('2d');
const tint = document.createElement('canvas'); tint.width = W * Z; tint.height = H * Z;
const tctx = tint.getContext('2d');
ctx.imageSmoothingEnabled = false; tctx.imageSmoothingEnabled = false;
const scrub = document.getElementById('scrub');
let timer = null;
function draw(k) {{
  const d = D[k];
  ctx.globalCompositeOperation = 'source-over';
  ctx.drawImage(document.getElementById('input'), 0, H * k, W, H, 0, 0, W * Z, H * Z);
  tctx.globalCompositeOperation = 'source-over';
  tctx.drawImage(document.getElementById('saliency'), 0, H * k, W, H, 0, 0, W * Z, H * Z);
  tctx.globalCompositeOperation = 'multiply';
  tctx.fillStyle = '#ff2020'; tctx.fillRect(0, 0, W * Z, H * Z);
  ctx.globalCompositeOperation = 'lighter';
  ctx.drawImage(tint, 0, 0);
  document.getElementById('label').textContent =
    `t ${{d.t.toFixed(2)}} s  ${{d.c.toUpperCase()}}  p left ${{d.p[0].toFixed(2)}} straight ${{d.p[1].toFixed(2)}} right ${{d.p[2].toFixed(2)}}`;
  document.getElementById('shares').textContent = 'frame shares: ' + d.f.map(s => s.toFixed(2)).join(' ');
  const x = {pw} * k / Math.max(D.length - 1, 1);
  const cursor = document.getElementById('cursor');
  cursor.setAttribute('x1', x); cursor.setAttribute('x2', x);
  const dot = document.getElementById('dot');
  dot.setAttribute('cx', d.x); dot.setAttribute('cy', d.y);
  scrub.value = k;
  document.body.dataset.shown = k;
}}
scrub.addEventListener('input', () => draw(+scrub.value));
document.getElementById('play').addEventListener('click', () => {{
  if (timer) {{ clearInterval(timer); timer = null; return; }}
  timer = setInterval(() => {{
    const k = +scrub.value + 1;
    if (k >= D.length) {{ clearInterval(timer); timer = null; return; }}
    draw(k);
  }}, 1000 / 15);
}});
window.addEventListener('load', () => draw(0));
</script></body></html>
"##,
        policy = escape(&r.policy),
        map = escape(&r.map),
        trial = r.trial,
        outcome = r.outcome.as_str(),
        last = n.saturating_sub(1),
        left = lines[0],
        straight = lines[1],
        right = lines[2],
        path = path.join(" "),
        data = data.join(","),
        zoom = ZOOM,
    )
}

/// `text` safe inside HTML.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
