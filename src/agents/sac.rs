//! Soft actor-critic (Haarnoja et al., 2018): twin critics, Polyak-averaged targets, a
//! tanh-squashed Gaussian actor and a fixed entropy weight α, as every agent here uses it;
//! optionally a learned α and rewards centred on a learned average (reward centering).
//!
//! Hidden layers use ReLU, as the authors' code does (the paper says tanh; either is allowed
//! by the spec, and ReLU is several times faster in burn 0.22).

mod networks;
pub(super) mod polyak;
mod two_threads;

use crate::rng::SeededRng;
use burn::module::{Module, Param};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use super::adam::adam;
use super::nets::{Activation, Mlp, matrix, normal};
use super::split::{add_grads, on_two_threads};

pub use networks::{Actor, Critics, LogAlpha, PlainActor};
use polyak::polyak;

/// SAC's hyper-parameters.
#[derive(Clone, Debug)]
pub struct SacSettings {
    /// Hidden width (two layers).
    pub hidden: usize,
    /// Adam learning rate of actor and critics.
    pub lr: f64,
    /// Discount per timestep.
    pub gamma: f32,
    /// Polyak factor of the target critics.
    pub tau: f64,
    /// Entropy weight (the starting value when it is learned).
    pub alpha: f32,
    /// Layer normalisation in the critics' hidden layers.
    pub critic_layer_norm: bool,
    /// Step size of the average reward subtracted from the rewards (0: none).
    pub reward_centering: f32,
    /// The target entropy when α is learned (`None`: α stays fixed).
    pub target_entropy: Option<f32>,
}

/// A batch of transitions, row-major.
#[derive(Clone, Debug, Default)]
pub struct Transitions {
    /// Observations: `n × obs_dim`.
    pub obs: Vec<f32>,
    /// Actions taken: `n × action_dim`.
    pub actions: Vec<f32>,
    /// Rewards: `n`.
    pub rewards: Vec<f32>,
    /// Next observations: `n × obs_dim`.
    pub next_obs: Vec<f32>,
    /// The discount of each next observation's value, `γ^k` for a reward summed over `k`
    /// steps (n-step returns); empty: `γ` for every row.
    pub discounts: Vec<f32>,
}

/// The losses of one SAC update.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SacLosses {
    /// Sum of both critics' mean squared TD errors.
    pub critic: f32,
    /// The actor's loss `α·log π − min Q`.
    pub actor: f32,
}

/// The SAC learner.
pub struct Sac {
    /// The policy.
    pub actor: Actor,
    /// The online critics.
    pub critics: Critics,
    /// The target critics (no autodiff).
    pub target: Critics,
    pub(super) actor_opt: ModuleOptimizer,
    pub(super) critic_opt: ModuleOptimizer,
    /// The learned log α and its optimiser, when α is learned.
    pub(super) log_alpha: Option<(LogAlpha, ModuleOptimizer)>,
    /// The average reward per step subtracted from the rewards (0 without reward centering).
    pub(super) reward_center: f32,
    settings: SacSettings,
    obs_dim: usize,
    action_dim: usize,
    device: Device,
    inner: Device,
    two_threads: bool,
}

impl Sac {
    /// A fresh learner for observations of `obs_dim` and actions in `[-bound, bound]^action_dim`.
    pub fn new(
        obs_dim: usize,
        action_dim: usize,
        bound: f32,
        settings: SacSettings,
        rng: &mut SeededRng,
        device: &Device,
    ) -> Self {
        let h = [settings.hidden, settings.hidden];
        let actor = Actor {
            net: Mlp::new(obs_dim, &h, 2 * action_dim, Activation::Relu, rng, device),
            action_dim,
            bound,
        };
        let q = |rng: &mut SeededRng| {
            let q = Mlp::new(obs_dim + action_dim, &h, 1, Activation::Relu, rng, device);
            if settings.critic_layer_norm {
                q.with_layer_norm(device)
            } else {
                q
            }
        };
        let critics = Critics {
            q1: q(rng),
            q2: q(rng),
        };
        let target = critics.valid();
        let log_alpha = settings.target_entropy.map(|_| {
            let v = Tensor::from_data(TensorData::new(vec![settings.alpha.ln()], [1]), device);
            (
                LogAlpha {
                    value: Param::from_tensor(v),
                },
                adam(),
            )
        });
        Self {
            actor,
            critics,
            target,
            actor_opt: adam(),
            critic_opt: adam(),
            log_alpha,
            reward_center: 0.0,
            settings,
            obs_dim,
            action_dim,
            device: device.clone(),
            inner: device.clone().inner(),
            two_threads: false,
        }
    }

