//! LILI's representation (Xie et al., "Learning Latent Representations to Influence
//! Multi-Agent Interaction", 2020): the previous interaction is encoded straight into the
//! strategy expected next, and a decoder reconstructs the next interaction's rewards from it.
//! SILI (Wang et al., 2021) uses the same networks and adds a stability reward to SAC.

use crate::rng::SeededRng;
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use super::adam::adam;
use super::nets::{Activation, Mlp, matrix};
use super::slow::SlowCopy;

/// Interactions per training window: the previous one and the one it predicts.
pub const WINDOW: usize = 2;

/// LILI's encoder and decoder.
#[derive(Module, Debug)]
pub struct LiliNets {
    /// E: `[n, (S+1)·H] -> [n, Z]`, the strategy of the next interaction.
    enc: Mlp,
    /// D: `[n, S·H + Z] -> [n, H]`, output `(x − 1)·100`.
    dec: Mlp,
}

/// Flattened data for `b` windows of two interactions, window-major.
pub struct PairBatch {
    /// Windows in the batch.
    pub b: usize,
    /// τ of the first interaction of each window: `[b, (S+1)·H]`.
    pub taus: Vec<f32>,
    /// States of the second interaction: `[b, S·H]`.
    pub states: Vec<f32>,
    /// Rewards of the second interaction: `[b, H]`.
    pub rewards: Vec<f32>,
}

impl LiliNets {
    /// Fresh networks for states of size `s`, horizon `h`, strategy size `z`.
    pub fn new(
        s: usize,
        h: usize,
        z: usize,
        hidden: usize,
        rng: &mut SeededRng,
        device: &Device,
    ) -> Self {
        let hh = [hidden, hidden];
        Self {
            enc: Mlp::new((s + 1) * h, &hh, z, Activation::Tanh, rng, device),
            dec: Mlp::new(s * h + z, &hh, h, Activation::Tanh, rng, device),
        }
    }

    /// The expected next strategy: `[n, (S+1)·H] -> [n, Z]`
    pub fn encode(&self, taus: Tensor<2>) -> Tensor<2> {
        self.enc.forward(taus)
    }

    /// MSE of the reconstructed rewards of each window's second interaction.
    pub fn loss(&self, batch: &PairBatch, device: &Device) -> Tensor<1> {
        let b = batch.b;
        let taus = matrix(batch.taus.clone(), b, batch.taus.len() / b, device);
        let states = matrix(batch.states.clone(), b, batch.states.len() / b, device);
        let rewards = matrix(batch.rewards.clone(), b, batch.rewards.len() / b, device);
        let z = self.encode(taus);
        let predicted = self
            .dec
            .forward(Tensor::cat(vec![states, z], 1))
            .sub_scalar(1.0)
            .mul_scalar(100.0);
        (predicted - rewards).powi_scalar(2).mean()
    }
}

/// LILI's representation with its optimiser.
pub struct Lili {
    /// The networks.
    pub nets: LiliNets,
    /// The slow copy the policy and critics read their latents from (`rep_tau` > 0).
    pub(super) slow: SlowCopy<LiliNets>,
    pub(super) opt: ModuleOptimizer,
    lr: f64,
}

impl Lili {
    /// Fresh networks and optimiser; with `tau` > 0 a slow copy that follows the networks by
    /// that share each update.
    pub fn new(nets: LiliNets, lr: f64, tau: f64) -> Self {
        Self {
            slow: SlowCopy::new(&nets, tau),
            nets,
            opt: adam(),
            lr,
        }
    }

    /// One Adam step; returns the loss before the step.
    pub fn update(&mut self, batch: &PairBatch, device: &Device) -> f32 {
        let loss = self.nets.loss(batch, device);
        let value = loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &self.nets);
        self.nets = self.opt.step(self.lr, self.nets.clone(), grads);
        value
    }
}
