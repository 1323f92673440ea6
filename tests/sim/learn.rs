//! Training with burn: clips, split, model shapes, loss going down, save/load, resume,
//! evaluation on held-out sessions, ensembles, the mirror view, and clear errors for bad datasets and model
//! files.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset;
use burn::prelude::*;
use kestrel::dataset::{EpisodeSummary, Label, Manifest, SessionWriter};
use kestrel::learn::flight::View;
use kestrel::learn::train::read_loss_log;
use kestrel::learn::{
    ClipBatcher, ClipShape, FcInput, LearnedPolicy, LrSchedule, ModelConfig, ModelKind, Preset,
    Recordings, Role, SplitFile, Temporal, TrainConfig, Trainer,
};
use kestrel::vocab::{Command, Frame, HEIGHT, RendererKind, WIDTH};

use crate::common::{ok, temp_dir};

/// The frame a synthetic pilot sees before choosing `command`: the side to turn to is bright,
/// the other dark (straight: both mid-gray), with a per-frame ripple so frames differ.
fn synthetic_frame(command: Command, ripple: u8) -> Vec<u8> {
    let (left, right) = match command {
        Command::Left => (210, 40),
        Command::Straight => (120, 120),
        Command::Right => (40, 210),
    };
    let mut pixels = vec![0u8; WIDTH * HEIGHT];
    for (i, p) in pixels.iter_mut().enumerate() {
        let x = i % WIDTH;
        let base: u8 = if x < WIDTH / 2 { left } else { right };
        *p = base.saturating_add(((x + i / WIDTH) as u8 ^ ripple) % 16);
    }
    pixels
}

/// A session of `episodes` episodes of `frames` frames whose labels follow the frames.
/// With `constant`, every frame of episode e is the gray level e (to trace clips).
pub fn synthetic_session(
    dir: &Path,
    episodes: usize,
    frames: usize,
    renderer: RendererKind,
    constant: bool,
) -> PathBuf {
    seeded_session(dir, episodes, frames, renderer, constant, 0)
}

/// [`synthetic_session`] whose episode e has seed `first_seed + e`: another recording of
/// other flights.
fn seeded_session(
    dir: &Path,
    episodes: usize,
    frames: usize,
    renderer: RendererKind,
    constant: bool,
    first_seed: u64,
) -> PathBuf {
    let manifest = Manifest::new(
        renderer,
        Path::new("scenes/train.ron"),
        "train",
        "synthetic",
    );
    let mut session = SessionWriter::create(dir, manifest).expect("session folder");
    for e in 0..episodes {
        let mut episode = session.begin_episode().expect("episode");
        for i in 0..frames {
            let command = Command::ALL[(i / 4 + e) % 3];
            let pixels = if constant {
                vec![e as u8; WIDTH * HEIGHT]
            } else {
                synthetic_frame(command, (i * 7 + e) as u8)
            };
            let label = Label {
                index: i as u64,
                t: (i + 1) as f64 / 15.0,
                label: command,
                executed: command,
                x: i as f32 * 0.1,
                z: 0.0,
                // Away from the goal and back, a different way in each episode.
                heading: 0.4 * (i as f32 * 0.2 + e as f32).sin(),
                flown_by: None,
                // The way the command turns, as a teacher's aim would lead it.
                aim: Some(0.3 * command.yaw_sign()),
            };
            episode.append(&pixels, &label).expect("append");
        }
        session
            .end_episode(episode, |written, expected| EpisodeSummary {
                outcome: None,
                frames: written,
                expected_frames: expected,
                seed: first_seed + e as u64,
                layout_seed: None,
                time_s: frames as f64 / 15.0,
            })
            .expect("end episode");
    }
    dir.to_owned()
}

/// A small, fast training config on `session` (1/8 size input, batch 16).
pub fn config(kind: ModelKind, session: &Path, iterations: usize) -> TrainConfig {
    let model = ModelConfig::new(kind, 15, WIDTH, HEIGHT, RendererKind::Cpu).with_downsample(8);
    TrainConfig::new(model, Preset::Cpu, vec![session.to_owned()], iterations)
        .with_batch_size(16)
        .with_learning_rate(0.003)
        .with_checkpoint_every(5)
        .with_eval_clips(200)
}

/// A tiny trained run, for the tests that fly or load one.
pub fn tiny_run(name: &str, kind: ModelKind, renderer: RendererKind) -> PathBuf {
    let root = temp_dir(name);
    let session = synthetic_session(&root.join("data"), 6, 40, renderer, false);
    let run = root.join("run");
    Trainer::create(&run, config(kind, &session, 30), Device::flex())
        .expect("trainer")
        .run(|_| {})
        .expect("training");
    run
}

#[test]
fn each_model_maps_a_batch_of_clips_to_three_logits() {
    let device = Device::flex();
    for kind in ModelKind::ALL {
        for (downsample, hidden) in [(1, 0), (4, 0), (4, 24)] {
            if hidden > 0 && kind == ModelKind::Dnn {
                continue;
            }
            for temporal in [Temporal::Same, Temporal::Causal] {
                let config = ModelConfig::new(kind, 15, WIDTH, HEIGHT, RendererKind::Cpu)
                    .with_downsample(downsample)
                    .with_temporal(temporal)
                    .with_reads_heading(true)
                    .with_hidden(hidden);
                let net = config.init(&device);
                let input = Tensor::<4>::zeros(
                    [2, config.frames_used(), config.height(), config.width()],
                    &device,
                );
                let what = format!("{kind:?} {temporal:?} at 1/{downsample}, hidden {hidden}");
                let trunk = net.trunk(input.clone());
                assert_eq!(trunk.dims(), [2, hidden.max(3)], "{what}");
                let headings = ClipBatcher::new(&config)
                    .compass_features(&[0.1.into(), (-0.1).into()], &device);
                assert_eq!(net.logits(input, headings).dims(), [2, 3], "{what}");
            }
        }
    }
}

