//! Accuracy and confusion matrices (the thesis's Tables 3–6).

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset;
use burn::prelude::*;

use super::data::{ClipBatcher, ClipDataset};
use super::model::Net;
use crate::vocab::Confusion;

/// Classifies up to `max_clips` clips of `data` (all when 0; otherwise spread evenly over it)
/// in batches of 50 on `device`, by the arg-max of `nets`' mean probability (of the one net's
/// logits when it is alone).
pub fn evaluate(
    nets: &[&Net],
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
        let batch = batcher.batch(clips, device);
        let predicted = match nets {
            [net] => net.decide(batch.frames, batch.headings),
            _ => nets
                .iter()
                .map(|net| {
                    let logits = net.decide(batch.frames.clone(), batch.headings.clone());
                    burn::tensor::activation::softmax(logits, 1)
                })
                .reduce(|a, b| a + b)
                .expect("at least one network"),
        }
        .argmax(1)
        .into_data();
        for (t, p) in truths.iter().zip(predicted.iter::<i64>()) {
            confusion.add(*t, p as usize);
        }
    }
    confusion
}
