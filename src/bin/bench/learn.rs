//! `bench learn` and `bench profile`: training throughput, decision latency and where a
//! training step goes, for each network, preset, convolution kernel and 3D-CNN form, on
//! random clips.

use std::time::Instant;

use burn::data::dataloader::batcher::Batcher;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::Distribution;
use kestrel::learn::kernels::{self, Kernels, set_kernels};
use kestrel::learn::{Clip, ClipBatcher, ModelConfig, ModelKind, Net, Preset, Temporal};
use kestrel::vocab::{HEIGHT, HISTORY_LEN, RendererKind, WIDTH};

/// What one row of `bench learn` measures.
#[derive(Debug, Clone, Copy)]
struct Row {
    kind: ModelKind,
    temporal: Temporal,
    kernels: Kernels,
    /// Clips per window for sequence training; 0 trains on clips.
    sequence: usize,
    /// Channels of the first convolutions (`train --channels`).
    channels: usize,
}

impl Row {
    fn label(&self) -> String {
        let form = match (self.kind, self.temporal, self.sequence) {
            (ModelKind::Cnn3d, Temporal::Same, _) => "same, clips".to_owned(),
            (ModelKind::Cnn3d, Temporal::Causal, 0) => "causal, clips".to_owned(),
            (ModelKind::Cnn3d, Temporal::Causal, n) => format!("causal, windows of {n}"),
            _ => "clips".to_owned(),
        };
        let form = match self.channels {
            8 => form,
            c => format!("{form}, {c} ch"),
        };
        let kernels = match self.kernels {
            Kernels::Kestrel => "kestrel",
            Kernels::Burn => "burn",
        };
        format!("{:<5} {kernels:<7} {form:<29}", self.kind.as_str())
    }

    fn config(&self, preset: Preset) -> ModelConfig {
        ModelConfig::new(self.kind, HISTORY_LEN, WIDTH, HEIGHT, RendererKind::Cpu)
            .with_downsample(preset.downsample())
            .with_temporal(self.temporal)
            .with_channels(self.channels)
    }
}

/// `frames` random gray frames of the config's input size, in 0–1, as `[n, frames, h, w]`.
fn random_frames(config: &ModelConfig, n: usize, frames: usize, device: &Device) -> Tensor<4> {
    Tensor::random(
        [n, frames, config.height(), config.width()],
        Distribution::Default,
        device,
    )
}

/// Training samples per second (clip-equivalent for sequence training) over `steps` timed
/// steps of batch 50, after one untimed.
fn training_rate(row: Row, config: &ModelConfig, steps: usize, device: &Device) -> f64 {
    set_kernels(row.kernels);
    let train = device.clone().autodiff();
    let mut model = config.init_seeded(0, &train);
    let mut optim = AdamConfig::new().init();
    let loss = burn::nn::loss::CrossEntropyLossConfig::new().init(&train);
    let batcher = ClipBatcher::new(config);
    let clip = |i: usize| Clip {
        frames: (0..config.frames_used() * config.width() * config.height())
            .map(|p| ((p * 31 + i * 17) % 251) as u8)
            .collect(),
        label: i % 3,
        compass: 0.0.into(),
        aim: None,
        episode: 0,
        end: i,
    };
    let mut elapsed = 0.0;
    let mut samples = 0;
    for step in 0..=steps {
        let start = Instant::now();
        let (logits, n) = match (&model, row.sequence) {
            (Net::CausalCnn3d(net), t) if t > 0 => {
                let windows = 50usize.div_ceil(t);
                let frames = random_frames(config, windows, t + config.frames_used() - 1, &train);
                (
                    net.forward_sequence(frames).reshape([windows * t, 3]),
                    windows * t,
                )
            }
            _ => {
                let batch = batcher.batch((0..50).map(|i| clip(i + step)).collect(), &train);
                (model.trunk(batch.frames), 50)
            }
        };
        let targets: Vec<i64> = (0..n as i64).map(|i| i % 3).collect();
        let targets = Tensor::<1, Int>::from_data(TensorData::new(targets, [n]), &train);
        let l = loss.forward(logits, targets);
        let grads = GradientsParams::from_grads(l.backward(), &model);
        model = optim.step(0.005, model, grads);
        // Step 0 warms up allocations and is not counted.
        if step > 0 {
            elapsed += start.elapsed().as_secs_f64();
            samples += n;
        }
    }
    samples as f64 / elapsed
}

