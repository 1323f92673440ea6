//! Demonstration datasets: recorded 15 Hz frames with the command active at each, one folder
//! per session and one sub-folder per episode. The format is documented in DATASET.md, so
//! that numpy and Pillow alone can read it; this module writes and reads it.
//!
//! Writing is crash-safe: frames and labels are appended and flushed once per simulated
//! second, an episode is marked complete only when it ended cleanly, and the manifest is
//! replaced atomically. Reading keeps going past a bad episode and says which file and
//! record was wrong.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::vocab::{Command, HEIGHT, Outcome, RendererKind, WIDTH};

/// Bytes of one frame in `frames.u8`.
pub const FRAME_BYTES: usize = WIDTH * HEIGHT;
/// Frames between two flushes: one simulated second at 15 Hz.
const FLUSH_EVERY: u64 = 15;
/// Version of the on-disk format, in the manifest. Version 2 added `labels.csv`'s
/// `flown_by` column, version 3 its `aim`; older sessions stay readable.
pub const FORMAT_VERSION: u32 = 3;

/// The header of `labels.csv`.
pub const LABELS_HEADER: &str = "index,t,label,executed,x,z,heading,flown_by,aim";
/// The header of version-2 `labels.csv` files, without `aim`.
pub const LABELS_HEADER_V2: &str = "index,t,label,executed,x,z,heading,flown_by";
/// The header of version-1 `labels.csv` files, without `flown_by` and `aim`.
pub const LABELS_HEADER_V1: &str = "index,t,label,executed,x,z,heading";

/// Who chose the command flown on a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlownBy {
    /// The pilot whose choice is the label (a human, the expert or the teacher).
    Pilot,
    /// A forced recovery perturbation.
    Perturbation,
    /// The student being trained (DAgger), its command flown and the pilot's recorded.
    Student,
    /// The pilot took over from the student near a collision (DAgger).
    Takeover,
}

impl FlownBy {
    /// All values, in the order of their names in files.
    pub const ALL: [FlownBy; 4] = [
        FlownBy::Pilot,
        FlownBy::Perturbation,
        FlownBy::Student,
        FlownBy::Takeover,
    ];

    /// The value's name in `labels.csv`.
    pub fn as_str(self) -> &'static str {
        match self {
            FlownBy::Pilot => "pilot",
            FlownBy::Perturbation => "perturbation",
            FlownBy::Student => "student",
            FlownBy::Takeover => "takeover",
        }
    }
}

/// One row of `labels.csv`: what was recorded with one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Label {
    /// Frame index within the episode, from 0.
    pub index: u64,
    /// Simulated time the frame shows, seconds.
    pub t: f64,
    /// The command the pilot (human or expert) chose for this frame: the training label.
    pub label: Command,
    /// The command actually flown (differs from `label` during a recovery perturbation).
    pub executed: Command,
    /// Drone position along the map, metres.
    pub x: f32,
    /// Drone position across the map, metres.
    pub z: f32,
    /// Drone heading, radians.
    pub heading: f32,
    /// Who chose `executed`; `None` in version-1 files, which did not record it.
    pub flown_by: Option<FlownBy>,
    /// Where the pilot steered at this frame, relative to the drone's heading, radians
    /// (positive is left; the pilot policy's `aim`); `None` for a pilot
    /// that does not say (the expert, a person) and in files before version 3.
    pub aim: Option<f32>,
}

/// The command's name in files.
pub fn command_name(command: Command) -> &'static str {
    match command {
        Command::Left => "left",
        Command::Straight => "straight",
        Command::Right => "right",
    }
}

fn parse_command(text: &str) -> Option<Command> {
    Command::ALL.into_iter().find(|c| command_name(*c) == text)
}

/// Written beside an episode's data once it ended cleanly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// How the flight ended; `None` when the pilot stopped recording (or quit) mid-flight.
    pub outcome: Option<Outcome>,
    /// Frames written.
    pub frames: u64,
    /// Frames the camera captured while recording; equal to `frames` unless some were lost.
    pub expected_frames: u64,
    /// Seed of the start jitter.
    pub seed: u64,
    /// Seed of the generated layout, if the scene has a generator.
    pub layout_seed: Option<u64>,
    /// Simulated duration, seconds.
    pub time_s: f64,
}

