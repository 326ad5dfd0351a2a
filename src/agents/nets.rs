//! Multi-layer perceptrons and the tensor plumbing shared by every agent.

use crate::rng::SeededRng;
use burn::module::{Module, Param};
use burn::nn::{LayerNorm, LayerNormConfig, Linear};
use burn::prelude::*;
use rand::Rng;

thread_local! {
    static MULTIPLY_ADDS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// The multiply-adds of the networks' matrix products computed on this thread so far, with
/// those of the halves its two-thread updates gave their helper thread (`m·k·n` for each
/// `[m, k]·[k, n]`, forward and backward). The fused layers count them
/// (`src/agents/dense.rs`); with the flex backend, which has none, it stays 0.
pub fn multiply_adds() -> u64 {
    MULTIPLY_ADDS.with(std::cell::Cell::get)
}

/// Adds `n` to this thread's [`multiply_adds`].
pub(super) fn count_multiply_adds(n: u64) {
    MULTIPLY_ADDS.with(|c| c.set(c.get() + n));
}

/// The non-linearity between hidden layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// tanh, as the paper's representation networks use.
    Tanh,
    /// ReLU, as the authors' SAC networks use.
    Relu,
}

/// A fully connected network: `d_in → hidden → … → d_out`, linear output; optionally a layer
/// normalisation after each hidden layer, before its activation.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    /// One per hidden layer with [`Mlp::with_layer_norm`], none otherwise.
    norms: Vec<LayerNorm>,
    #[module(skip)]
    activation: Activation,
}

impl Mlp {
    /// Xavier-uniform weights and zero biases, drawn from `rng` (not burn's global seed, so
    /// that several agents built in any order get the same weights for the same seed).
    pub fn new(
        d_in: usize,
        hidden: &[usize],
        d_out: usize,
        activation: Activation,
        rng: &mut SeededRng,
        device: &Device,
    ) -> Self {
        let mut sizes = vec![d_in];
        sizes.extend_from_slice(hidden);
        sizes.push(d_out);
        let layers = sizes
            .windows(2)
            .map(|w| xavier_linear(w[0], w[1], rng, device))
            .collect();
        Self {
            layers,
            norms: Vec::new(),
            activation,
        }
    }

    /// The same network with a layer normalisation (unit gain, zero bias to start) after each
    /// hidden layer, before the activation.
    pub fn with_layer_norm(mut self, device: &Device) -> Self {
        let hidden = &self.layers[..self.layers.len() - 1];
        self.norms = hidden
            .iter()
            .map(|l| LayerNormConfig::new(l.weight.val().dims()[1]).init(device))
            .collect();
        self
    }

    /// `[batch, d_in] -> [batch, d_out]`
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut x = x;
        for (i, layer) in self.layers.iter().enumerate() {
            x = match self.norms.get(i) {
                Some(norm) if i < last => {
                    activate(norm.forward(dense_layer(layer, x, None)), self.activation)
                }
                _ => dense_layer(layer, x, (i < last).then_some(self.activation)),
            };
        }
        x
    }

    /// [`Mlp::forward`] from burn's own layers (a product, an addition, a ReLU), which the
    /// fused layer is checked against.
    #[cfg(test)]
    pub fn forward_burn(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut x = x;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = match self.activation {
                    Activation::Tanh => fast_tanh(x),
                    Activation::Relu => burn::tensor::activation::relu(x),
                };
            }
        }
        x
    }
}

/// `act(layer(x))`: one fused operation on the ndarray backend ([`super::dense`]), burn's
/// layer and our activations on flex.
fn dense_layer(layer: &Linear, x: Tensor<2>, act: Option<Activation>) -> Tensor<2> {
    #[cfg(not(feature = "flex"))]
    if let Some(b) = &layer.bias {
        return super::dense::dense(x, layer.weight.val(), b.val(), act);
    }
    let y = layer.forward(x);
    match act {
        Some(a) => activate(y, a),
        None => y,
    }
}

fn activate(y: Tensor<2>, act: Activation) -> Tensor<2> {
    match act {
        Activation::Tanh => fast_tanh(y),
        Activation::Relu => burn::tensor::activation::relu(y),
    }
}

impl Mlp {
    /// The weights as plain arrays, for [`PlainMlp::forward`] (networks without layer
    /// normalisation: the actor's).
    pub fn plain(&self) -> PlainMlp {
        assert!(
            self.norms.is_empty(),
            "plain networks have no layer normalisation"
        );
        let layers = self
            .layers
            .iter()
            .map(|l| {
                let [d_in, d_out] = l.weight.val().dims();
                PlainLayer {
                    w: values(l.weight.val()),
                    b: l.bias
                        .as_ref()
                        .map_or(vec![0.0; d_out], |b| values(b.val())),
                    d_in,
                }
            })
            .collect();
        PlainMlp {
            layers,
            activation: self.activation,
        }
    }
}

/// An [`Mlp`]'s weights as row-major arrays: the same function for one input row at a time,
/// without a tensor op's overhead per layer. Planning an interaction is ten actor passes on
/// one row each, where burn's per-op cost outweighs the arithmetic many times over.
///
/// Sums run in another order than burn's matrix products, so outputs agree to rounding
/// (relative 1e-6), not bit for bit.
#[derive(Clone, Debug)]
pub struct PlainMlp {
    layers: Vec<PlainLayer>,
    activation: Activation,
}

