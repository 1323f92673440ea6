//! The max-pool's arithmetic on dense f32 buffers: the maximum of each 2×2 block (over two
//! frames when pooling in time too) and where it came from, and the scatter back.

use burn::backend::{Flex, TensorMetadata, tensor::FloatTensor};
use rayon::prelude::*;

/// The sizes of one pool.
#[derive(Debug, Clone, Copy)]
pub(super) struct Geometry {
    b: usize,
    c: usize,
    t: usize,
    h: usize,
    w: usize,
    /// Frames between the two pooled in time; 0 pools in space only.
    pair: usize,
}

impl Geometry {
    pub(super) fn new(x: &FloatTensor<Flex>, pair: usize) -> Self {
        let [b, c, t, h, w] = x.shape().dims();
        assert!(
            t > pair,
            "{t} frames are too few to pool frames {pair} apart"
        );
        Self {
            b,
            c,
            t,
            h,
            w,
            pair,
        }
    }

    pub(super) fn input_shape(&self) -> Vec<usize> {
        vec![self.b, self.c, self.t, self.h, self.w]
    }

    pub(super) fn output_shape(&self) -> Vec<usize> {
        vec![self.b, self.c, self.t - self.pair, self.h / 2, self.w / 2]
    }

    /// The pooled values and, for each, the index of its maximum within its input plane
    /// (one batch entry's channel, every frame).
    pub(super) fn forward(&self, x: &[f32]) -> (Vec<f32>, Vec<u32>) {
        let (ho, wo, to) = (self.h / 2, self.w / 2, self.t - self.pair);
        let (plane_in, plane_out) = (self.t * self.h * self.w, to * ho * wo);
        let mut y = vec![0.0f32; self.b * self.c * plane_out];
        let mut argmax = vec![0u32; y.len()];
        let frames: &[usize] = if self.pair > 0 { &[0, self.pair] } else { &[0] };
        y.par_chunks_mut(plane_out)
            .zip(argmax.par_chunks_mut(plane_out))
            .zip(x.par_chunks(plane_in))
            .for_each(|((y, argmax), x)| {
                for s in 0..to {
                    for r in 0..ho {
                        let out = (s * ho + r) * wo;
                        let (y, argmax) = (&mut y[out..out + wo], &mut argmax[out..out + wo]);
                        for (i, &f) in frames.iter().enumerate() {
                            let top = ((s + f) * self.h + 2 * r) * self.w;
                            let (up, down) =
                                (&x[top..top + self.w], &x[top + self.w..top + 2 * self.w]);
                            for q in 0..wo {
                                let candidates = [
                                    (up[2 * q], top + 2 * q),
                                    (up[2 * q + 1], top + 2 * q + 1),
                                    (down[2 * q], top + self.w + 2 * q),
                                    (down[2 * q + 1], top + self.w + 2 * q + 1),
                                ];
                                for (k, (v, at)) in candidates.into_iter().enumerate() {
                                    if (i == 0 && k == 0) || v > y[q] {
                                        (y[q], argmax[q]) = (v, at as u32);
                                    }
                                }
                            }
                        }
                    }
                }
            });
        (y, argmax)
    }

    /// The pooled values alone, as [`Self::forward`] computes them (the first of equal
    /// candidates kept, in the same order), without noting where each came from: what a
    /// pass outside autodiff needs.
    pub(super) fn max(&self, x: &[f32]) -> Vec<f32> {
        let (ho, wo, to) = (self.h / 2, self.w / 2, self.t - self.pair);
        let (plane_in, plane_out) = (self.t * self.h * self.w, to * ho * wo);
        let mut y = vec![0.0f32; self.b * self.c * plane_out];
        let larger = |a: f32, b: f32| if b > a { b } else { a };
        y.par_chunks_mut(plane_out)
            .zip(x.par_chunks(plane_in))
            .for_each(|(y, x)| {
                for (s, y) in y.chunks_exact_mut(ho * wo).enumerate() {
                    for (r, y) in y.chunks_exact_mut(wo).enumerate() {
                        let block = |f: usize| {
                            let top = ((s + f) * self.h + 2 * r) * self.w;
                            let up = &x[top..top + 2 * wo];
                            let down = &x[top + self.w..top + self.w + 2 * wo];
                            up.chunks_exact(2).zip(down.chunks_exact(2))
                        };
                        for (y, (u, d)) in y.iter_mut().zip(block(0)) {
                            *y = larger(larger(larger(u[0], u[1]), d[0]), d[1]);
                        }
                        if self.pair > 0 {
                            for (y, (u, d)) in y.iter_mut().zip(block(self.pair)) {
                                *y = larger(larger(larger(larger(*y, u[0]), u[1]), d[0]), d[1]);
                            }
                        }
                    }
                }
            });
        y
    }

    /// The input gradient: each output's gradient added at its maximum.
    pub(super) fn backward(&self, dy: &[f32], argmax: &[u32]) -> Vec<f32> {
        let plane_in = self.t * self.h * self.w;
        let plane_out = (self.t - self.pair) * (self.h / 2) * (self.w / 2);
        let mut dx = vec![0.0f32; self.b * self.c * plane_in];
        dx.par_chunks_mut(plane_in)
            .zip(dy.par_chunks(plane_out).zip(argmax.par_chunks(plane_out)))
            .for_each(|(dx, (dy, argmax))| {
                for (g, &i) in dy.iter().zip(argmax) {
                    dx[i as usize] += g;
                }
            });
        dx
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::Distribution;

    fn close(a: Tensor<5>, b: Tensor<5>, what: &str) {
        let worst = largest_difference(&a, &b, false);
        assert!(worst <= 1e-6, "{what}: off by {worst}");
    }

    #[test]
    fn the_pool_without_its_argmax_gives_the_same_bits() {
        for (shape, pair) in [
            ([2, 3, 5, 7, 9], 1),
            ([1, 2, 9, 4, 6], 2),
            ([3, 1, 2, 5, 5], 0),
        ] {
            // Few distinct values, so that many candidates tie.
            let n = shape.iter().product::<usize>();
            let values = (0..n).map(|i| (i * 7919 % 13) as f32 - 6.0).collect();
            let x = super::super::tensor(values, shape.to_vec());
            let g = super::Geometry::new(&x, pair);
            let x = super::super::values(&x);
            assert_eq!(g.max(x), g.forward(x).0, "{shape:?}, frames {pair} apart");
        }
    }

    #[test]
    fn the_pool_and_its_gradient_equal_burns_on_odd_shapes() {
        let device = Device::flex().autodiff();
        let module = MaxPool2dConfig::new([2, 2]).init();
        for (shape, pair) in [
            ([2, 3, 5, 7, 9], 1),
            ([1, 2, 9, 4, 6], 2),
            ([3, 1, 2, 5, 5], 0),
        ] {
            let what = format!("{shape:?}, frames {pair} apart");
            let x = Tensor::<5>::random(shape, Distribution::Default, &device);
            let xo = x.clone().require_grad();
            let ours = with_kernels(Kernels::Kestrel, || pool(&module, xo.clone(), pair));
            let probe = Tensor::<5>::random(ours.dims(), Distribution::Default, &device);
            let g_ours = (ours.clone() * probe.clone()).sum().backward();
            let xb = x.require_grad();
            let theirs = with_kernels(Kernels::Burn, || pool(&module, xb.clone(), pair));
            let g_theirs = (theirs.clone() * probe).sum().backward();
            close(ours, theirs, &what);
            close(
                xo.grad(&g_ours).expect("a gradient"),
                xb.grad(&g_theirs).expect("a gradient"),
                &format!("{what}: dx"),
            );
        }
    }
}
