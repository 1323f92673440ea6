//! The convolution's arithmetic on dense f32 buffers: im2col, one matrix product per chunk
//! of output frames, and the two gradients.
//!
//! The im2col rows run over (tap in time, input channel, tap in height, tap in width), so the
//! taps in time that reach a frame are one block of rows: near the ends of a temporally padded
//! input (the input gradient's transposed convolution) only those taps are computed.

use burn::backend::{Flex, TensorMetadata, tensor::FloatTensor};
use rayon::prelude::*;

use super::{Shared, dot};

/// Values per im2col matrix: 1 MB keeps it in a core's L2 cache (measured fastest here).
const CHUNK: usize = 1 << 18;

thread_local! {
    static SCRATCH: std::cell::Cell<Vec<f32>> = const { std::cell::Cell::new(Vec::new()) };
}

/// A thread's im2col buffer, lent for one task and handed back to the thread when dropped,
/// so the next convolution on the thread reuses its memory. A fresh buffer per call cost a
/// streamed step its pages: zeroed by the kernel, then filled again by `resize`.
struct Scratch(Vec<f32>);

impl Scratch {
    fn lend() -> Self {
        Self(SCRATCH.take())
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let col = std::mem::take(&mut self.0);
        SCRATCH.with(|kept| {
            let old = kept.take();
            kept.set(if col.capacity() >= old.capacity() {
                col
            } else {
                old
            });
        });
    }
}

/// The sizes of one convolution.
#[derive(Debug, Clone, Copy)]
pub(super) struct Geometry {
    b: usize,
    ci: usize,
    t: usize,
    h: usize,
    w: usize,
    co: usize,
    kt: usize,
    kh: usize,
    kw: usize,
    /// Temporal dilation, frames.
    d: usize,
    /// Zero frames before and after the input (0 but in the input gradient).
    pad_t: usize,
    /// Output frames.
    to: usize,
}

/// The output pixels whose im2col matrix is built at once: rows `y0 .. y0 + rows` of `n`
/// output frames from `t0` (whole frames when they fit, else a band of one frame), and the
/// taps in time `lo..hi` that reach real input frames.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    t0: usize,
    n: usize,
    y0: usize,
    rows: usize,
    lo: usize,
    hi: usize,
}

impl Chunk {
    /// Columns of its im2col matrix: output pixels.
    fn cols(&self, w: usize) -> usize {
        self.n * self.rows * w
    }
}

impl Geometry {
    pub(super) fn new(x: &FloatTensor<Flex>, weight: &FloatTensor<Flex>, d: usize) -> Self {
        let [b, ci, t, h, w] = x.shape().dims();
        let [co, wci, kt, kh, kw] = weight.shape().dims();
        assert_eq!(ci, wci, "input channels differ from the weight's");
        assert!(
            kh % 2 == 1 && kw % 2 == 1,
            "'same' padding needs odd kernels"
        );
        assert!(
            d >= 1 && t > (kt - 1) * d,
            "{t} frames are too few for the kernel"
        );
        let to = t - (kt - 1) * d;
        Self {
            b,
            ci,
            t,
            h,
            w,
            co,
            kt,
            kh,
            kw,
            d,
            pad_t: 0,
            to,
        }
    }

    pub(super) fn input_shape(&self) -> Vec<usize> {
        vec![self.b, self.ci, self.t, self.h, self.w]
    }

    pub(super) fn weight_shape(&self) -> Vec<usize> {
        vec![self.co, self.ci, self.kt, self.kh, self.kw]
    }

    pub(super) fn output_shape(&self) -> Vec<usize> {
        vec![self.b, self.co, self.to, self.h, self.w]
    }

    fn hw(&self) -> usize {
        self.h * self.w
    }

    /// im2col rows of one tap in time: input channels × spatial taps.
    fn rows_per_tap(&self) -> usize {
        self.ci * self.kh * self.kw
    }

    /// Rows of the full im2col matrix: one per weight of an output channel.
    fn k(&self) -> usize {
        self.kt * self.rows_per_tap()
    }

