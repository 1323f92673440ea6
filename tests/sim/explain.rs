//! Explanations of the bundled networks' decisions: the saliency maps follow the trained
//! weights, not the image (the model-randomisation sanity check of Adebayo et al. 2018).

use std::path::Path;
use std::process::Command as Process;

use burn::prelude::*;
use kestrel::dataset::Dataset;
use kestrel::learn::eval::View;
use kestrel::learn::{Compass, LearnedPolicy, explain};
use kestrel::vocab::{HEIGHT, WIDTH};

use crate::common::{ok, temp_dir};

/// Spearman's rank correlation of two equally long samples, ties ranked by their mean rank.
fn rank_correlation(a: &[f32], b: &[f32]) -> f64 {
    fn ranks(v: &[f32]) -> Vec<f64> {
        let mut order: Vec<usize> = (0..v.len()).collect();
        order.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut ranks = vec![0.0; v.len()];
        let mut start = 0;
        while start < order.len() {
            let end = (start..order.len())
                .find(|&k| v[order[k]] != v[order[start]])
                .unwrap_or(order.len());
            for &i in &order[start..end] {
                ranks[i] = (start + end - 1) as f64 / 2.0;
            }
            start = end;
        }
        ranks
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let mean = (ra.len() as f64 - 1.0) / 2.0;
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        ab += (x - mean) * (y - mean);
        aa += (x - mean) * (x - mean);
        bb += (y - mean) * (y - mean);
    }
    if aa == 0.0 || bb == 0.0 {
        return 0.0;
    }
    ab / (aa * bb).sqrt()
}

