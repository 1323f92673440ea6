//! The networks' own CPU kernels on burn's flex backend, forward and backward, as burn backend
//! extensions: a 3-D convolution with its ReLU ([`conv3d`]; the CNN's 2-D ones run as 3-D ones
//! of one frame), its max-pool ([`pool`]), and a fully connected layer on one row in flight
//! ([`linear`]).
//!
//! burn-flex 0.22 has no convolution backward of its own. Autodiff falls back to burn's
//! generic transposed convolution for the input gradient and to a convolution with the output
//! gradient as its kernel for the weight gradient, and those dominate a training step
//! (BENCHMARKS.md, "Where a training step goes"). Here the forward pass is one `gemm` product
//! (the crate flex itself uses) per im2col matrix; the input gradient is the same forward
//! convolution of the output gradient (padded in time) with the weight flipped and its
//! channels swapped; the weight gradient is `Σ dY · colᵀ` over the same im2col matrices, by
//! register-blocked dot products where the CPU has AVX-512 (`dot`). The pool keeps the index
//! of each maximum, so its backward pass is one scatter.
//!
//! The convolution covers exactly what the causal 3D-CNN and the CNN use: stride 1, no groups,
//! a bias, no temporal padding (`valid` in time, with a temporal dilation) and `same` padding
//! in height and width. [`conv_relu`], [`conv2d_relu`], [`pool`] and [`linear`] run these
//! kernels when the tensors live on flex;
//! otherwise, or after [`set_kernels`]`(Kernels::Burn)`, they run burn's own operations, which
//! give the same results (tests check within 1e-4).

mod conv;
mod dot;
mod pool;

use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::ops::FloatTensorOps;
use burn::backend::{
    Autodiff, Backend, DType, Dispatch, Flex, TensorMetadata, backend_extension,
    tensor::FloatTensor,
};
use burn::nn::conv::{Conv2d, Conv3d};
use burn::nn::pool::MaxPool2d;
use burn::nn::{Linear, PaddingConfig2d, PaddingConfig3d};
use burn::prelude::*;

/// Whose kernels the causal 3D-CNN runs on the CPU, and whether it streams in flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kernels {
    /// This module's kernels, and streaming flight (the default).
    Kestrel,
    /// burn's own operations (flex's forward, burn's generic backward) and whole-clip
    /// flight: the reference.
    Burn,
}

static BURN_KERNELS: AtomicBool = AtomicBool::new(false);

thread_local! {
    static SCOPED: Cell<Option<Kernels>> = const { Cell::new(None) };
}

/// Chooses the kernels for the whole process (`--kernels` on `train`, `trials`, `bench`).
pub fn set_kernels(kernels: Kernels) {
    BURN_KERNELS.store(kernels == Kernels::Burn, Ordering::Relaxed);
}

/// Runs `f` with `kernels` on this thread only, whatever the process uses (tests compare the
/// two side by side this way).
pub fn with_kernels<T>(kernels: Kernels, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Kernels>);
    impl Drop for Restore {
        fn drop(&mut self) {
            SCOPED.set(self.0);
        }
    }
    let _restore = Restore(SCOPED.replace(Some(kernels)));
    f()
}

/// The kernels in use now on this thread.
pub fn kernels() -> Kernels {
    SCOPED
        .get()
        .unwrap_or(if BURN_KERNELS.load(Ordering::Relaxed) {
            Kernels::Burn
        } else {
            Kernels::Kestrel
        })
}

/// Whether this module's kernels run on tensors of `device`.
fn ours(device: &Device) -> bool {
    kernels() == Kernels::Kestrel && device.clone().inner() == Device::flex()
}

/// `relu(module.forward(x))`, with this module's kernels where they apply (see the module
/// docs).
///
/// # Shapes
/// `[batch, channels_in, time, height, width]` →
/// `[batch, channels_out, time − (kernel_t − 1) · dilation_t, height, width]`.
pub fn conv_relu(module: &Conv3d, x: Tensor<5>) -> Tensor<5> {
    let [_, kh, kw] = module.kernel_size;
    let applies = module.stride == [1, 1, 1]
        && module.groups == 1
        && module.dilation[1..] == [1, 1]
        && kh % 2 == 1
        && kw % 2 == 1
        && module.padding == PaddingConfig3d::Explicit(0, kh / 2, kw / 2);
    match &module.bias {
        Some(bias) if applies && ours(&x.device()) => {
            conv3d(x, module.weight.val(), bias.val(), module.dilation[0], true)
        }
        _ => burn::tensor::activation::relu(module.forward(x)),
    }
}

