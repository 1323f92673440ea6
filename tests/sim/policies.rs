//! Policies as plugins: chosen by name, called at exactly 15 Hz, and the built-in expert
//! clears every shipped test map.

use std::sync::{Arc, Mutex};

use bevy::prelude::*;
use kestrel::components::policy::PolicyRegistry;
use kestrel::policy::{Observation, Policy};
use kestrel::trials::{self, TrialOptions, TrialSpec};
use kestrel::vocab::{Command, Outcome};

use crate::common::{corridor, fly, shipped};

struct Clock(Arc<Mutex<Vec<f64>>>);

impl Policy for Clock {
    fn decide(&mut self, obs: &Observation) -> Command {
        self.0.lock().expect("test log").push(obs.time_s);
        Command::Straight
    }
}

#[test]
fn policies_decide_at_exactly_15_hz_of_simulated_time() {
    let times = Arc::new(Mutex::new(Vec::new()));
    let episode = fly(
        &corridor(6.0, "timeout_s: 10.0"),
        0,
        Box::new(Clock(times.clone())),
    );
    assert_eq!(episode.outcome, Some(Outcome::Timeout));
    let times = times.lock().expect("test log");
    // Ticks k/15 for k = 1..=149; at k = 150 (t = 10 s) the timeout ends the episode first.
    assert_eq!(times.len(), 149);
    for (k, t) in times.iter().enumerate() {
        assert_eq!(*t, (k + 1) as f64 / 15.0);
    }
}

/// A user-written policy plugin, registered by name like the built-ins.
struct AlwaysLeftPlugin;

impl Plugin for AlwaysLeftPlugin {
    fn build(&self, app: &mut App) {
        app.world_mut()
            .resource_mut::<PolicyRegistry>()
            .register("left", "always left", |_| {
                Ok(Box::new(crate::common::Hold(Command::Left)))
            });
    }
}

#[test]
fn a_plugin_policy_is_flown_by_name_and_unknown_names_are_listed() {
    let spec = TrialSpec {
        scene: Arc::new(corridor(4.0, "")),
        trial: 0,
        seed: 0,
        policy: "left".to_owned(),
        layout_seed: None,
    };
    let result = trials::run_trial(&spec, &TrialOptions::default(), &|app| {
        app.add_plugins(AlwaysLeftPlugin);
    })
    .expect("the plugin registered `left`");
    assert_eq!(
        result.outcome,
        Outcome::Collision,
        "circling left hits the wall"
    );
    let unknown = TrialSpec {
        policy: "nope".to_owned(),
        ..spec
    };
    let err = trials::run_trial(&unknown, &TrialOptions::default(), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("unknown policy `nope`") && err.contains("expert, human-sim, straight"),
        "{err}"
    );
}

#[test]
fn the_expert_reaches_the_goal_on_every_shipped_test_map() {
    let scenes: Vec<_> = (1..=4)
        .map(|i| Arc::new(shipped(&format!("test_{i}.ron"))))
        .collect();
    let specs = trials::suite(&scenes, &["expert".to_owned()], 10, 0);
    let results = trials::run_trials(&specs, 2, &TrialOptions::default(), &|_| {}, |_, _| {});
    for scene in &scenes {
        let mine: Vec<_> = results
            .iter()
            .map(|r| r.as_ref().expect("expert builds"))
            .filter(|r| r.map == scene.name)
            .collect();
        let successes = mine
            .iter()
            .filter(|r| r.outcome == Outcome::Success)
            .count();
        assert!(
            successes * 100 >= 95 * mine.len(),
            "{}: {successes}/{}",
            scene.name,
            mine.len()
        );
        assert!(mine.iter().all(|r| r.min_clearance >= 0.05));
    }
}

#[test]
fn flying_straight_fails_on_the_test_maps() {
    let episode = fly(
        &shipped("test_1.ron"),
        0,
        Box::new(crate::common::Hold(Command::Straight)),
    );
    assert_eq!(
        episode.outcome,
        Some(Outcome::Collision),
        "test maps block the straight line"
    );
}

#[test]
fn the_core_registers_only_the_scripted_policies_and_binaries_add_the_learned_ones() {
    use kestrel::systems::learned::with_learned_policies;
    use kestrel::systems::policy::policy_registry;
    let names = |extend: &dyn Fn(&mut App)| -> Vec<String> {
        policy_registry(extend)
            .entries()
            .map(|(name, _)| name.to_owned())
            .collect()
    };
    assert_eq!(
        names(&|_| {}),
        ["expert", "human-sim", "straight", "teacher"]
    );
    assert_eq!(
        names(&with_learned_policies),
        [
            "3dcnn",
            "cnn",
            "dnn",
            "expert",
            "human-sim",
            "straight",
            "teacher"
        ]
    );
    // A trial app of the core alone refuses a learned policy by name, listing what it has.
    let spec = TrialSpec {
        scene: Arc::new(corridor(4.0, "")),
        trial: 0,
        seed: 0,
        policy: "cnn:assets/models/cnn".to_owned(),
        layout_seed: None,
    };
    let result = trials::run_trial(&spec, &TrialOptions::default(), &|_| {});
    let error = result
        .expect_err("no learned policies in the core")
        .to_string();
    assert!(error.contains("unknown policy `cnn`"), "{error}");
}

#[test]
fn the_teacher_plans_past_pockets_where_the_rule_without_a_plan_gets_caught() {
    // Generated U and L pockets opening towards the start. The teacher plans to the goal over
    // what it has seen this episode; the same teacher without the plan, 3 m of range and 1 s
    // of memory (the teacher before planning) turns into them and forgets them.
    let suite = trials::Suite::new(Arc::new(shipped("validation_pockets.ron")), 12).unwrap();
    let pilots = ["teacher", "teacher:plan=0,range=3,memory=1"].map(String::from);
    let options = TrialOptions {
        renderer: None,
        ..TrialOptions::default()
    };
    let results = trials::run_trials(&suite.trials(&pilots), 2, &options, &|_| {}, |_, _| {});
    let successes = |pilot: &str| {
        results
            .iter()
            .map(|r| r.as_ref().expect("the teacher builds"))
            .filter(|r| r.policy == pilot && r.outcome == Outcome::Success)
            .count()
    };
    let (planning, rule) = (successes(&pilots[0]), successes(&pilots[1]));
    assert!(planning >= 11, "the planning teacher: {planning}/12");
    assert!(
        rule + 3 <= planning,
        "without the plan {rule}/12, with it {planning}/12"
    );
}