#[test]
fn the_paper_size_networks_have_the_thesis_layer_sizes() {
    let device = Device::flex();
    let params = |kind, fc| {
        ModelConfig::new(kind, 15, WIDTH, HEIGHT, RendererKind::Cpu)
            .with_fc_input(fc)
            .init(&device)
            .num_params()
    };
    // Convolutions: 224 + 1 736 + 3 472 + 6 928 = 12 360. The FC layer reads 16 × 30 × 40
    // features per time step: 1 step (latest) or the 4 left after two 2×2×2 pools of 15
    // frames, each odd count padded with its oldest frame (all).
    assert_eq!(
        params(ModelKind::Cnn3d, FcInput::Latest),
        12_360 + 19_200 * 3 + 3
    );
    assert_eq!(
        params(ModelKind::Cnn3d, FcInput::All),
        12_360 + 4 * 19_200 * 3 + 3
    );
    // 2-D twin: 80 + 584 + 1 168 + 2 320 convolution weights and biases.
    assert_eq!(
        params(ModelKind::Cnn, FcInput::Latest),
        4_152 + 19_200 * 3 + 3
    );
    assert_eq!(
        params(ModelKind::Dnn, FcInput::Latest),
        19_200 * 100 + 100 + 2 * (100 * 100 + 100) + 100 * 3 + 3
    );
}

#[test]
fn clips_stay_inside_their_episode_and_pad_with_its_first_frame() {
    let dir = temp_dir("clips");
    let session = synthetic_session(&dir, 4, 20, RendererKind::Cpu, true);
    let recordings = Recordings::load(&[session], 4).expect("load");
    let (train, test) = recordings.split_frames(0.7, ClipShape::consecutive(15), 1);
    for data in [&train, &test] {
        for i in 0..data.len() {
            let clip = data.clip(i);
            assert_eq!(clip.frames.len(), 15 * 40 * 30);
            assert!(
                clip.frames.iter().all(|&p| p as usize == clip.episode),
                "clip ending at frame {} of episode {} holds another episode's frames",
                clip.end,
                clip.episode
            );
        }
    }
    assert_eq!(train.len() + test.len(), 4 * 20);
}

#[test]
fn the_episode_split_shares_no_episode_keeps_about_seventy_percent_and_ignores_the_seed() {
    let dir = temp_dir("split");
    let a = seeded_session(&dir.join("a"), 60, 3, RendererKind::Cpu, false, 0);
    let b = seeded_session(&dir.join("b"), 20, 3, RendererKind::Cpu, false, 500);
    let keys = |sessions: &[PathBuf]| {
        let recordings = Recordings::load(sessions, 8).expect("load");
        let keys: Vec<String> = recordings.episodes.iter().map(|e| e.key.clone()).collect();
        let split = recordings.split_episodes(0.7, 0.5, ClipShape::consecutive(1), &HashMap::new());
        let side = |d: &kestrel::learn::ClipDataset| -> Vec<String> {
            d.episodes().iter().map(|&e| keys[e].clone()).collect()
        };
        [
            side(&split.train),
            side(&split.validation),
            side(&split.test),
        ]
    };
    let [train, validation, test] = keys(std::slice::from_ref(&a));
    assert_eq!(train.len() + validation.len() + test.len(), 60);
    assert!(
        train
            .iter()
            .all(|k| !validation.contains(k) && !test.contains(k))
    );
    assert!(validation.iter().all(|k| !test.contains(k)));
    assert!(
        (30..=54).contains(&train.len()),
        "{} of 60 train",
        train.len()
    );
    assert!(!validation.is_empty() && !test.is_empty());
    // Another session read beside it leaves every episode of the first where it was.
    let [train2, validation2, test2] = keys(&[b, a]);
    for (before, after) in [
        (&train, &train2),
        (&validation, &validation2),
        (&test, &test2),
    ] {
        assert!(
            before.iter().all(|k| after.contains(k)),
            "{before:?} vs {after:?}"
        );
    }
    // The frame split, for comparison, puts clips of one episode on both sides.
    let session = synthetic_session(&dir.join("frames"), 10, 12, RendererKind::Cpu, false);
    let recordings = Recordings::load(&[session], 8).expect("load");
    let (train, test) = recordings.split_frames(0.7, ClipShape::consecutive(1), 3);
    assert!(train.episodes().iter().any(|e| test.episodes().contains(e)));
}

