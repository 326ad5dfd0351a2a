//! Adam as PyTorch sets it, in one pass over each parameter on the ndarray backend.
//!
//! burn's [`Adam`](burn::optim::Adam) takes thirteen tensor operations per parameter, each a
//! pass over memory and a dispatch, and an update of RILI steps 42 parameters. [`FusedAdam`]
//! does burn's arithmetic, in its order and in `f32` (so its results are burn's bit for bit; a
//! test compares them), in one loop over the parameter, its gradient and both moments, updating
//! the moments in place (a backend extension, as for the dense layers). Its state is burn's own
//! [`AdamState`], so a checkpoint stores the same record as before and older checkpoints load
//! unchanged.
//!
//! (The same loop through `into_data`/`from_data` is slower than burn's step: seven copies;
//! here only the parameter is copied, as burn's step copies it too.)

// burn 0.22 marks its ndarray backend deprecated; the design asks for it (see nets::cpu_device).
#![cfg_attr(not(feature = "flex"), allow(deprecated))]

use burn::optim::ModuleOptimizer;

/// Adam with β = (0.9, 0.999) and PyTorch's ε = 1e-8 (burn's default ε is 1e-5).
pub fn adam() -> ModuleOptimizer {
    #[cfg(not(feature = "flex"))]
    return ModuleOptimizer::from(fused::FusedAdam {
        beta_1: 0.9,
        beta_2: 0.999,
        epsilon: 1e-8,
    });
    #[cfg(feature = "flex")]
    burn::optim::AdamConfig::new().with_epsilon(1e-8).init()
}

#[cfg(not(feature = "flex"))]
mod fused {
    use burn::backend::ndarray::NdArrayTensor;
    use burn::backend::tensor::FloatTensor;
    use burn::backend::{Backend, Dispatch, NdArray, TensorMetadata, backend_extension};
    use burn::optim::{AdamState, AdaptiveMomentumState, LearningRate, Optimizer};
    use burn::prelude::*;
    use ndarray::ArcArray;

    /// Adam without weight decay, gradient clipping or AMSGrad, as burn computes it.
    #[derive(Clone, Copy, Debug)]
    pub struct FusedAdam {
        pub beta_1: f32,
        pub beta_2: f32,
        pub epsilon: f32,
    }

    /// The step as a burn operation.
    #[backend_extension(NdArray)]
    pub trait AdamOps: Backend {
        /// Step `time` (from 1) of `w` for gradient `g` and moments `m`, `v` (ignored on the
        /// first step): the new `(w, m, v)`.
        fn adam_step(
            w: FloatTensor<Self>,
            g: FloatTensor<Self>,
            m: FloatTensor<Self>,
            v: FloatTensor<Self>,
            adam: FusedAdam,
            lr: f32,
            time: usize,
        ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
    }

    fn array(t: NdArrayTensor) -> ArcArray<f32, ndarray::IxDyn> {
        match t {
            NdArrayTensor::F32(s) => s.into_shared(),
            other => panic!("Adam takes f32 tensors, not {:?}", other.dtype()),
        }
    }

    impl AdamOps for NdArray {
        fn adam_step(
            w: NdArrayTensor,
            g: NdArrayTensor,
            m: NdArrayTensor,
            v: NdArrayTensor,
            adam: FusedAdam,
            lr: f32,
            time: usize,
        ) -> (NdArrayTensor, NdArrayTensor, NdArrayTensor) {
            let g = array(g);
            // Standard-layout buffers, written in place; `as_slice_mut` copies only one that is
            // shared (the parameter, which the module being stepped still holds).
            let standard = |a: ArcArray<f32, ndarray::IxDyn>| {
                if a.is_standard_layout() {
                    a
                } else {
                    a.as_standard_layout().into_shared()
                }
            };
            let (mut w, mut m, mut v) =
                (standard(array(w)), standard(array(m)), standard(array(v)));
            let g = g.as_standard_layout();
            let slices = (
                w.as_slice_mut(),
                g.as_slice(),
                m.as_slice_mut(),
                v.as_slice_mut(),
            );
            let (Some(ws), Some(gs), Some(ms), Some(vs)) = slices else {
                unreachable!("standard layouts")
            };
            assert!(
                ws.len() == gs.len() && ms.len() == gs.len() && vs.len() == gs.len(),
                "a parameter, its gradient and its moments differ in size"
            );
            adam.apply(lr, time, ws, gs, ms, vs);
            (w.into(), m.into(), v.into())
        }
    }

    impl FusedAdam {
        /// Step `time` (from 1): every operation burn's `Adam` does, in its order. On the
        /// first step the moments are `(1 − β)·g`, without a `β·0` term (which would turn a
        /// gradient of −0 into +0).
        fn apply(
            &self,
            lr: f32,
            time: usize,
            w: &mut [f32],
            g: &[f32],
            m: &mut [f32],
            v: &mut [f32],
        ) {
            let (b1, b2) = (self.beta_1, self.beta_2);
            let (f1, f2) = (1.0 - b1, 1.0 - b2);
            let t = time as i32;
            let bias_correction2_sqrt = (1.0 - b2.powi(t)).sqrt();
            let combined = bias_correction2_sqrt / (1.0 - b1.powi(t));
            let eps = self.epsilon * bias_correction2_sqrt;
            let step = |w: &mut f32, m: f32, v: f32| {
                *w -= ((m * combined) / (v.sqrt() + eps)) * lr;
            };
            let all = w.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut());
            if time == 1 {
                for (((w, &g), m), v) in all {
                    *m = g * f1;
                    *v = (g * g) * f2;
                    step(w, *m, *v);
                }
            } else {
                for (((w, &g), m), v) in all {
                    *m = *m * b1 + g * f1;
                    *v = *v * b2 + (g * g) * f2;
                    step(w, *m, *v);
                }
            }
        }
    }

