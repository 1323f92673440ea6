//! Play mode as a person uses it (feature `play`): a real window under Xvfb, key presses
//! injected with xdotool, a screenshot of scene and HUD, and the recording it wrote; with a
//! student flying, a held key taking over and letting go handing back.
//!
//! Needs `xvfb`, `xdotool` and ImageMagick's `import` (installed by .ci/run). Run alone:
//! `cargo test --features play --test sim play -- --nocapture`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use kestrel::dataset::{Dataset, FlownBy, Labelled};
use kestrel::learn::ModelKind;
use kestrel::vocab::{Command as Cmd, RendererKind};

/// A child process ended when the test ends: SIGTERM first, so that Xvfb removes its lock
/// file, then SIGKILL.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_some() {
            return;
        }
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

/// The frames a recording session has written so far, over all its episodes (frames.u8
/// grows a whole frame at a time).
fn recorded_frames(data: &Path) -> u64 {
    let episodes = std::fs::read_dir(data.join("episodes"))
        .into_iter()
        .flatten();
    let bytes: u64 = episodes
        .flatten()
        .filter_map(|e| std::fs::metadata(e.path().join("frames.u8")).ok())
        .map(|m| m.len())
        .sum();
    bytes / kestrel::dataset::FRAME_BYTES as u64
}

/// Holds a key long enough for a frame to see it, as a person's press is.
fn press(display: &str, key: &str, hold: Duration) {
    assert!(xdotool(display, &["keydown", key]), "keydown {key}");
    std::thread::sleep(hold);
    assert!(xdotool(display, &["keyup", key]), "keyup {key}");
}

/// `play` running in a window of its own X server, with the flags `args`, focused.
struct Window {
    display: String,
    dir: PathBuf,
    log: PathBuf,
    play: Killed,
    _xvfb: Killed,
}

