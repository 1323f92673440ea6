//! A crate of one's own policies: a rule, a burn module of its own and a network trained by
//! kestrel's `train`, each registered by name beside the built-in policies, and flown by
//! kestrel's own `trials` command:
//!
//! ```sh
//! cargo run --release -- --headless --policy brightness
//! cargo run --release -- --headless --policy brightness:25 --policy bands --policy my-net:runs/a
//! ```

// `burn` by name in scope, for `#[derive(Module)]`: kestrel's, so no burn line in Cargo.toml.
use kestrel::burn;
use kestrel::burn::nn::{Linear, LinearConfig};
use kestrel::burn::prelude::*;
use kestrel::prelude::*;

/// Turns towards the brighter half of the band around the horizon, once the halves differ by
/// more than `threshold` gray levels (mean). Obstacles in the shipped maps are darker than the
/// sky and the far floor, so the brighter side is usually the open one: the kind of hand-made
/// rule the thesis's literature review starts from.
struct Brightness {
    threshold: f32,
}

impl Policy for Brightness {
    fn decide(&mut self, observation: &Observation) -> Command {
        let Some(frame) = observation.frames.latest() else {
            return Command::Straight; // flown without a camera
        };
        let [left, right] = halves(&frame.pixels);
        if left > right + self.threshold {
            Command::Left
        } else if right > left + self.threshold {
            Command::Right
        } else {
            Command::Straight
        }
    }
}

/// Mean gray level of the left and the right half of the middle third of a frame.
fn halves(pixels: &[u8]) -> [f32; 2] {
    let rows = HEIGHT / 3..2 * HEIGHT / 3;
    [0..WIDTH / 2, WIDTH / 2..WIDTH].map(|columns| {
        let sum: u32 = rows
            .clone()
            .flat_map(|y| &pixels[y * WIDTH + columns.start..y * WIDTH + columns.end])
            .map(|&p| p as u32)
            .sum();
        sum as f32 / (rows.len() * columns.len()) as f32
    })
}

/// A burn module of one's own: one linear layer from the two halves' brightness (0–1) to the
/// logits of left, straight and right, with weights set by hand (a trained one would load
/// them with `Module::load_file`).
#[derive(Module, Debug)]
struct BandsNet {
    fc: Linear,
}

impl BandsNet {
    fn new(device: &Device) -> Self {
        let fc = LinearConfig::new(2, 3).init(device);
        // logit(left) = 20·(l − r), logit(right) = 20·(r − l), logit(straight) = 1.
        let weight = Tensor::from_data([[20.0, 0.0, -20.0], [-20.0, 0.0, 20.0]], device);
        let bias = Tensor::from_data([0.0, 1.0, 0.0], device);
        Self {
            fc: Linear {
                weight: fc.weight.map(|_| weight),
                bias: fc.bias.map(|b| b.map(|_| bias)),
            },
        }
    }
}

/// Flies [`BandsNet`]: the most probable of its three commands.
struct Bands {
    net: BandsNet,
    device: Device,
}

impl Policy for Bands {
    fn decide(&mut self, observation: &Observation) -> Command {
        let Some(frame) = observation.frames.latest() else {
            return Command::Straight;
        };
        let input =
            Tensor::<2>::from_data([halves(&frame.pixels).map(|v| v / 255.0)], &self.device);
        let logits: Vec<f32> = self
            .net
            .fc
            .forward(input)
            .into_data()
            .try_to_vec()
            .expect("f32");
        let best = (0..3)
            .max_by(|&a, &b| logits[a].total_cmp(&logits[b]))
            .expect("3");
        [Command::Left, Command::Straight, Command::Right][best]
    }
}

/// Registers `brightness[:THRESHOLD]`, `bands`, and `my-net:RUN`: a 3D-CNN trained with kestrel's
/// `train --model 3dcnn --out RUN` (by default the bundled one), under a name of one's own.
struct MyPolicies;

impl Plugin for MyPolicies {
    fn build(&self, app: &mut App) {
        let mut registry = app.world_mut().get_resource_or_init::<PolicyRegistry>();
        registry.register(
            "brightness",
            "steer towards the brighter image half; brightness:THRESHOLD (gray levels, 15)",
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
        registry.register(
            "bands",
            "a hand-set burn layer over the image halves",
            |_| {
                let device = Device::default();
                Ok(Box::new(Bands {
                    net: BandsNet::new(&device),
                    device,
                }))
            },
        );
        registry.register(
            "my-net",
            "a 3D-CNN run of kestrel's `train`; my-net:RUN",
            |arg| {
                let run = if arg.is_empty() {
                    "assets/models/3dcnn"
                } else {
                    arg
                };
                let policy = LearnedPolicy::load(std::path::Path::new(run), ModelKind::Cnn3d)
                    .map_err(|e| e.to_string())?;
                Ok(Box::new(policy))
            },
        );
    }
}

fn main() -> kestrel::anyhow::Result<()> {
    // The built-in learned policies too, for the default rows and `--policy 3dcnn:RUN`.
    trials_main(&|app| {
        app.add_plugins((LearnedPoliciesPlugin, MyPolicies));
    })
}
