//! The maps, models and play bindings kestrel ships, built into every binary so that they are found from any
//! working directory: by a `cargo install`ed `trials`, by a user's own crate and by the
//! Python package. Embedded rather than looked up beside the installed crate because
//! `cargo install` (from a path or from git) keeps only the binaries; the 68 KB of scenes and
//! 6.4 MB of weights (the 3D-CNN's two networks, the CNN's and the DNN's) are a small part of
//! a headless `trials` of 35 MB. A shipped ensemble is its `ensemble.json` and its members'
//! networks, each also found by its own repository path (`assets/models/3dcnn/seed-1`).
//!
//! A shipped file is found by its path in the repository (`scenes/test_1.ron`,
//! `assets/models/3dcnn`) or by its bare name (`test_1`, `3dcnn`), but only where no such file
//! exists: a path that exists always means that file, so a user's edited copy wins.

use std::path::Path;

/// A shipped scene: its path in the repository and its text.
#[derive(Debug, Clone, Copy)]
pub struct ShippedScene {
    /// Path in the repository, e.g. `scenes/test_1.ron`.
    pub file: &'static str,
    /// The scene file's text.
    pub text: &'static str,
}

/// A shipped network: its run folder in the repository and the two files flight reads.
#[derive(Debug, Clone, Copy)]
pub struct ShippedNetwork {
    /// Run folder in the repository, e.g. `assets/models/cnn`.
    pub dir: &'static str,
    /// The run's `config.json`.
    pub config: &'static str,
    /// The run's `model.bpk`.
    pub weights: &'static [u8],
}

/// A shipped model: one network, or an ensemble of networks in folders below its own.
#[derive(Debug, Clone, Copy)]
pub struct ShippedModel {
    /// Model folder in the repository, e.g. `assets/models/3dcnn`.
    pub dir: &'static str,
    /// An ensemble's `ensemble.json`, its members' folders relative to [`Self::dir`]; none
    /// for one network.
    pub ensemble: Option<&'static str>,
    /// Its networks: the one network, of folder [`Self::dir`], or the ensemble's members.
    pub networks: &'static [ShippedNetwork],
}

macro_rules! scenes {
    ($($name:literal),* $(,)?) => {
        [$(ShippedScene {
            file: concat!("scenes/", $name, ".ron"),
            text: include_str!(concat!("../scenes/", $name, ".ron")),
        }),*]
    };
}

macro_rules! network {
    ($($dir:literal),+) => {
        ShippedNetwork {
            dir: concat!("assets/models/", $($dir),+),
            config: include_str!(concat!("../assets/models/", $($dir),+, "/config.json")),
            weights: include_bytes!(concat!("../assets/models/", $($dir),+, "/model.bpk")),
        }
    };
}

macro_rules! model {
    ($name:literal) => {
        ShippedModel {
            dir: concat!("assets/models/", $name),
            ensemble: None,
            networks: &[network!($name)],
        }
    };
    ($name:literal, ensemble [$($member:literal),+ $(,)?]) => {
        ShippedModel {
            dir: concat!("assets/models/", $name),
            ensemble: Some(include_str!(concat!("../assets/models/", $name, "/ensemble.json"))),
            networks: &[$(network!($name, "/", $member)),+],
        }
    };
}

/// Every scene in `scenes/`: the test maps, the training and dense fields and the validation
/// suites.
pub const SCENES: [ShippedScene; 12] = scenes![
    "test_1",
    "test_2",
    "test_3",
    "test_4",
    "train",
    "dense",
    "validation",
    "validation_barriers",
    "validation_pockets",
    "validation_poles",
    "validation_widths",
    "validation_clusters",
];

/// The bundled models of `assets/models`: the 3D-CNN an ensemble of two training seeds
/// (`assets/models/README.md`).
pub const MODELS: [ShippedModel; 3] = [
    model!("3dcnn", ensemble["seed-1", "seed-2"]),
    model!("cnn"),
    model!("dnn"),
];

/// The bare name of a shipped file: its file name without `.ron`.
fn bare(file: &str) -> &str {
    let name = file.rsplit('/').next().unwrap_or(file);
    name.strip_suffix(".ron").unwrap_or(name)
}

/// Whether `arg` names `file`: its repository path (with or without a leading `./`), its file
/// name or its bare name.
fn names(arg: &Path, file: &str) -> bool {
    let Some(arg) = arg.to_str() else {
        return false;
    };
    let arg = arg.strip_prefix("./").unwrap_or(arg);
    arg == file || arg == bare(file) || Some(arg) == file.rsplit('/').next()
}

/// The shipped scene `arg` names, unless a file of that path exists.
pub fn scene(arg: &Path) -> Option<ShippedScene> {
    if arg.exists() {
        return None;
    }
    SCENES.into_iter().find(|s| names(arg, s.file))
}

/// The shipped model `arg` names, unless a folder of that path exists.
pub fn model(arg: &Path) -> Option<ShippedModel> {
    if arg.exists() {
        return None;
    }
    MODELS.into_iter().find(|m| names(arg, m.dir))
}

/// The shipped network of run folder `dir` (its repository path: a model's, or an ensemble
/// member's), unless a folder of that path exists.
pub fn network(dir: &Path) -> Option<ShippedNetwork> {
    if dir.exists() {
        return None;
    }
    let dir = dir.to_str()?;
    let dir = dir.strip_prefix("./").unwrap_or(dir);
    MODELS
        .iter()
        .flat_map(|m| m.networks)
        .find(|n| n.dir == dir)
        .copied()
}

/// The shipped `assets/bindings.ron` (the play mode's keys and gamepad buttons), if `arg`
/// names it and no file of that path exists.
pub fn bindings(arg: &Path) -> Option<&'static str> {
    (!arg.exists() && names(arg, "assets/bindings.ron"))
        .then_some(include_str!("../assets/bindings.ron"))
}

/// The shipped scenes' bare names, for error messages: `test_1, test_2, …`.
pub fn scene_names() -> String {
    SCENES.map(|s| bare(s.file)).join(", ")
}

/// The shipped models' repository paths, for error messages.
pub fn model_names() -> String {
    MODELS.map(|m| m.dir).join(", ")
}