impl Window {
    fn open(name: &str, args: &[&std::ffi::OsStr]) -> Self {
        let dir = std::env::temp_dir().join(format!("kestrel-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        // Xvfb picks a free display and names it on its stdout: the tests of one process
        // run in parallel, and two that chose a number at once shared one server, where one
        // window took the other's keys.
        let mut xvfb = Killed(
            Command::new("Xvfb")
                .args([
                    "-displayfd",
                    "1",
                    "-screen",
                    "0",
                    "1280x800x24",
                    "-nolisten",
                    "tcp",
                    // An X server resets when its last client disconnects; the readiness
                    // probe below is such a client, and `play` connecting during that reset
                    // failed with XOpenDisplayFailed (about 3 runs in 11).
                    "-noreset",
                ])
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .expect("Xvfb is installed"),
        );
        let mut number = String::new();
        let stdout = xvfb.0.stdout.take().expect("Xvfb's stdout is piped");
        BufReader::new(stdout)
            .read_line(&mut number)
            .expect("Xvfb's stdout reads");
        assert!(!number.trim().is_empty(), "Xvfb named no display");
        let display = format!(":{}", number.trim());
        let log = dir.join("play.log");
        wait_for("Xvfb", Duration::from_secs(20), &log, || {
            xdotool(&display, &["getmouselocation"])
        });
        let play = Killed(
            Command::new(env!("CARGO_BIN_EXE_play"))
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .args(args)
                .env("DISPLAY", &display)
                .stdout(std::fs::File::create(dir.join("play.out")).expect("output file"))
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
        Window {
            display,
            dir,
            log,
            play,
            _xvfb: xvfb,
        }
    }

    fn press(&self, key: &str, hold: Duration) {
        press(&self.display, key, hold);
    }

    /// Holds `key` while the session at `data` records `frames` more frames, and at least
    /// their time at 15 Hz (on a loaded machine play simulates slower than the wall clock).
    fn hold(&self, key: &str, data: &Path, frames: u64) {
        assert!(xdotool(&self.display, &["keydown", key]), "keydown {key}");
        self.recorded_for(data, frames);
        assert!(xdotool(&self.display, &["keyup", key]), "keyup {key}");
    }

    /// Waits while the session at `data` records `frames` more frames, and at least their
    /// time at 15 Hz.
    fn recorded_for(&self, data: &Path, frames: u64) {
        let (start, from) = (Instant::now(), recorded_frames(data));
        let least = Duration::from_secs_f64(frames as f64 / 15.0);
        wait_for(
            "frames recorded",
            Duration::from_secs(120),
            &self.log,
            || start.elapsed() >= least && recorded_frames(data) >= from + frames,
        );
    }

    /// Starts recording to `data`: holds the record key until the session's manifest exists,
    /// then lets go (on a loaded machine a short tap can fall between two of play's frames
    /// and go unseen).
    fn start_recording(&self, data: &Path) {
        assert!(xdotool(&self.display, &["keydown", "r"]), "keydown r");
        wait_for(
            "recording to start",
            Duration::from_secs(60),
            &self.log,
            || data.join("manifest.json").exists(),
        );
        assert!(xdotool(&self.display, &["keyup", "r"]), "keyup r");
    }

    /// Esc, and play's exit.
    fn quit(&mut self) {
        self.press("Escape", Duration::from_millis(250));
        self.wait_for_exit(Duration::from_secs(30));
    }

    fn wait_for_exit(&mut self, limit: Duration) {
        let play = &mut self.play.0;
        wait_for("play to exit", limit, &self.log, || {
            play.try_wait().ok().flatten().is_some()
        });
    }

    /// The numbers of the pace line `play` prints on leaving, by name: wall and simulated
    /// seconds, and the frames shown, unshown and lost to lag (the late updates and the
    /// frames shown late are left out).
    fn pace(&self) -> [f64; 5] {
        let out = std::fs::read_to_string(self.dir.join("play.out")).expect("play's output");
        let line = out
            .lines()
            .find(|l| l.starts_with("pace:"))
            .unwrap_or_else(|| panic!("no pace line in {out:?}"));
        let numbers: Vec<f64> = line
            .split(|c: char| !(c.is_ascii_digit() || c == '.'))
            .filter_map(|w| w.parse().ok())
            .collect();
        let [wall, sim, _late, shown, _shown_late, unshown, lost] = numbers[..] else {
            panic!("seven numbers in {line:?}");
        };
        [wall, sim, shown, unshown, lost]
    }
}

#[test]
fn play_under_xvfb_records_what_the_pilot_flies() {
    let dir = std::env::temp_dir().join(format!("kestrel-play-rec-{}", std::process::id()));
    let data: PathBuf = dir.join("rec");
    let args = [
        "--scene".as_ref(),
        "scenes/train.ron".as_ref(),
        "--out".as_ref(),
        data.as_os_str(),
    ];
    let mut window = Window::open("play", &args);
    window.start_recording(&data);
    window.hold("Left", &data, 23);
    window.recorded_for(&data, 23);
    let shot = window.dir.join("screenshot.png");
    let status = Command::new("import")
        .args(["-window", "root"])
        .arg(&shot)
        .env("DISPLAY", &window.display)
        .status()
        .expect("ImageMagick import is installed");
    assert!(status.success());
    window.quit();

    let data = Dataset::open(&data).expect("the session was recorded");
    assert_eq!(data.manifest.pilot, "human");
    assert_eq!(data.manifest.labelled, Labelled::Every);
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
    std::fs::remove_dir_all(&window.dir).ok();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn play_with_a_student_hands_the_controls_to_a_held_key_and_back() {
    let run = crate::learn::tiny_run("play-student", ModelKind::Dnn, RendererKind::Cpu);
    let dir = run.parent().expect("run in a folder").to_owned();
    let data = dir.join("rec");
    let student = format!("dnn:{}", run.display());
    let args = [
        "--scene".as_ref(),
        "scenes/train.ron".as_ref(),
        "--student".as_ref(),
        student.as_ref(),
        "--out".as_ref(),
        data.as_os_str(),
    ];
    let mut window = Window::open("play-student", &args);
    window.start_recording(&data);
    window.recorded_for(&data, 18);
    window.hold("Left", &data, 23);
    window.recorded_for(&data, 23);
    window.quit();
    let [wall, sim, shown, ..] = window.pace();
    assert!(
        wall > 4.0 && sim > 0.0,
        "flown for 4.5 s and more: {wall} s, {sim} s"
    );
    assert!(
        shown >= 15.0,
        "the window showed the camera's frames: {shown}"
    );

    let data = Dataset::open(&data).expect("the session was recorded");
    assert_eq!(data.manifest.labelled, Labelled::Takeovers);
    let labels: Vec<_> = data.episodes.iter().flat_map(|e| &e.labels).collect();
    let by = |l: &&kestrel::dataset::Label| l.flown_by;
    let first_taken = labels
        .iter()
        .position(|l| by(l) == Some(FlownBy::Takeover))
        .expect("holding Left took over");
    let taken = labels.iter().filter(|l| by(l) == Some(FlownBy::Takeover));
    assert!(
        taken
            .clone()
            .all(|l| l.label == Cmd::Left && l.executed == Cmd::Left),
        "a takeover frame holds the pressed command"
    );
    assert!(taken.count() >= 10, "held for 1.5 s: {labels:?}");
    assert!(
        labels[..first_taken]
            .iter()
            .any(|l| by(l) == Some(FlownBy::Student)),
        "the student flew before"
    );
    let handed_back = labels[first_taken..]
        .iter()
        .skip_while(|l| by(l) == Some(FlownBy::Takeover))
        .collect::<Vec<_>>();
    assert!(
        handed_back.len() >= 10
            && handed_back
                .iter()
                .all(|l| by(l) == Some(FlownBy::Student) && l.label == l.executed),
        "letting go hands back to the student: {handed_back:?}"
    );
    std::fs::remove_dir_all(&window.dir).ok();
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn play_quits_after_the_given_wall_clock_seconds() {
    // Long enough for the test to find and focus the window first.
    let args = ["--quit-after".as_ref(), "12".as_ref()];
    let mut window = Window::open("play-quit", &args);
    window.wait_for_exit(Duration::from_secs(60));
    let [wall, sim, shown, unshown, _] = window.pace();
    assert!((12.0..20.0).contains(&wall), "left at {wall} s");
    assert!(sim <= wall + 0.1, "{sim} s simulated in {wall} s");
    // Every frame the simulation made is shown or counted as unshown.
    assert!(
        shown >= 1.0 && shown + unshown <= sim * 15.0 + 2.0,
        "{shown} + {unshown} in {sim} s"
    );
    std::fs::remove_dir_all(&window.dir).ok();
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
