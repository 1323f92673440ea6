//! A trained run as a [`Policy`]: the camera's last frames in, a command out, chosen from
//! the network's probabilities as its [`Act`] rule says.
//!
//! A run folder holds one network (`config.json`, `model.bpk`) or names several in
//! `ensemble.json` (`{"members": ["a", "b"]}`, folders relative to it, each a run of the same
//! config): an ensemble acts on the mean of its networks' probabilities. With the
//! [`View::Mirror`] view each network is also asked about the mirror image of what the camera
//! sees, and that answer, left and right swapped back, joins the mean.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;

use super::data::{ClipBatcher, DataError, Recordings, mirror_frames, mirror_label, shrink};
pub use super::eval::View;
use super::eval::{evaluate, mean_logits, softmax};
use super::explain::{Explanation, Question, explain, explain_all, input_clip};
use super::kernels::{Kernels, kernels};
use super::model::{Compass, ModelConfig, ModelKind, Net, Stream, yaw_rate};
use crate::policy::{CameraSpec, Observation, Policy, explained};
use crate::vocab::{Command, Confusion, Frame};

/// Why a run folder cannot fly.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A file is missing or unreadable.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The run holds another kind of network than asked for.
    #[error("{path}: this run is a `{found}` model, not `{wanted}`; use --policy {found}:{dir}")]
    Kind {
        /// config.json.
        path: PathBuf,
        /// Kind asked for.
        wanted: &'static str,
        /// Kind in the file.
        found: &'static str,
        /// The run folder.
        dir: String,
    },
}

/// How a learned policy turns the network's three probabilities into a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Act {
    /// The most probable command. A network that gives a turn 30 % never turns. The default:
    /// it won in closed loop (BENCHMARKS.md compares the three).
    #[default]
    ArgMax,
    /// A seeded draw from the probabilities.
    Sample,
    /// Sigma-delta: adds p(left) − p(right) to an accumulator each tick and issues a turn
    /// when it reaches half a pulse, taking one pulse off, so the mean turn rate follows the
    /// predicted one deterministically.
    Accumulate,
}

impl Act {
    /// Parses `argmax`, `sample` or `accumulate`.
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "argmax" => Ok(Act::ArgMax),
            "sample" => Ok(Act::Sample),
            "accumulate" => Ok(Act::Accumulate),
            other => Err(format!(
                "unknown act `{other}`: use argmax, sample or accumulate"
            )),
        }
    }
}

/// An [`Act`] rule with its state over one flight.
#[derive(Debug, Clone)]
pub struct Actor {
    act: Act,
    accumulator: f32,
    rng: rand_chacha::ChaCha8Rng,
}

impl Actor {
    /// A fresh rule: empty accumulator, the sampler's fixed seed.
    pub fn new(act: Act) -> Self {
        Self {
            act,
            accumulator: 0.0,
            rng: rand::SeedableRng::seed_from_u64(0x5A3_91E),
        }
    }

    /// The command for one tick's probabilities (left, straight, right).
    pub fn choose(&mut self, p: [f32; 3]) -> Command {
        let index = match self.act {
            Act::ArgMax => (0..3)
                .max_by(|&a, &b| p[a].total_cmp(&p[b]))
                .expect("three probabilities"),
            Act::Sample => {
                let u: f32 = rand::Rng::random(&mut self.rng);
                if u < p[0] {
                    0
                } else if u < p[0] + p[1] {
                    1
                } else {
                    2
                }
            }
            Act::Accumulate => {
                self.accumulator += p[0] - p[2];
                if self.accumulator >= 0.5 {
                    self.accumulator -= 1.0;
                    0
                } else if self.accumulator <= -0.5 {
                    self.accumulator += 1.0;
                    2
                } else {
                    1
                }
            }
        };
        Command::ALL[index]
    }
}

