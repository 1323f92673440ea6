//! Accuracy and confusion matrices (the thesis's Tables 3–6).

use burn::data::dataloader::batcher::Batcher;
use burn::data::dataset::Dataset;
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::data::{ClipBatcher, ClipDataset};
use super::model::Net;

/// Class names in label order.
pub const CLASSES: [&str; 3] = ["left", "straight", "right"];

/// A 3 × 3 confusion matrix: `counts[true][predicted]`, classes in label order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Confusion {
    /// Clip counts, rows = true class, columns = predicted class.
    pub counts: [[usize; 3]; 3],
}

impl Confusion {
    /// Counts one prediction.
    pub fn add(&mut self, truth: usize, predicted: usize) {
        self.counts[truth][predicted] += 1;
    }

    /// Clips counted.
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Share on the diagonal; 0 when empty.
    pub fn accuracy(&self) -> f64 {
        let right: usize = (0..3).map(|i| self.counts[i][i]).sum();
        right as f64 / self.total().max(1) as f64
    }

    /// Share of the clips of class `truth` predicted as that class (its recall); 0 when the
    /// class has no clips.
    pub fn recall(&self, truth: usize) -> f64 {
        self.row_shares(truth)[truth]
    }

    /// Mean recall over the classes present: the accuracy a class-balanced test set would
    /// give. Always-straight scores 1/3 on it whenever turns are present.
    pub fn balanced_accuracy(&self) -> f64 {
        let present: Vec<usize> = (0..3)
            .filter(|&t| self.counts[t].iter().sum::<usize>() > 0)
            .collect();
        present.iter().map(|&t| self.recall(t)).sum::<f64>() / present.len().max(1) as f64
    }

    /// Accuracy of always predicting `straight` on the same clips.
    pub fn straight_baseline(&self) -> f64 {
        self.counts[1].iter().sum::<usize>() as f64 / self.total().max(1) as f64
    }

    /// Row `truth` as shares of its clips (the thesis's tables are row-normalised).
    pub fn row_shares(&self, truth: usize) -> [f64; 3] {
        let n = self.counts[truth].iter().sum::<usize>().max(1) as f64;
        self.counts[truth].map(|c| c as f64 / n)
    }

    /// `true\predicted,left,straight,right` then one row per true class, counts.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("true\\predicted,left,straight,right\n");
        for (name, row) in CLASSES.iter().zip(&self.counts) {
            s.push_str(&format!("{name},{},{},{}\n", row[0], row[1], row[2]));
        }
        s
    }

    /// A Markdown table, counts with row shares in parentheses.
    pub fn to_markdown(&self) -> String {
        let mut s =
            String::from("| true \\ predicted | left | straight | right |\n|---|---|---|---|\n");
        for (t, name) in CLASSES.iter().enumerate() {
            let shares = self.row_shares(t);
            s.push_str(&format!("| {name} |"));
            for (count, share) in self.counts[t].iter().zip(shares) {
                s.push_str(&format!(" {count} ({:.1}%) |", 100.0 * share));
            }
            s.push('\n');
        }
        s
    }
}

/// Classifies up to `max_clips` clips of `data` (all when 0; otherwise spread evenly over it)
/// in batches of 50 on `device`.
pub fn evaluate(
    net: &Net,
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
        let predicted = net.forward(batch.frames).argmax(1).into_data();
        for (t, p) in truths.iter().zip(predicted.iter::<i64>()) {
            confusion.add(*t, p as usize);
        }
    }
    confusion
}