/// `relu(module.forward(x))` for a 2-D convolution: where [`conv_relu`]'s kernels apply (and
/// the padding keeps the size), as a 3-D convolution of one frame.
///
/// # Shapes
/// `[batch, channels_in, height, width]` → `[batch, channels_out, height, width]`.
pub fn conv2d_relu(module: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let [kh, kw] = module.kernel_size;
    let (ph, pw) = (kh / 2, kw / 2);
    let applies = module.stride == [1, 1]
        && module.groups == 1
        && module.dilation == [1, 1]
        && kh % 2 == 1
        && kw % 2 == 1
        && (module.padding == PaddingConfig2d::Same
            || module.padding == PaddingConfig2d::Explicit(ph, pw, ph, pw));
    match &module.bias {
        Some(bias) if applies && ours(&x.device()) => {
            let weight = module.weight.val().unsqueeze_dim(2);
            conv3d(x.unsqueeze_dim(2), weight, bias.val(), 1, true).squeeze_dim(2)
        }
        _ => burn::tensor::activation::relu(module.forward(x)),
    }
}

/// Rows that [`linear`] multiplies by its own product over the weight's rows: a decision
/// in flight asks one per view.
const FEW_ROWS: usize = 2;

/// `module.forward(x)`. Up to [`FEW_ROWS`] rows outside autodiff (a decision in flight) are
/// this module's product over the weight's rows, each row's sums in the same order, where
/// `gemm` would pack the whole weight for them; the same values to rounding.
///
/// # Shapes
/// `[…, d_input]` → `[…, d_output]`.
pub fn linear<const D: usize>(module: &Linear, x: Tensor<D>) -> Tensor<D> {
    let mut dims = x.dims();
    let rows = dims[..D - 1].iter().product::<usize>();
    match &module.bias {
        Some(bias) if rows <= FEW_ROWS && !x.is_autodiff() && ours(&x.device()) => {
            let rows: Tensor<2> = x.reshape([rows, dims[D - 1]]);
            let y: Tensor<2> =
                Tensor::from_dispatch(<Dispatch as KestrelBackend>::kestrel_row_product(
                    rows.into_dispatch(),
                    module.weight.val().into_dispatch(),
                    bias.val().into_dispatch(),
                ));
            dims[D - 1] = y.dims()[1];
            y.reshape(dims)
        }
        _ => module.forward(x),
    }
}

/// Max over 2×2 pixels (stride 2, odd edges dropped) and, when `pair` > 0, over each frame
/// and the one `pair` frames later, with this module's kernel where it applies; `pool` is
/// the 2×2 module burn's path runs.
///
/// # Shapes
/// `[batch, channels, time, h, w]` → `[batch, channels, time − pair, h / 2, w / 2]`.
pub fn pool(pool: &MaxPool2d, x: Tensor<5>, pair: usize) -> Tensor<5> {
    if ours(&x.device()) {
        return Tensor::from_dispatch(<Dispatch as KestrelBackend>::kestrel_max_pool(
            x.into_dispatch(),
            pair,
        ));
    }
    let [b, c, t, h, w] = x.dims();
    let x = pool.forward(x.reshape([b, c * t, h, w]));
    let [_, _, h2, w2] = x.dims();
    let x: Tensor<5> = x.reshape([b, c, t, h2, w2]);
    if pair == 0 {
        return x;
    }
    x.clone()
        .narrow(2, pair, t - pair)
        .max_pair(x.narrow(2, 0, t - pair))
}