    impl Optimizer for FusedAdam {
        type State<const D: usize> = AdamState<D>;

        fn step<const D: usize>(
            &self,
            lr: LearningRate,
            tensor: Tensor<D>,
            grad: Tensor<D>,
            state: Option<Self::State<D>>,
        ) -> (Tensor<D>, Option<Self::State<D>>) {
            let (time, m, v) = match state {
                Some(s) => (
                    s.momentum.time + 1,
                    s.momentum.moment_1,
                    s.momentum.moment_2,
                ),
                None => (1, grad.zeros_like(), grad.zeros_like()),
            };
            let (w, m, v) = <Dispatch as AdamOps>::adam_step(
                tensor.into_dispatch(),
                grad.into_dispatch(),
                m.into_dispatch(),
                v.into_dispatch(),
                *self,
                lr as f32,
                time,
            );
            let (w, m, v) = (
                Tensor::from_dispatch(w),
                Tensor::from_dispatch(m),
                Tensor::from_dispatch(v),
            );
            let momentum = AdaptiveMomentumState::new(time, m, v);
            (w, Some(AdamState::new(momentum)))
        }

        fn to_device<const D: usize>(mut state: Self::State<D>, device: &Device) -> Self::State<D> {
            let m = &mut state.momentum;
            m.moment_1 = m.moment_1.clone().to_device(device);
            m.moment_2 = m.moment_2.clone().to_device(device);
            state
        }
    }
}

#[cfg(all(test, not(feature = "flex")))]
mod tests {
    use crate::rng::SeededRng;
    use burn::module::{Module, ModuleVisitor, Param};
    use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
    use burn::prelude::*;
    use rand::SeedableRng;

    use super::adam;
    use crate::agents::nets::{Activation, Mlp, cpu_device, matrix, normal_vec, values};

    fn burns() -> ModuleOptimizer {
        AdamConfig::new().with_epsilon(1e-8).init()
    }

    /// Every parameter's bits, in visiting order.
    fn bits<M: Module>(m: &M) -> Vec<Vec<u32>> {
        struct Grab(Vec<Vec<u32>>);
        impl ModuleVisitor for Grab {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                self.0.push(
                    values(p.val().inner())
                        .iter()
                        .map(|x| x.to_bits())
                        .collect(),
                );
            }
        }
        let mut g = Grab(Vec::new());
        m.visit(&mut g);
        g.0
    }

    /// A network and a batch whose loss has gradients of both signs.
    fn net_and_batch(device: &Device) -> (Mlp, Tensor<2>, Tensor<2>) {
        let mut rng = SeededRng::seed_from_u64(11);
        let net = Mlp::new(3, &[8, 8], 2, Activation::Relu, &mut rng, device);
        let x = matrix(normal_vec(16 * 3, &mut rng), 16, 3, device);
        let y = matrix(normal_vec(16 * 2, &mut rng), 16, 2, device);
        (net, x, y)
    }

    fn step(net: Mlp, opt: &mut ModuleOptimizer, x: &Tensor<2>, y: &Tensor<2>, lr: f64) -> Mlp {
        let loss = (net.forward(x.clone()) - y.clone()).powi_scalar(2).mean();
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        opt.step(lr, net, grads)
    }

    #[test]
    fn the_fused_step_is_burns_adam_bit_for_bit() {
        let device = cpu_device();
        let (net, x, y) = net_and_batch(&device);
        let (mut a, mut b) = (net.clone(), net);
        let (mut ours, mut theirs) = (adam(), burns());
        for i in 0..6 {
            let lr = if i < 3 { 1e-3 } else { 3e-2 };
            a = step(a, &mut ours, &x, &y, lr);
            b = step(b, &mut theirs, &x, &y, lr);
            assert_eq!(bits(&a), bits(&b), "step {}", i + 1);
        }
        // The steps moved the weights (two optimisers that did nothing would agree too).
        let (fresh, _, _) = net_and_batch(&device);
        assert_ne!(bits(&a), bits(&fresh));
    }

    #[test]
    fn its_state_is_burns_record_both_ways() {
        let device = cpu_device();
        let (net, x, y) = net_and_batch(&device);
        let (mut ours, mut theirs, mut kept) = (adam(), burns(), adam());
        let mut a = step(net.clone(), &mut ours, &x, &y, 1e-2);
        let mut b = step(net.clone(), &mut theirs, &x, &y, 1e-2);
        let mut c = step(net, &mut kept, &x, &y, 1e-2);
        // Swap the states through their bytes, then take two more steps each; `c` keeps its
        // optimiser throughout.
        let mut to_theirs = burns()
            .from_bytes(ours.into_bytes().expect("our record"))
            .expect("burn reads our record");
        let mut to_ours = adam()
            .from_bytes(theirs.into_bytes().expect("burn's record"))
            .expect("we read burn's record");
        for _ in 0..2 {
            a = step(a, &mut to_theirs, &x, &y, 1e-2);
            b = step(b, &mut to_ours, &x, &y, 1e-2);
            c = step(c, &mut kept, &x, &y, 1e-2);
        }
        assert_eq!(bits(&a), bits(&c));
        assert_eq!(bits(&b), bits(&c));
        // A state lost on loading would start the moments again, and that does differ.
        let (net, _, _) = net_and_batch(&device);
        let mut restarted = step(net, &mut adam(), &x, &y, 1e-2);
        let mut fresh = adam();
        for _ in 0..2 {
            restarted = step(restarted, &mut fresh, &x, &y, 1e-2);
        }
        assert_ne!(bits(&restarted), bits(&c));
    }
}
