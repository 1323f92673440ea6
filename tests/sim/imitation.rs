//! Learning to fly like the teacher: clip assembly, flight and training agreeing bit for bit,
//! every frame reaching the 3D-CNN, the 3-D pool, mirroring, DAgger end to end with resume,
//! the bundled models, and clear errors for bad input.

use std::path::{Path, PathBuf};
use std::process::Command as Process;
use std::sync::Arc;

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset as _;
use burn::nn::pool::MaxPool2dConfig;
use burn::prelude::*;
use kestrel::dataset::{
    Dataset, EpisodeSummary, FlownBy, Label, Labelled, Manifest, SessionWriter,
};
use kestrel::learn::data::{Clip, mirror_label};
use kestrel::learn::model::max_pool_2x2x2;
use kestrel::learn::{
    ClipBatcher, ClipShape, Compass, FcInput, LearnedPolicy, ModelConfig, ModelKind, Recordings,
    Temporal, TrainConfig, Trainer,
};
use kestrel::vocab::{Command, FRAMES_KEPT, Frame, HEIGHT, RendererKind, WIDTH};

use crate::common::temp_dir;
use crate::learn::{config, synthetic_session, tiny_run};

/// One episode of `frames` frames, frame i a flat gray of level `10 + i` at heading
/// `i / 100` rad, labels cycling.
fn gray_ramp_session(dir: &Path, frames: usize) -> PathBuf {
    gray_ramp_session_flown(dir, frames, Labelled::Every, |_| FlownBy::Pilot)
}

/// [`gray_ramp_session`] with frame i flown by `flown_by(i)`, the session's labels `labelled`.
fn gray_ramp_session_flown(
    dir: &Path,
    frames: usize,
    labelled: Labelled,
    flown_by: impl Fn(usize) -> FlownBy,
) -> PathBuf {
    gray_ramp_session_commanded(dir, frames, labelled, flown_by, |i| Command::ALL[i % 3])
}

/// [`gray_ramp_session_flown`] with frame i labelled `command(i)`.
fn gray_ramp_session_commanded(
    dir: &Path,
    frames: usize,
    labelled: Labelled,
    flown_by: impl Fn(usize) -> FlownBy,
    command: impl Fn(usize) -> Command,
) -> PathBuf {
    let manifest = Manifest {
        labelled,
        ..Manifest::new(RendererKind::Cpu, Path::new("x.ron"), "x", "synthetic")
    };
    let mut session = SessionWriter::create(dir, manifest).expect("session");
    let mut episode = session.begin_episode().expect("episode");
    for i in 0..frames {
        let label = Label {
            index: i as u64,
            t: (i + 1) as f64 / 15.0,
            label: command(i),
            executed: command(i),
            x: 0.0,
            z: 0.0,
            heading: i as f32 / 100.0,
            flown_by: Some(flown_by(i)),
            aim: None,
        };
        episode
            .append(&vec![10 + i as u8; WIDTH * HEIGHT], &label)
            .expect("append");
    }
    session
        .end_episode(episode, |frames, expected_frames| EpisodeSummary {
            outcome: None,
            frames,
            expected_frames,
            seed: 0,
            layout_seed: None,
            time_s: frames as f64 / 15.0,
        })
        .expect("end");
    dir.to_owned()
}

/// Which frames of a gray-ramp session (frame i flat at level 10 + i) a clip of `size`-pixel
/// frames holds, oldest first.
fn ramp_frames(clip: &Clip, size: usize) -> Vec<usize> {
    clip.frames
        .chunks_exact(size)
        .map(|f| {
            assert!(f.iter().all(|&p| p == f[0]), "a frame stays flat");
            f[0] as usize - 10
        })
        .collect()
}

