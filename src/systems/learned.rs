//! The learned-policy plugin: `3dcnn:RUN`, `cnn:RUN` and `dnn:RUN` fly a trained run folder
//! (or an ensemble of runs, see [`LearnedPolicy`]);
//! `NAME:RUN@argmax|@sample|@accumulate` picks how probabilities become commands, and
//! `@plain|@mirror` what the networks are asked about (both at once: `@accumulate,mirror`).
//!
//! The network itself lives in [`crate::learn`], free of Bevy; this plugin only puts it in
//! the [`PolicyRegistry`], so the policy loop of `systems::policy` asks it like any other.

use bevy::prelude::*;

use crate::components::policy::PolicyRegistry;
use crate::learn::flight::{Act, View};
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
                    "trained 3D-CNN over 15-frame clips: 3dcnn:RUN_DIR[@OPTION,…] (an act rule argmax|sample|accumulate, a view plain|mirror)"
                }
                ModelKind::Cnn => {
                    "trained 2D-CNN on the latest frame: cnn:RUN_DIR[@OPTION,…] (an act rule argmax|sample|accumulate, a view plain|mirror)"
                }
                ModelKind::Dnn => {
                    "trained fully connected net on the latest frame: dnn:RUN_DIR[@OPTION,…] (an act rule argmax|sample|accumulate, a view plain|mirror)"
                }
            };
            registry.register(kind.as_str(), description, move |arg| {
                if arg.is_empty() {
                    return Err(format!(
                        "name the trained run: --policy {}:runs/NAME",
                        kind.as_str()
                    ));
                }
                let (dir, act, view) = flight_options(arg);
                LearnedPolicy::load(std::path::Path::new(dir), kind)
                    .map(|p| {
                        Box::new(p.with_act(act).with_view(view)) as Box<dyn crate::policy::Policy>
                    })
                    .map_err(|e| e.to_string())
            });
        }
    }
}

/// `RUN[@OPTION[,OPTION]]`: the run folder, the act rule and the view. A folder name may hold
/// `@` too: only known options after the last one are options.
fn flight_options(arg: &str) -> (&str, Act, View) {
    let parsed = arg.rsplit_once('@').and_then(|(dir, options)| {
        let (mut act, mut view) = (Act::default(), View::default());
        for option in options.split(',') {
            match (Act::parse(option), View::parse(option)) {
                (Ok(a), _) => act = a,
                (_, Ok(v)) => view = v,
                _ => return None,
            }
        }
        Some((dir, act, view))
    });
    parsed.unwrap_or((arg, Act::default(), View::default()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_after_the_last_at_pick_the_rule_and_the_view() {
        assert_eq!(
            flight_options("runs/a"),
            ("runs/a", Act::default(), View::default())
        );
        assert_eq!(
            flight_options("runs/a@accumulate,mirror"),
            ("runs/a", Act::Accumulate, View::Mirror)
        );
        assert_eq!(
            flight_options("runs/a@b@plain"),
            ("runs/a@b", Act::default(), View::Plain)
        );
        // An unknown option makes the whole argument the folder, whose error names it.
        assert_eq!(
            flight_options("runs/a@mirror,sideways"),
            ("runs/a@mirror,sideways", Act::default(), View::default())
        );
    }
}
