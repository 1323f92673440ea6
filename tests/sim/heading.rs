//! Incremental heading: Left and Right turn at the yaw rate while held (through the
//! first-order lag), Straight holds the heading, and the speed never changes.

use std::sync::{Arc, Mutex};

use kestrel::policy::{Observation, Policy};
use kestrel::vocab::{Command, Outcome};

use crate::common::{corridor, fly};

/// Holds `command` for the first `hold_s` seconds, then flies straight; logs every heading.
struct HoldFor {
    command: Command,
    hold_s: f64,
    log: Arc<Mutex<Vec<(f64, f32, f32, f32)>>>,
}

impl Policy for HoldFor {
    fn decide(&mut self, obs: &Observation) -> Command {
        let entry = (obs.time_s, obs.pose.heading, obs.pose.x, obs.pose.z);
        self.log.lock().expect("test log").push(entry);
        if obs.time_s < self.hold_s {
            self.command
        } else {
            Command::Straight
        }
    }
}

/// Heading change after holding `command` for `hold_s` and then flying straight for 1 s.
fn turn(command: Command, hold_s: f64) -> (f32, Vec<(f64, f32, f32, f32)>) {
    let log = Arc::new(Mutex::new(Vec::new()));
    let policy = HoldFor {
        command,
        hold_s,
        log: log.clone(),
    };
    let scene = corridor(60.0, &format!("timeout_s: {}", hold_s + 1.0));
    let episode = fly(&scene, 0, Box::new(policy));
    assert_eq!(episode.outcome, Some(Outcome::Timeout));
    let log = log.lock().expect("test log").clone();
    (episode.trajectory.last().expect("sampled").heading, log)
}

#[test]
fn holding_left_for_t_seconds_turns_by_yaw_rate_times_t() {
    let (yaw_rate, tau) = (60f32.to_radians(), 0.15f32);
    for hold in [0.4f64, 1.0] {
        let (heading, _) = turn(Command::Left, hold);
        // Decisions at k/15 s with k/15 < hold choose Left (k ≥ 1), each held 1/15 s. The
        // lag delays the start of the turn and prolongs its end by the same area, so once
        // it has settled the net turn is yaw_rate × held time.
        let ticks = (hold * 15.0).ceil() - 1.0;
        let expected = yaw_rate * (ticks / 15.0) as f32;
        assert!(
            (heading - expected).abs() < yaw_rate * 0.02,
            "held Left {hold} s: turned {heading} rad, expected {expected} (τ = {tau} s)"
        );
    }
}

#[test]
fn right_mirrors_left_and_straight_keeps_the_heading() {
    let (left, _) = turn(Command::Left, 1.0);
    let (right, _) = turn(Command::Right, 1.0);
    assert!(
        left > 0.5 && (left + right).abs() < 1e-3,
        "left {left}, right {right}"
    );
    let (straight, log) = turn(Command::Straight, 1.0);
    assert_eq!(straight, 0.0);
    assert!(log.iter().all(|&(_, h, _, z)| h == 0.0 && z == 0.0));
}

#[test]
fn the_turn_stops_when_the_command_is_released_and_speed_is_constant() {
    let (_, log) = turn(Command::Left, 1.0);
    // Released at 14/15 s; by 1.8 s the lag (τ = 0.15 s) has decayed below 1e-3 rad.
    let after: Vec<f32> = log.iter().filter(|e| e.0 >= 1.8).map(|e| e.1).collect();
    assert!(after.len() >= 3);
    let spread = after.iter().cloned().fold(f32::MIN, f32::max)
        - after.iter().cloned().fold(f32::MAX, f32::min);
    assert!(
        spread < 1e-3,
        "heading holds after release, spread {spread} rad"
    );
    for pair in log.windows(2) {
        let ((t0, _, x0, z0), (t1, _, x1, z1)) = (pair[0], pair[1]);
        let speed = (x1 - x0).hypot(z1 - z0) / (t1 - t0) as f32;
        assert!((speed - 1.5).abs() < 0.01, "speed {speed} m/s at t = {t0}");
    }
}