#[test]
fn an_episode_held_out_in_one_round_is_never_trained_on_in_the_next() {
    let dir = temp_dir("held-out");
    let round0_data = seeded_session(&dir.join("data-0"), 30, 3, RendererKind::Cpu, false, 0);
    let round1_data = seeded_session(&dir.join("data-1"), 30, 3, RendererKind::Cpu, false, 100);
    let round0 = dir.join("round-0");
    Trainer::create(
        &round0,
        config(ModelKind::Dnn, &round0_data, 5),
        Device::flex(),
    )
    .expect("round 0");
    let first = SplitFile::read(&round0).expect("round 0's split.json");
    let held: Vec<&str> = first
        .keys(Role::Validation)
        .chain(first.keys(Role::Test))
        .collect();
    assert!(!held.is_empty());
    // Round 1 pools both sessions, warm-starts from round 0, with another seed and a larger
    // training share: round 0's held-out episodes keep their sides all the same.
    let round1 = |name: &str, init_from: Option<PathBuf>| {
        let mut config = config(ModelKind::Dnn, &round0_data, 5)
            .with_seed(7)
            .with_train_fraction(0.95)
            .with_init_from(init_from);
        config.sessions = vec![round0_data.clone(), round1_data.clone()];
        Trainer::create(&dir.join(name), config, Device::flex()).expect("round 1");
        SplitFile::read(&dir.join(name)).expect("round 1's split.json")
    };
    let second = round1("round-1", Some(round0.join("model.bpk")));
    let trained: Vec<&str> = second.keys(Role::Train).collect();
    for key in &held {
        assert!(
            !trained.contains(key),
            "{key}: held out in round 0, trained in round 1"
        );
    }
    for role in [Role::Train, Role::Validation, Role::Test] {
        let kept: Vec<&str> = second.keys(role).collect();
        assert!(
            first.keys(role).all(|k| kept.contains(&k)),
            "{role:?} moved"
        );
    }
    // Without the warm start's split, that training share would train some of them.
    let fresh = round1("fresh", None);
    let fresh_trained: Vec<&str> = fresh.keys(Role::Train).collect();
    assert!(held.iter().any(|k| fresh_trained.contains(k)));
}

#[test]
fn a_few_training_steps_lower_the_loss_and_the_run_reports_accuracy() {
    for kind in ModelKind::ALL {
        let dir = temp_dir(&format!("train-{}", kind.as_str()));
        let session = synthetic_session(&dir.join("data"), 6, 40, RendererKind::Cpu, false);
        let run = dir.join("run");
        let eval = Trainer::create(&run, config(kind, &session, 30), Device::flex())
            .expect("trainer")
            .run(|_| {})
            .expect("training");
        let rows = read_loss_log(&run.join("loss.csv")).expect("loss.csv");
        assert_eq!(rows.len(), 30);
        let mean = |r: &[kestrel::learn::train::LossRow]| {
            r.iter().map(|r| r.loss).sum::<f32>() / r.len() as f32
        };
        let (first, last) = (mean(&rows[..5]), mean(&rows[25..]));
        assert!(last < 0.7 * first, "{kind:?}: loss {first} → {last}");
        assert!(eval.test_accuracy > 0.6, "{kind:?}: {eval:?}");
        for file in [
            "config.json",
            "train.json",
            "model.bpk",
            "eval.json",
            "loss.png",
            "confusion.png",
            "confusion_test.csv",
        ] {
            assert!(run.join(file).exists(), "{kind:?}: no {file}");
        }
    }
}

#[test]
fn training_is_seeded_and_a_resumed_run_matches_an_uninterrupted_one() {
    let dir = temp_dir("resume");
    let session = synthetic_session(&dir.join("data"), 4, 30, RendererKind::Cpu, false);
    let whole = dir.join("whole");
    Trainer::create(&whole, config(ModelKind::Cnn, &session, 10), Device::flex())
        .expect("trainer")
        .run(|_| {})
        .expect("training");
    // Stopped after 5 iterations (the checkpoint), then resumed to 10.
    let split = dir.join("split");
    Trainer::create(&split, config(ModelKind::Cnn, &session, 5), Device::flex())
        .expect("trainer")
        .run(|_| {})
        .expect("first half");
    let mut saved = TrainConfig::load(split.join("train.json")).expect("train.json");
    saved.iterations = 10;
    saved.save(split.join("train.json")).expect("save");
    let mut resumed_from = None;
    Trainer::resume(&split, Device::flex())
        .expect("resume")
        .run(|row| {
            resumed_from.get_or_insert(row.iteration);
        })
        .expect("second half");
    assert_eq!(resumed_from, Some(6), "resumes after the checkpoint");
    let a = read_loss_log(&whole.join("loss.csv")).expect("whole");
    let b = read_loss_log(&split.join("loss.csv")).expect("split");
    assert_eq!(a, b, "same seed, same batches, same losses");
}