#[test]
fn the_bundled_networks_saliency_changes_when_their_layers_are_re_initialised_from_the_top() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = temp_dir("explain-frames");
    ok(Process::new(env!("CARGO_BIN_EXE_record"))
        .current_dir(root)
        .args(["--headless", "--policy", "expert", "--minutes", "0.1"])
        .args(["--seed", "3", "--out"])
        .arg(&dir)
        .output()
        .expect("record runs"));
    let data = Dataset::open(&dir).expect("the session");
    let episode = &data.episodes[0];
    let pixels = episode.frames().expect("frames");
    let frames: Vec<&[u8]> = pixels.chunks(WIDTH * HEIGHT).collect();
    let device = Device::flex();
    for kind in ["3dcnn", "cnn", "dnn"] {
        let policy = LearnedPolicy::open(&root.join("assets/models").join(kind)).expect(kind);
        let config = policy.config();
        let nets = policy.networks();
        let trained = nets[0];
        let fresh = config.init_seeded(99, &device);
        let mut similarity = vec![0.0; trained.layers() + 1];
        let decisions: Vec<usize> = (20..frames.len()).step_by(20).collect();
        for &end in &decisions {
            let clip = &frames[..=end];
            let compass = Compass::from(episode.labels[end].heading);
            let base = explain(
                &[trained],
                View::Plain,
                config,
                clip,
                compass,
                None,
                &device,
            );
            // The policy explains its own networks alike (an ensemble's, the bundled
            // 3D-CNN's, together); the cascade below takes its first.
            let own = explain(&nets, View::Plain, config, clip, compass, None, &device);
            assert_eq!(policy.explain(clip, compass, None), own);
            for (layers, s) in similarity.iter_mut().enumerate() {
                let net = trained.clone().with_top_layers_of(fresh.clone(), layers);
                let command = Some(base.command);
                let map = explain(
                    &[&net],
                    View::Plain,
                    config,
                    clip,
                    compass,
                    command,
                    &device,
                );
                *s += rank_correlation(&base.saliency, &map.saliency) / decisions.len() as f64;
            }
        }
        eprintln!(
            "{kind}: rank correlation with the trained map, layers re-initialised 0..: {similarity:.2?}"
        );
        assert!(similarity[0] > 0.999, "{kind}: the trained map is itself");
        let last = similarity[similarity.len() - 1];
        assert!(
            last < 0.5,
            "{kind}: with every layer re-initialised the maps still correlate at {last:.2}"
        );
        // A map that stayed put while the weights change (an edge detector, Guided
        // Backprop) stays near 1 along the cascade.
        let cascade = &similarity[1..];
        let mean = cascade.iter().sum::<f64>() / cascade.len() as f64;
        assert!(
            mean < 0.75,
            "{kind}: along the cascade the maps still correlate at {mean:.2} on average"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `trials --headless --trials 1` on `map` with `policies` and `flags`, into `out`.
fn fly(out: &Path, map: &str, policies: &[&str], flags: &[&str]) {
    let mut command = Process::new(env!("CARGO_BIN_EXE_trials"));
    command.current_dir(env!("CARGO_MANIFEST_DIR"));
    command.args(["--headless", "--map", map, "--trials", "1"]);
    command.args(flags);
    for policy in policies {
        command.args(["--policy", policy]);
    }
    ok(command.arg("--out").arg(out).output().expect("trials runs"));
}

/// `explain.json` of `stem` in the report `dir`.
fn explain_json(dir: &Path, stem: &str) -> serde_json::Value {
    let text = std::fs::read(dir.join("explain").join(stem).join("explain.json"));
    serde_json::from_slice(&text.expect("explain.json")).expect("JSON")
}

/// `file`, a PNG of `stem`'s explanations in the report `dir`.
fn explain_png(dir: &Path, stem: &str, file: &str) -> image::GrayImage {
    image::open(dir.join("explain").join(stem).join(file))
        .unwrap_or_else(|e| panic!("{file}: {e}"))
        .to_luma8()
}

/// The rows of decision `k` (of `h` rows each) of a strip of maps.
fn rows_of(strip: &image::GrayImage, k: u32, h: u32) -> Vec<u8> {
    (k * h..(k + 1) * h)
        .flat_map(|y| (0..strip.width()).map(move |x| strip.get_pixel(x, y).0[0]))
        .collect()
}

#[test]
fn trials_explain_writes_the_decisions_of_a_learned_policy_beside_its_trial() {
    let root = temp_dir("explain-trials");
    let (all, some) = (root.join("all"), root.join("some"));
    let cnn = "cnn:assets/models/cnn@mirror";
    fly(
        &all,
        "scenes/test_1.ron",
        &[cnn],
        &["--explain", "--explain-every", "1"],
    );
    fly(&some, "scenes/test_1.ron", &[cnn, "expert"], &["--explain"]);
    let stem = "cnn_assets_models_cnn_mirror__test_1__000";
    // The expert cannot explain itself, and writes nothing.
    let written: Vec<_> = std::fs::read_dir(some.join("explain")).unwrap().collect();
    assert_eq!(written.len(), 1);

    let file = explain_json(&all, stem);
    let decisions = file["decisions"].as_array().unwrap();
    let trial: serde_json::Value = serde_json::from_slice(
        &std::fs::read(all.join("trials").join(format!("{stem}.json"))).unwrap(),
    )
    .unwrap();
    let trajectory = trial["trajectory"].as_array().unwrap();
    // With --explain-every 1, one decision per tick that had a frame: all but the first.
    assert_eq!(decisions.len() + 1, trajectory.len());
    let tick = |t: &serde_json::Value| (t.as_f64().unwrap() * 15.0).round() as i64;
    for d in decisions {
        let flown = trajectory
            .iter()
            .find(|p| tick(&p["t"]) == tick(&d["t"]))
            .expect("a trajectory point at each decision");
        assert_eq!(
            flown["command"].as_str().unwrap().to_lowercase(),
            d["command"].as_str().unwrap(),
            "the command explained is the command flown"
        );
        let p: f64 = d["probabilities"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .sum();
        assert!((p - 1.0).abs() < 1e-4);
        assert_eq!(
            d["frame_shares"].as_array().unwrap().len(),
            1,
            "the CNN reads one frame"
        );
    }
    let saliency = explain_png(&all, stem, "saliency.png");
    assert_eq!(
        (saliency.width(), saliency.height()),
        (40, 30 * decisions.len() as u32)
    );
    // Each decision's map is scaled to its own peak.
    for k in 0..decisions.len() as u32 {
        assert_eq!(
            rows_of(&saliency, k, 30).into_iter().max(),
            Some(255),
            "decision {k}"
        );
    }
    assert_eq!(
        explain_png(&all, stem, "input.png").height(),
        saliency.height()
    );
    // The layers' activations: a column per tick, a row of 3 pixels per channel.
    let layers = &file["layers"];
    assert_eq!(
        *layers,
        serde_json::json!([["conv1", 8], ["conv2", 8], ["conv3", 16], ["conv4", 16]])
    );
    let figure = explain_png(&all, stem, "layers.png");
    assert_eq!(
        (figure.width(), figure.height()),
        (decisions.len() as u32, (48 + 3) * 3)
    );

    // By default: every 4th decision from the first (and, had the trial failed, every one of
    // its last 2 s: the gallery's test), each explained exactly as when all are (whatever
    // else is explained or flies beside it).
    assert_eq!(trial["outcome"], "success");
    let wanted: Vec<usize> = (0..decisions.len()).filter(|&k| k % 4 == 0).collect();
    let sampled = explain_json(&some, stem);
    let sampled = sampled["decisions"].as_array().unwrap();
    assert_eq!(sampled.len(), wanted.len());
    assert!(
        wanted.len() < decisions.len() / 2,
        "{} of {}",
        wanted.len(),
        decisions.len()
    );
    let some_saliency = explain_png(&some, stem, "saliency.png");
    for (j, &k) in wanted.iter().enumerate() {
        assert_eq!(sampled[j], decisions[k], "decision {k}");
        assert_eq!(
            rows_of(&some_saliency, j as u32, 30),
            rows_of(&saliency, k as u32, 30),
            "decision {k}"
        );
    }

    // The report: a replay page per explained trial, the layers' figure, no gallery for a
    // trial that reached the goal.
    let index = std::fs::read_to_string(some.join("index.html")).unwrap();
    assert!(index.contains(&format!("href=\"replay/{stem}.html\"")));
    assert!(
        !index.contains("replay/expert"),
        "the expert has nothing to replay"
    );
    assert!(index.contains(&format!("src=\"explain/{stem}/layers.png\"")));
    assert!(!index.contains("gallery/") && !some.join("gallery").exists());
    let page = std::fs::read_to_string(some.join("replay").join(format!("{stem}.html"))).unwrap();
    for file in ["input.png", "saliency.png"] {
        assert!(
            page.contains(&format!("../explain/{stem}/{file}")),
            "{file}"
        );
    }
    assert_eq!(
        page.matches("{\"t\":").count(),
        wanted.len(),
        "one entry per decision"
    );
    // A report without explanations has none of it.
    let plain = root.join("plain");
    fly(&plain, "scenes/test_1.ron", &["expert"], &[]);
    let index = std::fs::read_to_string(plain.join("index.html")).unwrap();
    assert!(!index.contains("Replays") && !index.contains("layers.png"));
    assert!(!plain.join("replay").exists());
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_failure_gallery_shows_the_last_two_seconds_of_a_failed_trial_with_its_saliency() {
    let out = temp_dir("explain-gallery");
    // The bundled DNN flies into test_4's first obstacles.
    fly(
        &out,
        "scenes/test_4.ron",
        &["dnn:assets/models/dnn"],
        &["--explain"],
    );
    let stem = "dnn_assets_models_dnn__test_4__000";
    let trial: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join("trials").join(format!("{stem}.json"))).unwrap(),
    )
    .unwrap();
    assert_ne!(trial["outcome"], "success");
    let end = trial["time_s"].as_f64().unwrap();
    let file = explain_json(&out, stem);
    let decisions = file["decisions"].as_array().unwrap();
    let tail: Vec<usize> = (0..decisions.len())
        .filter(|&k| decisions[k]["t"].as_f64().unwrap() >= end - 2.0)
        .collect();
    // Every decision of the last 2 s is explained: 15 a second.
    assert!(tail.len() >= 29, "{} decisions in the last 2 s", tail.len());
    let ticks: Vec<i64> = tail
        .iter()
        .map(|&k| (decisions[k]["t"].as_f64().unwrap() * 15.0).round() as i64)
        .collect();
    assert!(ticks.windows(2).all(|w| w[1] == w[0] + 1), "{ticks:?}");

    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains(&format!("src=\"gallery/{stem}.png\"")));
    let sheet = image::open(out.join("gallery").join(format!("{stem}.png")))
        .unwrap()
        .to_rgb8();
    // Eight tiles a row, each the 40 × 30 input drawn 4× with 8 pixels around and 40 below
    // for its caption.
    let rows = tail.len().div_ceil(8) as u32;
    assert_eq!((sheet.width(), sheet.height()), (8 * 168, rows * 160));
    let (input, saliency) = (
        explain_png(&out, stem, "input.png"),
        explain_png(&out, stem, "saliency.png"),
    );
    for (tile, &k) in tail.iter().enumerate() {
        let (x0, y0) = (tile as u32 % 8 * 168 + 4, tile as u32 / 8 * 160 + 4);
        for (x, y) in [(0, 0), (20, 15), (39, 29), (7, 22)] {
            let at = (x, k as u32 * 30 + y);
            let want = kestrel::replay::overlay(input[at].0[0], saliency[at].0[0]);
            assert_eq!(
                sheet.get_pixel(x0 + 4 * x + 1, y0 + 4 * y + 2).0,
                want,
                "tile {tile} at ({x}, {y})"
            );
        }
    }
    std::fs::remove_dir_all(&out).ok();
}
