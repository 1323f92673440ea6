//! `kestrel._native`: the Rust half of the Python package. It wraps [`kestrel::env`] (episodes
//! stepped one decision at a time, each on its own thread), the policy registry, the trial
//! runner and the dataset reader; `kestrel/__init__.py` builds the Gymnasium classes on it.
//!
//! Every failure on user input becomes a Python exception whose message names the file and
//! place (scene `file:line:column`); a panic on a simulation thread becomes a `RuntimeError`.

use std::path::Path;
use std::sync::{Arc, Mutex};

use numpy::ndarray::{Array2, Array3};
use numpy::{Element, PyArray1, PyArray2, PyArray3};
use pyo3::IntoPyObjectExt;
use pyo3::exceptions::{PyFileNotFoundError, PyRuntimeError, PyValueError};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict};

use kestrel::components::policy::PolicyRegistry;
use kestrel::dataset::{Dataset, DatasetError, command_name};
use kestrel::env::{Advance, Env, EnvError, Step, Tick};
use kestrel::scene::{Scene, SceneError};
use kestrel::systems::learned::with_learned_policies;
use kestrel::systems::policy::policy_registry;
use kestrel::trials::{Summary, TrialOptions, TrialResult, TrialSpec, run_trial};
use kestrel::vocab::{Command, HEIGHT, Outcome, RendererKind, WIDTH};

pyo3::create_exception!(
    _native,
    SceneFileError,
    PyValueError,
    "A scene file that does not parse or describes an impossible map; the message names file:line:column."
);
pyo3::create_exception!(
    _native,
    DatasetFileError,
    PyValueError,
    "A dataset folder that cannot be read; the message names the file and record."
);

fn scene_error(e: SceneError) -> PyErr {
    match e {
        SceneError::Io { .. } | SceneError::Unknown { .. } => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        _ => SceneFileError::new_err(e.to_string()),
    }
}

fn env_error(e: EnvError) -> PyErr {
    match e {
        EnvError::Camera(_) => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

fn load_scene(path: &str) -> PyResult<Scene> {
    Scene::load(path).map_err(scene_error)
}

fn renderer(name: Option<&str>) -> PyResult<Option<RendererKind>> {
    match name {
        None | Some("none") => Ok(None),
        Some("cpu") => Ok(Some(RendererKind::Cpu)),
        Some(other) => Err(PyValueError::new_err(format!(
            "renderer must be \"cpu\" or None, not {other:?} (the GPU renderer needs the play build)"
        ))),
    }
}

fn command(action: i64) -> PyResult<Command> {
    usize::try_from(action)
        .ok()
        .and_then(|i| Command::ALL.get(i).copied())
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "action must be 0 (left), 1 (straight) or 2 (right), not {action}"
            ))
        })
}

fn registry() -> PolicyRegistry {
    policy_registry(&with_learned_policies)
}

fn tick_dict<'py>(py: Python<'py>, tick: &Tick) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(intern!(py, "time_s"), tick.time_s)?;
    d.set_item(intern!(py, "x"), tick.pose.x)?;
    d.set_item(intern!(py, "z"), tick.pose.z)?;
    d.set_item(intern!(py, "heading"), tick.pose.heading)?;
    d.set_item(intern!(py, "yaw_rate"), tick.yaw_rate)?;
    d.set_item(
        intern!(py, "frame"),
        PyByteArray::new(py, tick.frame.as_ref().map_or(&[][..], |f| &f.pixels)),
    )?;
    d.set_item(intern!(py, "clearance"), tick.clearance)?;
    d.set_item(intern!(py, "min_clearance"), tick.min_clearance)?;
    d.set_item(intern!(py, "farthest_x"), tick.farthest_x)?;
    d.set_item(intern!(py, "outcome"), tick.outcome.map(|o| o.as_str()))?;
    Ok(d)
}

/// Every environment's tick at once, as `Envs.ticks` and `Envs.step_batch` give it, batched
/// as Gymnasium's vector environments batch them: the frames (n × HEIGHT × WIDTH uint8;
/// `None` without a camera), the poses (n × 3 float32: x, z, heading) and the infos (an
/// array per key of [`INFO_KEYS`], with its mask `_key`, all true).
type Batch<'py> = (
    Option<Bound<'py, PyArray3<u8>>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyDict>,
);

/// The keys of a step's `info`, in order: the outcome (`None` while flying), then numbers.
const INFO_KEYS: [&str; 5] = [
    "outcome",
    "time_s",
    "clearance",
    "min_clearance",
    "farthest_x",
];