    /// The taps in time whose input frame exists for output frame `s`.
    fn taps(&self, s: usize) -> (usize, usize) {
        // Tap k reads input frame s + k·d − pad_t.
        let lo = self.pad_t.saturating_sub(s).div_ceil(self.d);
        let hi = (self.t + self.pad_t - s).div_ceil(self.d).min(self.kt);
        (lo.min(hi), hi)
    }

    /// The chunks of one sample: runs of output frames with the same taps (or bands of
    /// rows of one frame), each im2col matrix of at most [`CHUNK`] values (or one row).
    fn chunks(&self) -> Vec<Chunk> {
        let frames = CHUNK / (self.k() * self.hw());
        let rows = (CHUNK / (self.k() * self.w)).clamp(1, self.h);
        let mut out: Vec<Chunk> = Vec::new();
        for s in 0..self.to {
            let (lo, hi) = self.taps(s);
            let whole = Chunk {
                t0: s,
                n: 1,
                y0: 0,
                rows: self.h,
                lo,
                hi,
            };
            match out.last_mut() {
                Some(c) if frames > 1 && c.lo == lo && c.hi == hi && c.n < frames => c.n += 1,
                _ if frames >= 1 => out.push(whole),
                _ => out.extend((0..self.h).step_by(rows).map(|y0| Chunk {
                    y0,
                    rows: rows.min(self.h - y0),
                    ..whole
                })),
            }
        }
        out
    }

    /// The weight `[co, ci, kt, kh, kw]` with its rows in im2col order `[co, kt, ci, kh, kw]`,
    /// or, `back`, the other way round.
    fn reorder_weight(&self, weight: &[f32], back: bool) -> Vec<f32> {
        let taps = self.kh * self.kw;
        let mut out = vec![0.0f32; weight.len()];
        for co in 0..self.co {
            for ci in 0..self.ci {
                for kt in 0..self.kt {
                    let burn = ((co * self.ci + ci) * self.kt + kt) * taps;
                    let im2col = ((co * self.kt + kt) * self.ci + ci) * taps;
                    let (from, to) = if back { (im2col, burn) } else { (burn, im2col) };
                    out[to..to + taps].copy_from_slice(&weight[from..from + taps]);
                }
            }
        }
        out
    }

    /// The im2col matrix `[(hi − lo) · rows_per_tap, cols]` of a chunk of one sample `x`.
    ///
    /// Each of its rows, for one frame, is the input frame shifted by the tap: one contiguous
    /// copy, then zeros where the shift crossed an edge. Every value is written, so a buffer
    /// left from an earlier chunk is not cleared first, and one longer than the matrix keeps
    /// its tail (`resize` only fills what it adds).
    fn im2col(&self, x: &[f32], c: Chunk, col: &mut Vec<f32>) {
        let (h, w) = (self.h as isize, self.w as isize);
        let cols = c.cols(self.w);
        let len = (c.hi - c.lo) * self.rows_per_tap() * cols;
        if col.len() < len {
            col.resize(len, 0.0);
        }
        let band = c.rows * self.w;
        let (y0, y1) = (c.y0 as isize, (c.y0 + c.rows) as isize);
        let mut row = 0;
        for kt in c.lo..c.hi {
            for ci in 0..self.ci {
                for kh in 0..self.kh {
                    // Output row y reads input row y + dy; rows ya..yb have one.
                    let dy = kh as isize - (self.kh / 2) as isize;
                    let ya = y0.max(-dy).min(y1);
                    let yb = y1.min(h - dy).max(ya);
                    for kw in 0..self.kw {
                        let shift = kw as isize - (self.kw / 2) as isize;
                        for j in 0..c.n {
                            let frame = ci * self.t + c.t0 + j + kt * self.d - self.pad_t;
                            let src = &x[frame * self.hw()..(frame + 1) * self.hw()];
                            let dst = &mut col[row * cols + j * band..][..band];
                            let (qa, qb) = (((ya - y0) * w) as usize, ((yb - y0) * w) as usize);
                            dst[..qa].fill(0.0);
                            dst[qb..].fill(0.0);
                            // dst[q] = src[q + off] wherever that is inside the frame.
                            let off = (y0 + dy) * w + shift;
                            let from = (qa as isize).max(-off);
                            let to = (qb as isize).min(h * w - off);
                            if from < to {
                                dst[from as usize..to as usize].copy_from_slice(
                                    &src[(from + off) as usize..(to + off) as usize],
                                );
                            }
                            let edge = shift.unsigned_abs().min(self.w);
                            if edge > 0 {
                                for r in dst[qa..qb].chunks_exact_mut(self.w) {
                                    if shift < 0 {
                                        r[..edge].fill(0.0);
                                    } else {
                                        r[self.w - edge..].fill(0.0);
                                    }
                                }
                            }
                        }
                        row += 1;
                    }
                }
            }
        }
    }

