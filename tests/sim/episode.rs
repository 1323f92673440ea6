//! Episode rules: the 0.05 m clearance, the goal line, the timeout, exact 15 Hz sampling
//! and bit-identical replays.

use kestrel::policy::expert::Expert;
use kestrel::trials::{self, TrialOptions, TrialSpec};
use kestrel::vocab::{Command, Outcome};
use std::sync::Arc;

use crate::common::{Hold, corridor, fly, shipped};

/// Drone radius 0.2 m flying down the middle of a corridor: body clearance to each wall is
/// width / 2 − 0.2 for the whole flight.
fn wall_clearance_outcome(clearance: f32) -> (Option<Outcome>, f32) {
    let width = 2.0 * (0.2 + clearance);
    let episode = fly(&corridor(width, ""), 0, Box::new(Hold(Command::Straight)));
    (episode.outcome, episode.min_clearance)
}

#[test]
fn wall_clearance_of_0_049_fails_and_0_051_does_not() {
    let (outcome, min) = wall_clearance_outcome(0.049);
    assert_eq!(
        outcome,
        Some(Outcome::Collision),
        "0.049 m from a wall is a failure"
    );
    assert!((min - 0.049).abs() < 1e-4, "measured {min}");
    let (outcome, min) = wall_clearance_outcome(0.051);
    assert_eq!(
        outcome,
        Some(Outcome::Success),
        "0.051 m from a wall is not"
    );
    assert!((min - 0.051).abs() < 1e-4, "measured {min}");
}

#[test]
fn passing_a_pole_at_0_049_fails_and_at_0_051_does_not() {
    // Closest approach happens at x = 6, a sample point (6 m / 2.5 cm per step).
    let pass = |gap: f32| {
        let z = 0.2 + gap + 0.3;
        let scene = corridor(
            8.0,
            &format!("obstacles: [Cylinder(x: 6.0, z: {z}, radius: 0.3)]"),
        );
        fly(&scene, 0, Box::new(Hold(Command::Straight)))
    };
    let near = pass(0.049);
    assert_eq!(near.outcome, Some(Outcome::Collision));
    assert!(
        (near.farthest_x - 6.0).abs() < 0.03,
        "fails beside the pole, at {}",
        near.farthest_x
    );
    let far = pass(0.051);
    assert_eq!(far.outcome, Some(Outcome::Success));
    assert!(
        (far.min_clearance - 0.051).abs() < 1e-3,
        "measured {}",
        far.min_clearance
    );
}

#[test]
fn crossing_the_goal_line_succeeds_at_length_over_speed() {
    let episode = fly(&corridor(6.0, ""), 0, Box::new(Hold(Command::Straight)));
    assert_eq!(episode.outcome, Some(Outcome::Success));
    assert!(
        (episode.time_s - 24.0 / 1.5).abs() < 0.02,
        "took {} s",
        episode.time_s
    );
    assert!(episode.farthest_x >= 24.0);
}

/// Flies `Left` for `left_s`, `Straight` for `straight_s`, `Right` for `right_s`, then
/// `Straight` to the end: time in seconds of simulated flight.
struct Script {
    left_s: f64,
    straight_s: f64,
    right_s: f64,
}

impl kestrel::policy::Policy for Script {
    fn decide(&mut self, observation: &kestrel::policy::Observation) -> Command {
        let t = observation.time_s;
        if t < self.left_s {
            Command::Left
        } else if t < self.left_s + self.straight_s {
            Command::Straight
        } else if t < self.left_s + self.straight_s + self.right_s {
            Command::Right
        } else {
            Command::Straight
        }
    }
}

#[test]
fn rounding_the_end_of_a_wall_to_the_goal_line_is_out_of_bounds_not_success() {
    // Turn round (3 s at 60°/s), fly back past the walls' back ends at x = −3, turn round
    // again outside them, and fly to x = 24 along the outer side of the left wall.
    let script = || {
        Box::new(Script {
            left_s: 3.0,
            straight_s: 3.5,
            right_s: 3.0,
        })
    };
    let episode = fly(&corridor(8.0, ""), 0, script());
    assert_eq!(episode.outcome, Some(Outcome::OutOfBounds));
    let end = episode.trajectory.last().expect("a trajectory");
    assert!(
        (-3.05..-3.0).contains(&end.x),
        "ends where it leaves, behind the walls' back ends at x = −3: x = {}",
        end.x
    );
    assert!(episode.farthest_x < 24.0);
    // Started 30 m down a longer corridor, the same script stays between the walls' ends
    // and its second turn meets the left wall: the path crosses the wall's line, so above it
    // went round the wall's end.
    let long = crate::common::scene(
        "(name: \"long\", length: 54.0, start: (x: 30.0, jitter_z: 0.0, jitter_yaw_deg: 0.0))",
    );
    let inside = fly(&long, 0, script());
    assert_eq!(inside.outcome, Some(Outcome::Collision));
}