/// The numbers of `info` after its outcome, in [`INFO_KEYS`]' order.
fn info_numbers(tick: &Tick) -> [f64; 4] {
    [
        tick.time_s,
        tick.clearance as f64,
        tick.min_clearance as f64,
        tick.farthest_x as f64,
    ]
}

/// A small 1-D array of `values`, copied into numpy's own memory (cheaper than lending numpy
/// a `Vec`, as `PyArray1::from_vec` does).
fn array<'py, T: Element>(
    py: Python<'py>,
    values: impl Iterator<Item = T>,
) -> Bound<'py, PyArray1<T>> {
    PyArray1::from_slice(py, &values.collect::<Vec<T>>())
}

fn batch<'py>(py: Python<'py>, envs: &[Env]) -> PyResult<Batch<'py>> {
    let ticks = envs
        .iter()
        .map(|env| env.tick().ok_or_else(|| env_error(EnvError::NotReset)))
        .collect::<PyResult<Vec<&Tick>>>()?;
    let n = ticks.len();
    let frames = ticks
        .iter()
        .map(|t| t.frame.as_ref().map(|f| f.pixels.as_slice()))
        .collect::<Option<Vec<&[u8]>>>()
        .map(|pixels| {
            let shaped = Array3::from_shape_vec((n, HEIGHT, WIDTH), pixels.concat())
                .expect("the camera's frames are HEIGHT × WIDTH");
            PyArray3::from_owned_array(py, shaped)
        });
    let poses = ticks
        .iter()
        .flat_map(|t| [t.pose.x, t.pose.z, t.pose.heading])
        .collect();
    let poses = Array2::from_shape_vec((n, 3), poses).expect("three numbers per tick");
    let infos = PyDict::new(py);
    let outcomes = ticks
        .iter()
        .map(|t| t.outcome.map(|o| o.as_str()).into_py_any(py))
        .collect::<PyResult<Vec<Py<PyAny>>>>()?;
    let all = || array(py, ticks.iter().map(|_| true));
    infos.set_item(INFO_KEYS[0], PyArray1::from_slice(py, &outcomes))?;
    infos.set_item(format!("_{}", INFO_KEYS[0]), all())?;
    for (k, key) in INFO_KEYS[1..].iter().enumerate() {
        let column = array(py, ticks.iter().map(|t| info_numbers(t)[k]));
        infos.set_item(*key, column)?;
        infos.set_item(format!("_{key}"), all())?;
    }
    Ok((frames, PyArray2::from_owned_array(py, poses), infos))
}

/// N environments on one map each, stepped together on N simulation threads.
#[pyclass(module = "kestrel._native")]
struct Envs {
    envs: Mutex<Vec<Env>>,
}

impl Envs {
    fn with<T>(&self, f: impl FnOnce(&mut Vec<Env>) -> T) -> T {
        f(&mut self.envs.lock().expect("no panic while locked"))
    }

    fn tick<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.with(|envs| {
            let env = envs.get(i).ok_or_else(|| index_error(i, envs.len()))?;
            tick_dict(py, env.tick().ok_or_else(|| env_error(EnvError::NotReset))?)
        })
    }
    /// Flies or resets every environment as [`Envs::step`] documents; each one's step.
    fn advance(
        &self,
        py: Python<'_>,
        actions: Vec<Option<i64>>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<Vec<Option<Step>>> {
        let n = self.__len__();
        let seeds = seeds.unwrap_or_else(|| vec![None; n]);
        if actions.len() != n || seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} actions and {} seeds for {n} environments",
                actions.len(),
                seeds.len()
            )));
        }
        let advances = actions
            .into_iter()
            .zip(seeds)
            .map(|(action, seed)| match (seed, action) {
                (Some(seed), _) => Ok(Advance::Reset(seed)),
                (None, Some(a)) => command(a).map(Advance::Fly),
                (None, None) => Ok(Advance::Stay),
            })
            .collect::<PyResult<Vec<_>>>()?;
        py.detach(|| {
            self.with(|envs| kestrel::env::advance_all(envs, &advances))
                .into_iter()
                .map(Option::transpose)
                .collect::<Result<Vec<Option<Step>>, _>>()
                .map_err(env_error)
        })
    }
}

fn index_error(i: usize, n: usize) -> PyErr {
    pyo3::exceptions::PyIndexError::new_err(format!("environment {i} of {n}"))
}

