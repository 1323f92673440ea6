//! The causal 3D-CNN: exactly 15 frames reach each decision, one pass over a sequence gives
//! every clip's decision, streaming flight gives the full clip's logits, kestrel's kernels give
//! burn's results, training and flying do not depend on how threads share the work, and
//! sequence training trains (or refuses what it cannot train).

use burn::prelude::*;
use burn::tensor::Distribution;
use kestrel::learn::kernels::{Kernels, with_kernels};
use kestrel::learn::model::CausalCnn3d;
use kestrel::learn::{CAUSAL_REACH, LearnedPolicy, ModelConfig, ModelKind, Net, Temporal, Trainer};
use kestrel::vocab::{Frame, HEIGHT, RendererKind, WIDTH};

use crate::common::temp_dir;
use crate::learn::{camera_frames, config, synthetic_session};

fn causal_config(downsample: usize) -> ModelConfig {
    ModelConfig::new(ModelKind::Cnn3d, 15, WIDTH, HEIGHT, RendererKind::Cpu)
        .with_downsample(downsample)
        .with_temporal(Temporal::Causal)
}

fn causal(net: &Net) -> &CausalCnn3d {
    match net {
        Net::CausalCnn3d(m) => m,
        other => panic!("not the causal 3D-CNN: {other:?}"),
    }
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec().expect("f32")
}

fn worst(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn one_pass_over_a_sequence_gives_each_clips_decision() {
    let device = Device::flex();
    let config = causal_config(8);
    let net = config.init_seeded(3, &device);
    let (h, w) = (config.height(), config.width());
    let frames = Tensor::<4>::random([2, 40, h, w], Distribution::Default, &device);
    let all = causal(&net).forward_sequence(frames.clone());
    assert_eq!(all.dims(), [2, 40 - CAUSAL_REACH + 1, 3]);
    for s in 0..=40 - CAUSAL_REACH {
        let clip = net.trunk(frames.clone().narrow(1, s, CAUSAL_REACH));
        let seq = all.clone().narrow(1, s, 1).reshape([2, 3]);
        let off = worst(&values(clip), &values(seq));
        assert!(off <= 1e-5, "clip ending at frame {}: off by {off}", s + 14);
    }
}

#[test]
fn the_decision_at_frame_t_reads_exactly_frames_t_minus_14_to_t() {
    let device = Device::flex();
    let config = causal_config(8);
    let net = config.init_seeded(5, &device);
    let (h, w) = (config.height(), config.width());
    let frames = Tensor::<4>::random([1, 30, h, w], Distribution::Default, &device);
    let base = values(causal(&net).forward_sequence(frames.clone()));
    // Change frame 10 only: the decisions at frames 10 … 24 change, no other.
    let mut data = values(frames);
    for v in &mut data[10 * h * w..11 * h * w] {
        *v = 1.0 - *v;
    }
    let changed = Tensor::<4>::from_data(TensorData::new(data, [1, 30, h, w]), &device);
    let after = values(causal(&net).forward_sequence(changed));
    for (s, (a, b)) in base.chunks(3).zip(after.chunks(3)).enumerate() {
        let t = s + 14;
        if (10..10 + CAUSAL_REACH).contains(&t) {
            assert_ne!(a, b, "frame 10 must reach the decision at frame {t}");
        } else {
            assert_eq!(a, b, "frame 10 must not reach the decision at frame {t}");
        }
    }
}

#[test]
fn kestrels_kernels_give_burns_logits_and_gradients_for_the_whole_network() {
    let device = Device::flex().autodiff();
    let config = causal_config(4);
    let net = config.init_seeded(9, &device);
    let (h, w) = (config.height(), config.width());
    let frames = Tensor::<4>::random([3, 20, h, w], Distribution::Default, &device);
    let run = |kernels| {
        with_kernels(kernels, || {
            let logits = causal(&net).forward_sequence(frames.clone());
            let grads = logits.clone().powf_scalar(2.0).sum().backward();
            let params = burn::optim::GradientsParams::from_grads(grads, &net);
            let mut grads: Vec<f32> = Vec::new();
            struct Collect<'a>(&'a burn::optim::GradientsParams, &'a mut Vec<f32>);
            impl burn::module::ModuleVisitor for Collect<'_> {
                fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
                    if let Some(g) = self.0.get::<D>(param.id) {
                        self.1.extend(values(g));
                    }
                }
            }
            net.visit(&mut Collect(&params, &mut grads));
            (values(logits), grads)
        })
    };
    let (ours, ours_grads) = run(Kernels::Kestrel);
    let (theirs, theirs_grads) = run(Kernels::Burn);
    assert!(worst(&ours, &theirs) <= 1e-4, "logits");
    assert!(!ours_grads.is_empty() && ours_grads.len() == theirs_grads.len());
    let scale = theirs_grads.iter().fold(1.0f32, |m, g| m.max(g.abs()));
    let off = worst(&ours_grads, &theirs_grads) / scale;
    assert!(off <= 1e-4, "parameter gradients: off by {off} relative");
}

