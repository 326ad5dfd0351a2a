//! SAC's update on two threads: each critic on its own thread, the actor's rows in halves.

use burn::optim::GradientsParams;
use burn::prelude::*;

use super::{Sac, SacLosses, Transitions, critic_term, mean_of};
use crate::agents::nets::{matrix, normal_vec};
use crate::agents::split::{add_grads, on_two_threads, own_leaves};
use crate::rng::SeededRng;

impl Sac {
    /// [`Sac::update`] on two threads. The critics' step gives each thread one critic, on the
    /// whole batch, as the one-thread update computes it (a 500-row product ran at 154 GFLOP/s
    /// where a 250-row one ran at 119). The actor's heads and the actor's loss give each thread
    /// half of the rows (each half's sum divided by the whole batch's size: the actor's loss
    /// goes through both critics), and the halves' gradients are added before the Adam step.
    /// The noise is drawn as the one-thread update draws it, and the TD targets come from both
    /// halves' actor heads.
    pub(super) fn update_split(&mut self, batch: &Transitions, rng: &mut SeededRng) -> SacLosses {
        let n = batch.rewards.len();
        let (od, ad) = (self.obs_dim, self.action_dim);
        let half = n / 2;
        let parts = [(0, half), (half, n - half)];
        let alpha = self.alpha();
        let noise_next = normal_vec(n * ad, rng);
        let noise_now = normal_vec(n * ad, rng);
        let rows = |m: &[f32], w: usize, (from, len): (usize, usize)| {
            m[from * w..(from + len) * w].to_vec()
        };
        let device = self.device.clone();
        let obs: Vec<Tensor<2>> = parts
            .iter()
            .map(|&(from, len)| matrix(rows(&batch.obs, od, (from, len)), len, od, &device))
            .collect();

        // Each half's graph starts from leaves of its own (the same weights and parameter ids):
        // two graphs that share a leaf are merged by burn, and two threads merging them
        // deadlocked.
        let actors = [own_leaves(&self.actor), own_leaves(&self.actor)];

        // The actor's heads, with a graph, half by half.
        let [(m0, l0), (m1, l1)] = on_two_threads(|i| actors[i].heads(obs[i].clone()));

        // TD targets without any graph, as in the one-thread update.
        let y = self.td_target(
            batch,
            Tensor::cat(vec![m0.clone().inner(), m1.clone().inner()], 0),
            Tensor::cat(vec![l0.clone().inner(), l1.clone().inner()], 0),
            matrix(noise_next, n, ad, &self.inner),
            alpha,
        );
        let s = &self.settings;

        // The critics' step: each critic's loss on the whole batch with its backward pass on a
        // thread of its own (they share no parameter), as the one-thread update computes them.
        let critics = [&self.critics.q1, &self.critics.q2];
        let errors = self.centres();
        let [(c0, g0, e0), (c1, g1, e1)] = on_two_threads(|j| {
            let x = Tensor::cat(
                vec![
                    matrix(batch.obs.clone(), n, od, &device),
                    matrix(batch.actions.clone(), n, ad, &device),
                ],
                1,
            );
            critic_term(critics[j], x, Tensor::from_inner(y.clone()), errors)
        });
        let grads = add_grads(&self.critics.q2, g0, g1);
        self.critics = self.critic_opt.step(s.lr, self.critics.clone(), grads);
        self.move_center(mean_of(e0, e1));

        // The actor's step through the updated critics, whose weights stay out of it: each half
        // of the rows on a thread, each half's sum divided by the whole batch's size.
        let scale = 1.0 / n as f32;
        let fixed = [
            own_leaves(&self.critics).no_grad(),
            own_leaves(&self.critics).no_grad(),
        ];
        let heads = [(m0, l0), (m1, l1)];
        let [(a0, ga0, lp0), (a1, ga1, lp1)] = on_two_threads(|i| {
            let (from, len) = parts[i];
            let (mean, log_std) = heads[i].clone();
            let eps = matrix(rows(&noise_now, ad, (from, len)), len, ad, &device);
            let (a, log_pi) = actors[i].squash(mean, log_std, eps);
            let log_pi_sum = log_pi.clone().inner().sum().into_scalar::<f32>();
            let (q1, q2) = fixed[i].forward(obs[i].clone(), a);
            let loss = (log_pi.mul_scalar(alpha) - q1.min_pair(q2))
                .sum()
                .mul_scalar(scale);
            let value = loss.clone().into_scalar::<f32>();
            (
                value,
                GradientsParams::from_grads(loss.backward(), &actors[i]),
                log_pi_sum,
            )
        });
        let grads = add_grads(&self.actor, ga0, ga1);
        let mean_log_pi = self.log_alpha.is_some().then_some((lp0 + lp1) * scale);
        self.apply_actor(grads, mean_log_pi);
        SacLosses {
            critic: c0 + c1,
            actor: a0 + a1,
        }
    }
}