/// A trained network, or an ensemble of networks of one config, loaded for inference on the
/// backend `--backend` chose ([`crate::learn::backend::device`]; the CPU unless it chose
/// another).
#[derive(Debug)]
pub struct LearnedPolicy {
    config: ModelConfig,
    members: Vec<Member>,
    /// What each network is asked about: the frames, and with [`View::Mirror`] their mirror
    /// image too, in one batch.
    view: View,
    device: Device,
    actor: Actor,
    gyro: Gyro,
    /// The probabilities of the last decision.
    last: Option<[f32; 3]>,
    /// Decisions asked about and not yet explained (`trials --explain`).
    pending: Vec<Question>,
    /// Decisions of the last [`explained::TAIL_S`] asked about only if they end a failed
    /// flight.
    tail: std::collections::VecDeque<Question>,
}

/// Decisions explained together (one forward and backward pass). Small enough that a
/// batch's tensors stay under glibc's largest mmap threshold, so that with
/// [`super::keep_freed_memory`] (`trials --explain` calls it) they reuse the heap instead of
/// faulting in fresh pages: 20 took 2.3 s of system time on the default job where 50 took 9.4,
/// and 5 % less wall time (BENCHMARKS.md, "What `--explain` costs").
const EXPLAIN_BATCH: usize = 20;

/// The yaw rate in flight, from the headings of consecutive frames as training computes it
/// from a recording ([`EpisodeFrames::compass`](super::data::EpisodeFrames::compass)).
#[derive(Debug, Default)]
struct Gyro {
    /// The newest frame's index and the compass read at it.
    last: Option<(u64, Compass)>,
}

impl Gyro {
    /// The compass at frame `index` with heading `heading`: the yaw rate since the previous
    /// frame, 0 at a new episode's first frame or after a gap. Asked again about the same
    /// frame, the same answer.
    fn read(&mut self, index: u64, heading: f32) -> Compass {
        let yaw_rate = match self.last {
            Some((i, compass)) if i == index => return compass,
            Some((i, previous)) if i + 1 == index => yaw_rate(previous.heading, heading),
            _ => 0.0,
        };
        let compass = Compass { heading, yaw_rate };
        self.last = Some((index, compass));
        compass
    }
}

/// One network of a policy, with its stream in flight.
#[derive(Debug)]
struct Member {
    net: Net,
    /// One stream per residue of the frame index modulo the clip's frame stride (one for
    /// consecutive frames): stream r is fed the frames r, r + stride, ….
    streaming: Vec<Option<Streaming>>,
}

/// `ensemble.json`: the member runs, folders relative to the file's.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct EnsembleFile {
    members: Vec<PathBuf>,
}

/// A causal 3D-CNN's state in flight: the index of the newest frame fed, the layers'
/// newest time steps (of the clip's frames, [`ModelConfig::frame_stride`] apart), and that
/// frame's trunk output ([`Net::trunk`]), one row per view.
#[derive(Debug)]
struct Streaming {
    newest: u64,
    stream: Stream,
    trunk: Vec<f32>,
}

impl LearnedPolicy {
    /// Loads `dir/config.json` and `dir/model.bpk`, or the members `dir/ensemble.json`
    /// names; `kind` must match the config.
    pub fn load(dir: &Path, kind: ModelKind) -> Result<Self, RunError> {
        Self::read(dir, Some(kind))
    }

    /// Loads a run or an ensemble as [`Self::load`] does, whatever network it holds.
    pub fn open(dir: &Path) -> Result<Self, RunError> {
        Self::read(dir, None)
    }

    fn read(dir: &Path, kind: Option<ModelKind>) -> Result<Self, RunError> {
        let device = crate::learn::backend::device();
        // A shipped model's repository path, read from its files where they exist (at the
        // repository's root) and from the binary elsewhere.
        let dir = crate::shipped::model(dir).map_or(dir, |m| Path::new(m.dir));
        let shipped = crate::shipped::model(dir);
        let ensemble = dir.join("ensemble.json");
        let ensemble = match shipped {
            Some(m) => m.ensemble.map(|text| (ensemble, Ok(text.to_owned()))),
            None => ensemble
                .exists()
                .then(|| (ensemble.clone(), std::fs::read_to_string(&ensemble))),
        };
        let (config, nets) = if let Some((path, text)) = ensemble {
            read_ensemble(&path, text, kind, &device)?
        } else {
            let (config, net) = read_network(dir, kind, &device)?;
            (config, vec![net])
        };
        let members = nets
            .into_iter()
            .map(|net| Member {
                net,
                streaming: (0..config.frame_stride).map(|_| None).collect(),
            })
            .collect();
        Ok(Self {
            config,
            members,
            view: View::Plain,
            device,
            actor: Actor::new(Act::default()),
            gyro: Gyro::default(),
            last: None,
            pending: Vec::new(),
            tail: std::collections::VecDeque::new(),
        })
    }