    /// The output, through a ReLU when `relu`.
    pub(super) fn forward(&self, x: &[f32], weight: &[f32], bias: &[f32], relu: bool) -> Vec<f32> {
        let (hw, k) = (self.hw(), self.k());
        let weight = self.reorder_weight(weight, false);
        // Every output starts as its channel's bias; the products are added to it.
        let plane = self.to * hw;
        let mut y = Vec::with_capacity(self.b * self.co * plane);
        for _ in 0..self.b {
            for &v in bias {
                y.resize(y.len() + plane, v);
            }
        }
        let out = Shared(y.as_mut_ptr());
        let chunks = self.chunks();
        let tasks: Vec<(usize, Chunk)> = (0..self.b)
            .flat_map(|b| chunks.iter().map(move |&c| (b, c)))
            .collect();
        let sample = self.ci * self.t * hw;
        tasks
            .par_iter()
            .for_each_init(Scratch::lend, |col, &(b, c)| {
                let col = &mut col.0;
                self.im2col(&x[b * sample..(b + 1) * sample], c, col);
                let cols = c.cols(self.w);
                // SAFETY: this task alone writes its chunk's pixels of sample b, every channel;
                // `y` outlives the loop. The weight's columns lo..hi of each row are the taps
                // the im2col matrix holds.
                unsafe {
                    let dst = out
                        .ptr()
                        .add((b * self.co * self.to + c.t0) * hw + c.y0 * self.w);
                    gemm::gemm(
                        self.co,
                        cols,
                        (c.hi - c.lo) * self.rows_per_tap(),
                        dst,
                        1,
                        (self.to * hw) as isize,
                        true,
                        weight.as_ptr().add(c.lo * self.rows_per_tap()),
                        1,
                        k as isize,
                        col.as_ptr(),
                        1,
                        cols as isize,
                        1.0,
                        1.0,
                        false,
                        false,
                        false,
                        gemm::Parallelism::None,
                    );
                    if relu {
                        for ch in 0..self.co {
                            std::slice::from_raw_parts_mut(dst.add(ch * self.to * hw), cols)
                                .iter_mut()
                                .for_each(|v| *v = v.max(0.0));
                        }
                    }
                }
            });
        y
    }

    /// Takes the output gradient `dy` back through the ReLU whose output was `y`: zero where
    /// that was.
    pub(super) fn through_relu(&self, dy: &mut [f32], y: &[f32]) {
        let plane = self.to * self.hw();
        dy.par_chunks_mut(plane)
            .zip(y.par_chunks(plane))
            .for_each(|(dy, y)| {
                for (d, &y) in dy.iter_mut().zip(y) {
                    if y <= 0.0 {
                        *d = 0.0;
                    }
                }
            });
    }

    /// The input gradient: the same convolution of the output gradient, padded in time by
    /// the kernel's reach on both sides, with the weight flipped in every axis and its
    /// channels swapped (a transposed convolution as a forward one). Only the taps that reach
    /// a real output frame are computed.
    pub(super) fn input_grad(&self, weight: &[f32], dy: &[f32]) -> Vec<f32> {
        let taps = self.kt * self.kh * self.kw;
        let mut flipped = vec![0.0f32; weight.len()];
        for co in 0..self.co {
            for ci in 0..self.ci {
                let from = &weight[(co * self.ci + ci) * taps..][..taps];
                let to = &mut flipped[(ci * self.co + co) * taps..][..taps];
                for (i, v) in from.iter().rev().enumerate() {
                    to[i] = *v;
                }
            }
        }
        let transposed = Geometry {
            ci: self.co,
            co: self.ci,
            t: self.to,
            pad_t: (self.kt - 1) * self.d,
            to: self.t,
            ..*self
        };
        transposed.forward(dy, &flipped, &vec![0.0; self.ci], false)
    }