#[test]
fn a_cosine_schedule_anneals_the_rate_and_older_runs_read_as_constant() {
    let rate = |i| LrSchedule::Cosine.rate(0.001, i, 100);
    assert_eq!(rate(1), 0.001, "the first iteration steps at the base rate");
    assert!((rate(51) - 0.0005).abs() < 1e-12, "half way: half the rate");
    assert!((1..100).all(|i| rate(i + 1) < rate(i)) && rate(100) > 0.0);
    assert!((1..=100).all(|i| LrSchedule::Constant.rate(0.001, i, 100) == 0.001));
    // Two runs of one seed step alike at the base rate, then apart: the losses of
    // iterations 1 and 2 (before and after the first step) agree, later ones do not.
    let dir = temp_dir("lr-schedule");
    let session = synthetic_session(&dir.join("data"), 4, 30, RendererKind::Cpu, false);
    let losses = |name: &str, schedule| {
        let run = dir.join(name);
        let c = config(ModelKind::Cnn, &session, 10).with_lr_schedule(schedule);
        Trainer::create(&run, c, Device::flex())
            .expect("trainer")
            .run(|_| {})
            .expect("training");
        read_loss_log(&run.join("loss.csv")).expect("loss.csv")
    };
    let (constant, cosine) = (
        losses("constant", LrSchedule::Constant),
        losses("cosine", LrSchedule::Cosine),
    );
    assert_eq!(constant[..2], cosine[..2]);
    assert_ne!(constant[2..], cosine[2..]);
    // A train.json from before the schedule trained at a constant rate.
    let path = dir.join("cosine/train.json");
    let mut saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("train.json")).expect("json");
    assert_eq!(saved["lr_schedule"], "cosine");
    saved.as_object_mut().expect("fields").remove("lr_schedule");
    std::fs::write(&path, saved.to_string()).expect("train.json");
    let read = TrainConfig::read(&path).expect("an older train.json reads");
    assert_eq!(read.lr_schedule, LrSchedule::Constant);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn weighting_key_clips_changes_the_loss_and_older_runs_read_as_unweighted() {
    // The synthetic session holds each command for 4 frames, so about 3 clips in 4 are key
    // clips. One seed: the same batches, and the same network before the first step.
    let dir = temp_dir("keyframe-weight");
    let session = synthetic_session(&dir.join("data"), 4, 30, RendererKind::Cpu, false);
    let losses = |name: &str, weight: Option<f32>| {
        let run = dir.join(name);
        let mut c = config(ModelKind::Cnn, &session, 3);
        if let Some(w) = weight {
            c = c.with_keyframe_weight(w);
        }
        Trainer::create(&run, c, Device::flex())
            .expect("trainer")
            .run(|_| {})
            .expect("training");
        read_loss_log(&run.join("loss.csv")).expect("loss.csv")
    };
    let (default, one, three) = (
        losses("default", None),
        losses("one", Some(1.0)),
        losses("three", Some(3.0)),
    );
    assert_eq!(default, one, "a weight of 1 trains as before, bit for bit");
    assert_ne!(
        default[0].loss, three[0].loss,
        "the first batch's mean is reweighted"
    );
    assert_eq!(
        default[0].accuracy, three[0].accuracy,
        "the same batch, the same network"
    );
    // A train.json from before the weight trained every clip alike.
    let path = dir.join("three/train.json");
    let mut saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("train.json")).expect("json");
    assert_eq!(saved["keyframe_weight"], 3.0);
    saved
        .as_object_mut()
        .expect("fields")
        .remove("keyframe_weight");
    std::fs::write(&path, saved.to_string()).expect("train.json");
    let read = TrainConfig::read(&path).expect("an older train.json reads");
    assert_eq!(read.keyframe_weight, 1.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_network_learning_the_aim_estimates_it_and_decides_as_one_that_does_not() {
    // The synthetic pilot aims 0.3 rad to the side it turns to, which its frames show.
    let dir = temp_dir("aim");
    let session = synthetic_session(&dir.join("data"), 4, 40, RendererKind::Cpu, false);
    let train = |name: &str, aim: bool| {
        let run = dir.join(name);
        let mut c = config(ModelKind::Cnn, &session, 60);
        c.model = c.model.with_hidden(16).with_learns_aim(aim);
        if aim {
            c = c.with_aim_weight(1.0);
        }
        let trained = Trainer::create(&run, c, Device::flex())
            .expect("trainer")
            .train(|_| {})
            .expect("training");
        (
            trained.net,
            read_loss_log(&run.join("loss.csv")).expect("loss.csv"),
        )
    };
    let (plain, plain_loss) = train("plain", false);
    let (aiming, aim_loss) = train("aim", true);
    // The aim's unit draws its weights after every other layer's: the same network and the
    // same first batch, whose loss adds the aim's error.
    assert_eq!(plain_loss[0].accuracy, aim_loss[0].accuracy);
    assert!(
        aim_loss[0].loss > plain_loss[0].loss,
        "the aim's error is in the loss"
    );
    let saved = ModelConfig::read(&dir.join("aim/config.json")).expect("config.json");
    assert!(saved.learns_aim);
    let device = Device::flex();
    let recordings = Recordings::load(&[session], saved.downsample).expect("load");
    let (clips, _) = recordings.split_frames(1.0, saved.clip_shape(), 0);
    let items: Vec<_> = (0..clips.len()).map(|i| clips.clip(i)).collect();
    let commands: Vec<usize> = items.iter().map(|c| c.label).collect();
    let batch = ClipBatcher::new(&saved).batch(items, &device);
    let (logits, estimate) =
        aiming.logits_and_aim(batch.frames.clone(), batch.compass_features.clone());
    assert_eq!(
        logits.into_data(),
        aiming
            .logits(batch.frames.clone(), batch.compass_features.clone())
            .into_data(),
        "the logits are what flight computes"
    );
    let estimate: Vec<f32> = estimate
        .expect("it learns the aim")
        .into_data()
        .try_to_vec()
        .expect("f32");
    let mean = |class: usize| {
        let of: Vec<f32> = (0..estimate.len())
            .filter(|&i| commands[i] == class)
            .map(|i| estimate[i])
            .collect();
        of.iter().sum::<f32>() / of.len() as f32
    };
    // 0.3 rad over the scale of 45° is ±0.38, and 0 flying straight.
    assert!(
        mean(0) > 0.2 && mean(2) < -0.2 && mean(0) > mean(1) && mean(1) > mean(2),
        "estimates by command: left {}, straight {}, right {}",
        mean(0),
        mean(1),
        mean(2)
    );
    let (_, none) = plain.logits_and_aim(batch.frames, batch.compass_features);
    assert!(
        none.is_none(),
        "a network without the unit estimates nothing"
    );
    // Bad settings are refused, naming what to change.
    let err = |c: TrainConfig| match Trainer::create(&dir.join("bad"), c, Device::flex()) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("accepted"),
    };
    let no_unit = config(ModelKind::Cnn, &dir.join("data"), 5).with_aim_weight(1.0);
    assert!(err(no_unit).contains("no aim to learn"));
    let mut no_hidden = config(ModelKind::Cnn, &dir.join("data"), 5);
    no_hidden.model = no_hidden.model.with_learns_aim(true);
    assert!(err(no_hidden).contains("needs hidden above 0"));
    // A train.json from before the aim trained on the commands alone.
    let path = dir.join("aim/train.json");
    let mut saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("train.json")).expect("json");
    saved.as_object_mut().expect("fields").remove("aim_weight");
    saved["model"]
        .as_object_mut()
        .expect("model")
        .remove("learns_aim");
    std::fs::write(&path, saved.to_string()).expect("train.json");
    let read = TrainConfig::read(&path).expect("an older train.json reads");
    assert_eq!((read.aim_weight, read.model.learns_aim), (0.0, false));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_seeded_network_is_the_same_while_other_threads_draw_weights() {
    let model = ModelConfig::new(ModelKind::Cnn3d, 15, WIDTH, HEIGHT, RendererKind::Cpu)
        .with_downsample(8)
        .with_temporal(Temporal::Causal)
        .with_reads_heading(true);
    let device = Device::flex();
    let input = Tensor::<4>::from_data(
        TensorData::new(
            (0..15 * 15 * 20)
                .map(|i| (i % 7) as f32 / 7.0)
                .collect::<Vec<f32>>(),
            [1, 15, 15, 20],
        ),
        &device,
    );
    let output = |net: &kestrel::learn::Net| -> Vec<f32> {
        net.trunk(input.clone())
            .into_data()
            .try_to_vec()
            .expect("f32")
    };
    let alone = output(&model.init_seeded(7, &device));
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let mut seed = 100;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                output(&model.init_seeded(seed, &Device::flex()));
                seed += 1;
            }
        });
        let again: Vec<Vec<f32>> = (0..20)
            .map(|_| output(&model.init_seeded(7, &device)))
            .collect();
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        assert!(again.iter().all(|o| *o == alone), "{alone:?} vs {again:?}");
    });
}

