//! Explanations of the bundled networks' decisions: the saliency maps follow the trained
//! weights, not the image (the model-randomisation sanity check of Adebayo et al. 2018).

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
            // The policy explains its own network alike.
            assert_eq!(policy.explain(clip, compass, None), base);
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

/// `trials --headless --trials 1` on test_1 with `policies` and `flags`, into `out`.
fn fly(out: &std::path::Path, policies: &[&str], flags: &[&str]) {
    let mut command = Process::new(env!("CARGO_BIN_EXE_trials"));
    command.current_dir(env!("CARGO_MANIFEST_DIR"));
    command.args(["--headless", "--map", "scenes/test_1.ron", "--trials", "1"]);
    command.args(flags);
    for policy in policies {
        command.args(["--policy", policy]);
    }
    ok(command.arg("--out").arg(out).output().expect("trials runs"));
}

#[test]
fn trials_explain_writes_each_decision_of_a_learned_policy_beside_its_trial() {
    let root = temp_dir("explain-trials");
    let (a, b) = (root.join("a"), root.join("b"));
    fly(
        &a,
        &["cnn:assets/models/cnn@mirror", "expert"],
        &["--explain"],
    );
    fly(&b, &["cnn:assets/models/cnn@mirror"], &["--explain"]);
    let stem = "cnn_assets_models_cnn_mirror__test_1__000";
    let read = |dir: &std::path::Path, file: &str| {
        std::fs::read(dir.join("explain").join(stem).join(file))
    };
    let json = read(&a, "explain.json").expect("explain.json");
    // Deterministic, whatever else flies beside it.
    assert_eq!(json, read(&b, "explain.json").unwrap());
    assert_eq!(
        read(&a, "saliency.png").unwrap(),
        read(&b, "saliency.png").unwrap()
    );
    // The expert cannot explain itself, and writes nothing.
    let written: Vec<_> = std::fs::read_dir(a.join("explain")).unwrap().collect();
    assert_eq!(written.len(), 1);

    let file: serde_json::Value = serde_json::from_slice(&json).unwrap();
    let decisions = file["decisions"].as_array().unwrap();
    let trial: serde_json::Value = serde_json::from_slice(
        &std::fs::read(a.join("trials").join(format!("{stem}.json"))).unwrap(),
    )
    .unwrap();
    let trajectory = trial["trajectory"].as_array().unwrap();
    // One decision per tick that had a frame: all but the first.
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
    let png = image::open(a.join("explain").join(stem).join("saliency.png"))
        .unwrap()
        .to_luma8();
    assert_eq!(
        (png.width(), png.height()),
        (40, 30 * decisions.len() as u32)
    );
    // Each decision's map is scaled to its own peak.
    for k in 0..decisions.len() as u32 {
        let peak = (0..30)
            .flat_map(|y| (0..40).map(move |x| (x, 30 * k + y)))
            .map(|(x, y)| png.get_pixel(x, y).0[0])
            .max();
        assert_eq!(peak, Some(255), "decision {k}");
    }
    // The replay page, linked from the report, plays these files back.
    let index = std::fs::read_to_string(a.join("index.html")).unwrap();
    assert!(
        index.contains(&format!("replay/{stem}.html")),
        "index links the replay"
    );
    assert!(
        !index.contains("replay/expert"),
        "the expert has nothing to replay"
    );
    let page = std::fs::read_to_string(a.join("replay").join(format!("{stem}.html"))).unwrap();
    for file in ["input.png", "saliency.png"] {
        assert!(
            page.contains(&format!("../explain/{stem}/{file}")),
            "{file}"
        );
        assert!(a.join("explain").join(stem).join(file).exists(), "{file}");
    }
    assert_eq!(
        page.matches("{t:").count(),
        decisions.len(),
        "one entry per decision"
    );
    let input = image::open(a.join("explain").join(stem).join("input.png")).unwrap();
    assert_eq!(input.height(), png.height());
    // A report without explanations has no replays.
    let plain = root.join("plain");
    fly(&plain, &["expert"], &[]);
    let index = std::fs::read_to_string(plain.join("index.html")).unwrap();
    assert!(!index.contains("Replays") && !plain.join("replay").exists());
    std::fs::remove_dir_all(&root).ok();
}
