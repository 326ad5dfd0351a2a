//! SAC's networks: the tanh-squashed Gaussian actor (also as plain arrays, for planning), the
//! twin critics and the learned entropy weight.

use burn::module::{Module, Param};
use burn::prelude::*;

use crate::agents::nets::{Mlp, PlainMlp, fast_tanh, fast_tanh_f32};

/// ln(2π) / 2, the constant of the Gaussian log-density.
const HALF_LN_TAU: f32 = 0.918_938_5;

/// The policy: `[batch, obs] -> [batch, 2·action]` (mean, then log-std).
#[derive(Module, Debug)]
pub struct Actor {
    pub(super) net: Mlp,
    #[module(skip)]
    pub(super) action_dim: usize,
    #[module(skip)]
    pub(super) bound: f32,
}

impl Actor {
    /// A sampled action in the box and its log-probability, for noise `eps`.
    ///
    /// `[batch, obs]`, `[batch, action]` -> (`[batch, action]`, `[batch, 1]`)
    pub fn sample(&self, obs: Tensor<2>, eps: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let (mean, log_std) = self.heads(obs);
        self.squash(mean, log_std, eps)
    }

    /// The sample of [`Actor::sample`] from the policy's heads (mean, clamped log-std).
    pub(super) fn squash(
        &self,
        mean: Tensor<2>,
        log_std: Tensor<2>,
        eps: Tensor<2>,
    ) -> (Tensor<2>, Tensor<2>) {
        let u = mean + log_std.clone().exp() * eps.clone();
        let t = fast_tanh(u);
        let log_normal = eps.powi_scalar(2).mul_scalar(-0.5) - log_std - HALF_LN_TAU;
        // Change of variables for a = bound · tanh(u), with PyTorch SAC's 1e-6 guard.
        let log_jacobian = t
            .clone()
            .powi_scalar(2)
            .neg()
            .add_scalar(1.0)
            .mul_scalar(self.bound)
            .add_scalar(1e-6)
            .log();
        let log_pi = (log_normal - log_jacobian).sum_dim(1);
        (t.mul_scalar(self.bound), log_pi)
    }

    /// The same policy as plain arrays, for planning one row at a time.
    pub fn plain(&self) -> PlainActor {
        PlainActor {
            net: self.net.plain(),
            action_dim: self.action_dim,
            bound: self.bound,
        }
    }

    /// The deterministic action `bound · tanh(mean)`: `[batch, obs] -> [batch, action]`
    pub fn greedy(&self, obs: Tensor<2>) -> Tensor<2> {
        let (mean, _) = self.heads(obs);
        fast_tanh(mean).mul_scalar(self.bound)
    }

    pub(super) fn heads(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let out = self.net.forward(obs);
        let a = self.action_dim;
        let mean = out.clone().narrow(1, 0, a);
        let log_std = out.narrow(1, a, a).clamp(-20.0, 2.0);
        (mean, log_std)
    }
}

/// An [`Actor`] as plain arrays ([`PlainMlp`]): the actions of [`Actor::sample`] and
/// [`Actor::greedy`] for one observation, to rounding.
#[derive(Clone, Debug)]
pub struct PlainActor {
    net: PlainMlp,
    action_dim: usize,
    bound: f32,
}

impl PlainActor {
    /// The action of [`Actor::sample`] for one observation and noise `eps`.
    pub fn sample(&self, obs: &[f32], eps: &[f32]) -> Vec<f32> {
        let out = self.net.forward(obs);
        let (mean, log_std) = out.split_at(self.action_dim);
        mean.iter()
            .zip(log_std)
            .zip(eps)
            .map(|((m, s), e)| self.bound * fast_tanh_f32(m + s.clamp(-20.0, 2.0).exp() * e))
            .collect()
    }

    /// The action of [`Actor::greedy`] for one observation.
    pub fn greedy(&self, obs: &[f32]) -> Vec<f32> {
        let out = self.net.forward(obs);
        out[..self.action_dim]
            .iter()
            .map(|m| self.bound * fast_tanh_f32(*m))
            .collect()
    }
}

/// The twin Q networks: each `[batch, obs + action] -> [batch, 1]`.
#[derive(Module, Debug)]
pub struct Critics {
    pub(super) q1: Mlp,
    pub(super) q2: Mlp,
}

impl Critics {
    /// Both Q values: `[batch, obs]`, `[batch, action]` -> two `[batch, 1]`.
    pub fn forward(&self, obs: Tensor<2>, action: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let x = Tensor::cat(vec![obs, action], 1);
        (self.q1.forward(x.clone()), self.q2.forward(x))
    }
}

/// The logarithm of a learned entropy weight α (automatic entropy tuning).
#[derive(Module, Debug)]
pub struct LogAlpha {
    pub(super) value: Param<Tensor<1>>,
}