    /// Lets each update use a second thread (off by default): the two critics' steps side by
    /// side, the actor's in two halves of the batch ([`Sac::update`]), and the two target
    /// critics side by side. See
    /// [`Agent::set_two_threads`](super::Agent::set_two_threads).
    pub fn set_two_threads(&mut self, on: bool) {
        self.two_threads = on;
    }

    /// Whether updates use a second thread; see [`Sac::set_two_threads`].
    pub fn two_threads(&self) -> bool {
        self.two_threads
    }

    /// Size of the observation the policy sees.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The entropy weight α now: the fixed one, or the learned one.
    pub fn alpha(&self) -> f32 {
        match &self.log_alpha {
            None => self.settings.alpha,
            Some((log_alpha, _)) => log_alpha.value.val().inner().into_scalar::<f32>().exp(),
        }
    }

    /// Automatic entropy tuning's step on `−log α · (mean log π + target)`, from the mean
    /// log-probability of the actor's step (nothing when α is fixed).
    fn alpha_step(&mut self, mean_log_pi: f32) {
        let (Some(target), Some((log_alpha, opt))) =
            (self.settings.target_entropy, self.log_alpha.as_mut())
        else {
            return;
        };
        let loss = log_alpha
            .value
            .val()
            .mul_scalar(-(mean_log_pi + target))
            .sum();
        let grads = GradientsParams::from_grads(loss.backward(), &*log_alpha);
        *log_alpha = opt.step(self.settings.lr, log_alpha.clone(), grads);
    }

    /// One critic step, one actor step and one target update on `batch`.
    ///
    /// With [`Sac::set_two_threads`] on, the update runs on two threads
    /// ([`Sac::update_split`]): the same update to float rounding, not bit for bit (the actor's
    /// gradient is summed from two halves).
    pub fn update(&mut self, batch: &Transitions, rng: &mut SeededRng) -> SacLosses {
        if self.two_threads && batch.rewards.len() >= 2 {
            return self.update_split(batch, rng);
        }
        let n = batch.rewards.len();
        let (od, ad) = (self.obs_dim, self.action_dim);
        let alpha = self.alpha();
        let s = &self.settings;

        // The actor does not change before its own step, so one pass over the batch serves the
        // TD target and the policy loss: every next observation that is the following row's
        // observation (all but an interaction's last step) reuses that row's heads, and only
        // the others go through the actor again, without a graph.
        let obs = matrix(batch.obs.clone(), n, od, &self.device);
        let (mean, log_std) = self.actor.heads(obs.clone());
        let y = Tensor::from_inner(self.td_target(
            batch,
            mean.clone().inner(),
            log_std.clone().inner(),
            normal(n, ad, rng, &self.inner),
            alpha,
        ));

        let actions = matrix(batch.actions.clone(), n, ad, &self.device);
        let (critic, grads, error) =
            self.critic_grads(Tensor::cat(vec![obs.clone(), actions], 1), y);
        self.critics = self.critic_opt.step(s.lr, self.critics.clone(), grads);
        self.move_center(error);

        // Actor through the updated critics, whose weights stay out of this gradient.
        let (a, log_pi) = self
            .actor
            .squash(mean, log_std, normal(n, ad, rng, &self.device));
        let actor = self.actor_step(obs, a, log_pi, alpha);
        SacLosses { critic, actor }
    }

    /// The actor's step on `α·log π − min Q(s, a)` through the (updated) critics, whose weights
    /// stay out of the gradient, then [`Sac::apply_actor`]. Returns the actor's loss.
    fn actor_step(&mut self, obs: Tensor<2>, a: Tensor<2>, log_pi: Tensor<2>, alpha: f32) -> f32 {
        let mean_log_pi = self
            .log_alpha
            .is_some()
            .then(|| log_pi.clone().inner().mean().into_scalar::<f32>());
        let (q1, q2) = self.critics.clone().no_grad().forward(obs, a);
        let actor_loss = (log_pi.mul_scalar(alpha) - q1.min_pair(q2)).mean();
        let actor = actor_loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(actor_loss.backward(), &self.actor);
        self.apply_actor(grads, mean_log_pi);
        actor
    }

    /// The end of every update, on one thread or two: α's step from the batch's mean log π
    /// (when α is learned), the actor's Adam step with `grads`, and the target update.
    fn apply_actor(&mut self, grads: GradientsParams, mean_log_pi: Option<f32>) {
        if let Some(m) = mean_log_pi {
            self.alpha_step(m);
        }
        let s = &self.settings;
        self.actor = self.actor_opt.step(s.lr, self.actor.clone(), grads);
        self.target = polyak(self.target.clone(), &self.critics, s.tau);
    }