    /// The weight gradient, `Σ dY · colᵀ` over every sample and chunk. Each sample's sum runs
    /// in chunk order on one thread and the samples' sums are added in sample order, so the
    /// result does not depend on how the threads share the work.
    pub(super) fn weight_grad(&self, x: &[f32], dy: &[f32]) -> Vec<f32> {
        let (hw, k) = (self.hw(), self.k());
        let sample = self.ci * self.t * hw;
        let chunks = self.chunks();
        let per_sample: Vec<Vec<f32>> = (0..self.b)
            .into_par_iter()
            .map_init(Scratch::lend, |col, b| {
                let col = &mut col.0;
                let mut dw = vec![0.0f32; self.co * k];
                for &c in &chunks {
                    let cols = c.cols(self.w);
                    self.im2col(&x[b * sample..(b + 1) * sample], c, col);
                    let dy = dy[(b * self.co * self.to + c.t0) * hw + c.y0 * self.w..].as_ptr();
                    // SAFETY: dw is [co, k] with this chunk's taps at columns lo..hi; dy's
                    // rows hold `cols` values at stride to·hw inside the output gradient;
                    // col is [(hi − lo) · rows_per_tap, cols].
                    unsafe {
                        dot::accumulate(dot::Products {
                            dy,
                            ld: self.to * hw,
                            co: self.co,
                            col: col.as_ptr(),
                            rows: (c.hi - c.lo) * self.rows_per_tap(),
                            cols,
                            dw: dw.as_mut_ptr().add(c.lo * self.rows_per_tap()),
                            ldw: k,
                        });
                    }
                }
                dw
            })
            .collect();
        let mut dw = vec![0.0f32; self.co * k];
        for part in per_sample {
            dw.iter_mut().zip(&part).for_each(|(a, b)| *a += b);
        }
        self.reorder_weight(&dw, true)
    }