    /// Its networks: one, or an ensemble's members.
    pub fn networks(&self) -> Vec<&Net> {
        self.members.iter().map(|m| &m.net).collect()
    }

    /// How many networks decide together (1 unless the run is an ensemble).
    pub fn members(&self) -> usize {
        self.members.len()
    }

    /// The same policy asking its networks about `view`.
    pub fn with_view(mut self, view: View) -> Self {
        self.view = view;
        for m in &mut self.members {
            m.streaming.fill_with(|| None);
        }
        self
    }

    /// The view the policy asks about.
    pub fn view(&self) -> View {
        self.view
    }

    /// How many questions each network answers per decision: the plain view, and the
    /// mirror's too with [`View::Mirror`].
    fn views(&self) -> usize {
        match self.view {
            View::Plain => 1,
            View::Mirror => 2,
        }
    }

    /// Classifies the clip ending at every labelled frame of `sessions` (at most
    /// `max_clips`, spread evenly; 0 = all) as training's evaluation does: frames shrunk to
    /// the network's input, clips padded alike, arg-max (of the mean probability of an
    /// ensemble or of the mirror view). Meant for sessions no training saw
    /// (a fresh `record --seed`): every episode is held out. Sessions from another renderer
    /// or camera size than the network's are an error naming the session.
    pub fn evaluate(
        &self,
        sessions: &[PathBuf],
        max_clips: usize,
    ) -> Result<(Confusion, usize), DataError> {
        let c = &self.config;
        let recordings = Recordings::load(sessions, c.downsample)?;
        if (
            recordings.renderer,
            recordings.camera_width,
            recordings.camera_height,
        ) != (c.renderer, c.camera_width, c.camera_height)
        {
            return Err(DataError::Unusable {
                path: sessions[0].clone(),
                message: format!(
                    "frames are {}×{} from the {} renderer; the network was trained on {}×{} \
                     from {}",
                    recordings.camera_width,
                    recordings.camera_height,
                    recordings.renderer.as_str(),
                    c.camera_width,
                    c.camera_height,
                    c.renderer.as_str()
                ),
            });
        }
        let episodes = recordings.episodes.len();
        let (all, _) = recordings.split_frames(1.0, c.clip_shape(), 0);
        let batcher = ClipBatcher::new(c);
        let confusion = evaluate(
            &self.networks(),
            self.view(),
            &all,
            batcher,
            max_clips,
            &self.device,
        );
        Ok((confusion, episodes))
    }

    /// The same policy acting by `act`.
    pub fn with_act(mut self, act: Act) -> Self {
        self.actor = Actor::new(act);
        self
    }

    /// The loaded config.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Logits for one clip of camera frames (each `camera_width × camera_height`, oldest
    /// first, fewer than the clip length padded with the oldest) and the drone's compass at
    /// the newest (read only by networks trained with it: a heading alone reads as not
    /// turning). An ensemble's are the logarithms of its members' mean probabilities
    /// (softmax gives that mean back), and so are those of the mirror view.
    pub fn logits(&self, frames: &[&[u8]], heading: impl Into<Compass>) -> [f32; 3] {
        let heading = heading.into();
        let each: Vec<Vec<[f32; 3]>> = self
            .members
            .iter()
            .map(|m| self.member_logits(&m.net, self.frame_trunk(m, frames), heading))
            .collect();
        self.mean_of(each)
    }

    /// The mean of every member's answers (each member's, one per view): the members' plain
    /// answers first, then their mirrored ones.
    fn mean_of(&self, each: Vec<Vec<[f32; 3]>>) -> [f32; 3] {
        mean_logits((0..self.views()).flat_map(|v| each.iter().map(move |m| m[v])))
    }

    /// Explains `questions` in one batch, as this policy decides.
    fn explain_questions(&self, questions: &[Question]) -> Vec<Explanation> {
        explain_all(
            &self.networks(),
            self.view(),
            &self.config,
            questions,
            &self.device,
        )
    }

