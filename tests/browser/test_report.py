"""The report in a real browser (headless Chromium through Playwright): `trials --explain`'s
report opens from the file system, its images load, its replay page plays and scrubs, and at
every decision shown the frame, the saliency overlay, the label, the probability cursor and
the drone on the trajectory agree with the trial's files. A report without explanations
renders too.

`.ci/run` runs it: `python -m pytest tests/browser` with Playwright and Pillow from PyPI,
Debian's `chromium-headless-shell` (`$KESTREL_CHROMIUM`, default
/usr/bin/chromium-headless-shell) and the `trials` binary from `$KESTREL_BIN_DIR`.
"""

import json
import os
import subprocess
import time
from pathlib import Path

import pytest
from PIL import Image
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = os.environ.get("KESTREL_CHROMIUM", "/usr/bin/chromium-headless-shell")
STEM = "3dcnn_assets_models_3dcnn_mirror__test_4__000"
# The replay page's drawing: zoom of the input, probability plot width, trajectory plot.
ZOOM, PROBS_W, MAP_SCALE, MAP_MID = 8, 800.0, 800.0 / 24.0, 150.0


def trials(out, *args):
    """Runs `trials --headless` into `out` from the repository root."""
    binary = Path(os.environ["KESTREL_BIN_DIR"]) / "trials"
    subprocess.run(
        [str(binary), "--headless", "--out", str(out), *args],
        cwd=ROOT, check=True, stdout=subprocess.DEVNULL,
    )


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """An explained report: the bundled 3D-CNN and the DNN once on test_4."""
    out = tmp_path_factory.mktemp("report") / "explained"
    trials(out, "--explain", "--map", "scenes/test_4.ron", "--trials", "1",
           "--policy", "3dcnn:assets/models/3dcnn@mirror", "--policy", "dnn:assets/models/dnn")
    return out


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as p:
        # File pages may read the images beside them, so that the test can read the canvas.
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--allow-file-access-from-files"])
        yield b
        b.close()


def open_page(browser, path):
    """The page at `path`, with its script errors collected in `page.errors`."""
    page = browser.new_page()
    page.errors = []
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.goto(path.as_uri())
    page.wait_for_load_state("load")
    return page


def images_load(page):
    """Every <img> of the page has loaded (hidden ones included)."""
    broken = page.evaluate(
        "[...document.images].filter(i => !i.complete || i.naturalWidth === 0).map(i => i.src)")
    assert broken == [], broken


def overlay(gray, saliency):
    """The page's pixel: the input gray plus #ff2020 times the saliency, clamped."""
    tint = saliency * 32 / 255
    return [min(255, gray + saliency), min(255, gray + tint), min(255, gray + tint)]


def check_shown(page, k, files):
    """Decision `k` is what the page shows, as the trial's files say."""
    explain, inputs, saliency, trajectory, end_s = files
    assert page.evaluate("document.body.dataset.shown") == str(k)
    d = explain["decisions"][k]
    w, h = explain["width"], explain["height"]
    # The frame and its overlay: the centre of every zoomed network pixel.
    pixels = page.evaluate(
        """([w, h, z]) => {
             const data = document.getElementById('view').getContext('2d')
               .getImageData(0, 0, w * z, h * z).data;
             const out = [];
             for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
               const i = 4 * ((y * z + z / 2) * w * z + x * z + z / 2);
               out.push([data[i], data[i + 1], data[i + 2]]);
             }
             return out;
           }""",
        [w, h, ZOOM],
    )
    worst = 0
    for y in range(h):
        for x in range(w):
            want = overlay(inputs.getpixel((x, k * h + y)), saliency.getpixel((x, k * h + y)))
            got = pixels[y * w + x]
            worst = max(worst, max(abs(a - b) for a, b in zip(got, want)))
    assert worst <= 2, f"decision {k}: the canvas is {worst} gray levels off the files"
    # The label: time, command and probabilities.
    label = page.text_content("#label")
    p = d["probabilities"]
    assert label.startswith(f"t {d['t']:.2f} s  {d['command'].upper()}"), label
    assert f"left {p[0]:.2f} straight {p[1]:.2f} right {p[2]:.2f}" in label, label
    # The cursor on the probabilities, at the decision's time.
    cursor = float(page.get_attribute("#cursor", "x1"))
    assert abs(cursor - PROBS_W * d["t"] / end_s) < 0.01
    # The drone on the trajectory: the trial's point of the decision's time.
    point = min(trajectory, key=lambda q: abs(q["t"] - d["t"]))
    cx, cy = float(page.get_attribute("#dot", "cx")), float(page.get_attribute("#dot", "cy"))
    assert abs(cx - point["x"] * MAP_SCALE) < 0.01, (cx, point)
    assert abs(cy - (MAP_MID + point["z"] * MAP_SCALE)) < 0.01, (cy, point)