    /// The TD target `r + γ (min Q'(s', a') − α log π(a'|s'))`, without any graph, from the
    /// actor's heads of the batch's observations and the noise of the next actions.
    ///
    /// Every next observation that is the following row's observation (all but an
    /// interaction's last step) takes that row's heads; only the others go through the actor.
    fn td_target(
        &self,
        batch: &Transitions,
        mean: Tensor<2>,
        log_std: Tensor<2>,
        noise: Tensor<2>,
        alpha: f32,
    ) -> Tensor<2> {
        let n = batch.rewards.len();
        let od = self.obs_dim;
        let (rows, extra) = next_rows(batch, od);
        let actor_now = self.actor.valid();
        let (mut next_mean, mut next_log_std) = (mean, log_std);
        if !extra.is_empty() {
            let k = extra.len() / od;
            let (m, l) = actor_now.heads(matrix(extra, k, od, &self.inner));
            next_mean = Tensor::cat(vec![next_mean, m], 0);
            next_log_std = Tensor::cat(vec![next_log_std, l], 0);
        }
        let rows = Tensor::<1, Int>::from_data(TensorData::new(rows, [n]), &self.inner);
        let next_mean = next_mean.select(0, rows.clone());
        let next_log_std = next_log_std.select(0, rows);
        let next_obs = matrix(batch.next_obs.clone(), n, od, &self.inner);
        let (a2, log_pi2) = actor_now.squash(next_mean, next_log_std, noise);
        let (t1, t2) = self.target_values(Tensor::cat(vec![next_obs, a2], 1));
        let soft = t1.min_pair(t2) - log_pi2.mul_scalar(alpha);
        self.rewards(batch) + self.discounted(batch, soft)
    }

    /// The batch's rewards as the TD target takes them: with reward centering each less the
    /// average reward times the discounted steps it sums, `Σ_{j<k} γ^j = (1 − γ^k) / (1 − γ)`
    /// (1 for a one-step reward).
    pub(super) fn rewards(&self, batch: &Transitions) -> Tensor<2> {
        let n = batch.rewards.len();
        if !self.centres() {
            return matrix(batch.rewards.clone(), n, 1, &self.inner);
        }
        let (c, g) = (self.reward_center, self.settings.gamma);
        let centred = if batch.discounts.is_empty() {
            batch.rewards.iter().map(|r| r - c).collect()
        } else {
            let steps = |d: f32| (1.0 - d) / (1.0 - g);
            batch
                .rewards
                .iter()
                .zip(&batch.discounts)
                .map(|(r, d)| r - c * steps(*d))
                .collect()
        };
        matrix(centred, n, 1, &self.inner)
    }

    /// Reward centering's step after a critic step: the average reward moves by its step size
    /// times the batch's mean TD error `y − Q(s, a)` (both critics'), which is zero on average
    /// once it matches the policy's average reward (Naik et al. 2024, the TD-error form, which
    /// holds off-policy).
    fn move_center(&mut self, mean_error: Option<f32>) {
        if let Some(e) = mean_error {
            self.reward_center += self.settings.reward_centering * e;
        }
    }

    /// The average reward per step that reward centering subtracts (0 without it).
    pub fn reward_center(&self) -> f32 {
        self.reward_center
    }

    /// Whether the rewards are centred (a `reward_centering` step size other than 0).
    pub fn centres(&self) -> bool {
        self.settings.reward_centering != 0.0
    }

    /// The next observations' values times their discounts: `γ` for every row, or each row's
    /// own `γ^k` for n-step returns.
    fn discounted(&self, batch: &Transitions, values: Tensor<2>) -> Tensor<2> {
        if batch.discounts.is_empty() {
            values.mul_scalar(self.settings.gamma)
        } else {
            let n = batch.discounts.len();
            values * matrix(batch.discounts.clone(), n, 1, &self.inner)
        }
    }

    /// A critic step and a target update on `batch` without an actor step: the extra critic
    /// steps of `AgentConfig::critic_updates`. Returns the critics' loss.
    pub fn critic_update(&mut self, batch: &Transitions, rng: &mut SeededRng) -> f32 {
        let n = batch.rewards.len();
        let (od, ad) = (self.obs_dim, self.action_dim);
        let alpha = self.alpha();
        let obs = matrix(batch.obs.clone(), n, od, &self.inner);
        let (mean, log_std) = self.actor.valid().heads(obs.clone());
        let y = self.td_target(batch, mean, log_std, normal(n, ad, rng, &self.inner), alpha);
        let x = Tensor::cat(
            vec![
                Tensor::from_inner(obs),
                matrix(batch.actions.clone(), n, ad, &self.device),
            ],
            1,
        );
        let (critic, grads, error) = self.critic_grads(x, Tensor::from_inner(y));
        let s = &self.settings;
        self.critics = self.critic_opt.step(s.lr, self.critics.clone(), grads);
        self.target = polyak(self.target.clone(), &self.critics, s.tau);
        self.move_center(error);
        critic
    }

