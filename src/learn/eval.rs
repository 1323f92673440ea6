//! Accuracy and confusion matrices (the thesis's Tables 3–6), and what evaluation and
//! flight share: the [`View`] a policy asks its networks about and the mean of several
//! answers ([`mean_logits`]).

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset;
use burn::prelude::*;

use super::data::{ClipBatcher, ClipDataset, mirror_label};
use super::model::Net;
use crate::vocab::Confusion;

/// What a learned policy asks its networks about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum View {
    /// The frames and the heading as they are.
    #[default]
    Plain,
    /// Also their mirror image (every frame flipped left to right, the heading and the yaw
    /// rate negated), whose answer, left and right swapped back, is averaged in. The scenes
    /// and the camera are mirror-symmetric and training mirrors half its clips, so the
    /// mirrored question is one the network was trained on; the two answers differ where
    /// the network is lopsided.
    Mirror,
}

impl View {
    /// Parses `plain` or `mirror`.
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "plain" => Ok(View::Plain),
            "mirror" => Ok(View::Mirror),
            other => Err(format!("unknown view `{other}`: use plain or mirror")),
        }
    }
}

/// One network's logits as they are; several networks' (an ensemble's, or the plain and the
/// mirror view's) as the logarithms of their mean probabilities, which softmax gives back.
pub fn mean_logits(each: impl IntoIterator<Item = [f32; 3]>) -> [f32; 3] {
    let each: Vec<[f32; 3]> = each.into_iter().collect();
    if let [one] = each[..] {
        return one;
    }
    let mut mean = [0.0f32; 3];
    for logits in &each {
        for (m, p) in mean.iter_mut().zip(softmax(*logits)) {
            *m += p / each.len() as f32;
        }
    }
    mean.map(f32::ln)
}

/// The probabilities of three logits.
pub fn softmax(logits: [f32; 3]) -> [f32; 3] {
    let top = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e = logits.map(|l| (l - top).exp());
    let sum: f32 = e.iter().sum();
    e.map(|v| v / sum)
}

/// Classifies up to `max_clips` clips of `data` (all when 0; otherwise spread evenly over it)
/// in batches of 50 on `device`, by the arg-max of [`mean_logits`] over `nets` and, with
/// [`View::Mirror`], each net's answer on the mirrored clip (left and right swapped back).
pub fn evaluate(
    nets: &[&Net],
    view: View,
    data: &ClipDataset,
    batcher: ClipBatcher,
    max_clips: usize,
    device: &Device,
) -> Confusion {
    let len = data.len();
    let n = if max_clips == 0 {
        len
    } else {
        len.min(max_clips)
    };
    let indices: Vec<usize> = (0..n).map(|k| k * len / n.max(1)).collect();
    let mut confusion = Confusion::default();
    for chunk in indices.chunks(50) {
        let clips: Vec<_> = chunk.iter().map(|&i| data.clip(i)).collect();
        let truths: Vec<usize> = clips.iter().map(|c| c.label).collect();
        let mirrored = (view == View::Mirror).then(|| {
            let clips = clips.iter().map(|c| c.mirrored(batcher.width)).collect();
            batcher.batch(clips, device)
        });
        let batch = batcher.batch(clips, device);
        // Every answer of every clip: each net's, then its mirrored one (columns swapped back).
        let answers: Vec<Vec<[f32; 3]>> = nets
            .iter()
            .flat_map(|net| {
                let plain = rows(net.logits(batch.frames.clone(), batch.compass_features.clone()));
                let seen = mirrored.as_ref().map(|m| {
                    rows(net.logits(m.frames.clone(), m.compass_features.clone()))
                        .into_iter()
                        .map(|r| [0, 1, 2].map(|k| r[mirror_label(k)]))
                        .collect()
                });
                std::iter::once(plain).chain(seen)
            })
            .collect();
        for (row, truth) in truths.iter().enumerate() {
            let logits = mean_logits(answers.iter().map(|answer| answer[row]));
            confusion.add(*truth, arg_max(logits));
        }
    }
    confusion
}

/// The rows of a `[n, 3]` tensor of logits.
fn rows(logits: Tensor<2>) -> Vec<[f32; 3]> {
    let values: Vec<f32> = logits.into_data().try_to_vec().expect("logits are f32");
    values.chunks_exact(3).map(|r| [r[0], r[1], r[2]]).collect()
}

/// The index of the largest of three values, the first on a tie.
fn arg_max(values: [f32; 3]) -> usize {
    (1..3).fold(0, |best, k| if values[k] > values[best] { k } else { best })
}