/// Milliseconds per decision on one clip: the whole clip, or for a causal 3D-CNN with
/// `streaming` one newest frame into a full stream.
fn latency_ms(row: Row, config: &ModelConfig, streaming: bool, device: &Device) -> f64 {
    set_kernels(row.kernels);
    let net = config.init_seeded(0, device);
    let runs = 20;
    if let (Net::CausalCnn3d(net), true) = (&net, streaming) {
        let mut stream = net.stream();
        let frame = || random_frames(config, 1, 1, device);
        for _ in 0..HISTORY_LEN {
            net.step(&mut stream, frame());
        }
        let start = Instant::now();
        for _ in 0..runs {
            net.step(&mut stream, frame());
        }
        return 1e3 * start.elapsed().as_secs_f64() / runs as f64;
    }
    let one = random_frames(config, 1, config.frames_used(), device);
    let _ = net.trunk(one.clone()).into_data();
    let start = Instant::now();
    for _ in 0..runs {
        let _ = net.trunk(one.clone()).into_data();
    }
    1e3 * start.elapsed().as_secs_f64() / runs as f64
}

/// On a rayon pool of `threads` threads.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// `bench learn`: every row (of `only`'s kernels) at every preset, the convolutional
/// networks' rows once per count of `channels`.
// Long by design: a benchmark reads best as the one sequence of set-ups and timings it
// prints, row by row.
pub fn learning(
    device: Device,
    cpu_only: bool,
    inference_only: bool,
    only: Option<Kernels>,
    channels: &[usize],
) {
    let threads = rayon::current_num_threads();
    println!(
        "\nburn on {device:?}, {threads} rayon threads; batch 50, Adam; random 15-frame clips"
    );
    println!(
        "{:<5} {:<7} {:<29} {:<6} {:>7} {:>20} {:>16} {:>16}",
        "model",
        "kernels",
        "form",
        "preset",
        "input",
        "samples/s training",
        "ms/decision, 1 t",
        format!("ms/decision, {threads} t"),
    );
    let mut rows = vec![
        Row {
            kind: ModelKind::Cnn3d,
            temporal: Temporal::Same,
            kernels: Kernels::Burn,
            sequence: 0,
            channels: 8,
        },
        Row {
            kind: ModelKind::Cnn3d,
            temporal: Temporal::Causal,
            kernels: Kernels::Burn,
            sequence: 0,
            channels: 8,
        },
        Row {
            kind: ModelKind::Cnn3d,
            temporal: Temporal::Causal,
            kernels: Kernels::Kestrel,
            sequence: 0,
            channels: 8,
        },
    ];
    for sequence in [25, 50, 100] {
        rows.push(Row {
            sequence,
            ..rows[2]
        });
    }
    for kind in [ModelKind::Cnn, ModelKind::Dnn] {
        for kernels in [Kernels::Burn, Kernels::Kestrel] {
            rows.push(Row {
                kind,
                temporal: Temporal::Same,
                kernels,
                sequence: 0,
                channels: 8,
            });
        }
    }
    rows.retain(|row| only.is_none_or(|k| k == row.kernels));
    // The DNN has no convolutions: its row comes with the default channels alone.
    let rows: Vec<Row> = channels
        .iter()
        .flat_map(|&channels| {
            rows.iter()
                .filter(move |row| channels == 8 || row.kind != ModelKind::Dnn)
                .map(move |row| Row { channels, ..*row })
        })
        .collect();
    let presets: &[Preset] = if cpu_only {
        &[Preset::Cpu]
    } else {
        &[Preset::Cpu, Preset::Paper]
    };
    for &preset in presets {
        for row in &rows {
            let config = row.config(preset);
            // The paper-size 3D-CNN on burn's kernels takes tens of seconds a step here.
            let steps = match (row.kind, preset, row.kernels) {
                (ModelKind::Cnn3d, Preset::Paper, Kernels::Burn) => 1,
                (ModelKind::Cnn3d, Preset::Paper, _) => 2,
                _ => 6,
            };
            let training = if inference_only {
                "–".to_owned()
            } else {
                format!("{:.1}", training_rate(*row, &config, steps, &device))
            };
            let latency = |threads, streaming| {
                on_threads(threads, || latency_ms(*row, &config, streaming, &device))
            };
            // Sequence rows share the streaming flight of the causal clip row.
            let causal = row.temporal == Temporal::Causal && row.kind == ModelKind::Cnn3d;
            let (one, all) = if row.sequence > 0 {
                ("–".to_owned(), "–".to_owned())
            } else {
                let streaming = causal && row.kernels == Kernels::Kestrel;
                let show = |ms: f64| {
                    if streaming {
                        format!("{ms:.2} stream")
                    } else {
                        format!("{ms:.2}")
                    }
                };
                (
                    show(latency(1, streaming)),
                    show(latency(threads, streaming)),
                )
            };
            println!(
                "{} {:<6} {:>3}×{:<3} {training:>20} {one:>16} {all:>16}",
                row.label(),
                format!("{preset:?}").to_lowercase(),
                config.width(),
                config.height(),
            );
        }
    }
    set_kernels(Kernels::Kestrel);
}

