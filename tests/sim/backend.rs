//! burn's wgpu backend against the CPU's (flex, with kestrel's kernels): the three networks'
//! logits and every gradient of a training loss, a few training iterations, and a trial flown
//! with the result. Built with `--features wgpu`; `.ci/run` runs it on Mesa's lavapipe (a
//! Vulkan driver on the CPU), where no GPU is.

use burn::module::{Module, ModuleVisitor, Param};
use burn::nn::loss::CrossEntropyLossConfig;
use burn::prelude::*;
use kestrel::learn::{
    Backend, ClipBatcher, Compass, ModelConfig, ModelKind, Net, Temporal, TrainConfig, Trainer,
};
use kestrel::vocab::RendererKind;

use crate::common::{ok, temp_dir};
use crate::learn::{config, synthetic_session};

/// Largest difference allowed between the backends, relative to the largest magnitude of
/// the values compared: float sums in another order on the GPU, nothing more.
const TOLERANCE: f32 = 1e-4;

/// Every float parameter's gradient, in the module's order.
struct Grads<'a>(&'a burn::tensor::Gradients, Vec<Vec<f32>>);

impl ModuleVisitor for Grads<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let grad = param.val().grad(self.0).expect("every weight trains");
        self.1.push(grad.into_data().try_to_vec().expect("f32"));
    }
}

/// Logits and gradients of the cross-entropy of a fixed batch, with `net`'s weights on
/// `device` (autodiff).
fn logits_and_grads(net: &Net, config: &ModelConfig, device: &Device) -> (Vec<f32>, Vec<Vec<f32>>) {
    // Loaded into a network made on the autodiff device, as a warm start is: its weights
    // are tracked there.
    let net = config.init(device).load_record(net.clone().into_record());
    let batcher = ClipBatcher::new(config);
    let n = 6;
    let per_clip = config.frames_used() * config.height() * config.width();
    let pixels: Vec<u8> = (0..n * per_clip).map(|i| (i * 37 % 251) as u8).collect();
    let compasses: Vec<Compass> = (0..n)
        .map(|i| Compass {
            heading: 0.3 * i as f32 - 0.8,
            yaw_rate: 0.1,
        })
        .collect();
    let logits = net.logits(
        batcher.frames(&pixels, device),
        batcher.compass_features(&compasses, device),
    );
    let targets =
        Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 1, 2, 1, 1, 0], [n]), device);
    let loss = CrossEntropyLossConfig::new()
        .init(device)
        .forward(logits.clone(), targets);
    let gradients = loss.backward();
    let mut grads = Grads(&gradients, Vec::new());
    net.visit(&mut grads);
    (logits.into_data().try_to_vec().expect("f32"), grads.1)
}

/// The largest difference between `cpu` and `gpu`, relative to the largest value of `cpu`.
fn off_by(cpu: &[f32], gpu: &[f32]) -> f32 {
    assert_eq!(cpu.len(), gpu.len());
    let scale = cpu.iter().fold(1e-6f32, |m, v| m.max(v.abs()));
    let worst = cpu.iter().zip(gpu).map(|(a, b)| (a - b).abs());
    worst.fold(0.0, f32::max) / scale
}

/// The three networks as the bundle has them (the causal 3D-CNN, a hidden layer, the
/// heading), at the size tests train: 20×15 input.
fn networks() -> Vec<ModelConfig> {
    ModelKind::ALL
        .into_iter()
        .map(|kind| {
            let hidden = if kind == ModelKind::Dnn { 0 } else { 24 };
            config(kind, std::path::Path::new("unused"), 1)
                .model
                .with_temporal(Temporal::Causal)
                .with_reads_heading(true)
                .with_hidden(hidden)
        })
        .collect()
}