    /// Both target critics' values of `x` (no graph), side by side with two threads on.
    fn target_values(&self, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let (q1, q2) = (&self.target.q1, &self.target.q2);
        if self.two_threads {
            let [first, second] = on_two_threads(|j| [q1, q2][j].forward(x.clone()));
            (first, second)
        } else {
            (q1.forward(x.clone()), q2.forward(x))
        }
    }

    /// The critics' loss `Σ_j mean((Q_j(x) − y)²)` and its gradients (each critic's term with
    /// a backward pass of its own: they share no parameter), and with reward centering the
    /// mean TD error of both.
    fn critic_grads(&self, x: Tensor<2>, y: Tensor<2>) -> (f32, GradientsParams, Option<f32>) {
        let (q1, q2) = (&self.critics.q1, &self.critics.q2);
        let errors = self.centres();
        let ((l1, g1, e1), (l2, g2, e2)) = (
            critic_term(q1, x.clone(), y.clone(), errors),
            critic_term(q2, x, y, errors),
        );
        (l1 + l2, add_grads(q2, g1, g2), mean_of(e1, e2))
    }
}

/// One critic's term of the critics' loss, `mean((Q(x) − y)²)`, its gradients, and when
/// `error` is set the mean TD error `mean(y − Q(x))`.
fn critic_term(
    q: &Mlp,
    x: Tensor<2>,
    y: Tensor<2>,
    error: bool,
) -> (f32, GradientsParams, Option<f32>) {
    let diff = q.forward(x) - y;
    let mean_error = error.then(|| -diff.clone().inner().mean().into_scalar::<f32>());
    let loss = diff.powi_scalar(2).mean();
    let value = loss.clone().into_scalar::<f32>();
    (
        value,
        GradientsParams::from_grads(loss.backward(), q),
        mean_error,
    )
}

/// The mean of both critics' mean TD errors, when they were asked for.
fn mean_of(a: Option<f32>, b: Option<f32>) -> Option<f32> {
    Some((a? + b?) / 2.0)
}

#[cfg(test)]
impl Sac {
    /// The update written plainly (a second actor pass over every next observation), to
    /// show that the shared pass of [`Sac::update`] computes the same thing.
    pub(super) fn update_plain(&mut self, batch: &Transitions, rng: &mut SeededRng) -> SacLosses {
        let n = batch.rewards.len();
        let (od, ad) = (self.obs_dim, self.action_dim);
        let s = &self.settings;
        let next_obs = matrix(batch.next_obs.clone(), n, od, &self.inner);
        let (a2, log_pi2) = self
            .actor
            .valid()
            .sample(next_obs.clone(), normal(n, ad, rng, &self.inner));
        let (t1, t2) = self.target.forward(next_obs, a2);
        let alpha = self.alpha();
        let soft = t1.min_pair(t2) - log_pi2.mul_scalar(alpha);
        let y = Tensor::from_inner(self.rewards(batch) + self.discounted(batch, soft));
        let obs = matrix(batch.obs.clone(), n, od, &self.device);
        let actions = matrix(batch.actions.clone(), n, ad, &self.device);
        let (q1, q2) = self.critics.forward(obs.clone(), actions);
        let critic_loss = (q1 - y.clone()).powi_scalar(2).mean() + (q2 - y).powi_scalar(2).mean();
        let critic = critic_loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(critic_loss.backward(), &self.critics);
        self.critics = self.critic_opt.step(s.lr, self.critics.clone(), grads);
        let (a, log_pi) = self
            .actor
            .sample(obs.clone(), normal(n, ad, rng, &self.device));
        let actor = self.actor_step(obs, a, log_pi, alpha);
        SacLosses { critic, actor }
    }
}

/// For each transition, the row of its next observation in `[obs; extra]`, and `extra`: the
/// next observations that are not the following transition's observation (bit for bit).
fn next_rows(batch: &Transitions, od: usize) -> (Vec<i64>, Vec<f32>) {
    let n = batch.rewards.len();
    fn row(m: &[f32], i: usize, od: usize) -> &[f32] {
        &m[i * od..(i + 1) * od]
    }
    let mut rows = Vec::with_capacity(n);
    let mut extra = Vec::new();
    for i in 0..n {
        let next = row(&batch.next_obs, i, od);
        let same = i + 1 < n
            && next
                .iter()
                .zip(row(&batch.obs, i + 1, od))
                .all(|(a, b)| a.to_bits() == b.to_bits());
        if same {
            rows.push((i + 1) as i64);
        } else {
            rows.push((n + extra.len() / od) as i64);
            extra.extend_from_slice(next);
        }
    }
    (rows, extra)
}