/// The convolution of the module docs, then a ReLU when `relu`, on tensors of the flex
/// device (autodiff or not).
///
/// # Shapes
/// - `x`: `[batch, channels_in, time, height, width]`;
/// - `weight`: `[channels_out, channels_in, kernel_t, kernel_h, kernel_w]`, odd `kernel_h`
///   and `kernel_w`;
/// - `bias`: `[channels_out]`;
/// - output: `[batch, channels_out, time − (kernel_t − 1) · dilation_t, height, width]`.
pub fn conv3d(
    x: Tensor<5>,
    weight: Tensor<5>,
    bias: Tensor<1>,
    dilation_t: usize,
    relu: bool,
) -> Tensor<5> {
    Tensor::from_dispatch(<Dispatch as KestrelBackend>::kestrel_conv3d(
        x.into_dispatch(),
        weight.into_dispatch(),
        bias.into_dispatch(),
        dilation_t,
        relu,
    ))
}

/// The backend operations behind [`conv3d`] and [`pool`].
#[backend_extension(Flex, Autodiff)]
pub trait KestrelBackend: Backend {
    /// See [`conv3d`].
    fn kestrel_conv3d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        dilation_t: usize,
        relu: bool,
    ) -> FloatTensor<Self>;

    /// See [`pool`].
    fn kestrel_max_pool(x: FloatTensor<Self>, pair: usize) -> FloatTensor<Self>;

    /// `x · weight + bias` for `x` of a few rows `[rows, d_input]`, `weight` `[d_input,
    /// d_output]` (see [`linear`]).
    fn kestrel_row_product(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self>;
}

impl KestrelBackend for Flex {
    fn kestrel_conv3d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        dilation_t: usize,
        relu: bool,
    ) -> FloatTensor<Self> {
        let g = conv::Geometry::new(&x, &weight, dilation_t);
        let (x, weight, bias) = (dense(x), dense(weight), dense(bias));
        let y = g.forward(values(&x), values(&weight), values(&bias), relu);
        tensor(y, g.output_shape())
    }

    fn kestrel_max_pool(x: FloatTensor<Self>, pair: usize) -> FloatTensor<Self> {
        let g = pool::Geometry::new(&x, pair);
        tensor(g.max(values(&dense(x))), g.output_shape())
    }

    fn kestrel_row_product(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        let [rows, inputs] = x.shape().dims();
        let (x, weight, bias) = (dense(x), dense(weight), dense(bias));
        let (x, weight, bias) = (values(&x), values(&weight), values(&bias));
        let out = bias.len();
        assert_eq!(inputs * out, weight.len(), "rows of the weight's inputs");
        let mut sums = bias.repeat(rows);
        // Each weight row, once loaded, serves every row of `x`. Zero inputs are skipped: ReLU
        // and max-pool leave many.
        for (i, w) in weight.chunks_exact(out).enumerate() {
            for (r, sums) in sums.chunks_exact_mut(out).enumerate() {
                let v = x[r * inputs + i];
                if v != 0.0 {
                    sums.iter_mut().zip(w).for_each(|(s, &w)| *s += v * w);
                }
            }
        }
        tensor(sums, vec![rows, out])
    }
}

/// The convolution's recorded backward step: its input, weight and output, the dilation, and
/// whether a ReLU followed.
#[derive(Debug)]
struct ConvBackward;

impl Backward<Flex, 3> for ConvBackward {
    type State = (
        FloatTensor<Flex>,
        FloatTensor<Flex>,
        FloatTensor<Flex>,
        usize,
        bool,
    );

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (x, weight, y, dilation_t, relu) = ops.state;
        let g = conv::Geometry::new(&x, &weight, dilation_t);
        let mut dy = dense(grads.consume::<Flex>(&ops.node));
        if relu {
            g.through_relu(values_mut(&mut dy), values(&dense(y)));
        }
        let dy = values(&dy);
        let [px, pw, pb] = &ops.parents;
        let (x, weight) = (dense(x), dense(weight));
        if let Some(p) = px {
            let dx = g.input_grad(values(&weight), dy);
            grads.register::<Flex>(p.id, tensor(dx, g.input_shape()));
        }
        if let Some(p) = pw {
            let dw = g.weight_grad(values(&x), dy);
            grads.register::<Flex>(p.id, tensor(dw, g.weight_shape()));
        }
        if let Some(p) = pb {
            grads.register::<Flex>(p.id, tensor(g.bias_grad(dy), vec![weight.shape()[0]]));
        }
    }
}