#[test]
fn an_episode_that_runs_out_of_time_is_a_timeout() {
    // Circling forever in a wide hall never reaches the goal.
    let hall = corridor(20.0, "timeout_s: 7.5");
    let episode = fly(&hall, 0, Box::new(Hold(Command::Left)));
    assert_eq!(episode.outcome, Some(Outcome::Timeout));
    assert_eq!(episode.time_s, 7.5, "ends at the timeout exactly");
    assert!(episode.farthest_x < 24.0);
}

#[test]
fn the_trajectory_is_sampled_at_exactly_15_hz() {
    let episode = fly(
        &corridor(20.0, "timeout_s: 30.0"),
        0,
        Box::new(Hold(Command::Left)),
    );
    assert_eq!(
        episode.outcome,
        Some(Outcome::Timeout),
        "circles in the hall until the timeout"
    );
    let ticks: Vec<f64> = episode.trajectory.iter().map(|p| p.t).collect();
    // Decision ticks at k/15 s for k = 1..=449 while running; the tick at 30 s, where the
    // timeout ends the episode, is the final sample.
    assert_eq!(ticks.len(), 450, "30 s × 15 Hz samples");
    for (k, t) in ticks.iter().enumerate() {
        assert_eq!(*t, (k + 1) as f64 / 15.0, "sample {k}");
    }
}

#[test]
fn same_scene_seed_and_policy_give_a_bit_identical_trajectory() {
    let scene = shipped("test_3.ron");
    let a = fly(&scene, 7, Box::new(Expert::default()));
    let b = fly(&scene, 7, Box::new(Expert::default()));
    let bits = |e: &kestrel::components::episode::Episode| {
        e.trajectory
            .iter()
            .map(|p| {
                (
                    p.t.to_bits(),
                    p.x.to_bits(),
                    p.z.to_bits(),
                    p.heading.to_bits(),
                    p.command,
                )
            })
            .collect::<Vec<_>>()
    };
    assert!(a.trajectory.len() > 100);
    assert_eq!(bits(&a), bits(&b));
    let c = fly(&scene, 8, Box::new(Expert::default()));
    assert_ne!(bits(&a), bits(&c), "another seed jitters the start");
}

#[test]
fn results_do_not_depend_on_the_number_of_jobs() {
    let scenes = vec![
        Arc::new(shipped("test_1.ron")),
        Arc::new(shipped("test_4.ron")),
    ];
    let policies = vec!["expert".to_owned(), "straight".to_owned()];
    let specs: Vec<TrialSpec> = trials::suite(&scenes, &policies, 3, 40);
    let run = |jobs| {
        trials::run_trials(&specs, jobs, &TrialOptions::default(), &|_| {}, |_, _| {})
            .into_iter()
            .map(|r| r.expect("built-in policies build"))
            .collect::<Vec<_>>()
    };
    let one = run(1);
    assert_eq!(one.len(), 12);
    assert_eq!(one, run(2));
}

/// Compares the physics' bounded clearance with the full one around the drone at every
/// decision: (points where the clearance was below the bound, points where it was not).
struct BoundedProbe(std::sync::Arc<std::sync::Mutex<(usize, usize)>>);

impl kestrel::policy::Policy for BoundedProbe {
    fn decide(&mut self, obs: &kestrel::policy::Observation) -> Command {
        let mut seen = self.0.lock().expect("not poisoned");
        for i in 0..60 {
            let at = [
                obs.pose.x + (i % 10) as f32 * 0.3,
                obs.pose.z + (i / 10) as f32 * 0.5 - 1.25,
            ];
            let full = obs.free_space.clearance(at);
            for within in [0.05, 0.3, 1.0, 3.0] {
                let bounded = obs.free_space.clearance_within(at, within);
                if full < within {
                    assert_eq!(bounded.to_bits(), full.to_bits(), "{at:?} within {within}");
                    seen.0 += 1;
                } else {
                    assert!(bounded >= within, "{at:?}: {bounded} within {within}");
                    seen.1 += 1;
                }
            }
        }
        Command::Straight
    }
}

#[test]
fn the_bounded_clearance_is_the_clearance_below_its_bound() {
    let seen = std::sync::Arc::new(std::sync::Mutex::new((0, 0)));
    fly(
        &shipped("test_4.ron"),
        0,
        Box::new(BoundedProbe(seen.clone())),
    );
    let (below, beyond) = *seen.lock().expect("not poisoned");
    assert!(
        below > 100 && beyond > 100,
        "both cases probed: {below} below the bound, {beyond} beyond"
    );
}