    /// Explains the decision on the clip ending at the newest of `frames` with the compass
    /// `heading`, as [`Self::logits`] takes them: its probabilities and the saliency of
    /// `command`, or of the most probable command when `None` ([`explain`]).
    pub fn explain(
        &self,
        frames: &[&[u8]],
        heading: impl Into<Compass>,
        command: Option<Command>,
    ) -> Explanation {
        explain(
            &self.networks(),
            self.view(),
            &self.config,
            frames,
            heading.into(),
            command,
            &self.device,
        )
    }

    /// The network input of camera frames (oldest first) in every view: shrunk as they are,
    /// then (with [`View::Mirror`]) in a mirror, back to back.
    fn input<'a>(&self, frames: impl Iterator<Item = &'a [u8]>) -> Vec<u8> {
        let c = &self.config;
        let mut pixels: Vec<u8> = frames
            .flat_map(|f| shrink(f, c.camera_width, c.camera_height, c.downsample))
            .collect();
        if self.view == View::Mirror {
            let mirrored = mirror_frames(&pixels, c.width());
            pixels.extend(mirrored);
        }
        pixels
    }

    /// The trunk output ([`Net::trunk`]) of `member` on the clip ending at the newest of
    /// `frames`: one row per view.
    fn frame_trunk(&self, member: &Member, frames: &[&[u8]]) -> Vec<f32> {
        let c = &self.config;
        let clip = c.clip_shape().indices(frames.len() - 1).map(|f| frames[f]);
        let input = ClipBatcher::new(c).frames(&self.input(clip), &self.device);
        member
            .net
            .trunk(input)
            .into_data()
            .try_to_vec()
            .expect("trunk outputs are f32")
    }

    /// The logits of the clip ending at the newest of `history` (oldest first) and the
    /// compass `heading`, as [`Self::logits`] gives them. A causal 3D-CNN streams: when the
    /// newest frame follows the last one its stream was fed (one stream per residue of the
    /// frame index modulo the frame stride), only its time step is computed; at a new
    /// episode (or a gap) the stream restarts from the padded clip. Other networks, and
    /// `--kernels burn`, run the whole clip.
    pub fn flight_logits(&mut self, history: &[&Frame], heading: impl Into<Compass>) -> [f32; 3] {
        let heading = heading.into();
        let mut members = std::mem::take(&mut self.members);
        let each: Vec<Vec<[f32; 3]>> = members
            .iter_mut()
            .map(|m| {
                let trunk = self.frame_flight_trunk(m, history);
                self.member_logits(&m.net, trunk, heading)
            })
            .collect();
        self.members = members;
        self.mean_of(each)
    }

    /// A network's logits, one per view, from its trunk output (one row per view) and the
    /// compass, in the camera's world: the mirror view reads the mirrored compass, and its
    /// left and right swap back.
    fn member_logits(&self, net: &Net, trunk: Vec<f32>, heading: Compass) -> Vec<[f32; 3]> {
        let compasses = [heading, heading.mirrored()];
        let logits = self.head(net, trunk, &compasses[..self.views()]);
        let mut each: Vec<[f32; 3]> = logits.chunks_exact(3).map(|v| [v[0], v[1], v[2]]).collect();
        if let Some(mirrored) = each.get_mut(1) {
            *mirrored = std::array::from_fn(|k| mirrored[mirror_label(k)]);
        }
        each
    }

    /// The logits of trunk outputs (one row per compass) and the compasses, computed as
    /// [`Net::logits`] does; a network with neither a heading input nor a hidden layer has
    /// them already.
    fn head(&self, net: &Net, trunk: Vec<f32>, compasses: &[Compass]) -> Vec<f32> {
        if !self.config.reads_heading && self.config.hidden == 0 {
            return trunk;
        }
        let features = ClipBatcher::new(&self.config).compass_features(compasses, &self.device);
        let shape = [compasses.len(), trunk.len() / compasses.len()];
        let trunk = Tensor::<2>::from_data(TensorData::new(trunk, shape), &self.device);
        net.head(trunk, features)
            .into_data()
            .try_to_vec()
            .expect("logits are f32")
    }

    fn frame_flight_trunk(&self, member: &mut Member, history: &[&Frame]) -> Vec<f32> {
        let Net::CausalCnn3d(net) = &member.net else {
            return self.frame_trunk(member, &pixels_of(history));
        };
        if kernels() == Kernels::Burn {
            return self.frame_trunk(member, &pixels_of(history));
        }
        let newest = history.last().expect("a frame to decide on").index;
        let c = &self.config;
        // One frame in every view: `[views, 1, height, width]`.
        let frame = |f: &Frame| {
            ClipBatcher {
                frames_used: 1,
                ..ClipBatcher::new(c)
            }
            .frames(&self.input([f.pixels.as_slice()].into_iter()), &self.device)
        };
        let stride = c.frame_stride as u64;
        let streaming = &mut member.streaming[(newest % stride) as usize];
        match streaming {
            Some(s) if s.newest == newest => s.trunk.clone(),
            Some(s) if s.newest + stride == newest => {
                let trunk = net.step(&mut s.stream, frame(history[history.len() - 1]));
                s.newest = newest;
                s.trunk = trunk.expect("a full stream decides at every frame");
                s.trunk.clone()
            }
            _ => {
                let mut stream = net.stream();
                let mut trunk = None;
                for f in c.clip_shape().indices(history.len() - 1) {
                    trunk = net.step(&mut stream, frame(history[f]));
                }
                let trunk = trunk.expect("a clip's worth of frames fills the stream");
                *streaming = Some(Streaming {
                    newest,
                    stream,
                    trunk: trunk.clone(),
                });
                trunk
            }
        }
    }
}