    /// The bias gradient: the output gradient summed over everything but the channel.
    pub(super) fn bias_grad(&self, dy: &[f32]) -> Vec<f32> {
        let plane = self.to * self.hw();
        let sums: Vec<f64> = dy
            .par_chunks(plane)
            .map(|block| block.iter().map(|&v| v as f64).sum())
            .collect();
        let mut db = vec![0.0f64; self.co];
        for (i, s) in sums.into_iter().enumerate() {
            db[i % self.co] += s;
        }
        db.into_iter().map(|v| v as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::*;
    use burn::tensor::Distribution;
    use burn::tensor::module::conv3d as burn_conv3d;
    use burn::tensor::ops::ConvOptions;

    fn close(a: &Tensor<5>, b: &Tensor<5>, what: &str) {
        // Within 1e-4, relative to the size of sums over many terms.
        let worst = largest_difference(a, b, true);
        assert!(worst <= 1e-4, "{what}: off by {worst} (relative)");
    }

    #[test]
    fn outputs_and_every_gradient_equal_burns_conv3d_on_odd_shapes() {
        let device = Device::flex().autodiff();
        // (batch, in, out, frames, height, width, kernel t×h×w, temporal dilation, ReLU)
        let shapes = [
            (2, 1, 8, 15, 7, 9, [3, 3, 3], 1, true),
            (1, 3, 5, 9, 5, 4, [3, 3, 3], 2, false),
            (3, 8, 16, 6, 3, 5, [2, 1, 3], 3, true),
            (2, 2, 3, 4, 1, 1, [1, 3, 5], 1, false),
            // Big enough frames that an im2col matrix holds a band of rows, not whole frames.
            (1, 8, 12, 5, 37, 41, [3, 3, 3], 2, true),
        ];
        for (b, ci, co, t, h, w, k, d, relu) in shapes {
            let what = format!("{b}×{ci}→{co}, {t}×{h}×{w}, kernel {k:?}, dilation {d}");
            let uniform = Distribution::Uniform(-1.0, 1.0);
            let x = Tensor::<5>::random([b, ci, t, h, w], uniform, &device);
            let weight = Tensor::<5>::random([co, ci, k[0], k[1], k[2]], uniform, &device);
            let bias = Tensor::<1>::random([co], uniform, &device);
            let out = [b, co, t - (k[0] - 1) * d, h, w];
            let probe = Tensor::<5>::random(out, Distribution::Default, &device);
            let grads = |x: Tensor<5>, weight: Tensor<5>, bias: Tensor<1>, ours: bool| {
                let (x, weight, bias) =
                    (x.require_grad(), weight.require_grad(), bias.require_grad());
                let y = if ours {
                    conv3d(x.clone(), weight.clone(), bias.clone(), d, relu)
                } else {
                    let options =
                        ConvOptions::new([1, 1, 1], [0, k[1] / 2, k[2] / 2], [d, 1, 1], 1);
                    let y = burn_conv3d(x.clone(), weight.clone(), Some(bias.clone()), options);
                    if relu {
                        burn::tensor::activation::relu(y)
                    } else {
                        y
                    }
                };
                let g = (y.clone() * probe.clone()).sum().backward();
                let bias_grad: Tensor<5> = bias.grad(&g).expect("a gradient").unsqueeze();
                [
                    y,
                    x.grad(&g).expect("a gradient"),
                    weight.grad(&g).expect("a gradient"),
                    bias_grad,
                ]
            };
            let ours = grads(x.clone(), weight.clone(), bias.clone(), true);
            let theirs = grads(x, weight, bias, false);
            for (i, name) in ["output", "dx", "dweight", "dbias"].iter().enumerate() {
                close(&ours[i], &theirs[i], &format!("{what}: {name}"));
            }
        }
    }

    #[test]
    fn the_cnns_convolutions_and_one_row_products_equal_burns() {
        use burn::nn::conv::Conv2dConfig;
        use burn::nn::{LinearConfig, PaddingConfig2d};
        let device = Device::flex();
        let both = |f: &dyn Fn() -> Tensor<5>| {
            let ours = with_kernels(Kernels::Kestrel, f);
            (ours, with_kernels(Kernels::Burn, f))
        };
        // 'Same' and its explicit twin take these kernels; 'valid' takes burn's.
        for padding in [
            PaddingConfig2d::Same,
            PaddingConfig2d::Explicit(1, 1, 1, 1),
            PaddingConfig2d::Valid,
        ] {
            let conv = Conv2dConfig::new([3, 5], [3, 3])
                .with_padding(padding.clone())
                .init(&device);
            let x = Tensor::<4>::random([2, 3, 7, 9], Distribution::Default, &device);
            let (ours, theirs) = both(&|| conv2d_relu(&conv, x.clone()).unsqueeze_dim(2));
            close(&ours, &theirs, &format!("{padding:?}"));
        }
        // One row (flight) takes the row product, more rows (training's batches) burn's.
        let fc = LinearConfig::new(40, 7).init(&device);
        for rows in [1, 3] {
            let x = Tensor::<3>::random([rows, 1, 40], Distribution::Uniform(-1.0, 1.0), &device);
            let (ours, theirs) = both(&|| linear(&fc, x.clone()).unsqueeze_dims(&[0, 1]));
            assert_eq!(ours.dims(), [1, 1, rows, 1, 7]);
            close(&ours, &theirs, &format!("{rows} rows"));
        }
    }

    #[test]
    fn the_module_path_uses_these_kernels_only_where_they_apply() {
        use burn::nn::conv::Conv3dConfig;
        let device = Device::flex();
        let causal = Conv3dConfig::new([2, 4], [3, 3, 3])
            .with_padding(PaddingConfig3d::Explicit(0, 1, 1))
            .with_dilation([2, 1, 1])
            .init(&device);
        let x = Tensor::<5>::random([1, 2, 7, 4, 6], Distribution::Default, &device);
        let ours = with_kernels(Kernels::Kestrel, || conv_relu(&causal, x.clone()));
        let theirs = with_kernels(Kernels::Burn, || conv_relu(&causal, x.clone()));
        close(&ours, &theirs, "causal");
        let same = Conv3dConfig::new([2, 4], [3, 3, 3])
            .with_padding(PaddingConfig3d::Same)
            .init(&device);
        assert_eq!(
            conv_relu(&same, x).dims(),
            [1, 4, 7, 4, 6],
            "burn's, padded"
        );
    }
}