def trial_files(report, stem):
    explain = json.loads((report / "explain" / stem / "explain.json").read_text())
    inputs = Image.open(report / "explain" / stem / "input.png").convert("L")
    saliency = Image.open(report / "explain" / stem / "saliency.png").convert("L")
    trial = json.loads((report / "trials" / f"{stem}.json").read_text())
    return explain, inputs, saliency, trial["trajectory"], trial["time_s"]


def test_the_index_links_replays_gallery_and_layers_and_its_images_load(report, browser):
    page = open_page(browser, report / "index.html")
    images_load(page)
    links = page.eval_on_selector_all("a[href^='replay/']", "as => as.map(a => a.getAttribute('href'))")
    assert sorted(links) == sorted(f"replay/{s}.html" for s in (STEM, "dnn_assets_models_dnn__test_4__000"))
    # Every failed trial's last 2 s are in the gallery, and no successful one's (the expert's).
    # Both networks' layers show.
    outcomes = {f.stem: json.loads(f.read_text())["outcome"] for f in (report / "trials").glob("*.json")}
    failed = sorted(f"gallery/{stem}.png" for stem, outcome in outcomes.items() if outcome != "success")
    assert "dnn_assets_models_dnn__test_4__000" in outcomes and outcomes["expert__test_4__000"] == "success"
    assert failed, "the DNN crashes on test_4's first start"
    gallery = page.eval_on_selector_all("img[src^='gallery/']", "is => is.map(i => i.getAttribute('src'))")
    assert sorted(gallery) == failed
    assert page.locator("img.layers").count() == 2
    page.click(f"a[href='replay/{STEM}.html']")
    page.wait_for_load_state("load")
    assert page.url.endswith(f"replay/{STEM}.html")
    assert page.errors == []


def test_the_replay_shows_scrubs_and_plays_the_trials_files(report, browser):
    files = trial_files(report, STEM)
    decisions = files[0]["decisions"]
    page = open_page(browser, report / "replay" / f"{STEM}.html")
    images_load(page)
    page.wait_for_function("document.body.dataset.shown === '0'")
    check_shown(page, 0, files)
    # Scrubbing to any decision shows it.
    for k in (1, len(decisions) // 2, len(decisions) - 1):
        page.locator("#scrub").fill(str(k))
        check_shown(page, k, files)
    # Playing advances at real time from the shown decision and stops at the last.
    start = len(decisions) - 12
    page.locator("#scrub").fill(str(start))
    page.click("#play")
    began = time.monotonic()
    page.wait_for_function("document.body.dataset.playing === 'yes'")
    page.wait_for_function(f"+document.body.dataset.shown > {start}", timeout=5000)
    page.wait_for_function("document.body.dataset.playing === ''", timeout=15000)
    played = time.monotonic() - began
    span = decisions[-1]["t"] - decisions[start]["t"]
    assert span * 0.8 <= played <= span + 3.0, f"{span:.2f} s of flight played in {played:.2f} s"
    check_shown(page, len(decisions) - 1, files)
    assert page.errors == []


def test_a_report_without_explanations_renders(tmp_path, browser):
    out = tmp_path / "plain"
    trials(out, "--map", "scenes/test_1.ron", "--trials", "1", "--policy", "expert")
    page = open_page(browser, out / "index.html")
    images_load(page)
    assert page.locator("img").count() >= 3
    assert page.locator("a[href^='replay/']").count() == 0
    assert "Replays" not in page.content()
    assert page.errors == []