/// Which frames of a session carry a label a learner may train on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Labelled {
    /// Every frame: the pilot chose a command for each, whoever flew it (demonstrations,
    /// DAgger). Sessions older than this field read so.
    #[default]
    Every,
    /// Only the frames the pilot flew after taking over (`flown_by` = `takeover`), as in
    /// human-gated DAgger: the pilot watched the rest and gave no command, so their `label`
    /// is the student's own command, kept as context for the clips.
    Takeovers,
}

impl Labelled {
    /// Whether a frame flown by `flown_by` is a training label.
    pub fn is_label(self, flown_by: Option<FlownBy>) -> bool {
        self == Labelled::Every || flown_by == Some(FlownBy::Takeover)
    }
}

/// `manifest.json`: what the session recorded and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Frame width, pixels.
    pub width: usize,
    /// Frame height, pixels.
    pub height: usize,
    /// Frames per simulated second.
    pub fps: u32,
    /// Renderer that made every frame.
    pub renderer: RendererKind,
    /// The scene file flown.
    pub scene_file: PathBuf,
    /// Its name.
    pub scene_name: String,
    /// Who flew: `human`, or the policy spec (e.g. `expert`).
    pub pilot: String,
    /// Input bindings in use, for human sessions.
    pub bindings: Option<String>,
    /// Label order used for one-hot vectors.
    pub classes: Vec<String>,
    /// Episode folder names, in recording order.
    pub episodes: Vec<String>,
    /// Frames written over all episodes.
    pub frames_written: u64,
    /// Frames captured over all episodes; `frames_written` short of it is a dropped frame.
    pub frames_expected: u64,
    /// Which frames are training labels.
    #[serde(default)]
    pub labelled: Labelled,
}

impl Manifest {
    /// A manifest for a new session.
    pub fn new(renderer: RendererKind, scene_file: &Path, scene_name: &str, pilot: &str) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            width: WIDTH,
            height: HEIGHT,
            fps: crate::vocab::DECISION_HZ,
            renderer,
            scene_file: scene_file.to_owned(),
            scene_name: scene_name.to_owned(),
            pilot: pilot.to_owned(),
            bindings: None,
            classes: Command::ALL
                .iter()
                .map(|c| command_name(*c).to_owned())
                .collect(),
            episodes: Vec::new(),
            frames_written: 0,
            frames_expected: 0,
            labelled: Labelled::Every,
        }
    }
}

