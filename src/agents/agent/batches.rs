//! The batches an update learns from: SAC's transitions and the partner models' windows.

use super::Agent;
use crate::agents::Method;
use crate::agents::lili::PairBatch;
use crate::agents::memory::Interaction;
use crate::agents::rili::WindowBatch;
use crate::agents::sac::Transitions;

impl Agent {
    /// SAC's batch: every step of each window's last interaction. `latents` holds the current
    /// latent of each window (rows `0..b`), then the next interaction's (rows `b..2b`).
    pub(in crate::agents) fn transitions(
        &self,
        windows: &[Vec<&Interaction>],
        latents: &[f32],
    ) -> Transitions {
        let (s, a, o) = (
            self.spec.state_dim,
            self.spec.action_dim,
            self.spec.oracle_dim,
        );
        let l = self.latent_dim();
        let b = windows.len();
        let oracle = self.method == Method::Oracle;
        let mut t = Transitions::default();
        for (w, window) in windows.iter().enumerate() {
            let cur = window.last().expect("windows are never empty");
            let lat = &latents[w * l..(w + 1) * l];
            let next_lat = if l > 0 {
                &latents[(b + w) * l..(b + w + 1) * l]
            } else {
                &[][..]
            };
            let h = self.spec.horizon;
            let time = self.config.time_input;
            for step in 0..h {
                t.obs
                    .extend_from_slice(&cur.states[step * s..(step + 1) * s]);
                if time {
                    t.obs.push(time_share(step, h));
                }
                t.obs.extend_from_slice(lat);
                if oracle {
                    t.obs
                        .extend_from_slice(&cur.oracle[step * o..(step + 1) * o]);
                }
                t.actions
                    .extend_from_slice(&cur.actions[step * a..(step + 1) * a]);
                let mut r = cur.rewards[step];
                if step + 1 < h {
                    t.next_obs
                        .extend_from_slice(&cur.states[(step + 1) * s..(step + 2) * s]);
                    if time {
                        t.next_obs.push(time_share(step + 1, h));
                    }
                    t.next_obs.extend_from_slice(lat);
                    if oracle {
                        t.next_obs
                            .extend_from_slice(&cur.oracle[(step + 1) * o..(step + 2) * o]);
                    }
                } else {
                    // Never cut at the boundary: bootstrap into the next interaction's start.
                    t.next_obs.extend_from_slice(&self.spec.home);
                    if time {
                        t.next_obs.push(time_share(0, h));
                    }
                    t.next_obs.extend_from_slice(next_lat);
                    if oracle {
                        t.next_obs.extend_from_slice(&cur.next_oracle);
                    }
                    if self.method == Method::Sili {
                        let change = lat
                            .iter()
                            .zip(next_lat)
                            .map(|(x, y)| (x - y) * (x - y))
                            .sum::<f32>()
                            .sqrt();
                        let beta = self.config.sili_beta as f32;
                        r = (1.0 - beta) * r - beta * self.config.sili_scale as f32 * change;
                    }
                }
                t.rewards.push(r * self.config.sac_reward_scale as f32);
            }
        }
        if self.config.n_step > 1 {
            n_step_returns(
                &mut t,
                self.spec.horizon,
                self.config.n_step,
                self.config.gamma,
            );
        }
        t
    }
}

/// Turns one-step transitions into n-step ones, interaction by interaction (`horizon` rows
/// each): the reward of step t becomes `Σ_{j<k} γ^j r_{t+j}` with `k = min(n, horizon − t)`,
/// its next observation that of step `t + k − 1`, and its discount `γ^k`.
fn n_step_returns(t: &mut Transitions, horizon: usize, n: usize, gamma: f64) {
    let rows = t.rewards.len();
    let od = t.obs.len() / rows;
    let (mut rewards, mut next_obs) = (
        Vec::with_capacity(rows),
        Vec::with_capacity(t.next_obs.len()),
    );
    for start in (0..rows).step_by(horizon) {
        for step in 0..horizon {
            let k = n.min(horizon - step);
            let row = start + step;
            let sum: f64 = (0..k)
                .map(|j| gamma.powi(j as i32) * f64::from(t.rewards[row + j]))
                .sum();
            rewards.push(sum as f32);
            let last = row + k - 1;
            next_obs.extend_from_slice(&t.next_obs[last * od..(last + 1) * od]);
            t.discounts.push(gamma.powi(k as i32) as f32);
        }
    }
    t.rewards = rewards;
    t.next_obs = next_obs;
}

/// The step's share of the interaction, `t / H`, that [`AgentConfig::time_input`] adds to what
/// the policy and critics read.
pub(in crate::agents) fn time_share(step: usize, horizon: usize) -> f32 {
    step as f32 / horizon as f32
}

pub(in crate::agents) fn window_batch(
    windows: &[Vec<&Interaction>],
    reward_scale: f32,
) -> WindowBatch {
    let mut batch = WindowBatch {
        b: windows.len(),
        taus: Vec::new(),
        states: Vec::new(),
        rewards: Vec::new(),
    };
    for i in windows.iter().flatten() {
        i.tau_into(&mut batch.taus, reward_scale);
        batch.states.extend_from_slice(&i.states);
        batch.rewards.extend_from_slice(&i.rewards);
    }
    batch
}

pub(super) fn pair_batch(windows: &[Vec<&Interaction>], reward_scale: f32) -> PairBatch {
    let mut batch = PairBatch {
        b: windows.len(),
        taus: Vec::new(),
        states: Vec::new(),
        rewards: Vec::new(),
    };
    for w in windows {
        w[0].tau_into(&mut batch.taus, reward_scale);
        batch.states.extend_from_slice(&w[1].states);
        batch.rewards.extend_from_slice(&w[1].rewards);
    }
    batch
}