/// The sizes and times of a run folder's `config.json` and `model.bpk` (none if missing).
type Stamp = [Option<(u64, std::time::SystemTime)>; 2];

/// Networks read in this process, by folder and device, with the [`Stamp`] they were read
/// at. A trial job builds its policy again for every trial, and reading the same weights
/// again cost a trial of the bundled 3D-CNN about 15 ms; a folder whose files changed since
/// is read again.
static READ: std::sync::Mutex<Vec<(PathBuf, String, Stamp, ModelConfig, Net)>> =
    std::sync::Mutex::new(Vec::new());

/// Reads `dir/config.json` and `dir/model.bpk` ([`READ`] keeps what it read); `kind`, when
/// given, must match the config.
fn read_network(
    dir: &Path,
    kind: Option<ModelKind>,
    device: &Device,
) -> Result<(ModelConfig, Net), RunError> {
    let stamp = ["config.json", "model.bpk"].map(|name| {
        let meta = std::fs::metadata(dir.join(name)).ok()?;
        Some((meta.len(), meta.modified().ok()?))
    });
    let on = format!("{device:?}");
    let mut read = READ.lock().unwrap_or_else(|e| e.into_inner());
    let cached = read
        .iter()
        .find(|(d, o, s, ..)| d == dir && *o == on && *s == stamp);
    let (config, net) = match cached {
        Some((.., config, net)) => (config.clone(), net.clone()),
        None => {
            let (config, net) = read_network_files(dir, device)?;
            read.retain(|(d, o, ..)| !(d == dir && *o == on));
            read.push((dir.to_owned(), on, stamp, config.clone(), net.clone()));
            (config, net)
        }
    };
    if let Some(kind) = kind.filter(|&k| k != config.kind) {
        return Err(RunError::Kind {
            path: dir.join("config.json"),
            wanted: kind.as_str(),
            found: config.kind.as_str(),
            dir: dir.display().to_string(),
        });
    }
    Ok((config, net))
}

