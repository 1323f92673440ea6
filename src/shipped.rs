//! The maps, models and play bindings kestrel ships, built into every binary so that they are found from any
//! working directory: by a `cargo install`ed `trials`, by a user's own crate and by the
//! Python package. Embedded rather than looked up beside the installed crate because
//! `cargo install` (from a path or from git) keeps only the binaries; the 68 KB of scenes and
//! 5 MB of weights are a small part of a headless `trials` of 32 MB.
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

/// A shipped model: its run folder in the repository and the two files flight reads.
#[derive(Debug, Clone, Copy)]
pub struct ShippedModel {
    /// Run folder in the repository, e.g. `assets/models/3dcnn`.
    pub dir: &'static str,
    /// The run's `config.json`.
    pub config: &'static str,
    /// The run's `model.bpk`.
    pub weights: &'static [u8],
}

macro_rules! scenes {
    ($($name:literal),* $(,)?) => {
        [$(ShippedScene {
            file: concat!("scenes/", $name, ".ron"),
            text: include_str!(concat!("../scenes/", $name, ".ron")),
        }),*]
    };
}

macro_rules! models {
    ($($name:literal),* $(,)?) => {
        [$(ShippedModel {
            dir: concat!("assets/models/", $name),
            config: include_str!(concat!("../assets/models/", $name, "/config.json")),
            weights: include_bytes!(concat!("../assets/models/", $name, "/model.bpk")),
        }),*]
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

/// The bundled models of `assets/models`.
pub const MODELS: [ShippedModel; 3] = models!["3dcnn", "cnn", "dnn"];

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
