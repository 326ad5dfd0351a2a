//! RILI's representation (Parekh & Losey, "Learning Latent Representations to Co-Adapt to
//! Humans", section "Implementing RILI"): a strategy encoder, a dynamics encoder, a predictor
//! of the next strategy and a reward decoder, trained with reconstruction and KL terms.
//!
//! The predictor takes (z, p), as the authors' code does; the paper's φ also reads τ.

use crate::rng::SeededRng;
use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use super::adam::adam;
use super::nets::{Activation, Mlp, matrix, normal};
use super::slow::SlowCopy;

/// Interactions per training window: four to encode, the fifth to forecast.
pub const WINDOW: usize = 5;
/// Interactions the latent is computed from.
pub const HISTORY: usize = WINDOW - 1;

/// The four networks of RILI's representation.
#[derive(Module, Debug)]
pub struct RiliNets {
    /// E_z: `[n, (S+1)·H] -> [n, Z]`, deterministic.
    enc_z: Mlp,
    /// E_p: `[n, 4·Z] -> [n, 2·P]` (mean, log-variance).
    enc_p: Mlp,
    /// φ: `[n, Z + P] -> [n, 2·Z]` (mean, log-variance of the next strategy).
    pred: Mlp,
    /// D: `[n, S·H + Z] -> [n, H]`, output `(x − 1)·100`.
    dec: Mlp,
    #[module(skip)]
    z: usize,
    #[module(skip)]
    p: usize,
}

/// Flattened batch data for `b` windows of `WINDOW` interactions, window-major.
pub struct WindowBatch {
    /// Windows in the batch.
    pub b: usize,
    /// τ of every interaction: `[b·WINDOW, (S+1)·H]`.
    pub taus: Vec<f32>,
    /// States of every interaction: `[b·WINDOW, S·H]`.
    pub states: Vec<f32>,
    /// Rewards of every interaction: `[b·WINDOW, H]`.
    pub rewards: Vec<f32>,
}

/// Mean-field KL divergence to N(0, I), averaged over batch and dimensions.
fn kl(mean: Tensor<2>, log_var: Tensor<2>) -> Tensor<1> {
    (log_var.clone().exp() + mean.powi_scalar(2) - log_var)
        .sub_scalar(1.0)
        .mean()
        .mul_scalar(0.5)
}

/// Splits `[n, 2k]` into the mean and log-variance halves.
fn gaussian(out: Tensor<2>, k: usize) -> (Tensor<2>, Tensor<2>) {
    (out.clone().narrow(1, 0, k), out.narrow(1, k, k))
}

/// `mean + exp(log_var / 2) · eps`
fn reparameterise(mean: Tensor<2>, log_var: Tensor<2>, eps: Tensor<2>) -> Tensor<2> {
    mean + log_var.mul_scalar(0.5).exp() * eps
}

impl RiliNets {
    /// Fresh networks for states of size `s`, horizon `h`, strategy size `z`, dynamics size `p`.
    pub fn new(
        s: usize,
        h: usize,
        z: usize,
        p: usize,
        hidden: usize,
        rng: &mut SeededRng,
        device: &Device,
    ) -> Self {
        let hh = [hidden, hidden];
        let t = Activation::Tanh;
        Self {
            enc_z: Mlp::new((s + 1) * h, &hh, z, t, rng, device),
            enc_p: Mlp::new(HISTORY * z, &hh, 2 * p, t, rng, device),
            pred: Mlp::new(z + p, &hh, 2 * z, t, rng, device),
            dec: Mlp::new(s * h + z, &hh, h, t, rng, device),
            z,
            p,
        }
    }

    /// Size of the latent the policy sees: `[ẑ sample, σ of ẑ, p sample]`.
    pub fn latent_dim(&self) -> usize {
        2 * self.z + self.p
    }

    /// `[n, (S+1)·H] -> [n, Z]`
    pub fn strategies(&self, taus: Tensor<2>) -> Tensor<2> {
        self.enc_z.forward(taus)
    }

    fn decode(&self, states: Tensor<2>, z: Tensor<2>) -> Tensor<2> {
        self.dec
            .forward(Tensor::cat(vec![states, z], 1))
            .sub_scalar(1.0)
            .mul_scalar(100.0)
    }