/// [`read_network`]'s reading of the files, whatever network they hold.
fn read_network_files(dir: &Path, device: &Device) -> Result<(ModelConfig, Net), RunError> {
    let shipped = crate::shipped::network(dir);
    let path = dir.join("config.json");
    if shipped.is_none() && !dir.is_dir() {
        return Err(RunError::File {
            path: dir.to_owned(),
            message: format!(
                "no such run folder (train one with `train --out DIR`), and no shipped model of \
                 that name (shipped: {})",
                crate::shipped::model_names()
            ),
        });
    }
    let config = match shipped {
        Some(m) => ModelConfig::parse(m.config),
        None => ModelConfig::read(&path),
    }
    .map_err(|message| RunError::File { path, message })?;
    let weights = dir.join("model.bpk");
    let net = config.init(device);
    let net = match shipped {
        Some(m) => ModuleRecord::from_bytes(Bytes::from_bytes_vec(m.weights.to_vec()))
            .and_then(|record| net.try_load_record(record)),
        None => net.try_load_file(&weights),
    }
    .map_err(|e| RunError::File {
        path: weights,
        message: format!("does not match config.json ({}): {e}", config.kind.as_str()),
    })?;
    Ok((config, net))
}

/// Reads the members the `ensemble.json` at `path` (of text `text`, read from it or shipped)
/// names: run folders relative to it, each of `kind` when given and all of the first one's
/// config.
fn read_ensemble(
    path: &Path,
    text: std::io::Result<String>,
    kind: Option<ModelKind>,
    device: &Device,
) -> Result<(ModelConfig, Vec<Net>), RunError> {
    let file = |message: String| RunError::File {
        path: path.to_owned(),
        message,
    };
    let text = text.map_err(|e| file(e.to_string()))?;
    let list: EnsembleFile = serde_json::from_str(&text).map_err(|e| file(e.to_string()))?;
    let dir = path.parent().expect("a file in a folder");
    let mut config: Option<ModelConfig> = None;
    let mut nets = Vec::new();
    for member in &list.members {
        let member_dir = dir.join(member);
        if member_dir.join("ensemble.json").exists() {
            return Err(file(format!(
                "member {} is an ensemble itself: name its members instead",
                member.display()
            )));
        }
        let (c, net) = read_network(&member_dir, kind, device)?;
        if let Some(first) = &config
            && !same_input(first, &c)
        {
            return Err(RunError::File {
                path: member_dir.join("config.json"),
                message: format!(
                    "differs from the first member's ({}): an ensemble's networks must be \
                     built and fed alike",
                    list.members[0].display()
                ),
            });
        }
        config.get_or_insert(c);
        nets.push(net);
    }
    let config = config.ok_or_else(|| file("`members` names no run".into()))?;
    Ok((config, nets))
}

/// Whether two configs build the same network and read the same input.
fn same_input(a: &ModelConfig, b: &ModelConfig) -> bool {
    serde_json::to_value(a).ok() == serde_json::to_value(b).ok()
}

fn pixels_of<'a>(history: &[&'a Frame]) -> Vec<&'a [u8]> {
    history.iter().map(|f| f.pixels.as_slice()).collect()
}

impl Policy for LearnedPolicy {
    fn decide(&mut self, observation: &Observation) -> Command {
        let history: Vec<&Frame> = observation.frames.frames().collect();
        if history.is_empty() {
            return Command::Straight;
        }
        let newest = history.last().expect("not empty").index;
        let compass = self.gyro.read(newest, observation.compass);
        let p = softmax(self.flight_logits(&history, compass));
        self.last = Some(p);
        self.actor.choose(p)
    }

    fn probabilities(&self) -> Option<[f32; 3]> {
        self.last
    }

    fn explain_decision(
        &mut self,
        observation: &Observation,
        command: Command,
        if_last: bool,
    ) -> Vec<Explanation> {
        let history: Vec<&Frame> = observation.frames.frames().collect();
        let Some(newest) = history.last() else {
            return Vec::new();
        };
        let compass = self.gyro.read(newest.index, observation.compass);
        let question = Question {
            clip: input_clip(&self.config, &pixels_of(&history)),
            compass,
            command: Some(command),
            time_s: observation.time_s,
        };
        let now = question.time_s;
        if if_last {
            self.tail.push_back(question);
        } else {
            self.pending.push(question);
        }
        while self
            .tail
            .front()
            .is_some_and(|q| q.time_s < now - explained::TAIL_S)
        {
            self.tail.pop_front();
        }
        if self.pending.len() < EXPLAIN_BATCH {
            return Vec::new();
        }
        let questions = std::mem::take(&mut self.pending);
        self.explain_questions(&questions)
    }