#[test]
fn sequence_training_trains_and_its_policy_streams_the_full_clips_logits() {
    let root = temp_dir("sequence-stream");
    let session = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    let mut settings = config(ModelKind::Cnn3d, &session, 80).with_sequence(8);
    // With the heading, whose term each window step adds to its clip's hidden layer.
    settings.model = settings
        .model
        .with_temporal(Temporal::Causal)
        .with_reads_heading(true)
        .with_hidden(16);
    let run = root.join("run");
    let eval = Trainer::create(&run, settings.clone(), Device::flex())
        .expect("trainer")
        .run(|_| {})
        .expect("training");
    // The same settings train the same run, bit for bit, however the threads share the work.
    let again = root.join("again");
    Trainer::create(&again, settings, Device::flex())
        .expect("trainer")
        .run(|_| {})
        .expect("training");
    let log = |dir: &std::path::Path| std::fs::read_to_string(dir.join("loss.csv")).expect("loss");
    assert_eq!(log(&run), log(&again), "two runs of one seed differ");
    let rows = kestrel::learn::train::read_loss_log(&run.join("loss.csv")).expect("loss log");
    let mean = |r: &[kestrel::learn::train::LossRow]| {
        r.iter().map(|r| r.loss).sum::<f32>() / r.len() as f32
    };
    assert!(
        mean(&rows[60..]) < 0.7 * mean(&rows[..5]),
        "sequence training lowers the loss: {:?}",
        rows.iter().map(|r| r.loss).collect::<Vec<_>>()
    );
    assert!(
        eval.test_accuracy > 0.6,
        "test accuracy {}",
        eval.test_accuracy
    );

    let mut policy = LearnedPolicy::load(&run, ModelKind::Cnn3d).expect("load");
    let data = kestrel::dataset::Dataset::open(&session).expect("dataset");
    for episode in data.episodes.iter().take(2) {
        let raw = episode.frames().expect("frames");
        let frames = camera_frames(
            &raw.chunks_exact(WIDTH * HEIGHT)
                .map(<[u8]>::to_vec)
                .collect::<Vec<_>>(),
        );
        for end in 0..frames.len() {
            let history: Vec<&Frame> = frames[(end + 1).saturating_sub(15)..=end].iter().collect();
            let pixels: Vec<&[u8]> = history.iter().map(|f| f.pixels.as_slice()).collect();
            let full = policy.logits(&pixels, 0.1);
            let streamed = policy.flight_logits(&history, 0.1);
            assert!(
                worst(&full, &streamed) <= 1e-5,
                "frame {end}: {full:?} vs {streamed:?}"
            );
            // A tick without a new frame decides on the same frame.
            assert_eq!(
                policy.flight_logits(&history, 0.1),
                streamed,
                "frame {end} again"
            );
        }
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn sequence_training_refuses_a_network_that_is_not_causal() {
    let root = temp_dir("sequence-refused");
    let session = synthetic_session(&root.join("data"), 3, 20, RendererKind::Cpu, false);
    for kind in [ModelKind::Cnn, ModelKind::Cnn3d] {
        let settings = config(kind, &session, 5).with_sequence(4);
        let run = root.join(format!("run-{}", kind.as_str()));
        let Err(err) = Trainer::create(&run, settings, Device::flex()) else {
            panic!("{kind:?} is not causal");
        };
        let err = err.to_string();
        assert!(
            err.contains("--sequence") && err.contains("causal"),
            "{err}"
        );
        assert!(!run.exists(), "nothing written for a refused run");
    }
    let mut bad = causal_config(8);
    bad.clip = 10;
    let settings = config(ModelKind::Cnn3d, &session, 5);
    let settings = kestrel::learn::TrainConfig {
        model: bad,
        ..settings
    };
    let Err(err) = Trainer::create(&root.join("run-clip"), settings, Device::flex()) else {
        panic!("a causal 3D-CNN over clips of 10");
    };
    let err = err.to_string();
    assert!(err.contains("15 frames") && err.contains("10"), "{err}");
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_bundled_3d_cnn_flies_the_same_trials_with_one_job_or_two_and_with_burns_kernels() {
    let root = temp_dir("jobs-3dcnn");
    let fly = |jobs: &str, kernels: &str| {
        let out = root.join(format!("jobs-{jobs}-{kernels}"));
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_trials"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "--headless",
                "--policy",
                // As the main job flies it (with the mirror view).
                kestrel::cli::BUNDLED_POLICIES[0],
                "--trials",
                "3",
            ])
            .args(["--map", "scenes/test_3.ron", "--map", "scenes/test_4.ron"])
            .args(["--jobs", jobs, "--kernels", kernels, "--out"])
            .arg(&out)
            .output()
            .expect("trials runs");
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        std::fs::read_to_string(out.join("trials.csv")).expect("trials.csv")
    };
    let streamed = fly("2", "kestrel");
    assert_eq!(fly("1", "kestrel"), streamed, "outcomes depend on --jobs");
    // burn's own kernels on whole clips: the reference the streaming flight must match.
    assert_eq!(fly("2", "burn"), streamed, "outcomes depend on --kernels");
    std::fs::remove_dir_all(&root).ok();
}