/// Why a dataset, or part of it, could not be used. Each variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// A JSON file does not hold what it should.
    #[error("{path}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What was wrong, with line and column.
        message: String,
    },
    /// A row of `labels.csv` is malformed.
    #[error("{path}:{line}: {message}")]
    Record {
        /// The labels file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// `frames.u8` does not hold one whole frame per label row.
    #[error("{path}: {message}")]
    Frames {
        /// The frames file.
        path: PathBuf,
        /// What does not add up.
        message: String,
    },
    /// The output folder already holds something.
    #[error("{0}: dataset folder is not empty; choose another")]
    NotEmpty(PathBuf),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes one recording session.
#[derive(Debug)]
pub struct SessionWriter {
    dir: PathBuf,
    manifest: Manifest,
}

impl SessionWriter {
    /// Creates the session folder (which must not exist or be empty) and its manifest.
    pub fn create(dir: &Path, manifest: Manifest) -> Result<Self, DatasetError> {
        if dir.exists() && fs::read_dir(dir).map_err(io(dir))?.next().is_some() {
            return Err(DatasetError::NotEmpty(dir.to_owned()));
        }
        fs::create_dir_all(dir.join("episodes")).map_err(io(dir))?;
        let writer = Self {
            dir: dir.to_owned(),
            manifest,
        };
        writer.save_manifest()?;
        Ok(writer)
    }

    /// Reopens an interrupted session to go on recording: the episodes that ended cleanly
    /// are kept (their summaries are returned, in order) and the episode that was being
    /// written when the recording stopped, and anything after it, is removed.
    pub fn reopen(dir: &Path) -> Result<(Self, Vec<EpisodeSummary>), DatasetError> {
        let mut manifest: Manifest = read_json(&dir.join("manifest.json"))?;
        let mut done = Vec::new();
        for name in &manifest.episodes {
            let path = dir.join("episodes").join(name).join("episode.json");
            if !path.exists() {
                break;
            }
            done.push(read_json::<EpisodeSummary>(&path)?);
        }
        for name in manifest.episodes.drain(done.len()..) {
            let folder = dir.join("episodes").join(name);
            fs::remove_dir_all(&folder).map_err(io(&folder))?;
        }
        manifest.frames_written = done.iter().map(|e| e.frames).sum();
        manifest.frames_expected = done.iter().map(|e| e.expected_frames).sum();
        let writer = Self {
            dir: dir.to_owned(),
            manifest,
        };
        writer.save_manifest()?;
        Ok((writer, done))
    }

    /// The manifest as written so far.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Starts the next episode's folder.
    pub fn begin_episode(&mut self) -> Result<EpisodeWriter, DatasetError> {
        let name = format!("{:06}", self.manifest.episodes.len());
        let dir = self.dir.join("episodes").join(&name);
        fs::create_dir_all(&dir).map_err(io(&dir))?;
        self.manifest.episodes.push(name);
        self.save_manifest()?;
        let open = |file: &str| {
            let path = dir.join(file);
            OpenOptions::new()
                .create_new(true)
                .append(true)
                .open(&path)
                .map(BufWriter::new)
                .map_err(io(&path))
        };
        let frames = open("frames.u8")?;
        let mut labels = open("labels.csv")?;
        // On disk at once: a recording killed before its first flush keeps a readable header.
        writeln!(labels, "{LABELS_HEADER}")
            .and_then(|_| labels.flush())
            .map_err(io(&dir.join("labels.csv")))?;
        Ok(EpisodeWriter {
            frames,
            labels,
            dir,
            written: 0,
            expected: 0,
        })
    }

    /// Closes an episode that ended cleanly: flushes it, marks it complete and updates the
    /// manifest's counts.
    pub fn end_episode(
        &mut self,
        mut episode: EpisodeWriter,
        summary: impl FnOnce(u64, u64) -> EpisodeSummary,
    ) -> Result<EpisodeSummary, DatasetError> {
        episode.flush()?;
        let summary = summary(episode.written, episode.expected);
        let path = episode.dir.join("episode.json");
        write_json_atomically(&path, &summary)?;
        self.manifest.frames_written += episode.written;
        self.manifest.frames_expected += episode.expected;
        self.save_manifest()?;
        Ok(summary)
    }

    fn save_manifest(&self) -> Result<(), DatasetError> {
        write_json_atomically(&self.dir.join("manifest.json"), &self.manifest)
    }
}

/// Appends one episode's frames and labels.
#[derive(Debug)]
pub struct EpisodeWriter {
    frames: BufWriter<File>,
    labels: BufWriter<File>,
    dir: PathBuf,
    written: u64,
    expected: u64,
}

impl EpisodeWriter {
    /// Appends a frame with its label; flushes once per simulated second.
    pub fn append(&mut self, pixels: &[u8], label: &Label) -> Result<(), DatasetError> {
        assert_eq!(pixels.len(), FRAME_BYTES, "frames are 160×120 gray");
        self.expected += 1;
        let frames_path = self.dir.join("frames.u8");
        self.frames.write_all(pixels).map_err(io(&frames_path))?;
        let labels_path = self.dir.join("labels.csv");
        writeln!(
            self.labels,
            "{},{},{},{},{},{},{},{},{}",
            label.index,
            label.t,
            command_name(label.label),
            command_name(label.executed),
            label.x,
            label.z,
            label.heading,
            label.flown_by.unwrap_or(FlownBy::Pilot).as_str(),
            label.aim.map_or_else(String::new, |a| a.to_string())
        )
        .map_err(io(&labels_path))?;
        self.written += 1;
        if self.written.is_multiple_of(FLUSH_EVERY) {
            self.flush()?;
        }
        Ok(())
    }

    /// Frames written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    /// Counts a frame the camera captured but that could not be written.
    pub fn count_dropped(&mut self) {
        self.expected += 1;
    }

    fn flush(&mut self) -> Result<(), DatasetError> {
        // Frames first: a label row is only ever on disk after its frame.
        self.frames
            .flush()
            .map_err(io(&self.dir.join("frames.u8")))?;
        self.labels
            .flush()
            .map_err(io(&self.dir.join("labels.csv")))
    }
}

fn write_json_atomically(path: &Path, value: &impl Serialize) -> Result<(), DatasetError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| DatasetError::Json {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    let tmp = path.with_extension("json.tmp");
    fs::write(&tmp, text).map_err(io(&tmp))?;
    fs::rename(&tmp, path).map_err(io(path))
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, DatasetError> {
    let text = fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|e| DatasetError::Json {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// One episode as read back: its labels, and its frames on demand (two hours of frames are
/// two gigabytes).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeData {
    /// Folder name.
    pub name: String,
    /// The summary, present only for episodes that ended cleanly.
    pub summary: Option<EpisodeSummary>,
    /// One per frame.
    pub labels: Vec<Label>,
    frames_path: PathBuf,
}

impl EpisodeData {
    /// True when the episode ended cleanly.
    pub fn is_complete(&self) -> bool {
        self.summary.is_some()
    }

    /// The `labels.len()` frames, [`FRAME_BYTES`] each, read from `frames.u8`.
    pub fn frames(&self) -> Result<Vec<u8>, DatasetError> {
        if self.labels.is_empty() {
            // An episode killed before its first frame may have no frames file.
            return Ok(Vec::new());
        }
        let mut frames = fs::read(&self.frames_path).map_err(io(&self.frames_path))?;
        let wanted = self.labels.len() * FRAME_BYTES;
        if frames.len() < wanted {
            return Err(DatasetError::Frames {
                path: self.frames_path.clone(),
                message: format!("shrank to {} bytes since it was opened", frames.len()),
            });
        }
        frames.truncate(wanted);
        Ok(frames)
    }
}

/// A dataset read back: the readable episodes and what was wrong with the others.
#[derive(Debug)]
pub struct Dataset {
    /// The session's manifest.
    pub manifest: Manifest,
    /// Episodes that could be read, complete or not, in recording order.
    pub episodes: Vec<EpisodeData>,
    /// One error per episode that could not be read.
    pub problems: Vec<DatasetError>,
}

impl Dataset {
    /// What `record --stats` prints about the session in `dir`: its scene, pilot and
    /// camera, its episodes and frames, the class balance, the label runs and the
    /// unreadable episodes.
    pub fn stats(&self, dir: &Path) -> String {
        use std::fmt::Write as _;
        let complete = self.episodes.iter().filter(|e| e.is_complete()).count();
        let frames: usize = self.episodes.iter().map(|e| e.labels.len()).sum();
        let m = &self.manifest;
        let mut text = format!(
            "{}: scene {} ({}), pilot {}, renderer {}, {}×{} at {} fps\n",
            dir.display(),
            m.scene_name,
            m.scene_file.display(),
            m.pilot,
            m.renderer.as_str(),
            m.width,
            m.height,
            m.fps
        );
        let _ = writeln!(
            text,
            "episodes: {} readable ({complete} complete), {} unreadable; frames: {frames} ({:.1} min); dropped: {}",
            self.episodes.len(),
            self.problems.len(),
            frames as f64 / m.fps as f64 / 60.0,
            m.frames_expected.saturating_sub(m.frames_written)
        );
        text += &self.takeover_line();
        text += "class balance:\n";
        for (command, n) in Command::ALL.iter().zip(self.class_counts()) {
            let _ = writeln!(
                text,
                "  {:<9} {n:>8}  {:>5.1}%",
                command_name(*command),
                100.0 * n as f64 / frames.max(1) as f64
            );
        }
        text += "label runs (consecutive frames with one label):\n";
        for (command, lengths) in Command::ALL.iter().zip(&label_runs(&self.episodes)) {
            let n = lengths.len().max(1) as f64;
            let mean = lengths.iter().sum::<usize>() as f64 / n;
            let single = lengths.iter().filter(|&&l| l == 1).count() as f64 / n;
            let _ = writeln!(
                text,
                "  {:<9} {:>6} runs, mean {mean:>5.2} frames, {:>5.1}% one frame long",
                command_name(*command),
                lengths.len(),
                100.0 * single
            );
        }
        for problem in &self.problems {
            let _ = writeln!(text, "unreadable: {problem}");
        }
        text
    }

    /// `record --stats`'s line on the takeovers and which frames are labels.
    fn takeover_line(&self) -> String {
        let (count, taken) = self.episodes.iter().fold((0, 0), |(n, f), e| {
            let (en, ef) = takeovers(&e.labels);
            (n + en, f + ef)
        });
        let labels = match self.manifest.labelled {
            Labelled::Every => "every frame labelled",
            Labelled::Takeovers => "the only labels (human-gated)",
        };
        format!("takeovers: {count}, {taken} frames, {labels}\n")
    }

    /// Reads a session folder. A missing or corrupt manifest is an error; a bad episode is
    /// listed in `problems` and the rest stay readable. An episode cut short by a crash is
    /// read up to its last whole frame that has a label, and is not complete.
    ///
    /// ```no_run
    /// use kestrel::dataset::Dataset;
    ///
    /// // A session recorded with `record --headless --out data/teacher-60m`.
    /// let data = Dataset::open("data/teacher-60m".as_ref())?;
    /// for episode in &data.episodes {
    ///     let frames = episode.frames()?; // 160 × 120 gray levels per label, back to back
    ///     for label in &episode.labels {
    ///         println!("frame {} at {:.2} s: {:?}", label.index, label.t, label.label);
    ///     }
    ///     assert_eq!(frames.len(), episode.labels.len() * 160 * 120);
    /// }
    /// # Ok::<(), kestrel::dataset::DatasetError>(())
    /// ```
    pub fn open(dir: &Path) -> Result<Self, DatasetError> {
        let manifest: Manifest = read_json(&dir.join("manifest.json"))?;
        let mut episodes = Vec::new();
        let mut problems = Vec::new();
        for name in &manifest.episodes {
            match read_episode(&dir.join("episodes").join(name), name) {
                Ok(e) => episodes.push(e),
                Err(e) => problems.push(e),
            }
        }
        Ok(Self {
            manifest,
            episodes,
            problems,
        })
    }

    /// Frames per label over all readable episodes, in [`Command::ALL`] order.
    pub fn class_counts(&self) -> [usize; 3] {
        let mut counts = [0; 3];
        for label in self.episodes.iter().flat_map(|e| &e.labels) {
            counts[label.label.index()] += 1;
        }
        counts
    }
}

/// The takeovers in one episode's `labels` (runs of frames flown by
/// [`FlownBy::Takeover`]) and the frames they hold.
pub fn takeovers(labels: &[Label]) -> (usize, usize) {
    labels
        .chunk_by(|a, b| a.flown_by == b.flown_by)
        .filter(|run| run[0].flown_by == Some(FlownBy::Takeover))
        .fold((0, 0), |(count, frames), run| {
            (count + 1, frames + run.len())
        })
}

/// Lengths of the runs of consecutive equal labels within episodes, per class in
/// [`Command::ALL`] order: how long the pilot holds each command, in frames.
pub fn label_runs(episodes: &[EpisodeData]) -> [Vec<usize>; 3] {
    let mut runs: [Vec<usize>; 3] = Default::default();
    for episode in episodes {
        for run in episode.labels.chunk_by(|a, b| a.label == b.label) {
            let class = run[0].label.index();
            runs[class].push(run.len());
        }
    }
    runs
}

/// One-hot vector of a label, in [`Command::ALL`] order.
pub fn one_hot(command: Command) -> [f32; 3] {
    let mut v = [0.0; 3];
    v[command.index()] = 1.0;
    v
}

/// The whole frames in `frames_path`; in a finished episode (`finished`) they must be
/// exactly its `labels` rows.
fn whole_frames(frames_path: &Path, labels: usize, finished: bool) -> Result<usize, DatasetError> {
    let bytes = fs::metadata(frames_path).map_err(io(frames_path))?.len() as usize;
    let whole = bytes / FRAME_BYTES;
    if finished && (whole != labels || !bytes.is_multiple_of(FRAME_BYTES)) {
        return Err(DatasetError::Frames {
            path: frames_path.to_owned(),
            message: format!(
                "holds {bytes} bytes = {whole} frames and {} extra bytes, but labels.csv has {labels} rows",
                bytes % FRAME_BYTES,
            ),
        });
    }
    Ok(whole)
}

/// The fields per row that a `labels.csv` header announces: 9 (today's), 8 (version 2's,
/// without `aim`), 7 (version 1's, without `flown_by` either), or `None` for another header.
fn label_columns(header: Option<&str>) -> Option<usize> {
    match header.map(str::trim_end) {
        Some(LABELS_HEADER) => Some(9),
        Some(LABELS_HEADER_V2) => Some(8),
        Some(LABELS_HEADER_V1) => Some(7),
        _ => None,
    }
}

/// One row of `labels.csv` (its fields), which must be frame `expected`; `bad` makes the
/// error naming the row.
fn parse_label(
    fields: &[&str],
    expected: usize,
    bad: &dyn Fn(String) -> DatasetError,
) -> Result<Label, DatasetError> {
    let number = |k: usize, what: &str| -> Result<f64, DatasetError> {
        fields[k]
            .parse::<f64>()
            .map_err(|_| bad(format!("{what}: `{}` is not a number", fields[k])))
    };
    let command = |k: usize, what: &str| {
        parse_command(fields[k]).ok_or_else(|| {
            bad(format!(
                "{what}: `{}` is not left, straight or right",
                fields[k]
            ))
        })
    };
    let index = fields[0]
        .parse::<u64>()
        .map_err(|_| bad(format!("index: `{}` is not a frame number", fields[0])))?;
    if index != expected as u64 {
        return Err(bad(format!(
            "index {index} out of order, expected {expected}"
        )));
    }
    let (t, label, executed) = (
        number(1, "t")?,
        command(2, "label")?,
        command(3, "executed")?,
    );
    let (x, z, heading) = (number(4, "x")?, number(5, "z")?, number(6, "heading")?);
    let flown_by = match fields.get(7) {
        None => None,
        Some(text) => Some(
            FlownBy::ALL
                .into_iter()
                .find(|f| f.as_str() == *text)
                .ok_or_else(|| {
                    bad(format!(
                        "flown_by: `{text}` is not pilot, perturbation, student or takeover"
                    ))
                })?,
        ),
    };
    let aim = match fields.get(8) {
        None | Some(&"") => None,
        Some(_) => match number(8, "aim")? {
            a if a.is_finite() => Some(a as f32),
            a => return Err(bad(format!("aim: {a} is not a finite angle"))),
        },
    };
    Ok(Label {
        index,
        t,
        label,
        executed,
        x: x as f32,
        z: z as f32,
        heading: heading as f32,
        flown_by,
        aim,
    })
}

fn read_episode(dir: &Path, name: &str) -> Result<EpisodeData, DatasetError> {
    let summary_path = dir.join("episode.json");
    let summary = summary_path
        .exists()
        .then(|| read_json::<EpisodeSummary>(&summary_path))
        .transpose()?;
    let labels_path = dir.join("labels.csv");
    let frames_path = dir.join("frames.u8");
    let in_flight = summary.is_none();
    let text = match fs::read_to_string(&labels_path) {
        Err(e) if in_flight && e.kind() == std::io::ErrorKind::NotFound => String::new(),
        read => read.map_err(io(&labels_path))?,
    };
    let labels = if in_flight && !text.contains('\n') && LABELS_HEADER.starts_with(&text) {
        // Killed between creating the folder and writing the header: no frame yet.
        Vec::new()
    } else {
        let mut labels = parse_labels(&text, &labels_path, in_flight)?;
        let whole = whole_frames(&frames_path, labels.len(), !in_flight)?;
        // A crash can leave a frame without its label row, or a partial frame: keep the pairs.
        labels.truncate(whole.min(labels.len()));
        labels
    };
    Ok(EpisodeData {
        name: name.to_owned(),
        summary,
        labels,
        frames_path,
    })
}

/// The rows of `labels.csv` (its `text`, read from `path`); in an episode still `in_flight`
/// a last row without its newline is one the process died writing, and is left out.
fn parse_labels(text: &str, path: &Path, in_flight: bool) -> Result<Vec<Label>, DatasetError> {
    let bad = |line: usize, message: String| DatasetError::Record {
        path: path.to_owned(),
        line,
        message,
    };
    let mut lines = text.split_inclusive('\n').enumerate();
    let columns = label_columns(lines.next().map(|(_, header)| header)).ok_or_else(|| {
        bad(
            1,
            format!(
                "expected the header `{LABELS_HEADER}` (or version 2's `{LABELS_HEADER_V2}`, or version 1's `{LABELS_HEADER_V1}`)"
            ),
        )
    })?;
    let mut labels = Vec::new();
    for (i, raw) in lines {
        if !raw.ends_with('\n') && in_flight {
            break;
        }
        let line = i + 1;
        let fields: Vec<&str> = raw.trim_end().split(',').collect();
        if fields.len() != columns {
            return Err(bad(
                line,
                format!("expected {columns} fields, found {}", fields.len()),
            ));
        }
        labels.push(parse_label(&fields, labels.len(), &|message| {
            bad(line, message)
        })?);
    }
    Ok(labels)
}
