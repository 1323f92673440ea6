//! CPU ↔ GPU parity (feature `render`): both renderers draw the same poses and the images
//! are compared, as mean absolute gray-level difference and as silhouette agreement.

use super::CameraPose;
use super::cpu::CpuRenderer;
use super::gpu::{GpuError, GpuRenderer};
use crate::scene::view::RenderWorld;
use crate::vocab::{HEIGHT, WIDTH};

/// How far the two renderers' images of one scene are apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Parity {
    /// Poses compared.
    pub poses: usize,
    /// Mean absolute difference over all pixels of all poses, gray levels of 255.
    pub mean_abs_diff: f64,
    /// Largest per-pose mean absolute difference, gray levels.
    pub worst_pose_diff: f64,
    /// Pixels that are obstacle in one silhouette image and not in the other, as a fraction
    /// of the pixels that are obstacle in either.
    pub silhouette_mismatch: f64,
}

/// Renders `poses` of `world` with both renderers and compares them.
pub fn compare(world: &RenderWorld, poses: &[CameraPose]) -> Result<Parity, GpuError> {
    let mut cpu = CpuRenderer::default();
    let (mut a, mut b) = (vec![0u8; WIDTH * HEIGHT], vec![0u8; WIDTH * HEIGHT]);
    let mut gpu = GpuRenderer::new(world)?;
    let (mut total, mut worst) = (0.0, 0.0f64);
    for &pose in poses {
        cpu.render(world, pose, &mut a);
        gpu.render(pose, &mut b)?;
        let diff = mean_abs_diff(&a, &b);
        total += diff;
        worst = worst.max(diff);
    }
    drop(gpu);
    let silhouette = world.silhouette();
    let mut gpu = GpuRenderer::new(&silhouette)?;
    let (mut either, mut mismatched) = (0usize, 0usize);
    for &pose in poses {
        cpu.render(&silhouette, pose, &mut a);
        gpu.render(pose, &mut b)?;
        for (p, q) in a.iter().zip(&b) {
            let (p, q) = (*p < 128, *q < 128);
            either += (p || q) as usize;
            mismatched += (p != q) as usize;
        }
    }
    Ok(Parity {
        poses: poses.len(),
        mean_abs_diff: total / poses.len().max(1) as f64,
        worst_pose_diff: worst,
        silhouette_mismatch: mismatched as f64 / either.max(1) as f64,
    })
}

/// Mean absolute difference of two gray images, gray levels.
pub fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    let sum: u64 = a.iter().zip(b).map(|(p, q)| p.abs_diff(*q) as u64).sum();
    sum as f64 / a.len().max(1) as f64
}