    /// Latents from windows of four strategies: `[m, 4, Z] -> [m, 2Z + P]`; with `means`, the
    /// means of p and ẑ stand for their samples and nothing is drawn from `rng`.
    pub fn latents(&self, z: Tensor<3>, means: bool, rng: &mut SeededRng) -> Tensor<2> {
        let [m, k, zd] = z.dims();
        let device = z.device();
        let (mp, lvp) = gaussian(self.enc_p.forward(z.clone().reshape([m, k * zd])), self.p);
        let p = if means {
            mp
        } else {
            reparameterise(mp, lvp, normal(m, self.p, rng, &device))
        };
        let last = z.narrow(1, k - 1, 1).reshape([m, zd]);
        let (mz, lvz) = gaussian(self.pred.forward(Tensor::cat(vec![last, p.clone()], 1)), zd);
        let sigma = lvz.clone().mul_scalar(0.5).exp();
        let zhat = if means {
            mz
        } else {
            mz + sigma.clone() * normal(m, zd, rng, &device)
        };
        Tensor::cat(vec![zhat, sigma, p], 1)
    }

    /// The KL divergence of the dynamics posterior N(μ_p, σ_p²) to the prior N(0, I), summed over
    /// its dimensions, for windows of four strategies: `[m, 4, Z] -> [m, 1]`.
    pub fn dynamics_kl(&self, z: Tensor<3>) -> Tensor<2> {
        let [m, k, zd] = z.dims();
        let (mp, lvp) = gaussian(self.enc_p.forward(z.reshape([m, k * zd])), self.p);
        (lvp.clone().exp() + mp.powi_scalar(2) - lvp)
            .sub_scalar(1.0)
            .sum_dim(1)
            .mul_scalar(0.5)
    }

    /// The three-part loss of the spec on a batch of windows.
    pub fn loss(&self, batch: &WindowBatch, rng: &mut SeededRng, device: &Device) -> Tensor<1> {
        let (b, w) = (batch.b, WINDOW);
        let (z, p) = (self.z, self.p);
        let tau_dim = batch.taus.len() / (b * w);
        let sh = batch.states.len() / (b * w);
        let h = batch.rewards.len() / (b * w);
        let taus = matrix(batch.taus.clone(), b * w, tau_dim, device);
        let states = matrix(batch.states.clone(), b * w, sh, device).reshape([b, w, sh]);
        let rewards = matrix(batch.rewards.clone(), b * w, h, device).reshape([b, w, h]);
        let zs = self.strategies(taus).reshape([b, w, z]);

        // One p per window from z_1..z_4, then ẑ_{k+1} ~ φ(z_k, p) for k = 1..4.
        let first4 = zs.clone().narrow(1, 0, HISTORY);
        let (mp, lvp) = gaussian(
            self.enc_p.forward(first4.clone().reshape([b, HISTORY * z])),
            p,
        );
        let pk = reparameterise(mp.clone(), lvp.clone(), normal(b, p, rng, device));
        let pk = pk
            .reshape([b, 1, p])
            .repeat_dim(1, HISTORY)
            .reshape([b * HISTORY, p]);
        let zk = first4.reshape([b * HISTORY, z]);
        let (mz, lvz) = gaussian(self.pred.forward(Tensor::cat(vec![zk.clone(), pk], 1)), z);
        let zhat = reparameterise(mz.clone(), lvz.clone(), normal(b * HISTORY, z, rng, device));

        let part = |t: Tensor<3>, from: usize, d: usize| {
            t.narrow(1, from, HISTORY).reshape([b * HISTORY, d])
        };
        let own = self.decode(part(states.clone(), 0, sh), zk) - part(rewards.clone(), 0, h);
        let next = self.decode(part(states, 1, sh), zhat) - part(rewards, 1, h);
        let k = HISTORY as f32;
        own.powi_scalar(2).mean().mul_scalar(k)
            + next.powi_scalar(2).mean().mul_scalar(k)
            + (kl(mz, lvz).mul_scalar(k) + kl(mp, lvp)).mul_scalar(0.5)
    }
}

/// RILI's representation with its optimiser.
pub struct Rili {
    /// The networks.
    pub nets: RiliNets,
    /// The slow copy the policy and critics read their latents from (`rep_tau` > 0).
    pub(super) slow: SlowCopy<RiliNets>,
    pub(super) opt: ModuleOptimizer,
    lr: f64,
}

impl Rili {
    /// Fresh networks and optimiser; with `tau` > 0 a slow copy that follows the networks by
    /// that share each update.
    pub fn new(nets: RiliNets, lr: f64, tau: f64) -> Self {
        Self {
            slow: SlowCopy::new(&nets, tau),
            nets,
            opt: adam(),
            lr,
        }
    }

    /// One Adam step on the loss; returns the loss before the step.
    pub fn update(&mut self, batch: &WindowBatch, rng: &mut SeededRng, device: &Device) -> f32 {
        let loss = self.nets.loss(batch, rng, device);
        let value = loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &self.nets);
        self.nets = self.opt.step(self.lr, self.nets.clone(), grads);
        value
    }
}