#[derive(Clone, Debug)]
struct PlainLayer {
    /// `d_in × d_out`, row-major (burn's `Linear` layout).
    w: Vec<f32>,
    b: Vec<f32>,
    d_in: usize,
}

impl PlainMlp {
    /// `[d_in] -> [d_out]`
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        let last = self.layers.len() - 1;
        let mut x = x.to_vec();
        for (i, layer) in self.layers.iter().enumerate() {
            debug_assert_eq!(x.len(), layer.d_in);
            let mut y = layer.b.clone();
            add_product(&mut y, &x, &layer.w);
            if i < last {
                for v in &mut y {
                    *v = match self.activation {
                        Activation::Tanh => fast_tanh_f32(*v),
                        Activation::Relu => v.max(0.0),
                    };
                }
            }
            x = y;
        }
        x
    }
}

/// `y += x · w` for a row `x` and a row-major `w` of `x.len()` rows.
fn add_product(y: &mut [f32], x: &[f32], w: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has the features the function is compiled for (checked above).
        return unsafe { add_product_avx2(y, x, w) };
    }
    add_product_plain(y, x, w);
}

#[inline(always)]
fn add_product_plain(y: &mut [f32], x: &[f32], w: &[f32]) {
    for (xi, row) in x.iter().zip(w.chunks_exact(y.len())) {
        for (yj, wij) in y.iter_mut().zip(row) {
            *yj += xi * wij;
        }
    }
}

/// [`add_product_plain`] compiled with AVX2 (and FMA) enabled: 8 floats a step where the
/// default build, for the baseline x86-64, uses 4-wide SSE (planning was then 14% of a loaded
/// server's CPU). Rust does not fuse `a * b + c` on its own, so the sums round as in the plain
/// version.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn add_product_avx2(y: &mut [f32], x: &[f32], w: &[f32]) {
    add_product_plain(y, x, w);
}

/// [`fast_tanh`] of one number, the same formula.
pub fn fast_tanh_f32(x: f32) -> f32 {
    1.0 - 2.0 / ((x.clamp(-15.0, 15.0) * 2.0).exp() + 1.0)
}

fn xavier_linear(d_in: usize, d_out: usize, rng: &mut SeededRng, device: &Device) -> Linear {
    let a = (6.0 / (d_in + d_out) as f32).sqrt();
    let w: Vec<f32> = (0..d_in * d_out).map(|_| rng.random_range(-a..a)).collect();
    Linear {
        weight: Param::from_tensor(matrix(w, d_in, d_out, device)),
        bias: Some(Param::from_tensor(Tensor::zeros([d_out], device))),
    }
}

/// tanh as `1 − 2 / (exp(2x) + 1)`, exact to float rounding.
///
/// burn 0.22's own `tanh` is many times slower on the ndarray backend; the input is clamped
/// to ±15 (where tanh is ±1 in f32) so that `exp` cannot overflow into a NaN gradient.
pub fn fast_tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let e = x.clamp(-15.0, 15.0).mul_scalar(2.0).exp();
    e.add_scalar(1.0).recip().mul_scalar(-2.0).add_scalar(1.0)
}

/// Makes this thread's float arithmetic treat subnormal numbers (below 1.2e-38 in f32) as
/// zero, as inputs and as results (x86-64's FTZ and DAZ bits; nothing on other targets).
/// Threads spawned from this one afterwards inherit the setting.
///
/// After some hundreds of updates, some values of a learning step fall into the subnormal
/// range, where each operation on them is many times slower: without this, an update's median
/// time rose by about a quarter after the first 800 updates and stayed there (docs/design.md).
/// What changes is only what lies below 1.2e-38 in size.
pub fn flush_subnormals() {
    #[cfg(target_arch = "x86_64")]
    {
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control register through a
        // local; setting bits 15 (flush to zero) and 6 (denormals are zero) changes only how
        // subnormal floats are rounded.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags));
            csr |= 0x8040;
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, preserves_flags, readonly));
        }
    }
}

/// A `[rows, cols]` tensor from row-major data.
pub fn matrix(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    debug_assert_eq!(data.len(), rows * cols);
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

/// The values of a tensor, row-major.
pub fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("agents use f32 tensors")
}

/// A `[rows, cols]` tensor of standard normal draws from `rng`.
pub fn normal(rows: usize, cols: usize, rng: &mut SeededRng, device: &Device) -> Tensor<2> {
    matrix(normal_vec(rows * cols, rng), rows, cols, device)
}

/// `n` standard normal draws (Box–Muller), so that every draw comes from the run's own RNG.
pub fn normal_vec(n: usize, rng: &mut SeededRng) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        let u1: f32 = rng.random_range(f32::MIN_POSITIVE..1.0);
        let u2: f32 = rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f32::consts::TAU * u2).sin_cos();
        out.push(r * c);
        out.push(r * s);
    }
    out.truncate(n);
    out
}

/// The CPU device every agent runs on (burn's ndarray backend with autodiff).
///
/// burn 0.22 marks `Device::ndarray()` deprecated in favour of `flex`; the design asks for
/// ndarray, and the speed issue compares the two on the same bench before any change.
#[cfg(not(feature = "flex"))]
#[expect(deprecated)]
pub fn cpu_device() -> Device {
    Device::ndarray().autodiff()
}

/// The CPU device every agent runs on (burn's flex backend with autodiff; feature `flex`).
#[cfg(feature = "flex")]
pub fn cpu_device() -> Device {
    Device::flex().autodiff()
}
