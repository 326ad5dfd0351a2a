//! A dense layer `act(x·W + b)` (act: none, ReLU or our tanh) as one burn operation with a
//! backward pass of its own, for the ndarray backend (a backend extension, see burn's
//! `#[backend_extension]`).
//!
//! burn builds a layer from a matrix product, a broadcast addition and a ReLU, each its own
//! allocation and autodiff node; the product first copies any transposed operand (every
//! product of a backward pass has one) into a fresh array, element by element. A profile of the
//! SAC update put 9% of its time in those copies, 9% in ReLU's backward pass (a mask, then a
//! fill) and 7% in additions; our tanh ([`fast_tanh`]) is seven operations. Here the bias is
//! written into the output, the product added onto it, and the activation applied in the same
//! buffer; the backward pass scales the gradient by the activation's derivative in one pass and
//! hands the transposed operands to the matrix product as they are (gemm reads them in place,
//! see [`mat_mul`]).
//!
//! The arithmetic is burn's, operation by operation: the same products and sums, and tanh's
//! gradient as the backward passes of its formula's seven operations compute it (from the `exp`
//! the forward pass kept). A small network's values and gradients are burn's bit for bit (a
//! test). A product whose operand is a transposed view rather than burn's copy of it can round
//! its last bits otherwise, as gemm reads the two layouts in different ways: on some shapes it
//! does (a test's tiny layer, and the agents' sizes, where a learning run parts from burn's
//! layers' run like another rounding).
//!
//! (tanh's derivative comes through the formula's chain, not as `1 − tanh²`: the same function,
//! but `1 − tanh²` rounds to exactly 0 for saturated units, where the chain gives about 1e-8,
//! which Adam scales up to steps of about the learning rate.)

// burn 0.22 marks its ndarray backend deprecated; the design asks for it (see nets::cpu_device).
#![allow(deprecated)]

#[cfg(doc)]
use super::nets::fast_tanh;
use super::nets::{Activation, count_multiply_adds};
use burn::backend::TensorMetadata;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::ndarray::NdArrayTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Autodiff, AutodiffBackend, Backend, Dispatch, NdArray, backend_extension};
use burn::prelude::*;
use ndarray::{Array1, Array2, ArrayView1, ArrayView2, ArrayViewD, Axis, Ix1, Ix2, Zip};

/// The layer as a burn operation.
#[backend_extension(NdArray, Autodiff)]
pub trait DenseOps: Backend {
    /// `act(x·w + b)`: `[n, i]`, `[i, o]`, `[o]` -> `[n, o]`.
    fn dense(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        act: Option<Activation>,
    ) -> FloatTensor<Self>;
}

/// `act(x·w + b)` for tensors of `[n, i]`, `[i, o]` and `[o]`; no activation for `None`.
pub fn dense(x: Tensor<2>, w: Tensor<2>, b: Tensor<1>, act: Option<Activation>) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as DenseOps>::dense(
        x.into_dispatch(),
        w.into_dispatch(),
        b.into_dispatch(),
        act,
    ))
}

fn view(t: &NdArrayTensor) -> ArrayViewD<'_, f32> {
    match t {
        NdArrayTensor::F32(s) => s.view(),
        other => panic!("dense layers take f32 tensors, not {:?}", other.dtype()),
    }
}

fn matrix(t: &NdArrayTensor) -> ArrayView2<'_, f32> {
    view(t).into_dimensionality::<Ix2>().expect("a matrix")
}

fn vector(t: &NdArrayTensor) -> ArrayView1<'_, f32> {
    view(t).into_dimensionality::<Ix1>().expect("a vector")
}

fn tensor2(a: Array2<f32>) -> NdArrayTensor {
    a.into_dyn().into_shared().into()
}

fn tensor1(a: Array1<f32>) -> NdArrayTensor {
    a.into_dyn().into_shared().into()
}

/// burn's ReLU, `clamp_min(0)`: NaN and −0 stay as they are.
#[inline(always)]
fn relu(v: f32) -> f32 {
    if v < 0.0 { 0.0 } else { v }
}

/// [`fast_tanh`] of one number, its operations in its order.
#[inline(always)]
fn tanh(v: f32) -> f32 {
    tanh_of_exp(tanh_exp(v))
}

/// The `exp(2·clamp(z, −15, 15))` of [`fast_tanh`], negated where `z` lies beyond the clamp
/// (where the clamp passes no gradient); `exp` is positive, so its sign is free to say so.
#[inline(always)]
fn tanh_exp(z: f32) -> f32 {
    let e = (z.clamp(-15.0, 15.0) * 2.0).exp();
    if (-15.0..=15.0).contains(&z) { e } else { -e }
}

/// [`fast_tanh`] from its [`tanh_exp`]: `1 − 2·(1 / (e + 1))`, as `(1 / (e + 1))·(−2) + 1`.
#[inline(always)]
fn tanh_of_exp(e: f32) -> f32 {
    (1.0 / (e.abs() + 1.0)) * -2.0 + 1.0
}