#[test]
fn wgpu_gives_the_cpus_logits_and_gradients_for_every_network() {
    let wgpu = Backend::Wgpu.device().expect("built with --features wgpu");
    for config in networks() {
        let net = config.init_seeded(3, &Device::flex());
        let (cpu_logits, cpu_grads) = logits_and_grads(&net, &config, &Device::flex().autodiff());
        let (gpu_logits, gpu_grads) = logits_and_grads(&net, &config, &wgpu.clone().autodiff());
        let kind = config.kind.as_str();
        let logits = off_by(&cpu_logits, &gpu_logits);
        assert_eq!(cpu_grads.len(), gpu_grads.len());
        let grads = (cpu_grads.iter().zip(&gpu_grads))
            .map(|(c, g)| off_by(c, g))
            .fold(0.0, f32::max);
        eprintln!("{kind}: wgpu off by {logits:e} (logits), {grads:e} (worst gradient)");
        assert!(
            logits <= TOLERANCE && grads <= TOLERANCE,
            "{kind}: {logits:e}, {grads:e}"
        );
        // A positive control: another network's logits are far outside the tolerance.
        let other = config.init_seeded(4, &Device::flex());
        let (other_logits, _) = logits_and_grads(&other, &config, &wgpu.clone().autodiff());
        assert!(
            off_by(&cpu_logits, &other_logits) > 100.0 * TOLERANCE,
            "{kind}"
        );
    }
}

#[test]
fn networks_train_on_wgpu_and_fly_there_and_the_bundle_flies_alike_on_both() {
    let root = temp_dir("wgpu-train");
    let session = synthetic_session(&root.join("data"), 6, 40, RendererKind::Cpu, false);
    let wgpu = Backend::Wgpu.device().expect("built with --features wgpu");
    for config in networks() {
        let kind = config.kind.as_str();
        let run = root.join(kind);
        let train = TrainConfig {
            model: config,
            ..crate::learn::config(ModelKind::Dnn, &session, 8)
        };
        let evaluation = Trainer::create(&run, train, wgpu.clone())
            .expect("trainer")
            .run(|row| assert!(row.loss.is_finite(), "{kind}: loss {}", row.loss))
            .expect("training on wgpu");
        assert!(
            evaluation.trained_on.contains("Wgpu"),
            "{}",
            evaluation.trained_on
        );
        let eval_json = std::fs::read_to_string(run.join("eval.json")).expect("eval.json");
        assert!(
            eval_json.contains("\"trained_on\": \"Device<Cube(Wgpu"),
            "{eval_json}"
        );
        // Its weights fly a trial on the GPU and on the CPU.
        for backend in ["wgpu", "cpu"] {
            let policy = format!("{kind}:{}", run.display());
            let out = root.join(format!("{kind}-trials-{backend}"));
            let summary = fly_test_1(&policy, backend, &out);
            assert!(
                summary.contains(&format!("| {kind} |")),
                "{backend}: {summary}"
            );
        }
    }
    // The bundled CNN, trained on the CPU, flies a trial on the GPU as it does on the CPU: every
    // decision the same, so the same path (trials.csv: outcome, farthest point, time,
    // clearance).
    let fly = |backend: &str| {
        let out = root.join(format!("bundle-{backend}"));
        fly_test_1("cnn:assets/models/cnn@mirror", backend, &out);
        std::fs::read_to_string(out.join("trials.csv")).expect("trials.csv")
    };
    assert_eq!(fly("wgpu"), fly("cpu"));
}

/// One trial of test_1 by `policy` with its networks on `backend`, written to `out`: what
/// `trials` prints.
fn fly_test_1(policy: &str, backend: &str, out: &std::path::Path) -> String {
    let printout = ok(std::process::Command::new(env!("CARGO_BIN_EXE_trials"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["--headless", "--trials", "1", "--map", "test_1"])
        .args(["--backend", backend, "--policy", policy, "--out"])
        .arg(out)
        .output()
        .expect("trials runs"));
    String::from_utf8_lossy(&printout.stdout).into_owned()
}
