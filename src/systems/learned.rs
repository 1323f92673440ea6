//! The learned-policy plugin: `3dcnn:RUN`, `cnn:RUN` and `dnn:RUN` fly a trained run folder
//! (or an ensemble of runs, see [`LearnedPolicy`]);
//! `NAME:RUN@argmax|@sample|@accumulate` picks how probabilities become commands.
//!
//! The network itself lives in [`crate::learn`], free of Bevy; this plugin only puts it in
//! the [`PolicyRegistry`], so the policy loop of `systems::policy` asks it like any other.

use bevy::prelude::*;

use crate::components::policy::PolicyRegistry;
use crate::learn::flight::Act;
use crate::learn::{LearnedPolicy, ModelKind};

/// Adds [`LearnedPoliciesPlugin`] to a trial app: the extension the shipped binaries pass
/// (`trials_main(&with_learned_policies)`); the core [`crate::SimPlugin`] does not add it.
pub fn with_learned_policies(app: &mut App) {
    app.add_plugins(LearnedPoliciesPlugin);
}

/// Registers one policy per network kind; the argument is the run folder.
pub struct LearnedPoliciesPlugin;

impl Plugin for LearnedPoliciesPlugin {
    fn build(&self, app: &mut App) {
        let mut registry = app.world_mut().get_resource_or_init::<PolicyRegistry>();
        for kind in ModelKind::ALL {
            let description = match kind {
                ModelKind::Cnn3d => {
                    "trained 3D-CNN over 15-frame clips: 3dcnn:RUN_DIR[@argmax|@sample|@accumulate]"
                }
                ModelKind::Cnn => {
                    "trained 2D-CNN on the latest frame: cnn:RUN_DIR[@argmax|@sample|@accumulate]"
                }
                ModelKind::Dnn => {
                    "trained fully connected net on the latest frame: dnn:RUN_DIR[@argmax|@sample|@accumulate]"
                }
            };
            registry.register(kind.as_str(), description, move |arg| {
                if arg.is_empty() {
                    return Err(format!(
                        "name the trained run: --policy {}:runs/NAME",
                        kind.as_str()
                    ));
                }
                // A folder name may hold `@` too: only a known rule after the last one is one.
                let (dir, act) = match arg.rsplit_once('@').map(|(d, a)| (d, Act::parse(a))) {
                    Some((dir, Ok(act))) => (dir, act),
                    _ => (arg, Act::default()),
                };
                LearnedPolicy::load(std::path::Path::new(dir), kind)
                    .map(|p| Box::new(p.with_act(act)) as Box<dyn crate::policy::Policy>)
                    .map_err(|e| e.to_string())
            });
        }
    }
}