/// The gradient through [`fast_tanh`] from its [`tanh_exp`], as burn's backward passes of its
/// seven operations compute it, in their order: `·(−2)`, then the reciprocal's
/// `·(−1/(e + 1)²)`, `exp`'s `·e` and `·2`, and zero beyond the clamp.
#[inline(always)]
fn tanh_grad(g: f32, e: f32) -> f32 {
    if e < 0.0 {
        return 0.0;
    }
    let t = e + 1.0;
    (((g * -2.0) * -(1.0 / (t * t))) * e) * 2.0
}

/// `act(x·w + b)`, and with `keep`, what the backward pass of tanh needs besides the output:
/// [`tanh_exp`] of the pre-activation (ReLU's needs only the output).
fn forward(
    x: &NdArrayTensor,
    w: &NdArrayTensor,
    b: &NdArrayTensor,
    act: Option<Activation>,
    keep: bool,
) -> (Array2<f32>, Option<Array2<f32>>) {
    let (x, w, b) = (matrix(x), matrix(w), vector(b));
    let (n, o) = (x.nrows(), w.ncols());
    assert_eq!(
        x.ncols(),
        w.nrows(),
        "a dense layer's input and weight do not fit"
    );
    assert_eq!(b.len(), o, "a dense layer's weight and bias do not fit");
    // The bias in every row, a row at a time (a copy of the broadcast view goes element by
    // element).
    let bias = b.to_vec();
    let mut rows = Vec::with_capacity(n * o);
    for _ in 0..n {
        rows.extend_from_slice(&bias);
    }
    let mut out = Array2::from_shape_vec((n, o), rows).expect("n rows of the bias");
    mat_mul(1.0, &x, &w, 1.0, &mut out);
    count_multiply_adds((n * x.ncols() * o) as u64);
    let kept = match act {
        Some(Activation::Relu) => {
            out.mapv_inplace(relu);
            None
        }
        Some(Activation::Tanh) if keep => {
            let e = out.mapv(tanh_exp);
            out.zip_mut_with(&e, |y, &e| *y = tanh_of_exp(e));
            Some(e)
        }
        Some(Activation::Tanh) => {
            out.mapv_inplace(tanh);
            None
        }
        None => None,
    };
    (out, kept)
}

impl DenseOps for NdArray {
    fn dense(
        x: NdArrayTensor,
        w: NdArrayTensor,
        b: NdArrayTensor,
        act: Option<Activation>,
    ) -> NdArrayTensor {
        tensor2(forward(&x, &w, &b, act, false).0)
    }
}

/// `a·b` into a new array; transposed views go to the product as they are.
fn product(a: ArrayView2<'_, f32>, b: ArrayView2<'_, f32>) -> Array2<f32> {
    let mut out = Array2::zeros((a.nrows(), b.ncols()));
    mat_mul(1.0, &a, &b, 0.0, &mut out);
    count_multiply_adds((a.nrows() * a.ncols() * b.ncols()) as u64);
    out
}

/// Whether `gemm` runs its AVX-512 kernels: built with the `avx512` feature, on a CPU that has
/// them. Otherwise its AVX2 kernels, whose results are the same on every x86-64 CPU with AVX2.
pub fn avx512_kernels() -> bool {
    #[cfg(all(feature = "avx512", target_arch = "x86_64"))]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(all(feature = "avx512", target_arch = "x86_64")))]
    {
        false
    }
}

/// `c ← α·a·b + β·c`: `gemm`'s kernels ([`avx512_kernels`] says which) for every product larger
/// than 7 on a side whose operands are contiguous along their rows or their columns (all of the
/// agents' products), ndarray's own `matrixmultiply` for the rest. The choice, the strides and
/// the leading dimensions follow the rules by which ndarray 0.17 hands a product to BLAS. Runs
/// on the calling thread: the agents choose their own threads.
pub fn mat_mul(
    alpha: f32,
    a: &ArrayView2<'_, f32>,
    b: &ArrayView2<'_, f32>,
    beta: f32,
    c: &mut Array2<f32>,
) {
    let ((m, k), n) = (a.dim(), b.ncols());
    assert_eq!(k, b.nrows(), "a product's inner sizes differ");
    assert_eq!(c.dim(), (m, n), "a product's output has the wrong shape");
    const CUTOFF: usize = 7;
    if m > 0
        && n > 0
        && k > 0
        && (m > CUTOFF || n > CUTOFF || k > CUTOFF)
        && let (Some((a_rs, a_cs)), Some((b_rs, b_cs)), Some((c_rs, c_cs))) =
            (gemm_strides(a), gemm_strides(b), gemm_strides(&c.view()))
    {
        // gemm computes dst ← α·dst + β·lhs·rhs (BLAS's α and β change places); with β = 0
        // it does not read C.
        // SAFETY: the pointers are those of the three arrays, whose shapes were checked
        // above, and the strides address only their elements (`gemm_strides`); `c` is
        // borrowed mutably, so it aliases neither `a` nor `b`.
        unsafe {
            gemm::gemm(
                m,
                n,
                k,
                c.as_mut_ptr(),
                c_cs,
                c_rs,
                beta != 0.0,
                a.as_ptr(),
                a_cs,
                a_rs,
                b.as_ptr(),
                b_cs,
                b_rs,
                beta,
                alpha,
                false,
                false,
                false,
                gemm::Parallelism::None,
            );
        }
        return;
    }
    ndarray::linalg::general_mat_mul(alpha, a, b, beta, c);
}