#[test]
fn the_saved_model_is_the_trained_model_in_memory() {
    let root = temp_dir("roundtrip");
    let session = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    let run = root.join("run");
    let mut c = config(ModelKind::Cnn3d, &session, 30);
    c.model = c.model.with_reads_heading(true).with_hidden(8);
    let trained = Trainer::create(&run, c, Device::flex())
        .expect("trainer")
        .train(|_| {})
        .expect("training");
    let policy = LearnedPolicy::load(&run, ModelKind::Cnn3d).expect("load");
    let config = policy.config().clone();
    let device = Device::flex();
    let loaded = config
        .init(&device)
        .try_load_file(run.join("model.bpk"))
        .expect("weights");
    let fresh = config.init_seeded(99, &device);
    let recordings = Recordings::load(&[session], config.downsample).expect("load");
    let (clips, _) = recordings.split_frames(1.0, config.clip_shape(), 0);
    let batch = ClipBatcher::new(&config).batch((0..40).map(|i| clips.clip(i)).collect(), &device);
    let logits = |net: &kestrel::learn::Net| -> Vec<f32> {
        net.logits(batch.frames.clone(), batch.compass_features.clone())
            .into_data()
            .try_to_vec()
            .expect("f32")
    };
    let in_memory = logits(&trained.net);
    assert_eq!(
        in_memory,
        logits(&loaded),
        "model.bpk holds the network as trained"
    );
    assert_ne!(in_memory, logits(&fresh), "and not an untrained one");
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn bad_datasets_and_model_files_give_clear_errors() {
    let dir = temp_dir("bad-learn");
    // A missing dataset names the manifest it looked for.
    let missing = dir.join("nowhere");
    let e = Recordings::load(&[missing], 4).unwrap_err().to_string();
    assert!(e.contains("nowhere") && e.contains("manifest.json"), "{e}");
    // A corrupt manifest is named with its line and column.
    let corrupt = dir.join("corrupt");
    std::fs::create_dir_all(&corrupt).unwrap();
    std::fs::write(corrupt.join("manifest.json"), "{ \"format_version\": ").unwrap();
    let e = Recordings::load(&[corrupt], 4).unwrap_err().to_string();
    assert!(e.contains("manifest.json") && e.contains("line"), "{e}");

    let run = tiny_run("bad-model", ModelKind::Cnn, RendererKind::Cpu);
    // Asking for another architecture than the run holds.
    let e = LearnedPolicy::load(&run, ModelKind::Dnn)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("config.json") && e.contains("`cnn` model"),
        "{e}"
    );
    // Weights of another architecture under a config that claims this one.
    let other = tiny_run("bad-model-dnn", ModelKind::Dnn, RendererKind::Cpu);
    std::fs::copy(other.join("model.bpk"), run.join("model.bpk")).unwrap();
    let e = LearnedPolicy::load(&run, ModelKind::Cnn)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.bpk") && e.contains("does not match"),
        "{e}"
    );
    // A config that does not match its weights (another input size).
    std::fs::copy(other.join("model.bpk"), other.join("weights.bak")).unwrap();
    let mut config = ModelConfig::load(other.join("config.json")).unwrap();
    config.downsample = 4;
    config.save(other.join("config.json")).unwrap();
    let e = LearnedPolicy::load(&other, ModelKind::Dnn)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.bpk") && e.contains("does not match"),
        "{e}"
    );
    // A truncated weights file, under its own config.
    config.downsample = 8;
    config.save(other.join("config.json")).unwrap();
    let bytes = std::fs::read(other.join("weights.bak")).unwrap();
    std::fs::write(other.join("model.bpk"), &bytes[..bytes.len() / 2]).unwrap();
    let e = LearnedPolicy::load(&other, ModelKind::Dnn)
        .unwrap_err()
        .to_string();
    assert!(e.contains("model.bpk"), "{e}");
    // Configs that name a network that cannot be built: the error names the file and field.
    let text = std::fs::read_to_string(other.join("config.json")).unwrap();
    for (field, bad, message) in [
        // Found by `fuzz model`: a downsample of 0 divided by zero while building the network.
        (
            "\"downsample\": 8",
            "\"downsample\": 0",
            "downsample: 1, 2, 4 or 8, not 0",
        ),
        // A hidden layer on the DNN, which has its own.
        (
            "\"hidden\": 0",
            "\"hidden\": 16",
            "hidden: the dnn has three hidden layers",
        ),
        // A frame stride on a network that reads one frame, and one past the camera's history.
        (
            "\"frame_stride\": 1",
            "\"frame_stride\": 2",
            "frame_stride: the dnn reads the newest frame alone",
        ),
        (
            "\"frame_stride\": 1",
            "\"frame_stride\": 4",
            "frame_stride: 1 to 3, not 4",
        ),
        // Channels on a network without convolutions, and too few.
        (
            "\"channels\": 8",
            "\"channels\": 16",
            "channels: the dnn has no convolutions",
        ),
        (
            "\"channels\": 8",
            "\"channels\": 0",
            "channels: 1 to 64, not 0",
        ),
    ] {
        let changed = text.replace(field, bad);
        assert_ne!(changed, text, "the config names {field}");
        std::fs::write(other.join("config.json"), changed).unwrap();
        let e = LearnedPolicy::load(&other, ModelKind::Dnn)
            .unwrap_err()
            .to_string();
        assert!(e.contains("config.json") && e.contains(message), "{e}");
    }
    // A run folder that is not there.
    let e = LearnedPolicy::load(&dir.join("no-run"), ModelKind::Cnn)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no-run") && e.contains("no such run"), "{e}");
}