/// The pool's recorded backward step: its geometry and where each maximum came from.
#[derive(Debug)]
struct PoolBackward;

impl Backward<Flex, 1> for PoolBackward {
    type State = (pool::Geometry, Arc<Vec<u32>>);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (g, argmax) = ops.state;
        let dy = dense(grads.consume::<Flex>(&ops.node));
        if let Some(p) = &ops.parents[0] {
            let dx = g.backward(values(&dy), &argmax);
            grads.register::<Flex>(p.id, tensor(dx, g.input_shape()));
        }
    }
}

impl<C: CheckpointStrategy> KestrelBackend for Autodiff<Flex, C> {
    fn kestrel_conv3d(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        dilation_t: usize,
        relu: bool,
    ) -> FloatTensor<Self> {
        let (x, xn) = x.into_parts();
        let (weight, wn) = weight.into_parts();
        let (bias, bn) = bias.into_parts();
        let prep = ConvBackward
            .prepare::<C>([xn, wn, bn])
            .compute_bound()
            .stateful();
        let y = Flex::kestrel_conv3d(x.clone(), weight.clone(), bias, dilation_t, relu);
        match prep {
            OpsKind::Tracked(prep) => prep.finish((x, weight, y.clone(), dilation_t, relu), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }

    fn kestrel_row_product(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        // `linear` asks only outside autodiff; here, the same product as a tracked matmul.
        let out = bias.shape()[0];
        let bias = Self::float_reshape(bias, [1, out].into());
        Self::float_add(Self::float_matmul(x, weight), bias)
    }

    fn kestrel_max_pool(x: FloatTensor<Self>, pair: usize) -> FloatTensor<Self> {
        let (x, xn) = x.into_parts();
        let g = pool::Geometry::new(&x, pair);
        let prep = PoolBackward.prepare::<C>([xn]).compute_bound().stateful();
        let (y, argmax) = g.forward(values(&dense(x)));
        let y = tensor(y, g.output_shape());
        match prep {
            OpsKind::Tracked(prep) => prep.finish((g, Arc::new(argmax)), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

/// A pointer that tasks writing disjoint parts of one buffer may share.
#[derive(Clone, Copy)]
struct Shared(*mut f32);
// SAFETY: every task writes a region no other task touches (see each use).
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

impl Shared {
    /// The pointer (a method, so closures capture the whole `Shared`).
    fn ptr(&self) -> *mut f32 {
        self.0
    }
}

/// A flex tensor laid out densely in row-major order (copied only when it is not).
fn dense(t: FloatTensor<Flex>) -> FloatTensor<Flex> {
    assert_eq!(t.dtype(), DType::F32, "kestrel's kernels run on f32 only");
    if t.is_contiguous() {
        t
    } else {
        t.to_contiguous()
    }
}

/// The values of a [`dense`] tensor.
fn values(t: &FloatTensor<Flex>) -> &[f32] {
    let start = t.layout().start_offset();
    &t.storage::<f32>()[start..start + t.layout().num_elements()]
}

/// The values of a [`dense`] tensor to change in place (copied first if shared).
fn values_mut(t: &mut FloatTensor<Flex>) -> &mut [f32] {
    let (start, n) = (t.layout().start_offset(), t.layout().num_elements());
    &mut t.storage_mut::<f32>()[start..start + n]
}

/// A flex tensor of `shape` holding `values`.
fn tensor(values: Vec<f32>, shape: Vec<usize>) -> FloatTensor<Flex> {
    FloatTensor::<Flex>::from_data(TensorData::new(values, shape))
}

/// The largest difference between two tensors of one shape, absolute or, with `relative`,
/// relative to the second's magnitude where that exceeds 1 (the kernels' tests).
#[cfg(test)]
fn largest_difference(a: &Tensor<5>, b: &Tensor<5>, relative: bool) -> f32 {
    let (a, b) = (
        a.to_data().try_to_vec::<f32>().expect("f32"),
        b.to_data().try_to_vec::<f32>().expect("f32"),
    );
    assert_eq!(a.len(), b.len(), "sizes differ");
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs() / if relative { y.abs().max(1.0) } else { 1.0 })
        .fold(0.0, f32::max)
}