/// The (row, column) strides under which ndarray 0.17 hands `x` to BLAS, or `None` when it
/// does not: contiguous along its rows (preferred) or its columns, positive strides, and a
/// leading stride no shorter than the other side; a side of length one takes the leading
/// stride BLAS needs.
fn gemm_strides(x: &ArrayView2<'_, f32>) -> Option<(isize, isize)> {
    let (rows, cols) = x.dim();
    let (s0, s1) = (x.strides()[0], x.strides()[1]);
    if s0 < 1 || s1 < 1 || s0 > i32::MAX as isize || s1 > i32::MAX as isize {
        return None;
    }
    if rows > i32::MAX as usize || cols > i32::MAX as usize {
        return None;
    }
    // ndarray's test, with its own names: for row order the inner stride is s1, the outer s0.
    let fits = |inner: isize, outer: isize, inner_dim: usize, outer_dim: usize| {
        (inner == 1 || outer_dim == 1) && !(inner_dim > 1 && (outer as usize) < outer_dim)
    };
    if fits(s1, s0, rows, cols) {
        let ld = if rows <= 1 { s0.max(cols as isize) } else { s0 };
        Some((ld, 1))
    } else if fits(s0, s1, cols, rows) {
        let ld = if cols <= 1 { s1.max(rows as isize) } else { s1 };
        Some((1, ld))
    } else {
        None
    }
}

/// The backward pass: from the output's gradient `g`, `x`'s (`g·wᵀ`), `w`'s (`xᵀ·g`) and
/// `b`'s (the column sums of `g`), with `g` first multiplied by the activation's derivative.
#[derive(Debug)]
struct DenseBackward;

/// What the backward pass keeps: `x` and `w` when the other needs a gradient, and the
/// activation with what [`forward`] kept of it.
#[derive(Clone, Debug)]
struct DenseState {
    x: Option<NdArrayTensor>,
    w: Option<NdArrayTensor>,
    act: Option<(Activation, NdArrayTensor)>,
}

impl Backward<NdArray, 3> for DenseBackward {
    type State = DenseState;

    fn backward(self, ops: Ops<DenseState, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let grad = grads.consume::<NdArray>(&ops.node);
        let scaled = ops.state.act.as_ref().map(|(act, out)| {
            let (g, y) = (matrix(&grad), matrix(out));
            match act {
                // burn's ReLU backward: zero where the output is ≤ 0.
                Activation::Relu => Zip::from(&g)
                    .and(&y)
                    .map_collect(|&g, &y| if y <= 0.0 { 0.0 } else { g }),
                Activation::Tanh => Zip::from(&g).and(&y).map_collect(|&g, &e| tanh_grad(g, e)),
            }
        });
        let g = scaled.as_ref().map_or_else(|| matrix(&grad), |s| s.view());
        let [px, pw, pb] = ops.parents;
        if let Some(node) = px {
            let w = ops
                .state
                .w
                .as_ref()
                .expect("w is kept when x needs a gradient");
            grads.register::<NdArray>(node.id, tensor2(product(g, matrix(w).t())));
        }
        if let Some(node) = pw {
            let x = ops
                .state
                .x
                .as_ref()
                .expect("x is kept when w needs a gradient");
            grads.register::<NdArray>(node.id, tensor2(product(matrix(x).t(), g)));
        }
        if let Some(node) = pb {
            grads.register::<NdArray>(node.id, tensor1(g.sum_axis(Axis(0))));
        }
    }
}

impl<C: CheckpointStrategy> DenseOps for Autodiff<NdArray, C> {
    fn dense(
        x: FloatTensor<Self>,
        w: FloatTensor<Self>,
        b: FloatTensor<Self>,
        act: Option<Activation>,
    ) -> FloatTensor<Self> {
        let (x_tracked, w_tracked) = (x.is_tracked(), w.is_tracked());
        let prep = DenseBackward
            .prepare::<C>([x.node(), w.node(), b.node()])
            .compute_bound()
            .stateful();
        let (x, w, b) = (Self::inner(x), Self::inner(w), Self::inner(b));
        match prep {
            OpsKind::Tracked(prep) => {
                let (out, kept) = forward(&x, &w, &b, act, true);
                let out = tensor2(out);
                // ReLU's backward reads the output itself (shared, not copied).
                let kept = match act {
                    Some(Activation::Relu) => Some(out.clone()),
                    _ => kept.map(tensor2),
                };
                let state = DenseState {
                    x: w_tracked.then_some(x),
                    w: x_tracked.then_some(w),
                    act: act.zip(kept),
                };
                prep.finish(state, out)
            }
            OpsKind::UnTracked(prep) => prep.finish(NdArray::dense(x, w, b, act)),
        }
    }
}

#[cfg(test)]
mod tests;