#[pymethods]
impl Envs {
    /// One environment per scene file; `renderer` is "cpu" or None (no camera);
    /// `fresh_layouts` draws a new layout from a generator scene's seed at every reset.
    #[new]
    #[pyo3(signature = (scenes, renderer=Some("cpu"), fresh_layouts=true))]
    fn new(scenes: Vec<String>, renderer: Option<&str>, fresh_layouts: bool) -> PyResult<Self> {
        let kind = self::renderer(renderer)?;
        let envs = scenes
            .iter()
            .map(|path| {
                load_scene(path)
                    .map(|scene| Env::new(scene, kind).with_fresh_layouts(fresh_layouts))
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok(Self {
            envs: Mutex::new(envs),
        })
    }

    /// Number of environments.
    fn __len__(&self) -> usize {
        self.with(|envs| envs.len())
    }

    /// Name, length (m), width (m), timeout (s) and the drone's speed (m/s) of environment
    /// i's map.
    fn scene<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        self.with(|envs| {
            let scene = envs
                .get(i)
                .ok_or_else(|| index_error(i, envs.len()))?
                .scene();
            let d = PyDict::new(py);
            d.set_item("name", &scene.name)?;
            d.set_item("length", scene.length)?;
            d.set_item("width", scene.width)?;
            d.set_item("timeout_s", scene.timeout_s)?;
            d.set_item("speed", scene.drone.speed)?;
            Ok(d)
        })
    }

    /// Starts environment i's episode with `seed` (the trials' start-jitter seed) and returns
    /// its first tick.
    fn reset_one<'py>(&self, py: Python<'py>, i: usize, seed: u64) -> PyResult<Bound<'py, PyDict>> {
        py.detach(|| {
            self.with(|envs| {
                let n = envs.len();
                let env = envs.get_mut(i).ok_or_else(|| index_error(i, n))?;
                env.reset(seed).map(|_| ()).map_err(env_error)
            })
        })?;
        self.tick(py, i)
    }

    /// Resets every environment, environment i with `seeds[i]`, all at once; their first
    /// ticks in one batch, as [`Self::ticks`] gives them.
    fn reset<'py>(&self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<Batch<'py>> {
        let n = self.__len__();
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} seeds for {n} environments",
                seeds.len()
            )));
        }
        py.detach(|| {
            self.with(|envs| kestrel::env::reset_all(envs, &seeds))
                .into_iter()
                .collect::<Result<Vec<()>, _>>()
                .map_err(env_error)
        })?;
        self.ticks(py)
    }

    /// Flies `actions[i]` in environment i until its next decision tick, all at once; per
    /// environment (tick, reward, terminated, truncated), or None where the action was None.
    /// Where `seeds[i]` is given, environment i starts its next episode with it instead,
    /// while the others fly (its first tick, reward 0, neither flag).
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, seeds=None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: Vec<Option<i64>>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<Vec<Option<(Bound<'py, PyDict>, f32, bool, bool)>>> {
        self.advance(py, actions, seeds)?
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                s.map(|s| Ok((self.tick(py, i)?, s.reward, s.terminated, s.truncated)))
                    .transpose()
            })
            .collect()
    }

    /// [`Self::step`] with every environment's new tick in one batch, as [`Self::ticks`]
    /// gives it, then the rewards (float64) and both flags (bool), one array each (0 and
    /// false where the action was None or the environment reset).
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (actions, seeds=None))]
    fn step_batch<'py>(
        &self,
        py: Python<'py>,
        actions: Vec<Option<i64>>,
        seeds: Option<Vec<Option<u64>>>,
    ) -> PyResult<(
        Batch<'py>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let steps = self.advance(py, actions, seeds)?;
        let taken =
            |f: fn(&Step) -> bool| array(py, steps.iter().map(|s| s.as_ref().is_some_and(f)));
        Ok((
            self.ticks(py)?,
            array(
                py,
                steps
                    .iter()
                    .map(|s| s.as_ref().map_or(0.0, |s| s.reward as f64)),
            ),
            taken(|s| s.terminated),
            taken(|s| s.truncated),
        ))
    }

    /// Every environment's current tick in one batch: its frames, poses and infos (see
    /// `Batch`).
    fn ticks<'py>(&self, py: Python<'py>) -> PyResult<Batch<'py>> {
        self.with(|envs| batch(py, envs))
    }

    /// Environment i's last 15 frames, oldest first, padded with the oldest early on:
    /// 15 × 120 × 160 gray levels.
    fn frame_stack<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyByteArray>> {
        self.with(|envs| {
            let env = envs.get(i).ok_or_else(|| index_error(i, envs.len()))?;
            Ok(PyByteArray::new(py, &env.frame_stack()))
        })
    }

    /// What `policy` would fly now in environment i, on the observation a trial gives it.
    fn ask(&self, py: Python<'_>, i: usize, policy: &Policy) -> PyResult<usize> {
        let mut slot = policy.policy.lock().expect("no panic while locked");
        let taken = slot
            .take()
            .ok_or_else(|| PyRuntimeError::new_err("the policy is in use"))?;
        let asked = py.detach(|| {
            self.with(|envs| {
                let n = envs.len();
                let env = envs.get_mut(i).ok_or_else(|| index_error(i, n))?;
                env.ask(taken).map_err(env_error)
            })
        });
        match asked {
            Ok((command, back)) => {
                *slot = Some(back);
                Ok(command.index())
            }
            Err(e) => {
                *slot = Some(policy.build()?);
                Err(e)
            }
        }
    }
}