    fn finish_explaining(&mut self, failed: bool) -> Vec<Explanation> {
        let mut questions = std::mem::take(&mut self.pending);
        let tail = std::mem::take(&mut self.tail);
        if failed {
            questions.extend(tail);
        }
        questions.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
        self.explain_questions(&questions)
    }

    fn check_camera(&self, camera: &CameraSpec) -> Result<(), String> {
        let c = &self.config;
        let Some(renderer) = camera.renderer else {
            return Err("a learned policy needs the camera: use --renderer cpu".into());
        };
        let mut problems = Vec::new();
        if renderer != c.renderer {
            problems.push(format!(
                "trained on {} frames, the trial's camera uses the {} renderer",
                c.renderer.as_str(),
                renderer.as_str()
            ));
        }
        if (camera.width, camera.height) != (c.camera_width, c.camera_height) {
            problems.push(format!(
                "trained on {}×{} frames, the camera gives {}×{}",
                c.camera_width, c.camera_height, camera.width, camera.height
            ));
        }
        let span = c.clip_shape().span();
        if camera.history < span {
            problems.push(format!(
                "reads clips spanning {span} frames, the camera keeps {} frames",
                camera.history
            ));
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems.join("; "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::data::EpisodeFrames;

    #[test]
    fn flight_reads_the_yaw_rate_as_training_computes_it_from_the_recording() {
        let headings = vec![0.1, 0.15, 0.12, 3.1, -3.1, -3.0];
        let recorded = EpisodeFrames {
            frames: Vec::new(),
            labels: vec![1; headings.len()],
            headings: headings.clone(),
            aims: vec![None; headings.len()],
            targets: vec![true; headings.len()],
            key: String::new(),
            origin: String::new(),
        };
        let mut gyro = Gyro::default();
        for (f, &h) in headings.iter().enumerate() {
            let flown = gyro.read(f as u64, h);
            assert_eq!(flown, recorded.compass(f), "frame {f}");
            assert_eq!(gyro.read(f as u64, h), flown, "frame {f} asked again");
        }
        assert_eq!(recorded.compass(0).yaw_rate, 0.0, "none at the first frame");
        assert!(
            (recorded.compass(1).yaw_rate - 0.75).abs() < 1e-5,
            "0.05 rad in 1/15 s"
        );
        let across = recorded.compass(4).yaw_rate;
        assert!(
            (across - (std::f32::consts::TAU - 6.2) * 15.0).abs() < 1e-3,
            "a turn across ±π is a small one: {across}"
        );
        assert_eq!(
            gyro.read(0, 0.3).yaw_rate,
            0.0,
            "a new episode starts still"
        );
        assert_eq!(gyro.read(5, 0.4).yaw_rate, 0.0, "and so does a gap");
    }

    fn fly(act: Act, p: [f32; 3], ticks: usize) -> Vec<Command> {
        let mut actor = Actor::new(act);
        (0..ticks).map(|_| actor.choose(p)).collect()
    }

    #[test]
    fn argmax_never_turns_on_a_minority_turn_and_the_others_do_at_its_rate() {
        let p = [0.3, 0.7, 0.0];
        assert!(
            fly(Act::ArgMax, p, 30)
                .iter()
                .all(|&c| c == Command::Straight)
        );
        let turns = |v: &[Command]| v.iter().filter(|&&c| c == Command::Left).count();
        let accumulated = fly(Act::Accumulate, p, 30);
        assert_eq!(
            turns(&accumulated),
            9,
            "30 ticks × 0.3 = 9 pulses: {accumulated:?}"
        );
        assert!(!accumulated.contains(&Command::Right));
        let sampled = fly(Act::Sample, p, 300);
        assert!((60..120).contains(&turns(&sampled)), "about 90 of 300");
        assert_eq!(sampled, fly(Act::Sample, p, 300), "seeded");
        assert_eq!(fly(Act::ArgMax, [0.1, 0.2, 0.7], 1), vec![Command::Right]);
    }

    #[test]
    fn act_rules_parse_by_name() {
        assert_eq!(Act::parse("accumulate"), Ok(Act::Accumulate));
        assert!(Act::parse("greedy").unwrap_err().contains("greedy"));
    }
}