#[test]
fn the_clip_ending_at_t_is_frames_t_minus_14_to_t_padded_with_frame_0() {
    let dir = temp_dir("clip-ramp");
    let session = gray_ramp_session(&dir, 40);
    let recordings = Recordings::load(&[session], 8).expect("load");
    let (all, _) = recordings.split_frames(1.0, ClipShape::consecutive(15), 0);
    assert_eq!(all.len(), 40);
    let size = (WIDTH / 8) * (HEIGHT / 8);
    for i in 0..all.len() {
        let clip = all.clip(i);
        let t = clip.end;
        let levels = ramp_frames(&clip, size);
        let expected: Vec<usize> = (0..15).map(|k| (t + k).saturating_sub(14)).collect();
        assert_eq!(levels, expected, "clip ending at {t}");
        assert_eq!(clip.label, t % 3, "the label is labels[{t}]");
        // The compass: headings[t], and the yaw rate since frame t − 1 (0.01 rad a frame at
        // 15 Hz), none at the first frame, as flight reads it.
        let compass = |f: usize| (f as f32 / 100.0, if f == 0 { 0.0 } else { 0.15 });
        let close = |c: Compass, (heading, rate): (f32, f32)| {
            c.heading == heading && (c.yaw_rate - rate).abs() < 1e-4
        };
        assert!(
            close(clip.compass, compass(t)),
            "the compass is frame {t}'s: {:?}",
            clip.compass
        );
        // Sequence training's window of 5 clips ending at t: each clip's own compass.
        let window = all.window(i, 5);
        for (s, c) in window.compasses.iter().enumerate() {
            let end = (t + s).saturating_sub(4);
            assert!(
                close(*c, compass(end)),
                "window ending at {t}, clip {s}: {c:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_strided_clip_holds_every_nth_frame_up_to_t_padded_with_frame_0() {
    let dir = temp_dir("clip-stride");
    let session = gray_ramp_session(&dir, 40);
    let recordings = Recordings::load(&[session], 8).expect("load");
    let size = (WIDTH / 8) * (HEIGHT / 8);
    for stride in [2, 3] {
        let shape = ClipShape { frames: 15, stride };
        assert_eq!(shape.span(), 14 * stride + 1);
        let (all, _) = recordings.clone().split_frames(1.0, shape, 0);
        assert_eq!(all.len(), 40, "a clip ends at every labelled frame");
        for i in 0..all.len() {
            let clip = all.clip(i);
            let t = clip.end;
            let levels = ramp_frames(&clip, size);
            let expected: Vec<usize> = (0..15)
                .map(|k| t.saturating_sub((14 - k) * stride))
                .collect();
            assert_eq!(levels, expected, "stride {stride}, clip ending at {t}");
            assert_eq!(clip.label, t % 3, "the label is labels[{t}]");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_human_gated_session_trains_only_on_takeovers_with_the_rest_as_their_context() {
    let dir = temp_dir("takeover-ramp");
    let taken = |i: usize| (20..30).contains(&i);
    let by = |i| {
        if taken(i) {
            FlownBy::Takeover
        } else {
            FlownBy::Student
        }
    };
    let session = gray_ramp_session_flown(&dir, 40, Labelled::Takeovers, by);
    let recordings = Recordings::load(std::slice::from_ref(&session), 8).expect("load");
    let (all, _) = recordings.split_frames(1.0, ClipShape::consecutive(15), 0);
    let mut ends: Vec<usize> = (0..all.len()).map(|i| all.clip(i).end).collect();
    let at = |end: usize| {
        ends.iter()
            .position(|&e| e == end)
            .expect("a clip ends there")
    };
    let (first, third) = (at(20), at(22));
    ends.sort_unstable();
    assert_eq!(
        ends,
        (20..30).collect::<Vec<_>>(),
        "clips end at takeover frames only"
    );
    // The first takeover clip sees the student's frames 6..=19 before it.
    let size = (WIDTH / 8) * (HEIGHT / 8);
    let clip = all.clip(first);
    let levels: Vec<u8> = clip.frames.chunks_exact(size).map(|f| f[0] - 10).collect();
    assert_eq!(levels, (6..=20).collect::<Vec<u8>>());
    // A window ending at frame 22 trains on the clips ending at 20..=22 only.
    let window = all.window(third, 5);
    assert_eq!(
        window.labels,
        vec![None, None, Some(20 % 3), Some(21 % 3), Some(22 % 3)]
    );
    let stats = Dataset::open(&session).expect("open").stats(&session);
    assert!(
        stats.contains("takeovers: 1, 10 frames, the only labels (human-gated)"),
        "{stats}"
    );
    // The same frames in a session that labels every frame, or one written before the
    // field existed, train on all 40.
    let every = gray_ramp_session_flown(&dir.join("every"), 40, Labelled::Every, by);
    let manifest = every.join("manifest.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).expect("read")).expect("json");
    json.as_object_mut().expect("object").remove("labelled");
    std::fs::write(&manifest, json.to_string()).expect("write");
    let recordings = Recordings::load(std::slice::from_ref(&every), 8).expect("load");
    assert_eq!(
        recordings
            .split_frames(1.0, ClipShape::consecutive(15), 0)
            .0
            .len(),
        40
    );
    // Labels led by 4 frames (`train --label-lead 4`): a frame takes the command 4 frames on
    // and is a label only if that frame is, so the takeover's labels move to frames 16..=25
    // and the last 4 frames of an episode are not trained on.
    let led = |session: &Path| {
        let mut recordings = Recordings::load(&[session.to_owned()], 8).expect("load");
        recordings.lead_labels(4);
        let (all, _) = recordings.split_frames(1.0, ClipShape::consecutive(15), 0);
        let mut labels: Vec<(usize, usize)> = (0..all.len())
            .map(|i| (all.clip(i).end, all.clip(i).label))
            .collect();
        labels.sort_unstable();
        labels
    };
    let lead =
        |frames: std::ops::Range<usize>| frames.map(|e| (e, (e + 4) % 3)).collect::<Vec<_>>();
    assert_eq!(led(&session), lead(16..26));
    assert_eq!(led(&every), lead(0..36));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn key_clips_are_those_whose_command_changed_in_the_3_frames_before() {
    // Straight for frames 0..10, left for 10..20, straight again for 20..40.
    let dir = temp_dir("key-clips");
    let command = |i: usize| {
        if (10..20).contains(&i) {
            Command::Left
        } else {
            Command::Straight
        }
    };
    let session =
        gray_ramp_session_commanded(&dir, 40, Labelled::Every, |_| FlownBy::Pilot, command);
    let recordings = Recordings::load(std::slice::from_ref(&session), 8).expect("load");
    let (all, _) = recordings.split_frames(1.0, ClipShape::consecutive(15), 0);
    let mut keys: Vec<usize> = (0..all.len())
        .map(|i| all.clip(i))
        .filter(|c| all.is_key(c.episode, c.end))
        .map(|c| c.end)
        .collect();
    keys.sort_unstable();
    assert_eq!(keys, vec![10, 11, 12, 20, 21, 22]);
    assert_eq!(all.key_share(), 6.0 / 40.0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn flight_and_training_see_the_same_clip_and_give_the_same_logits() {
    let root = temp_dir("agree");
    let session = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    // Networks that read the heading too, so that its input is checked as well: the
    // thesis's padded 3D-CNN, and the causal one with a hidden layer, which streams in flight,
    // without and with the yaw rate, with clips of every other and every third frame
    // (spanning 29 and 43 frames, longer than the episodes' 40: padded as in flight), and
    // with other channel counts than the default 8.
    for (name, temporal, hidden, yaw_rate, stride, channels) in [
        ("same", Temporal::Same, 0, false, 1, 8),
        ("causal-hidden", Temporal::Causal, 16, false, 1, 8),
        ("causal-yaw-rate", Temporal::Causal, 16, true, 1, 8),
        ("causal-stride-2", Temporal::Causal, 16, false, 2, 8),
        ("causal-stride-3", Temporal::Causal, 0, true, 3, 8),
        ("causal-channels-5", Temporal::Causal, 16, false, 1, 5),
        ("same-channels-12", Temporal::Same, 0, false, 1, 12),
    ] {
        let run = root.join(name);
        let mut c = config(ModelKind::Cnn3d, &session, 30);
        c.model = c
            .model
            .with_reads_heading(true)
            .with_temporal(temporal)
            .with_hidden(hidden)
            .with_reads_yaw_rate(yaw_rate)
            .with_frame_stride(stride)
            .with_channels(channels);
        Trainer::create(&run, c, Device::flex())
            .expect("trainer")
            .run(|_| {})
            .expect("training");
        flight_and_training_agree(&run, &session);
    }
    std::fs::remove_dir_all(&root).ok();
}

/// Replays the first episode of `session` through the policy of `run`, whole clips and
/// streamed, and compares each decision with the network's output on the dataset's clip.
fn flight_and_training_agree(run: &Path, session: &Path) {
    let mut policy = LearnedPolicy::load(run, ModelKind::Cnn3d).expect("load");
    let config = policy.config().clone();
    let device = Device::flex();
    let net = config
        .init(&device)
        .try_load_file(run.join("model.bpk"))
        .expect("weights");
    let data = Dataset::open(session).expect("dataset");
    let episode = &data.episodes[0];
    let raw = episode.frames().expect("frames");
    let frames: Vec<&[u8]> = raw.chunks_exact(WIDTH * HEIGHT).collect();
    let camera =
        crate::learn::camera_frames(&frames.iter().map(|f| f.to_vec()).collect::<Vec<_>>());
    let recordings = Recordings::load(&[session.to_owned()], config.downsample).expect("load");
    let (all, _) = recordings.split_frames(1.0, config.clip_shape(), 0);
    let batcher = ClipBatcher::new(&config);
    for i in 0..all.len() {
        let clip = all.clip(i);
        if clip.episode != 0 {
            continue;
        }
        // What the policy sees in flight: the history up to this frame, as much as a camera
        // keeps.
        let history = &frames[(clip.end + 1).saturating_sub(FRAMES_KEPT)..=clip.end];
        // The compass as flight reads it: the newest frame's heading, and the yaw rate from
        // the heading one frame before.
        let heading = episode.labels[clip.end].heading;
        let yaw_rate = match clip.end {
            0 => 0.0,
            t => kestrel::learn::model::yaw_rate(episode.labels[t - 1].heading, heading),
        };
        let compass = Compass { heading, yaw_rate };
        assert_eq!(
            clip.compass, compass,
            "the clip's compass is its newest frame's"
        );
        let flown = policy.logits(history, compass);
        let batch = batcher.batch(vec![clip.clone()], &device);
        let trained: Vec<f32> = net
            .logits(batch.frames, batch.compass_features)
            .into_data()
            .try_to_vec()
            .expect("f32");
        assert_eq!(flown.to_vec(), trained, "frame {}", clip.end);
        // Flight streams the causal network; it decides as the whole clip does.
        let streamed: Vec<&Frame> = camera[(clip.end + 1).saturating_sub(FRAMES_KEPT)..=clip.end]
            .iter()
            .collect();
        let streamed = policy.flight_logits(&streamed, compass);
        let off = streamed
            .iter()
            .zip(&flown)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(off <= 1e-5, "frame {}: streamed {streamed:?}", clip.end);
    }
}

#[test]
fn the_oldest_frame_of_a_clip_reaches_the_3d_cnn_output() {
    let device = Device::flex();
    for fc in [FcInput::All, FcInput::Latest] {
        let config = ModelConfig::new(ModelKind::Cnn3d, 15, WIDTH, HEIGHT, RendererKind::Cpu)
            .with_downsample(8)
            .with_fc_input(fc);
        let net = config.init_seeded(7, &device);
        let (h, w) = (config.height(), config.width());
        let base = Tensor::<4>::random([1, 15, h, w], burn::tensor::Distribution::Default, &device);
        let mut changed = base.clone().into_data().try_to_vec::<f32>().expect("f32");
        for v in &mut changed[..h * w] {
            *v = 1.0 - *v;
        }
        let changed = Tensor::<4>::from_data(TensorData::new(changed, [1, 15, h, w]), &device);
        let a: Vec<f32> = net.trunk(base).into_data().try_to_vec().expect("f32");
        let b: Vec<f32> = net.trunk(changed).into_data().try_to_vec().expect("f32");
        match fc {
            FcInput::All => assert_ne!(a, b, "the oldest frame must change the logits"),
            // The latest time step alone reaches back 10 frames: documented, and checked.
            FcInput::Latest => assert!(
                a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6),
                "fc-input latest sees the newest 10 frames: {a:?} vs {b:?}"
            ),
        }
    }
}

#[test]
fn the_3d_max_pool_substitute_equals_a_brute_force_pool() {
    let device = Device::flex();
    let pool = MaxPool2dConfig::new([2, 2]).init();
    for (t, h, w) in [(15usize, 6usize, 8usize), (8, 5, 7), (1, 2, 2)] {
        let x = Tensor::<5>::random(
            [2, 3, t, h, w],
            burn::tensor::Distribution::Default,
            &device,
        );
        let v: Vec<f32> = x.clone().into_data().try_to_vec().expect("f32");
        let out = max_pool_2x2x2(&pool, x);
        let (t2, h2, w2) = (t.div_ceil(2), h / 2, w / 2);
        assert_eq!(out.dims(), [2, 3, t2, h2, w2]);
        let got: Vec<f32> = out.into_data().try_to_vec().expect("f32");
        // Odd counts repeat the oldest frame in front: padded index p is frame max(p-1, 0).
        let pad = t % 2;
        let at = |b: usize, c: usize, f: usize, y: usize, x: usize| {
            v[(((b * 3 + c) * t + f) * h + y) * w + x]
        };
        for b in 0..2 {
            for c in 0..3 {
                for f in 0..t2 {
                    for y in 0..h2 {
                        for x in 0..w2 {
                            let mut best = f32::NEG_INFINITY;
                            for df in 0..2 {
                                let frame = (2 * f + df).saturating_sub(pad);
                                for dy in 0..2 {
                                    for dx in 0..2 {
                                        best = best.max(at(b, c, frame, 2 * y + dy, 2 * x + dx));
                                    }
                                }
                            }
                            let i = (((b * 3 + c) * t2 + f) * h2 + y) * w2 + x;
                            assert_eq!(got[i], best, "t {t}: ({b},{c},{f},{y},{x})");
                        }
                    }
                }
            }
        }
    }
    // Every time step into the fully connected layer: the FcInput::All forward runs.
    let config = ModelConfig::new(ModelKind::Cnn3d, 15, WIDTH, HEIGHT, RendererKind::Cpu)
        .with_downsample(4)
        .with_fc_input(FcInput::All);
    let out = config
        .init(&device)
        .trunk(Tensor::zeros([3, 15, 30, 40], &device));
    assert_eq!(out.dims(), [3, 3]);
}

#[test]
fn a_mirrored_left_clip_is_labelled_right_and_mirroring_twice_is_the_identity() {
    let (w, h) = (6, 2);
    let frames: Vec<u8> = (0..2 * w * h).map(|i| i as u8).collect();
    let clip = Clip {
        frames,
        label: 0,
        compass: Compass {
            heading: 0.3,
            yaw_rate: 0.5,
        },
        aim: Some(0.2),
        episode: 3,
        end: 9,
    };
    let mirrored = clip.mirrored(w);
    assert_eq!(mirrored.label, 2, "left becomes right");
    assert_eq!(
        mirrored.aim,
        Some(-0.2),
        "an aim left of the heading becomes one right of it"
    );
    assert_eq!(
        mirrored.compass,
        Compass {
            heading: -0.3,
            yaw_rate: -0.5
        },
        "a heading left of the goal becomes one right of it, turning the other way"
    );
    assert_eq!(&mirrored.frames[..w], &[5, 4, 3, 2, 1, 0], "rows reversed");
    assert_eq!(mirrored.mirrored(w), clip);
    assert_eq!(mirror_label(1), 1, "straight stays straight");
}

fn dagger() -> Process {
    let mut cmd = Process::new(env!("CARGO_BIN_EXE_dagger"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    cmd
}

fn run_ok(cmd: &mut Process) -> String {
    let out = cmd.output().expect("runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    text
}

#[test]
fn dagger_aggregates_rounds_and_resumes_after_a_stop_between_rounds() {
    let dir = temp_dir("dagger");
    let args = |cmd: &mut Process| {
        cmd.args([
            "--model",
            "dnn",
            "--rounds",
            "1",
            "--minutes",
            "0.3",
            "--iterations",
            "4",
            "--trials",
            "1",
            "--validation",
            "scenes/validation.ron:2",
            "--validation",
            "scenes/validation_poles.ron:1",
            "--map",
            "scenes/test_1.ron",
            "--out",
        ])
        .arg(&dir);
    };
    let mut first = dagger();
    args(&mut first);
    run_ok(&mut first);
    let rounds = std::fs::read_to_string(dir.join("rounds.csv")).expect("rounds.csv");
    assert_eq!(
        rounds.lines().count(),
        3,
        "header and two rounds:\n{rounds}"
    );
    assert!(
        rounds.starts_with(
            "round,beta,frames,validation_success,validation_farthest_m,\
             validation_poles_success,validation_poles_farthest_m,\
             report_only_test_1_success,report_only_test_1_farthest_m,\
             labels,takeovers_per_min\n"
        ),
        "the validation suites' columns, then the map's marked report-only:\n{rounds}"
    );
    let chosen: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("chosen.json")).expect("chosen.json"),
    )
    .expect("json");
    assert_eq!(
        chosen["chosen_on"],
        serde_json::json!(["validation", "validation_poles"]),
        "{chosen}"
    );
    // The round chosen has the best mean success over the suites.
    let mean = |line: &str| {
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap_or(0.0)).collect();
        (cells[3] + cells[5]) / 2.0
    };
    let best = rounds
        .lines()
        .skip(1)
        .map(mean)
        .fold(f64::NEG_INFINITY, f64::max);
    let rate = chosen["validation_success"].as_f64().expect("a rate");
    assert!((rate - best).abs() < 1e-3, "{chosen} vs\n{rounds}");
    assert!(dir.join("rounds.png").exists());
    let train = TrainConfig::load(dir.join("round-1/model/train.json")).expect("train.json");
    assert_eq!(
        train.sessions,
        vec![dir.join("round-0/data"), dir.join("round-1/data")],
        "round 1 trains on round 0's data too"
    );
    assert_eq!(
        train.init_from,
        Some(dir.join("round-0/model/model.bpk")),
        "warm start"
    );
    let flown: Vec<FlownBy> = Dataset::open(&dir.join("round-1/data"))
        .expect("round 1 data")
        .episodes
        .iter()
        .flat_map(|e| e.labels.iter().filter_map(|l| l.flown_by))
        .collect();
    assert!(
        flown.contains(&FlownBy::Student),
        "the student flies in round 1"
    );
    assert!(
        !flown.contains(&FlownBy::Perturbation),
        "no perturbations after round 0"
    );
    // Stopped after round 0: round 1 is gone, round 0 must be kept as it is.
    let kept = std::fs::read(dir.join("round-0/model/model.bpk")).expect("model");
    let round0_data = std::fs::metadata(dir.join("round-0/data/manifest.json"))
        .and_then(|m| m.modified())
        .expect("mtime");
    std::fs::remove_dir_all(dir.join("round-1")).expect("remove round 1");
    let text = run_ok(dagger().args(["--resume", "--out"]).arg(&dir));
    assert!(text.contains("round 1"), "{text}");
    assert_eq!(
        std::fs::read(dir.join("round-0/model/model.bpk")).expect("model"),
        kept,
        "round 0 is not retrained"
    );
    assert_eq!(
        std::fs::metadata(dir.join("round-0/data/manifest.json"))
            .and_then(|m| m.modified())
            .expect("mtime"),
        round0_data,
        "round 0 is not re-recorded"
    );
    assert!(dir.join("round-1/trials/summary.md").exists());
    assert_eq!(
        std::fs::read_to_string(dir.join("rounds.csv")).expect("rounds.csv"),
        rounds,
        "the resumed run reproduces the same rounds"
    );
    // A run folder moved elsewhere keeps its rounds.
    let moved = dir.with_extension("moved");
    std::fs::rename(&dir, &moved).expect("move the run");
    run_ok(dagger().args(["--resume", "--out"]).arg(&moved));
    assert_eq!(
        std::fs::read_to_string(moved.join("rounds.csv")).expect("rounds.csv"),
        rounds,
        "a moved run reads its rounds' trials"
    );
    std::fs::rename(&moved, &dir).expect("move it back");

    // Extending the run: a shorter --rounds, a --scene without added rounds and a setting of
    // the run are refused, naming the flag, and change nothing.
    let settings = std::fs::read_to_string(dir.join("dagger.json")).expect("dagger.json");
    for (flags, named) in [
        (&["--rounds", "0"][..], "--rounds 0"),
        (&["--scene", "scenes/dense.ron"][..], "--scene"),
        (&["--beta", "0.9"][..], "--beta"),
    ] {
        let out = dagger()
            .args(["--resume", "--out"])
            .arg(&dir)
            .args(flags)
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && stderr.contains(named), "{stderr}");
        assert_eq!(
            std::fs::read_to_string(dir.join("dagger.json")).expect("dagger.json"),
            settings,
            "{named}: the settings are kept"
        );
    }
    // A larger --rounds adds rounds; --scene and --round-iterations with it are those of the
    // added rounds only.
    run_ok(
        dagger()
            .args(["--resume", "--rounds", "2", "--scene", "scenes/dense.ron"])
            .args(["--round-iterations", "3", "--out"])
            .arg(&dir),
    );
    let extended = std::fs::read_to_string(dir.join("rounds.csv")).expect("rounds.csv");
    assert!(
        extended.starts_with(&rounds) && extended.lines().count() == 4,
        "the earlier rounds stay as they were:\n{extended}"
    );
    let scene_of = |round: usize| {
        Dataset::open(&dir.join(format!("round-{round}/data")))
            .expect("round data")
            .manifest
            .scene_name
    };
    assert_eq!((scene_of(1), scene_of(2)), ("train".into(), "dense".into()));
    let iterations = |round: usize| {
        TrainConfig::load(dir.join(format!("round-{round}/model/train.json")))
            .expect("train.json")
            .iterations
    };
    assert_eq!((iterations(1), iterations(2)), (2, 3));
    let train = TrainConfig::load(dir.join("round-2/model/train.json")).expect("train.json");
    assert_eq!(train.sessions.len(), 3, "round 2 pools all three rounds");

    // A round folder from another model is refused, naming the file; nothing is lost.
    let config = dir.join("round-1/model/config.json");
    let mut other = ModelConfig::load(&config).expect("config");
    other.kind = ModelKind::Cnn;
    other.save(&config).expect("save");
    let out = dagger()
        .args(["--resume", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("round-1/model/config.json") && stderr.contains("`cnn`"),
        "{stderr}"
    );
    assert!(
        dir.join("round-1/model/model.bpk").exists(),
        "nothing removed"
    );

    // A bad flag is named, and an existing run is not touched.
    let out = dagger()
        .args(["--model", "dnn", "--beta", "2", "--out"])
        .arg(temp_dir("dagger-bad"))
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--beta"));
    let out = dagger()
        .args(["--model", "dnn", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not empty"));
    assert!(dir.join("rounds.csv").exists(), "the existing run is kept");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_bundled_models_load_and_the_3d_cnn_still_flies_validation_layouts_and_test_maps() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for kind in ModelKind::ALL {
        let run = root.join("assets/models").join(kind.as_str());
        let policy = LearnedPolicy::load(&run, kind).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(policy.config().kind, kind);
        // What a binary run from elsewhere embeds: the same networks as the folder holds.
        let shipped = kestrel::shipped::MODELS
            .into_iter()
            .find(|m| root.join(m.dir) == run)
            .expect("every bundled model is shipped");
        assert_eq!(policy.members(), shipped.networks.len(), "{}", shipped.dir);
        let members: Vec<PathBuf> = match shipped.ensemble {
            Some(text) => {
                let file: serde_json::Value = serde_json::from_str(text).expect("ensemble.json");
                let names = file["members"].as_array().expect("members");
                names
                    .iter()
                    .map(|n| run.join(n.as_str().expect("a folder")))
                    .collect()
            }
            None => vec![run.clone()],
        };
        let embedded: Vec<PathBuf> = shipped.networks.iter().map(|n| root.join(n.dir)).collect();
        assert_eq!(
            members, embedded,
            "the shipped networks are the members, in order"
        );
    }
    // The bundled 3D-CNN as `trials` flies it, on the first 5 layouts of each of the six
    // validation suites and 1 start of each test map. Outcomes are deterministic; the floor
    // sits just under what the bundle reaches (BENCHMARKS.md, "Two more DAgger rounds"), so a
    // regression fails.
    let policy = vec![kestrel::cli::BUNDLED_POLICIES[0].to_owned()];
    let mut specs = Vec::new();
    for suite in kestrel::cli::VALIDATION_SUITES {
        let name = Path::new(suite)
            .file_name()
            .expect("a file")
            .to_str()
            .expect("utf-8");
        let scene = Arc::new(crate::common::shipped(name));
        specs.extend(
            kestrel::trials::Suite::new(scene, 5)
                .expect("a generator scene")
                .trials(&policy),
        );
    }
    let maps: Vec<_> = (1..=4)
        .map(|i| Arc::new(crate::common::shipped(&format!("test_{i}.ron"))))
        .collect();
    specs.extend(kestrel::trials::suite(&maps, &policy, 1, 0));
    let failed: Vec<String> = fly_with_camera(&specs)
        .iter()
        .filter(|r| r.outcome != kestrel::vocab::Outcome::Success)
        .map(|r| format!("{} #{}: {}", r.map, r.trial, r.outcome.as_str()))
        .collect();
    let reached = specs.len() - failed.len();
    println!(
        "bundle regression: {reached} of {} reached the goal; failed: {failed:?}",
        specs.len()
    );
    assert!(
        reached >= BUNDLE_FLOOR,
        "the bundled 3D-CNN reached the goal in {reached} of {} trials, below {BUNDLE_FLOOR}; \
         failed: {failed:?}",
        specs.len()
    );
}

#[test]
fn an_exact_compass_flies_bit_for_bit_as_before_and_a_biased_one_changes_the_flight() {
    // The bundled 3D-CNN reads the heading through the scene's compass.
    let layout = crate::common::shipped("validation.ron").with_generator_seed(5_000_000_003);
    let fly = |compass: Option<&str>| {
        let mut scene = layout.clone();
        if let Some(text) = compass {
            scene.compass = ron::from_str(text).expect("compass");
        }
        let spec = kestrel::trials::TrialSpec {
            scene: Arc::new(scene),
            trial: 0,
            seed: 3,
            policy: kestrel::cli::BUNDLED_POLICIES[0].to_owned(),
            layout_seed: None,
        };
        fly_with_camera(&[spec])[0]
            .trajectory
            .iter()
            .map(|p| (p.x.to_bits(), p.z.to_bits(), p.command))
            .collect::<Vec<_>>()
    };
    let default = fly(None);
    assert_eq!(fly(Some("(bias_deg: 0.0, noise_deg: 0.0)")), default);
    assert_ne!(fly(Some("(bias_deg: 10.0, noise_deg: 0.0)")), default);
}

/// Runs `specs` as `trials` does (CPU camera, the learned policies, two jobs).
fn fly_with_camera(specs: &[kestrel::trials::TrialSpec]) -> Vec<kestrel::trials::TrialResult> {
    let options = kestrel::trials::TrialOptions {
        renderer: Some(RendererKind::Cpu),
        ..kestrel::trials::TrialOptions::default()
    };
    let extend = kestrel::systems::learned::with_learned_policies;
    kestrel::trials::run_trials(specs, 2, &options, &extend, |_, _| {})
        .into_iter()
        .map(|r| r.expect("the bundle flies"))
        .collect()
}

/// Trials of the bundle regression test that must reach the goal: what the bundle (the
/// ensemble of two seeds) reaches (32 of 34: the first 5 layouts of every suite but fences'
/// #0 and #4, and the first start of every test map), less one.
const BUNDLE_FLOOR: usize = 31;

/// One DAgger round into `dir` on top of a tiny DNN trained on a synthetic session (named
/// `name`), with `flags` added; the run and its session.
fn dagger_from_a_tiny_bc_run(name: &str, dir: &Path, flags: &[&str]) -> (PathBuf, PathBuf) {
    let run = tiny_run(name, ModelKind::Dnn, RendererKind::Cpu);
    let data = run.parent().expect("run in a folder").join("data");
    run_ok(
        dagger()
            .args(["--model", "dnn", "--rounds", "1", "--round-iterations", "2"])
            .args(["--validation", "scenes/validation.ron:1"])
            .args(flags)
            .arg("--bc-data")
            .arg(&data)
            .arg("--bc-model")
            .arg(&run)
            .arg("--out")
            .arg(dir),
    );
    (run, data)
}

#[test]
fn human_gated_dagger_with_a_simulated_person_labels_only_its_takeovers() {
    let dir = temp_dir("hg-dagger");
    let (_, data) = dagger_from_a_tiny_bc_run(
        "hg-dagger-bc",
        &dir,
        &[
            "--minutes",
            "0.5",
            "--gate",
            "human",
            "--teacher",
            "human-sim:seed=1",
        ],
    );
    let settings: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("dagger.json")).expect("json"))
            .expect("json");
    assert_eq!(settings["gate"], "human");
    assert_eq!(settings["takeover"], 0.5, "a person's takeover clearance");
    let round = Dataset::open(&dir.join("round-1/data")).expect("round 1's data");
    assert_eq!(round.manifest.labelled, Labelled::Takeovers);
    let (mut taken, mut takeovers) = (0, 0);
    for e in &round.episodes {
        let mut before = false;
        for l in &e.labels {
            let now = l.flown_by == Some(FlownBy::Takeover);
            if !now {
                assert_eq!(l.flown_by, Some(FlownBy::Student), "no β, no perturbation");
                assert_eq!(
                    l.label, l.executed,
                    "an untaken frame keeps the student's command"
                );
            }
            taken += usize::from(now);
            takeovers += usize::from(now && !before);
            before = now;
        }
    }
    assert!(takeovers > 0, "the barely trained student needs the person");
    let frames: usize = round.episodes.iter().map(|e| e.labels.len()).sum();
    let first = Dataset::open(&data).expect("round 0's data");
    let first: usize = first.episodes.iter().map(|e| e.labels.len()).sum();
    let rounds = std::fs::read_to_string(dir.join("rounds.csv")).expect("rounds.csv");
    let lines: Vec<&str> = rounds.lines().collect();
    assert!(lines[0].ends_with(",labels,takeovers_per_min"), "{rounds}");
    let row: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(row[1], "", "no β in a human-gated round: {rounds}");
    let per_min = takeovers as f64 / (frames as f64 / 15.0 / 60.0);
    assert_eq!(row[2], (first + frames).to_string(), "frames: {rounds}");
    assert_eq!(
        row[row.len() - 2],
        (first + taken).to_string(),
        "labels: {rounds}"
    );
    assert_eq!(row[row.len() - 1], format!("{per_min:.2}"), "{rounds}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn dagger_can_start_from_an_existing_behaviour_cloning_run() {
    let dir = temp_dir("dagger-from-bc");
    let (run, data) = dagger_from_a_tiny_bc_run(
        "dagger-bc",
        &dir,
        &[
            "--minutes",
            "0.2",
            "--lr-schedule",
            "cosine",
            "--keyframe-weight",
            "2",
        ],
    );
    assert!(
        !dir.join("round-0/data").exists(),
        "round 0 is not recorded again"
    );
    assert!(
        !dir.join("round-0/model").exists(),
        "round 0 is not trained again"
    );
    let train = TrainConfig::load(dir.join("round-1/model/train.json")).expect("train.json");
    assert_eq!(train.sessions, vec![data.clone(), dir.join("round-1/data")]);
    assert_eq!(train.init_from, Some(run.join("model.bpk")));
    assert_eq!(train.model.downsample, 8, "the BC run's network is kept");
    // The round anneals its own iterations from the preset's rate.
    assert_eq!(train.lr_schedule, kestrel::learn::LrSchedule::Cosine);
    assert_eq!(train.learning_rate_at(1), train.learning_rate);
    assert!(train.learning_rate_at(train.iterations) < train.learning_rate);
    assert_eq!(train.keyframe_weight, 2.0, "every round weighs key clips");
    let rounds = std::fs::read_to_string(dir.join("rounds.csv")).expect("rounds.csv");
    assert_eq!(rounds.lines().count(), 3, "{rounds}");
    // Without --map, no test map flies.
    let flown = std::fs::read_to_string(dir.join("round-1/trials/trials.csv")).expect("trials");
    assert!(
        flown
            .lines()
            .skip(1)
            .all(|l| l.split(',').nth(1) == Some("validation")),
        "{flown}"
    );

    // An ensemble cannot be warm-started from: refused before anything is written.
    let ensemble = dir.join("ensemble");
    std::fs::create_dir_all(&ensemble).expect("folder");
    let member = run.display().to_string();
    std::fs::write(
        ensemble.join("ensemble.json"),
        serde_json::json!({ "members": [&member, &member] }).to_string(),
    )
    .expect("ensemble.json");
    // A round 0 from --bc-model that dagger refuses: it says why, naming the flag, and
    // writes nothing.
    let refused = dir.join("refused");
    let refuses = |flags: &[&str], bc_model: &Path, why: &str| {
        let out = dagger()
            .args(["--model", "dnn"])
            .args(flags)
            .arg("--bc-data")
            .arg(&data)
            .arg("--bc-model")
            .arg(bc_model)
            .arg("--out")
            .arg(&refused)
            .output()
            .expect("dagger runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && stderr.contains("--bc-model") && stderr.contains(why),
            "{stderr}"
        );
        assert!(!refused.exists(), "nothing written");
    };
    refuses(&["--rounds", "1"], &ensemble, "ensemble of 2");
    // dagger.json holds round 0's network, the BC run's; a network flag beside --bc-model
    // is refused.
    let settings = kestrel::dagger::Settings::load(&dir).expect("dagger.json");
    assert_eq!(
        (settings.network.kind, settings.network.downsample),
        (ModelKind::Dnn, 8)
    );
    refuses(&["--hidden", "16"], &run, "only --model");
    // Rounds that learn the teacher's aim need a round 0 with the aim's unit.
    refuses(&["--aim-weight", "1"], &run, "lacks");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_dagger_json_of_an_older_kestrel_resumes_with_the_network_it_trained() {
    // Settings once held the network's kind as `model` and what it reads beside it.
    let dir = temp_dir("old-dagger-json");
    std::fs::create_dir_all(&dir).expect("folder");
    let old = serde_json::json!({
        "model": "3dcnn", "rounds": 2, "minutes": 15.0, "teacher": "teacher", "beta": 0.5,
        "takeover": 0.15, "perturb_rate": 0.15, "preset": "cpu", "iterations": 1500,
        "round_iterations": 500, "scene": "scenes/train.ron", "seed": 1000, "trials": 10,
        "maps": [], "sequence": 0, "heading": true, "hidden": 256, "yaw_rate": false
    });
    std::fs::write(dir.join("dagger.json"), old.to_string()).expect("dagger.json");
    let settings = kestrel::dagger::Settings::load(&dir).expect("an old dagger.json loads");
    let n = &settings.network;
    assert_eq!(
        (
            n.kind,
            n.reads_heading,
            n.hidden,
            n.reads_yaw_rate,
            n.downsample
        ),
        (ModelKind::Cnn3d, true, 256, false, 4)
    );
    assert!(n.is_causal() && n.fc_input == kestrel::learn::FcInput::All);
    assert_eq!(
        (
            settings.rounds,
            settings.validation,
            settings.label_lead,
            settings.lr_schedule,
            settings.keyframe_weight
        ),
        (2, vec![], 0, kestrel::learn::LrSchedule::Constant, 1.0)
    );
    // A run from before there were several validation suites flew one.
    let mut one_suite = old.clone();
    one_suite["validation"] = serde_json::json!({"scene": "scenes/validation.ron", "layouts": 100});
    std::fs::write(dir.join("dagger.json"), one_suite.to_string()).expect("dagger.json");
    let settings = kestrel::dagger::Settings::load(&dir).expect("a one-suite dagger.json loads");
    assert_eq!(settings.validation.len(), 1);
    assert_eq!(settings.validation[0].layouts, 100);
    // A network written before the frame stride (2026-12-22) has consecutive frames.
    let mut before_stride = serde_json::to_value(&settings).expect("settings serialize");
    let network = before_stride["network"].as_object_mut().expect("a network");
    assert!(network.remove("frame_stride").is_some());
    std::fs::write(dir.join("dagger.json"), before_stride.to_string()).expect("dagger.json");
    let settings = kestrel::dagger::Settings::load(&dir).expect("a dagger.json before strides");
    assert_eq!(settings.network.frame_stride, 1);
    // ... and one written before the channel count (2026-12-25), the thesis's 8.
    let mut before_channels = serde_json::to_value(&settings).expect("settings serialize");
    let network = before_channels["network"]
        .as_object_mut()
        .expect("a network");
    assert!(network.remove("channels").is_some());
    std::fs::write(dir.join("dagger.json"), before_channels.to_string()).expect("dagger.json");
    let settings = kestrel::dagger::Settings::load(&dir).expect("a dagger.json before channels");
    assert_eq!(settings.network.channels, 8);
    std::fs::remove_dir_all(&dir).ok();
}

/// The logits of `config`'s network (weights from seed 1) on a clip of flat mid-gray frames,
/// as a function of the compass it reads.
fn on_gray_frames(config: &ModelConfig) -> impl Fn(Compass) -> Vec<f32> {
    let device = Device::flex();
    let net = config.init_seeded(1, &device);
    let batcher = ClipBatcher::new(config);
    let frames = Tensor::<4>::full(
        [1, config.frames_used(), config.height(), config.width()],
        0.5,
        &device,
    );
    move |compass| {
        net.logits(
            frames.clone(),
            batcher.compass_features(&[compass], &device),
        )
        .into_data()
        .try_to_vec()
        .expect("f32")
    }
}

#[test]
fn only_a_network_trained_with_the_heading_reads_it_and_older_configs_do_not() {
    for kind in ModelKind::ALL {
        for (heading, hidden) in [(false, 0), (true, 0), (false, 8), (true, 8)] {
            if hidden > 0 && kind == ModelKind::Dnn {
                continue;
            }
            let config = ModelConfig::new(kind, 15, WIDTH, HEIGHT, RendererKind::Cpu)
                .with_downsample(4)
                .with_reads_heading(heading)
                .with_hidden(hidden);
            let decide = on_gray_frames(&config);
            let at = |h: f32| decide(h.into());
            if heading {
                assert_ne!(
                    at(0.0),
                    at(0.3),
                    "{kind:?} (hidden {hidden}) reads the heading"
                );
                assert_ne!(
                    at(0.3),
                    at(-0.3),
                    "{kind:?} tells left of the goal from right"
                );
            } else {
                assert_eq!(
                    at(0.0),
                    at(0.3),
                    "{kind:?} (hidden {hidden}) without the heading ignores it"
                );
            }
        }
    }
    // A config.json written before the field existed.
    let dir = temp_dir("old-config");
    std::fs::create_dir_all(&dir).expect("folder");
    let path = dir.join("config.json");
    std::fs::write(
        &path,
        r#"{"kind":"3dcnn","clip":15,"camera_width":160,"camera_height":120,"renderer":"cpu","downsample":4,"fc_input":"all","temporal":"causal"}"#,
    )
    .expect("write");
    let old = ModelConfig::read(&path).expect("reads");
    assert!(
        !old.reads_heading && old.hidden == 0 && !old.reads_yaw_rate,
        "{old:?}"
    );
    // One written when the two inputs were named `heading` and `yaw_rate`.
    std::fs::write(
        &path,
        r#"{"kind":"3dcnn","clip":15,"camera_width":160,"camera_height":120,"renderer":"cpu","downsample":4,"fc_input":"all","temporal":"causal","heading":true,"hidden":0,"yaw_rate":true}"#,
    )
    .expect("write");
    let renamed = ModelConfig::read(&path).expect("reads");
    assert!(
        renamed.reads_heading && renamed.reads_yaw_rate,
        "{renamed:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn only_a_network_trained_with_the_yaw_rate_reads_it_and_it_needs_the_heading() {
    for (kind, hidden) in [
        (ModelKind::Cnn3d, 8),
        (ModelKind::Cnn3d, 0),
        (ModelKind::Cnn, 0),
    ] {
        for yaw_rate in [false, true] {
            let config = ModelConfig::new(kind, 15, WIDTH, HEIGHT, RendererKind::Cpu)
                .with_downsample(4)
                .with_temporal(Temporal::Causal)
                .with_reads_heading(true)
                .with_hidden(hidden)
                .with_reads_yaw_rate(yaw_rate);
            let decide = on_gray_frames(&config);
            let at = |heading: f32, yaw_rate: f32| decide(Compass { heading, yaw_rate });
            let what = format!("{kind:?}, hidden {hidden}, yaw rate {yaw_rate}");
            assert_eq!(
                at(0.2, 0.5) != at(0.2, -0.5),
                yaw_rate,
                "{what}: reads the yaw rate exactly when trained with it"
            );
        }
    }
    let bad = ModelConfig::new(ModelKind::Cnn3d, 15, WIDTH, HEIGHT, RendererKind::Cpu)
        .with_downsample(4)
        .with_reads_yaw_rate(true);
    let error = bad.check().expect_err("the yaw rate without the heading");
    assert!(
        error.contains("yaw_rate") && error.contains("heading"),
        "{error}"
    );
}
