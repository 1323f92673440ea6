//! Why a learned policy decides as it does: the saliency of a decision, the gradient of the
//! chosen command's probability with respect to every pixel of the network's input clip
//! (Simonyan et al. 2014), computed with burn's autodiff, summed per frame for the 3D-CNN;
//! and what its layers saw, each channel's mean activation ([`Trace`]).
//!
//! Plain gradients pass the model-randomisation sanity check of Adebayo et al. (2018): the
//! maps change when the trained weights are re-initialised from the top
//! ([`Net::with_top_layers_of`]); tests/sim/explain.rs checks that on the bundled networks.

use burn::prelude::*;
use burn::tensor::activation::softmax;

use super::data::{ClipBatcher, shrink};
use super::eval::View;
use super::model::{Compass, ModelConfig, Net, Trace};
pub use crate::policy::explained::Explanation;
use crate::vocab::Command;

/// A decision to explain: the network's input clip, the compass and the command.
#[derive(Debug, Clone)]
pub struct Question {
    /// The clip as the network reads it: `frames_used × height × width` gray levels, camera
    /// frames shrunk by the model's `downsample`, oldest first ([`input_clip`]).
    pub clip: Vec<u8>,
    /// The drone's compass at the newest frame.
    pub compass: Compass,
    /// The command to explain, or `None` for the most probable.
    pub command: Option<Command>,
    /// Simulated time of the decision, seconds (kept in the explanation).
    pub time_s: f64,
}

/// The network input of the clip ending at the newest of `frames` (camera frames, oldest
/// first, fewer than the clip padded with the oldest as in flight).
///
/// # Panics
/// If `frames` is empty.
pub fn input_clip(config: &ModelConfig, frames: &[&[u8]]) -> Vec<u8> {
    let c = config;
    assert!(!frames.is_empty(), "a frame to explain");
    c.clip_shape()
        .indices(frames.len() - 1)
        .flat_map(|f| shrink(frames[f], c.camera_width, c.camera_height, c.downsample))
        .collect()
}

/// Explains the decision of `nets` (one network or an ensemble of one `config`, each also
/// asked about the mirror image with [`View::Mirror`]) on the clip ending at the newest of
/// `frames` with the drone's compass `compass`; `command`: the command to explain, or `None`
/// for the most probable.
///
/// # Panics
/// If `nets` or `frames` is empty.
pub fn explain(
    nets: &[&Net],
    view: View,
    config: &ModelConfig,
    frames: &[&[u8]],
    compass: Compass,
    command: Option<Command>,
    device: &Device,
) -> Explanation {
    let question = Question {
        clip: input_clip(config, frames),
        compass,
        command,
        time_s: 0.0,
    };
    explain_all(nets, view, config, &[question], device)
        .pop()
        .expect("one answer per question")
}

