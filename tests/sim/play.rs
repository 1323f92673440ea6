//! Play mode as a person uses it (feature `play`): a real window under Xvfb, key presses
//! injected with xdotool, a screenshot of scene and HUD, and the recording it wrote.
//!
//! Needs `xvfb`, `xdotool` and ImageMagick's `import` (installed by .ci/run). Run alone:
//! `cargo test --features play --test sim play -- --nocapture`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use kestrel::dataset::Dataset;

/// A child process ended when the test ends: SIGTERM first, so that Xvfb removes its lock
/// file, then SIGKILL.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = Command::new("kill").arg(self.0.id().to_string()).status();
        for _ in 0..50 {
            if self.0.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A display number no X server holds.
fn free_display() -> String {
    let n = (40..100)
        .map(|k| 40 + (k + std::process::id()) % 60)
        .find(|n| !Path::new(&format!("/tmp/.X{n}-lock")).exists())
        .expect("a free X display number");
    format!(":{n}")
}

fn xdotool(display: &str, args: &[&str]) -> bool {
    Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn wait_for(what: &str, limit: Duration, log: &Path, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        if start.elapsed() > limit {
            let log = std::fs::read_to_string(log).unwrap_or_default();
            // A panic's message comes before its backtrace: show from there, in order.
            let lines: Vec<&str> = log.lines().collect();
            let from = lines
                .iter()
                .position(|l| l.contains("panicked"))
                .unwrap_or(lines.len().saturating_sub(20));
            panic!(
                "timed out waiting for {what}; play's output:\n{}",
                lines[from..lines.len().min(from + 20)].join("\n")
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Holds a key long enough for a frame to see it, as a person's press is.
fn press(display: &str, key: &str, hold: Duration) {
    assert!(xdotool(display, &["keydown", key]), "keydown {key}");
    std::thread::sleep(hold);
    assert!(xdotool(display, &["keyup", key]), "keyup {key}");
}

#[test]
fn play_under_xvfb_records_what_the_pilot_flies() {
    let display = free_display();
    let dir = std::env::temp_dir().join(format!("kestrel-play-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let _xvfb = Killed(
        Command::new("Xvfb")
            .args([
                display.as_str(),
                "-screen",
                "0",
                "1280x800x24",
                "-nolisten",
                "tcp",
                // An X server resets when its last client disconnects; the readiness probe
                // below is such a client, and `play` connecting during that reset failed
                // with XOpenDisplayFailed (about 3 runs in 11).
                "-noreset",
            ])
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb is installed"),
    );
    let log = dir.join("play.log");
    wait_for("Xvfb", Duration::from_secs(20), &log, || {
        xdotool(&display, &["getmouselocation"])
    });
    let data: PathBuf = dir.join("rec");
    let mut play = Killed(
        Command::new(env!("CARGO_BIN_EXE_play"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["--scene", "scenes/train.ron", "--out"])
            .arg(&data)
            .env("DISPLAY", &display)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("play starts"),
    );
    let find = ["search", "--name", "kestrel play"];
    wait_for("the play window", Duration::from_secs(90), &log, || {
        xdotool(&display, &find)
    });
    std::thread::sleep(Duration::from_secs(3));
    let focus = ["search", "--name", "kestrel play", "windowfocus", "--sync"];
    assert!(xdotool(&display, &focus));
    let tap = Duration::from_millis(250);
    press(&display, "r", tap);
    std::thread::sleep(Duration::from_millis(300));
    press(&display, "Left", Duration::from_millis(1500));
    std::thread::sleep(Duration::from_millis(1500));
    let shot = dir.join("screenshot.png");
    let status = Command::new("import")
        .args(["-window", "root"])
        .arg(&shot)
        .env("DISPLAY", &display)
        .status()
        .expect("ImageMagick import is installed");
    assert!(status.success());
    press(&display, "Escape", tap);
    wait_for("play to exit", Duration::from_secs(30), &log, || {
        play.0.try_wait().ok().flatten().is_some()
    });

    let data = Dataset::open(&data).expect("the session was recorded");
    assert_eq!(data.manifest.pilot, "human");
    assert!(
        data.manifest
            .bindings
            .as_deref()
            .is_some_and(|b| b.ends_with("bindings.ron"))
    );
    // A collision restarts the episode, and recording goes on in the next one.
    assert!(data.problems.is_empty(), "{:?}", data.problems);
    assert!(!data.episodes.is_empty(), "recording started");
    assert!(
        data.episodes.iter().all(|e| e.is_complete()),
        "quitting and restarts close episodes cleanly"
    );
    let labels: Vec<_> = data.episodes.iter().flat_map(|e| &e.labels).collect();
    assert!(labels.len() >= 20, "{} frames", labels.len());
    assert!(
        labels
            .iter()
            .any(|l| l.label == kestrel::vocab::Command::Left),
        "holding Left is recorded as left"
    );
    assert_eq!(data.manifest.frames_written, data.manifest.frames_expected);
    assert_screenshot_shows_a_scene(&shot);
    std::fs::remove_dir_all(&dir).ok();
}

/// The screenshot is not blank: it has the many gray levels of a rendered scene.
fn assert_screenshot_shows_a_scene(path: &Path) {
    let bytes = std::fs::read(path).expect("screenshot written");
    assert_eq!(&bytes[1..4], b"PNG");
    let image = image::load_from_memory(&bytes).expect("a PNG").to_luma8();
    let mut levels = [false; 256];
    for p in image.pixels() {
        levels[p.0[0] as usize] = true;
    }
    let distinct = levels.iter().filter(|&&l| l).count();
    assert!(
        distinct > 30,
        "{} gray levels: the window shows a scene",
        distinct
    );
}
