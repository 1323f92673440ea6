//! A user-written policy plugin: steer towards the brighter half of the image.
//!
//! Obstacles in the shipped maps are darker than the sky and the far floor, so the brighter
//! side of the horizon band is usually the open one. This is the kind of hand-made rule the
//! thesis's literature review starts from, here as a plugin the `trials` command can fly:
//!
//! ```sh
//! cargo run --release --example brightness_policy -- --headless --policy brightness
//! ```
//!
//! See POLICIES.md for the walk-through.

use bevy::prelude::*;
use kestrel::components::policy::PolicyRegistry;
use kestrel::policy::{Observation, Policy};
use kestrel::systems::learned::LearnedPoliciesPlugin;
use kestrel::vocab::{Command, HEIGHT, WIDTH};

/// Turns towards the brighter half of the band around the horizon, once the halves differ by
/// more than `threshold` gray levels (mean).
struct Brightness {
    threshold: f32,
}

impl Policy for Brightness {
    fn decide(&mut self, observation: &Observation) -> Command {
        let Some(frame) = observation.frames.latest() else {
            return Command::Straight; // no camera: nothing to go on
        };
        let band = HEIGHT / 3..2 * HEIGHT / 3;
        let mean = |columns: std::ops::Range<usize>| {
            let mut sum = 0u64;
            for y in band.clone() {
                sum += frame.pixels[y * WIDTH + columns.start..y * WIDTH + columns.end]
                    .iter()
                    .map(|&p| p as u64)
                    .sum::<u64>();
            }
            sum as f32 / (band.len() * columns.len()) as f32
        };
        let (left, right) = (mean(0..WIDTH / 2), mean(WIDTH / 2..WIDTH));
        if left > right + self.threshold {
            Command::Left
        } else if right > left + self.threshold {
            Command::Right
        } else {
            Command::Straight
        }
    }
}

/// Registers `brightness` (argument: the threshold in gray levels, default 15).
struct BrightnessPolicyPlugin;

impl Plugin for BrightnessPolicyPlugin {
    fn build(&self, app: &mut App) {
        let mut registry = app.world_mut().get_resource_or_init::<PolicyRegistry>();
        registry.register(
            "brightness",
            "example plugin: steer towards the brighter image half; brightness:THRESHOLD",
            |arg| {
                let threshold = if arg.is_empty() {
                    15.0
                } else {
                    arg.parse()
                        .map_err(|_| format!("`{arg}` is not a threshold in gray levels"))?
                };
                Ok(Box::new(Brightness { threshold }))
            },
        );
    }
}

fn main() -> anyhow::Result<()> {
    // The shipped learned policies too, so that the default run (which flies the bundled
    // models) still works beside the new policy.
    kestrel::cli::trials_main(&|app| {
        app.add_plugins((LearnedPoliciesPlugin, BrightnessPolicyPlugin));
    })
}