/// Explains many decisions at once, as [`explain`] explains one: one forward and one
/// backward pass over the batch (the rows do not interact).
///
/// # Panics
/// If `nets` is empty.
pub fn explain_all(
    nets: &[&Net],
    view: View,
    config: &ModelConfig,
    questions: &[Question],
    device: &Device,
) -> Vec<Explanation> {
    assert!(!nets.is_empty(), "a network");
    if questions.is_empty() {
        return Vec::new();
    }
    let c = config;
    let device = device.clone().autodiff();
    let batcher = ClipBatcher::new(c);
    let pixels: Vec<u8> = questions
        .iter()
        .flat_map(|q| q.clip.iter().copied())
        .collect();
    let input = batcher.frames(&pixels, &device);
    let nets: Vec<Net> = nets
        .iter()
        .map(|n| (*n).clone().fork(&device).no_grad())
        .collect();
    let mut compasses: Vec<Compass> = questions.iter().map(|q| q.compass).collect();
    if view == View::Mirror {
        compasses.extend(questions.iter().map(|q| q.compass.mirrored()));
    }
    let features = batcher.compass_features(&compasses, &device);
    let mut trace = Trace::on();
    let forward = |input| mean_probabilities(&nets, view, input, &features, &mut trace);
    let commands: Vec<Option<Command>> = questions.iter().map(|q| q.command).collect();
    let answers = saliency(input, forward, &commands);
    let layers = trace.layers();
    let activations = per_row(&layers, questions.len());
    let names: Vec<(&'static str, usize)> = (nets[0].traced_layers().iter().copied())
        .zip(layers.iter().map(|l| l.dims()[1]))
        .collect();
    answers
        .into_iter()
        .zip(questions)
        .zip(activations)
        .map(
            |(((probabilities, command, saliency), q), activations)| Explanation {
                time_s: q.time_s,
                probabilities,
                command,
                frames: c.frames_used(),
                height: c.height(),
                width: c.width(),
                saliency,
                input: q.clip[q.clip.len() - c.height() * c.width()..].to_vec(),
                layers: names.clone(),
                activations,
            },
        )
        .collect()
}

/// Row k of each traced layer (`[rows or more, channels]`), the layers one after another,
/// for the first `rows` rows.
fn per_row(layers: &[Tensor<2>], rows: usize) -> Vec<Vec<f32>> {
    let mut out = vec![Vec::new(); rows];
    for layer in layers {
        let channels = layer.dims()[1];
        let values: Vec<f32> = layer
            .clone()
            .narrow(0, 0, rows)
            .into_data()
            .try_to_vec()
            .expect("activations are f32");
        for (row, v) in out.iter_mut().zip(values.chunks(channels)) {
            row.extend_from_slice(v);
        }
    }
    out
}

/// The mean probabilities of `nets` for each of the `n` clips of `clips` (`[n, …]`), with
/// [`View::Mirror`] over both views: `[n, 3]`. `features`: the compasses of the clips, then
/// with the mirror view the mirrored ones. `trace` notes the first network's layers (the
/// plain view's rows first).
fn mean_probabilities(
    nets: &[Net],
    view: View,
    clips: Tensor<4>,
    features: &Tensor<2>,
    trace: &mut Trace,
) -> Tensor<2> {
    let n = clips.dims()[0];
    // Both views go through each network as one batch: the mirror images after the clips.
    let clips = match view {
        View::Plain => clips,
        View::Mirror => Tensor::cat(vec![clips.clone(), clips.flip([3])], 0),
    };
    let mut sum: Option<Tensor<2>> = None;
    let mut answers = 0.0;
    let mut off = Trace::default();
    for (k, net) in nets.iter().enumerate() {
        let trace = if k == 0 { &mut *trace } else { &mut off };
        let trunk = net.trunk_traced(clips.clone(), trace);
        let p = softmax(net.head(trunk, features.clone()), 1);
        let mut each = p.clone().narrow(0, 0, n);
        answers += 1.0;
        if view == View::Mirror {
            // Left and right of the mirror image swap back.
            each = each + p.narrow(0, n, n).flip([1]);
            answers += 1.0;
        }
        sum = Some(match sum {
            Some(s) => s + each,
            None => each,
        });
    }
    sum.expect("a network") / answers
}

/// For each row of `input` (`[n, frames, height, width]` on an autodiff device): the
/// probabilities `forward` gives it (`[n, 3]`, rows independent), the command explained
/// (its entry of `commands`, or the most probable), and |∂p/∂input| of that command's
/// probability, one value per pixel of the row.
fn saliency(
    input: Tensor<4>,
    forward: impl FnOnce(Tensor<4>) -> Tensor<2>,
    commands: &[Option<Command>],
) -> Vec<([f32; 3], Command, Vec<f32>)> {
    let n = commands.len();
    let device = input.device();
    let input = input.require_grad();
    let p = forward(input.clone());
    let values: Vec<f32> = p
        .clone()
        .into_data()
        .try_to_vec()
        .expect("probabilities are f32");
    let rows: Vec<([f32; 3], Command)> = values
        .chunks(3)
        .zip(commands)
        .map(|(v, c)| {
            let probabilities = [v[0], v[1], v[2]];
            (
                probabilities,
                c.unwrap_or_else(|| most_probable(probabilities)),
            )
        })
        .collect();
    let pick: Vec<f32> = rows
        .iter()
        .flat_map(|(_, c)| Command::ALL.map(|k| if k == *c { 1.0 } else { 0.0 }))
        .collect();
    let pick = Tensor::<2>::from_data(TensorData::new(pick, [n, 3]), &device);
    let gradients = (p * pick).sum().backward();
    let saliency: Vec<f32> = input
        .grad(&gradients)
        .expect("the input requires its gradient")
        .abs()
        .into_data()
        .try_to_vec()
        .expect("gradients are f32");
    let per_row = saliency.len() / n;
    rows.into_iter()
        .zip(saliency.chunks(per_row))
        .map(|((p, c), map)| (p, c, map.to_vec()))
        .collect()
}

/// Left, straight or right, whichever is most probable (the first of a tie).
fn most_probable(p: [f32; 3]) -> Command {
    let best = (0..3).fold(0, |best, k| if p[k] > p[best] { k } else { best });
    Command::ALL[best]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::model::{ModelKind, Temporal};
    use crate::vocab::{HEIGHT, HISTORY_LEN, RendererKind, WIDTH};

    /// A clip of `frames` × 30 × 40 gray levels between 0.1 and 0.9 on an autodiff device.
    fn clip(frames: usize, device: &Device) -> Tensor<4> {
        let values: Vec<f32> = (0..frames * 30 * 40)
            .map(|k| 0.1 + 0.8 * ((k * 7919 % 1000) as f32 / 1000.0))
            .collect();
        Tensor::from_data(TensorData::new(values, [1, frames, 30, 40]), device)
    }

    /// Probabilities from a left logit and zero logits for straight and right.
    fn from_left_logit(left: Tensor<2>) -> Tensor<2> {
        let zeros = left.zeros_like();
        softmax(Tensor::cat(vec![left, zeros.clone(), zeros], 1), 1)
    }

    #[test]
    fn a_network_that_reads_one_pixel_gets_all_the_saliency_there() {
        let device = Device::flex().autodiff();
        let one_pixel = |x: Tensor<4>| {
            let pixel = x.narrow(1, 7, 1).narrow(2, 12, 1).narrow(3, 20, 1);
            from_left_logit(pixel.reshape([1, 1]) * 4.0)
        };
        let (p, command, map) = saliency(clip(15, &device), one_pixel, &[None]).remove(0);
        assert_eq!(command, Command::Left, "{p:?}");
        let at = (7 * 30 + 12) * 40 + 20;
        assert!(map[at] > 0.0);
        assert!(map.iter().enumerate().all(|(k, &v)| k == at || v == 0.0));
    }

    #[test]
    fn a_network_that_reads_one_frame_gets_all_the_saliency_there() {
        let device = Device::flex().autodiff();
        let weights = clip(1, &device) - 0.5;
        let one_frame = move |x: Tensor<4>| {
            let frame = x.narrow(1, 3, 1);
            from_left_logit((frame * weights).sum().reshape([1, 1]))
        };
        let (_, _, map) = saliency(clip(15, &device), one_frame, &[Some(Command::Right)]).remove(0);
        let explanation = Explanation {
            time_s: 0.0,
            probabilities: [0.0; 3],
            command: Command::Right,
            frames: 15,
            height: 30,
            width: 40,
            saliency: map,
            input: Vec::new(),
            layers: Vec::new(),
            activations: Vec::new(),
        };
        let shares = explanation.per_frame();
        assert!((shares[3] - 1.0).abs() < 1e-6, "{shares:?}");
        assert!(shares.iter().enumerate().all(|(k, &s)| k == 3 || s == 0.0));
    }

    /// A 40 × 30 network of `kind` with seeded weights, its config, and 15 camera frames.
    fn network(kind: ModelKind, seed: u64) -> (ModelConfig, Net, Vec<Vec<u8>>) {
        let config = ModelConfig::new(kind, HISTORY_LEN, WIDTH, HEIGHT, RendererKind::Cpu)
            .with_downsample(4)
            .with_temporal(Temporal::Causal)
            .with_reads_heading(true)
            .with_hidden(if kind == ModelKind::Dnn { 0 } else { 16 });
        let net = config.init_seeded(seed, &Device::flex());
        let frames = (0..HISTORY_LEN)
            .map(|f| {
                (0..WIDTH * HEIGHT)
                    .map(|k| ((k / WIDTH + 3 * f + k % 37) % 256) as u8)
                    .collect()
            })
            .collect();
        (config, net, frames)
    }

    #[test]
    fn explanations_repeat_and_give_the_policys_probabilities() {
        let device = Device::flex();
        for kind in [ModelKind::Cnn3d, ModelKind::Cnn, ModelKind::Dnn] {
            let (config, net, frames) = network(kind, 5);
            let frames: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
            let compass = Compass::from(0.3);
            let ask = || {
                explain(
                    &[&net],
                    View::Plain,
                    &config,
                    &frames,
                    compass,
                    None,
                    &device,
                )
            };
            let (first, again) = (ask(), ask());
            assert_eq!(first, again, "{kind:?}: deterministic");
            assert_eq!(first.saliency.len(), config.frames_used() * 30 * 40);
            assert!(first.saliency.iter().any(|&v| v > 0.0), "{kind:?}");
            // The probabilities are the network's own, computed without autodiff.
            let batcher = ClipBatcher::new(&config);
            let pixels: Vec<u8> =
                crate::learn::data::clip_frames(frames.len() - 1, config.frames_used())
                    .flat_map(|f| shrink(frames[f], WIDTH, HEIGHT, 4))
                    .collect();
            let logits = net.logits(
                batcher.frames(&pixels, &device),
                batcher.compass_features(&[compass], &device),
            );
            let p: Vec<f32> = softmax(logits, 1).into_data().try_to_vec().unwrap();
            for (a, b) in p.iter().zip(first.probabilities) {
                assert!((a - b).abs() < 1e-5, "{kind:?}");
            }
            // So are the layers' activations, each channel's mean after its ReLU.
            let mut trace = Trace::on();
            net.trunk_traced(batcher.frames(&pixels, &device), &mut trace);
            let layers = trace.layers();
            let names: Vec<&str> = first.layers.iter().map(|(n, _)| *n).collect();
            assert_eq!(names, net.traced_layers(), "{kind:?}");
            let own = per_row(&layers, 1).remove(0);
            let channels: usize = first.layers.iter().map(|(_, c)| c).sum();
            assert_eq!((first.activations.len(), own.len()), (channels, channels));
            for (a, b) in own.iter().zip(&first.activations) {
                assert!(*b >= 0.0 && (a - b).abs() < 1e-5, "{kind:?}: {a} {b}");
            }
            assert!(first.activations.iter().any(|&a| a > 0.0), "{kind:?}");
            // The mirror view's probabilities are the mean of both views'.
            let mirror = explain(
                &[&net],
                View::Mirror,
                &config,
                &frames,
                compass,
                None,
                &device,
            );
            assert!((mirror.probabilities.iter().sum::<f32>() - 1.0).abs() < 1e-5);
            assert_ne!(
                mirror.saliency, first.saliency,
                "{kind:?}: both views count"
            );
            let plain_view = mirror.activations.iter().zip(&first.activations);
            assert!(
                plain_view.map(|(a, b)| (a - b).abs()).fold(0.0, f32::max) < 1e-5,
                "{kind:?}: the layers' activations are the plain view's"
            );
        }
    }

    #[test]
    fn a_batch_explains_each_decision_as_it_would_alone() {
        let device = Device::flex();
        let (config, net, frames) = network(ModelKind::Cnn3d, 7);
        let frames: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        let questions: Vec<Question> = (2..frames.len())
            .step_by(4)
            .map(|end| Question {
                clip: input_clip(&config, &frames[..=end]),
                compass: Compass::from(0.1 * end as f32),
                command: None,
                time_s: end as f64,
            })
            .collect();
        let all = explain_all(&[&net], View::Mirror, &config, &questions, &device);
        assert_eq!(all.len(), questions.len());
        for (q, e) in questions.iter().zip(&all) {
            let one = std::slice::from_ref(q);
            let alone = explain_all(&[&net], View::Mirror, &config, one, &device).remove(0);
            assert_eq!((e.time_s, e.command), (alone.time_s, alone.command));
            let peak = alone.saliency.iter().copied().fold(0.0f32, f32::max);
            let worst = e
                .saliency
                .iter()
                .zip(&alone.saliency)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(worst <= 1e-4 * peak, "{worst} of {peak}");
            for (a, b) in e.probabilities.iter().zip(alone.probabilities) {
                assert!((a - b).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn cascading_randomisation_replaces_layers_from_the_top() {
        let (config, trained, _) = network(ModelKind::Cnn3d, 5);
        let fresh = config.init_seeded(6, &Device::flex());
        // Hidden layer's output, heading, fc, four convolutions.
        assert_eq!(trained.layers(), 7);
        let weights = |net: &Net| -> Vec<Vec<f32>> {
            let mut all = Vec::new();
            struct Collect<'a>(&'a mut Vec<Vec<f32>>);
            impl burn::module::ModuleVisitor for Collect<'_> {
                fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<Tensor<D>>) {
                    self.0.push(p.val().into_data().try_to_vec().unwrap());
                }
            }
            net.visit(&mut Collect(&mut all));
            all
        };
        let before = weights(&trained);
        let none = trained.clone().with_top_layers_of(fresh.clone(), 0);
        assert_eq!(weights(&none), before);
        let changed = |layers| {
            let after = weights(&trained.clone().with_top_layers_of(fresh.clone(), layers));
            before.iter().zip(&after).filter(|(a, b)| a != b).count()
        };
        // Each layer has a weight and a bias.
        assert_eq!(changed(1), 2);
        assert_eq!(changed(3), 6);
        assert_eq!(changed(7), before.len());
    }
}
