//! Accuracy and confusion matrices (the thesis's Tables 3–6).

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset;
use burn::prelude::*;
use burn::tensor::activation::softmax;

use super::data::{ClipBatcher, ClipDataset, mirror_label};
use super::model::Net;
use crate::vocab::Confusion;

/// Classifies up to `max_clips` clips of `data` (all when 0; otherwise spread evenly over it)
/// in batches of 50 on `device`, by the arg-max of `nets`' mean probability (of the one net's
/// logits when it is alone); with `mirror`, each net's answer on the mirrored clip (left and
/// right swapped back) joins the mean.
pub fn evaluate(
    nets: &[&Net],
    mirror: bool,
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
    // The class of column k of a mirrored answer is mirror_label(k).
    let swap = Tensor::<1, Int>::from_data(
        TensorData::new((0..3).map(|k| mirror_label(k) as i64).collect(), [3]),
        device,
    );
    let mut confusion = Confusion::default();
    for chunk in indices.chunks(50) {
        let clips: Vec<_> = chunk.iter().map(|&i| data.clip(i)).collect();
        let truths: Vec<usize> = clips.iter().map(|c| c.label).collect();
        let mirrored = mirror.then(|| {
            let clips = clips.iter().map(|c| c.mirrored(batcher.width)).collect();
            batcher.batch(clips, device)
        });
        let batch = batcher.batch(clips, device);
        let scores = match (nets, &mirrored) {
            ([net], None) => net.decide(batch.frames, batch.headings),
            _ => nets
                .iter()
                .flat_map(|net| {
                    let plain = net.decide(batch.frames.clone(), batch.headings.clone());
                    let seen = mirrored.as_ref().map(|m| {
                        net.decide(m.frames.clone(), m.headings.clone())
                            .select(1, swap.clone())
                    });
                    std::iter::once(plain).chain(seen)
                })
                .map(|logits| softmax(logits, 1))
                .reduce(|a, b| a + b)
                .expect("at least one network"),
        };
        let predicted = scores.argmax(1).into_data();
        for (t, p) in truths.iter().zip(predicted.iter::<i64>()) {
            confusion.add(*t, p as usize);
        }
    }
    confusion
}