/// A policy from the registry (`expert`, `teacher`, `straight`, `3dcnn:RUN`, …), with the
/// state it keeps between the decisions of one episode.
#[pyclass(module = "kestrel._native")]
struct Policy {
    spec: String,
    policy: Mutex<Option<Box<dyn kestrel::policy::Policy>>>,
}

impl Policy {
    fn build(&self) -> PyResult<Box<dyn kestrel::policy::Policy>> {
        registry()
            .create(&self.spec)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

#[pymethods]
impl Policy {
    /// The policy `spec` names, as `--policy` takes it.
    #[new]
    fn new(spec: String) -> PyResult<Self> {
        let policy = Self {
            spec,
            policy: Mutex::new(None),
        };
        *policy.policy.lock().expect("fresh") = Some(policy.build()?);
        Ok(policy)
    }

    /// A fresh instance, for a new episode.
    fn reset(&self) -> PyResult<()> {
        *self.policy.lock().expect("no panic while locked") = Some(self.build()?);
        Ok(())
    }

    /// `NAME[:ARG]` as given.
    #[getter]
    fn spec(&self) -> &str {
        &self.spec
    }
}

/// Every registered policy name with its description.
#[pyfunction]
fn policies() -> Vec<(String, String)> {
    registry()
        .entries()
        .map(|(n, d)| (n.to_owned(), d.to_owned()))
        .collect()
}

/// Runs one Rust trial: `policy` flies `scene` with start-jitter `seed`; its outcome,
/// farthest point (m), duration (s), smallest clearance (m) and decisions taken.
#[pyfunction]
#[pyo3(signature = (scene, policy, seed, renderer=Some("cpu")))]
fn trial<'py>(
    py: Python<'py>,
    scene: &str,
    policy: &str,
    seed: u64,
    renderer: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = TrialSpec {
        scene: Arc::new(load_scene(scene)?),
        trial: 0,
        seed,
        policy: policy.to_owned(),
        layout_seed: None,
    };
    let options = TrialOptions {
        renderer: self::renderer(renderer)?,
        ..TrialOptions::default()
    };
    let result = py
        .detach(|| run_trial(&spec, &options, &with_learned_policies))
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("outcome", result.outcome.as_str())?;
    d.set_item("farthest_x", result.farthest_x)?;
    d.set_item("time_s", result.time_s)?;
    d.set_item("min_clearance", result.min_clearance)?;
    d.set_item("decisions", result.trajectory.len().saturating_sub(1))?;
    Ok(d)
}

/// The Rust report's success and farthest-point tables (summary.md) for finished episodes,
/// each `(policy, map, outcome, farthest_x)`, rows and columns in first-seen order.
#[pyfunction]
fn summary(results: Vec<(String, String, String, f32)>) -> PyResult<String> {
    let results = results
        .into_iter()
        .map(|(policy, map, outcome, farthest_x)| {
            let outcome = Outcome::from_name(&outcome).ok_or_else(|| {
                PyValueError::new_err(format!(
                    "outcome must be success, collision, timeout or out_of_bounds, not {outcome:?}"
                ))
            })?;
            Ok(TrialResult {
                map,
                trial: 0,
                seed: 0,
                policy,
                renderer: None,
                outcome,
                farthest_x,
                time_s: 0.0,
                min_clearance: 0.0,
                layout_seed: None,
                layout: None,
                trajectory: Vec::new(),
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok(Summary::new(&results).to_markdown())
}

/// Reads a recorded session folder with the reader DATASET.md describes. Per readable
/// episode: its name, whether it ended cleanly, its frames (bytes, 120 × 160 each) and one
/// list per `labels.csv` column; and one message per unreadable episode.
#[pyfunction]
fn read_dataset<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyDict>> {
    let dataset_error = |e: DatasetError| DatasetFileError::new_err(e.to_string());
    let dataset = py
        .detach(|| Dataset::open(Path::new(path)))
        .map_err(dataset_error)?;
    let d = PyDict::new(py);
    let manifest = &dataset.manifest;
    d.set_item("scene", &manifest.scene_name)?;
    d.set_item("pilot", &manifest.pilot)?;
    d.set_item("renderer", manifest.renderer.as_str())?;
    let mut episodes = Vec::new();
    for e in &dataset.episodes {
        let frames = py.detach(|| e.frames()).map_err(dataset_error)?;
        let ep = PyDict::new(py);
        ep.set_item("name", &e.name)?;
        ep.set_item("complete", e.is_complete())?;
        ep.set_item("frames", PyByteArray::new(py, &frames))?;
        let column = |f: &dyn Fn(&kestrel::dataset::Label) -> f64| -> Vec<f64> {
            e.labels.iter().map(f).collect()
        };
        ep.set_item(
            "index",
            e.labels.iter().map(|l| l.index).collect::<Vec<_>>(),
        )?;
        ep.set_item("t", column(&|l| l.t))?;
        ep.set_item(
            "label",
            e.labels.iter().map(|l| l.label.index()).collect::<Vec<_>>(),
        )?;
        ep.set_item(
            "executed",
            e.labels
                .iter()
                .map(|l| l.executed.index())
                .collect::<Vec<_>>(),
        )?;
        ep.set_item("x", column(&|l| l.x as f64))?;
        ep.set_item("z", column(&|l| l.z as f64))?;
        ep.set_item("heading", column(&|l| l.heading as f64))?;
        ep.set_item("aim", column(&|l| l.aim.map_or(f64::NAN, f64::from)))?;
        ep.set_item(
            "flown_by",
            e.labels
                .iter()
                .map(|l| l.flown_by.map(|f| f.as_str()))
                .collect::<Vec<_>>(),
        )?;
        ep.set_item(
            "trainable",
            e.labels
                .iter()
                .map(|l| manifest.labelled.is_label(l.flown_by))
                .collect::<Vec<_>>(),
        )?;
        episodes.push(ep);
    }
    d.set_item("episodes", episodes)?;
    d.set_item(
        "problems",
        dataset
            .problems
            .iter()
            .map(|p| p.to_string())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("classes", Command::ALL.map(command_name).to_vec())?;
    Ok(d)
}

/// Runs (or resumes) the DAgger run in `out` as the `dagger` command does: each keyword
/// is one of its flags (`model="cnn"`, `round_iterations=2`, `resume=True`; a list gives a
/// flag several values, `False` or `None` leaves a flag out).
#[pyfunction]
#[pyo3(signature = (out, **options))]
fn dagger(py: Python<'_>, out: &str, options: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
    let mut args = vec!["--out".to_owned(), out.to_owned()];
    for (key, value) in options.into_iter().flatten() {
        let flag = format!("--{}", key.extract::<String>()?.replace('_', "-"));
        if value.is_none() {
            continue;
        }
        if let Ok(on) = value.extract::<bool>() {
            if on {
                args.push(flag);
            }
            continue;
        }
        args.push(flag);
        // pyo3 does not extract a `str` as a list, so a string is one value.
        match value.extract::<Vec<Bound<'_, PyAny>>>() {
            Ok(values) => {
                for v in values {
                    args.push(v.str()?.to_string());
                }
            }
            Err(_) => args.push(value.str()?.to_string()),
        }
    }
    let flags = kestrel::dagger::DaggerArgs::parse(args).map_err(PyValueError::new_err)?;
    kestrel::learn::set_backend(flags.backend).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.detach(|| {
        flags
            .settings()
            .and_then(|settings| kestrel::dagger::run(&settings, &flags.out))
    })
    .map_err(|e| PyRuntimeError::new_err(format!("{e:#}")))
}

/// The module.
#[pymodule]
mod _native {
    use pyo3::prelude::*;

    #[pymodule_export]
    use super::{
        DatasetFileError, Envs, Policy, SceneFileError, dagger, policies, read_dataset, summary,
        trial,
    };

    /// The constants the Python package reads from here rather than copying: the camera's
    /// size and clip length, the command names in action order, the env's collision
    /// penalty, and the order of a batch's tick numbers.
    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        use kestrel::vocab::{Command, HEIGHT, HISTORY_LEN, WIDTH};
        m.add("HEIGHT", HEIGHT)?;
        m.add("WIDTH", WIDTH)?;
        m.add("HISTORY", HISTORY_LEN)?;
        m.add("INFO_KEYS", super::INFO_KEYS)?;
        m.add(
            "ACTIONS",
            Command::ALL.map(kestrel::dataset::command_name).to_vec(),
        )?;
        m.add("COLLISION_PENALTY", kestrel::env::COLLISION_PENALTY)?;
        Ok(())
    }
}