/// `bench profile`: forward and backward time of each convolution of the causal 3D-CNN in
/// one batch-50 training step, with each kernel, beside the whole step.
// Long by design: a benchmark reads best as the one sequence of set-ups and timings it
// prints, row by row.
pub fn profile(device: Device, cpu_only: bool) {
    let presets: &[Preset] = if cpu_only {
        &[Preset::Cpu]
    } else {
        &[Preset::Cpu, Preset::Paper]
    };
    let train = device.clone().autodiff();
    println!(
        "\nwhere a training step of the causal 3D-CNN goes: batch 50 clips, {} rayon threads, ms",
        rayon::current_num_threads()
    );
    let causal = Row {
        kind: ModelKind::Cnn3d,
        temporal: Temporal::Causal,
        kernels: Kernels::Kestrel,
        sequence: 0,
        channels: 8,
    };
    for &preset in presets {
        let config = causal.config(preset);
        let (w, h) = (config.width(), config.height());
        // (layer, channels in → out, input frames, input size, temporal dilation)
        let layers = [
            ("conv1", 1, 8, 15, (h, w), 1),
            ("conv2", 8, 8, 13, (h, w), 1),
            ("conv3", 8, 16, 10, (h / 2, w / 2), 2),
            ("conv4", 16, 16, 6, (h / 2, w / 2), 2),
        ];
        println!(
            "{:<6} {:>7} {:<8} {:>10} {:>10} {:>10} {:>10} {:>8}",
            "preset", "input", "layer", "burn fwd", "burn bwd", "ours fwd", "ours bwd", "speed-up"
        );
        let mut totals = [0.0; 4];
        for (name, ci, co, t, (lh, lw), d) in layers {
            let module = burn::nn::conv::Conv3dConfig::new([ci, co], [3, 3, 3])
                .with_padding(burn::nn::PaddingConfig3d::Explicit(0, 1, 1))
                .with_dilation([d, 1, 1])
                .init(&train);
            let mut times = [0.0; 4];
            for (k, kernels) in [Kernels::Burn, Kernels::Kestrel].into_iter().enumerate() {
                set_kernels(kernels);
                let runs = if preset == Preset::Paper && kernels == Kernels::Burn {
                    1
                } else {
                    3
                };
                for run in 0..=runs {
                    // As in the network: the frames need no gradient, the features do.
                    let x = Tensor::<5>::random([50, ci, t, lh, lw], Distribution::Default, &train);
                    let x = if name == "conv1" { x } else { x.require_grad() };
                    let start = Instant::now();
                    let y = kernels::conv_relu(&module, x);
                    let forward = start.elapsed().as_secs_f64();
                    let loss = y.sum();
                    let start = Instant::now();
                    let _ = loss.backward();
                    let backward = start.elapsed().as_secs_f64();
                    if run > 0 {
                        times[2 * k] += 1e3 * forward / runs as f64;
                        times[2 * k + 1] += 1e3 * backward / runs as f64;
                    }
                }
            }
            for (total, time) in totals.iter_mut().zip(times) {
                *total += time;
            }
            println!(
                "{:<6} {:>3}×{:<3} {name:<8} {:>10.0} {:>10.0} {:>10.0} {:>10.0} {:>7.1}×",
                format!("{preset:?}").to_lowercase(),
                w,
                h,
                times[0],
                times[1],
                times[2],
                times[3],
                (times[0] + times[1]) / (times[2] + times[3]),
            );
        }
        let steps = if preset == Preset::Paper { 1 } else { 4 };
        let step_ms = |kernels| {
            let row = Row { kernels, ..causal };
            1e3 * 50.0 / training_rate(row, &config, steps, &device)
        };
        let (burn, ours) = (step_ms(Kernels::Burn), step_ms(Kernels::Kestrel));
        println!(
            "{:<6} {:>3}×{:<3} {:<8} {:>10.0} {:>10.0} {:>10.0} {:>10.0} {:>7.1}×",
            "",
            w,
            h,
            "4 convs",
            totals[0],
            totals[1],
            totals[2],
            totals[3],
            (totals[0] + totals[1]) / (totals[2] + totals[3]),
        );
        println!(
            "{:<6} {:>3}×{:<3} {:<8} {:>21.0} {:>21.0} {:>7.1}×",
            "",
            w,
            h,
            "step",
            burn,
            ours,
            burn / ours
        );
    }
    set_kernels(Kernels::Kestrel);
}