#[test]
fn the_train_command_names_a_missing_dataset_or_a_bad_flag_and_writes_nothing() {
    let dir = temp_dir("train-cli");
    let train = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_train"))
            .args(args)
            .arg("--data")
            .arg(dir.join("no-data"))
            .arg("--out")
            .arg(dir.join("run"))
            .output()
            .expect("train runs");
        assert!(!out.status.success());
        assert!(!dir.join("run").exists(), "nothing written for {args:?}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let stderr = train(&["--model", "cnn"]);
    assert!(
        stderr.contains("no-data") && stderr.contains("manifest.json"),
        "{stderr}"
    );
    let stderr = train(&["--model", "dnn", "--hidden", "8"]);
    assert!(
        stderr.contains("--hidden 8") && stderr.contains("the dnn has three hidden layers"),
        "{stderr}"
    );
    // The yaw rate is read beside the heading.
    let stderr = train(&["--model", "3dcnn", "--yaw-rate", "--no-heading"]);
    assert!(
        stderr.contains("--yaw-rate") && stderr.contains("--no-heading"),
        "{stderr}"
    );
    // A frame stride is the 3D-CNN's, and its clips are not sequence training's windows.
    let stderr = train(&["--model", "cnn", "--frame-stride", "2"]);
    assert!(
        stderr.contains("--frame-stride 2") && stderr.contains("the cnn reads the newest frame"),
        "{stderr}"
    );
    // Channels are the convolutions'.
    let stderr = train(&["--model", "dnn", "--channels", "16"]);
    assert!(
        stderr.contains("--channels 16") && stderr.contains("the dnn has no convolutions"),
        "{stderr}"
    );
    // A key clip's weight is positive, and sequence training weighs by class instead.
    let stderr = train(&["--model", "cnn", "--keyframe-weight", "0"]);
    assert!(
        stderr.contains("--keyframe-weight 0") && stderr.contains("positive"),
        "{stderr}"
    );
    let stderr = train(&[
        "--model",
        "3dcnn",
        "--keyframe-weight",
        "2",
        "--sequence",
        "4",
    ]);
    assert!(
        stderr.contains("--keyframe-weight") && stderr.contains("--sequence"),
        "{stderr}"
    );
}

#[test]
fn a_trained_run_is_evaluated_on_held_out_sessions() {
    let run = tiny_run("evaluate", ModelKind::Cnn, RendererKind::Cpu);
    let dir = temp_dir("evaluate-data");
    let fresh = synthetic_session(&dir.join("fresh"), 3, 40, RendererKind::Cpu, false);
    let policy = LearnedPolicy::load(&run, ModelKind::Cnn).expect("run");
    let (confusion, episodes) = policy
        .evaluate(std::slice::from_ref(&fresh), 0)
        .expect("evaluate");
    assert_eq!(
        (confusion.total(), episodes),
        (3 * 40, 3),
        "every clip, once"
    );
    // The synthetic frames show their label: the tiny network learned that.
    assert!(confusion.accuracy() > 0.6, "{confusion:?}");
    let (sample, _) = policy
        .evaluate(std::slice::from_ref(&fresh), 50)
        .expect("evaluate");
    assert_eq!(sample.total(), 50);

    // Frames from another renderer are refused, naming the session.
    let gpu = synthetic_session(&dir.join("gpu"), 2, 10, RendererKind::Gpu, false);
    let e = policy.evaluate(&[gpu], 0).unwrap_err().to_string();
    assert!(e.contains("gpu") && e.contains("renderer"), "{e}");

    // The command prints the scores and writes nothing into the run.
    let evaluate = |extra: &[&std::ffi::OsStr]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_train"))
            .arg("--evaluate")
            .arg(&run)
            .arg("--data")
            .arg(&fresh)
            .args(extra)
            .output()
            .expect("train runs")
    };
    let before = std::fs::read_dir(&run).expect("run").count();
    let stdout = String::from_utf8(ok(evaluate(&[])).stdout).expect("utf-8");
    assert!(
        stdout.contains("cnn of ")
            && stdout.contains("120 clips of 3 held-out episodes")
            && stdout.contains("balanced accuracy"),
        "{stdout}"
    );
    assert_eq!(std::fs::read_dir(&run).expect("run").count(), before);
    // --evaluate with --out is a usage error naming both flags.
    let out = evaluate(&["--out".as_ref(), dir.join("run").as_os_str()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("--evaluate") && stderr.contains("--out"),
        "{stderr}"
    );
    assert!(!dir.join("run").exists());
}

/// Softmax of three logits, as a policy turns them into probabilities.
fn probabilities(logits: [f32; 3]) -> [f32; 3] {
    let e = logits.map(f32::exp);
    let sum: f32 = e.iter().sum();
    e.map(|v| v / sum)
}

/// A tiny causal 3D-CNN that reads the heading, trained for 20 iterations on `session` with
/// `seed` into `run`.
fn causal_run(run: &Path, session: &Path, seed: u64) {
    let mut settings = config(ModelKind::Cnn3d, session, 20).with_seed(seed);
    settings.model = settings
        .model
        .with_temporal(Temporal::Causal)
        .with_reads_heading(true);
    Trainer::create(run, settings, Device::flex())
        .expect("trainer")
        .run(|_| {})
        .expect("training");
}

/// 25 synthetic camera frames whose command changes every 4 frames.
fn synthetic_pixels() -> Vec<Vec<u8>> {
    (0..25)
        .map(|i| synthetic_frame(Command::ALL[(i / 4) % 3], i as u8))
        .collect()
}

/// Frames as the camera hands them to a policy: numbered from 0 in each episode.
pub fn camera_frames(episode: &[Vec<u8>]) -> Vec<Frame> {
    episode
        .iter()
        .enumerate()
        .map(|(i, pixels)| Frame {
            index: i as u64,
            time_s: i as f64 / 15.0,
            pixels: pixels.clone(),
            renderer: RendererKind::Cpu,
        })
        .collect()
}

#[test]
fn an_ensemble_acts_on_the_mean_of_its_members_probabilities() {
    let root = temp_dir("ensemble");
    let session = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    for (name, seed) in [("a", 1), ("b", 2)] {
        causal_run(&root.join(name), &session, seed);
    }
    let write = |name: &str, text: &str| {
        let dir = root.join(name);
        std::fs::create_dir_all(&dir).expect("folder");
        std::fs::write(dir.join("ensemble.json"), text).expect("ensemble.json");
        dir
    };
    let ensemble = write("ensemble", r#"{"members": ["../a", "../b"]}"#);
    let a = LearnedPolicy::load(&root.join("a"), ModelKind::Cnn3d).expect("a");
    let b = LearnedPolicy::load(&root.join("b"), ModelKind::Cnn3d).expect("b");
    let mut both = LearnedPolicy::load(&ensemble, ModelKind::Cnn3d).expect("ensemble");
    assert_eq!((a.members(), both.members()), (1, 2));

    // In flight (streaming, frame by frame) the ensemble's probabilities are the members'
    // mean, computed from each member's whole clip.
    let frames = camera_frames(&synthetic_pixels());
    let mut members_differ = false;
    for end in 0..frames.len() {
        let history: Vec<&Frame> = frames[(end + 1).saturating_sub(15)..=end].iter().collect();
        let pixels: Vec<&[u8]> = history.iter().map(|f| f.pixels.as_slice()).collect();
        let (pa, pb) = (
            probabilities(a.logits(&pixels, 0.1)),
            probabilities(b.logits(&pixels, 0.1)),
        );
        let flown = probabilities(both.flight_logits(&history, 0.1));
        for k in 0..3 {
            let mean = (pa[k] + pb[k]) / 2.0;
            assert!(
                (flown[k] - mean).abs() < 1e-5,
                "frame {end}: {flown:?}, members {pa:?} {pb:?}"
            );
        }
        members_differ |= (pa[0] - pb[0]).abs() > 1e-3;
    }
    assert!(members_differ, "two seeds make two networks");

    // Evaluation scores the ensemble on every clip.
    let (confusion, episodes) = both
        .evaluate(std::slice::from_ref(&session), 0)
        .expect("evaluate");
    assert_eq!((confusion.total(), episodes), (6 * 40, 6));

    // An ensemble of one is its member, bit for bit.
    let one = write("one", r#"{"members": ["../a"]}"#);
    let one = LearnedPolicy::load(&one, ModelKind::Cnn3d).expect("one");
    let pixels: Vec<&[u8]> = frames[..15].iter().map(|f| f.pixels.as_slice()).collect();
    assert_eq!(one.logits(&pixels, 0.3), a.logits(&pixels, 0.3));

    // A run folder whose weights change (a retrained round) is read again, not the copy the
    // process kept from the first reading.
    let retrained = root.join("retrained");
    std::fs::create_dir_all(&retrained).expect("mkdir");
    for (file, from) in [("config.json", "a"), ("model.bpk", "a")] {
        std::fs::copy(root.join(from).join(file), retrained.join(file)).expect("copy");
    }
    let load = || LearnedPolicy::load(&retrained, ModelKind::Cnn3d).expect("retrained");
    assert_eq!(load().logits(&pixels, 0.3), a.logits(&pixels, 0.3));
    std::fs::copy(root.join("b/model.bpk"), retrained.join("model.bpk")).expect("copy");
    assert_eq!(load().logits(&pixels, 0.3), b.logits(&pixels, 0.3));

    // Bad ensembles name the file and the member.
    let error =
        |dir: &Path, kind: ModelKind| LearnedPolicy::load(dir, kind).unwrap_err().to_string();
    let e = error(&ensemble, ModelKind::Cnn);
    assert!(e.contains("a/config.json") && e.contains("`3dcnn`"), "{e}");
    let e = error(
        &write("missing", r#"{"members": ["../a", "../nowhere"]}"#),
        ModelKind::Cnn3d,
    );
    assert!(
        e.contains("nowhere") && e.contains("no such run folder"),
        "{e}"
    );
    let e = error(&write("empty", r#"{"members": []}"#), ModelKind::Cnn3d);
    assert!(
        e.contains("ensemble.json") && e.contains("names no run"),
        "{e}"
    );
    let e = error(&write("typo", r#"{"member": ["../a"]}"#), ModelKind::Cnn3d);
    assert!(e.contains("ensemble.json") && e.contains("member"), "{e}");
    let e = error(
        &write("nested", r#"{"members": ["../a", "../one"]}"#),
        ModelKind::Cnn3d,
    );
    assert!(e.contains("ensemble itself"), "{e}");
    // A member trained on another renderer's frames cannot share the ensemble's input.
    let other = root.join("other");
    std::fs::create_dir_all(&other).expect("folder");
    std::fs::copy(root.join("b/model.bpk"), other.join("model.bpk")).expect("weights");
    let config = std::fs::read_to_string(root.join("b/config.json")).expect("config");
    assert!(config.contains(r#""renderer":"cpu""#) || config.contains(r#""renderer": "cpu""#));
    std::fs::write(
        other.join("config.json"),
        config.replace(r#""cpu""#, r#""gpu""#),
    )
    .expect("config");
    let e = error(
        &write("mixed", r#"{"members": ["../a", "../other"]}"#),
        ModelKind::Cnn3d,
    );
    assert!(
        e.contains("other/config.json") && e.contains("differs from the first member"),
        "{e}"
    );
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_mirror_view_flies_a_left_right_symmetric_policy() {
    let root = temp_dir("mirror-view");
    let session = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    let run = root.join("run");
    causal_run(&run, &session, 0);
    let load = |view| {
        LearnedPolicy::load(&run, ModelKind::Cnn3d)
            .expect("run")
            .with_view(view)
    };
    let plain = load(View::Plain);
    let (mut mirror, mut in_mirror) = (load(View::Mirror), load(View::Mirror));
    assert_eq!((mirror.members(), mirror.view()), (1, View::Mirror));

    let flip = |pixels: &Vec<u8>| -> Vec<u8> {
        pixels
            .chunks_exact(WIDTH)
            .flat_map(|row| row.iter().rev().copied())
            .collect()
    };
    let pixels = synthetic_pixels();
    let frames = camera_frames(&pixels);
    let flipped = camera_frames(&pixels.iter().map(flip).collect::<Vec<_>>());
    let mut lopsided = false;
    for end in 0..frames.len() {
        let start = (end + 1).saturating_sub(15);
        let seen: Vec<&Frame> = frames[start..=end].iter().collect();
        let mirrored: Vec<&Frame> = flipped[start..=end].iter().collect();
        let a: Vec<&[u8]> = seen.iter().map(|f| f.pixels.as_slice()).collect();
        let b: Vec<&[u8]> = mirrored.iter().map(|f| f.pixels.as_slice()).collect();
        let p = probabilities(mirror.flight_logits(&seen, 0.2));
        let q = probabilities(in_mirror.flight_logits(&mirrored, -0.2));
        let straight_on = probabilities(plain.logits(&a, 0.2));
        let from_mirror = probabilities(plain.logits(&b, -0.2));
        for k in 0..3 {
            // What the policy does in a mirror is the mirror image of what it does.
            assert!(
                (p[k] - q[2 - k]).abs() < 1e-5,
                "frame {end}: {p:?} vs {q:?}"
            );
            // Its probability is the mean of the two questions, the mirrored one swapped back.
            let mean = (straight_on[k] + from_mirror[2 - k]) / 2.0;
            assert!((p[k] - mean).abs() < 1e-5, "frame {end}: {p:?} vs {mean}");
        }
        lopsided |= (straight_on[0] - from_mirror[2]).abs() > 1e-3;
    }
    assert!(
        lopsided,
        "a network trained briefly is not symmetric by itself"
    );

    let (confusion, _) = mirror
        .evaluate(std::slice::from_ref(&session), 0)
        .expect("evaluate");
    assert_eq!(confusion.total(), 6 * 40);
    assert!(confusion.accuracy() > 0.6, "{confusion:?}");
    std::fs::remove_dir_all(&root).ok();
}
