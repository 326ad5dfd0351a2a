//! Inference without learning: a frozen snapshot of an agent's policy and representation.

use std::sync::OnceLock;

use crate::rng::SeededRng;
use burn::prelude::*;
use rand::Rng;

use super::Method;
use super::agent::{Mode, Plan, time_share};
use super::lili::LiliNets;
use super::memory::Interaction;
use super::nets::{matrix, normal_vec, values};
use super::rili::RiliNets;
use super::sac::{Actor, PlainActor};
use crate::envs::EnvSpec;

/// The representation networks of a snapshot.
pub(super) enum PlannerRep {
    None,
    Rili(RiliNets),
    Lili(LiliNets),
}

/// A frozen agent for choosing actions: cheap to share (`Send + Sync`) and never blocked by
/// a learning step. Made by [`super::Agent::planner`].
pub struct Planner {
    pub(super) method: Method,
    pub(super) spec: EnvSpec,
    pub(super) latent_dim: usize,
    pub(super) history_len: usize,
    pub(super) exploring: bool,
    pub(super) updates: u64,
    pub(super) actor: Actor,
    /// The actor as plain arrays, made on the first [`Planner::plan`].
    pub(super) plain: OnceLock<PlainActor>,
    pub(super) rep: PlannerRep,
    /// The factor on τ's rewards where they enter the encoders (`AgentConfig::rep_reward_scale`).
    pub(super) rep_reward_scale: f32,
    /// Whether the policy reads the step's share of the interaction (`AgentConfig::time_input`).
    pub(super) time_input: bool,
    /// Whether RILI's latent holds means rather than samples (`AgentConfig::latent_means`).
    pub(super) latent_means: bool,
    pub(super) device: Device,
}

impl Planner {
    /// The method of the agent this snapshot came from.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The agent's update count when the snapshot was taken.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// How many past interactions the latent is computed from.
    pub fn history_len(&self) -> usize {
        self.history_len
    }

    /// True while [`Mode::Explore`] gives uniformly random actions.
    pub fn exploring(&self) -> bool {
        self.exploring
    }

    /// The latent for the next interaction from the partner's recent history (oldest first).
    ///
    /// Zeros until [`Planner::history_len`] interactions exist; empty for SAC and Oracle.
    pub fn latent(&self, history: &[Interaction], rng: &mut SeededRng) -> Vec<f32> {
        let k = self.history_len;
        if k == 0 {
            return Vec::new();
        }
        if history.len() < k {
            return vec![0.0; self.latent_dim];
        }
        let mut taus = Vec::new();
        for i in &history[history.len() - k..] {
            i.tau_into(&mut taus, self.rep_reward_scale);
        }
        let tau_dim = taus.len() / k;
        let taus = matrix(taus, k, tau_dim, &self.device);
        match &self.rep {
            PlannerRep::Rili(nets) => {
                let z = nets.strategies(taus);
                let zd = z.dims()[1];
                values(nets.latents(z.reshape([1, k, zd]), self.latent_means, rng))
            }
            PlannerRep::Lili(nets) => values(nets.encode(taus)),
            PlannerRep::None => unreachable!("methods without a latent return early"),
        }
    }

    /// One action at `step` of the interaction (0 at home) for the current state, the
    /// interaction's latent and the Oracle's view.
    pub fn act(
        &self,
        step: usize,
        state: &[f32],
        latent: &[f32],
        oracle: &[f32],
        mode: Mode,
        rng: &mut SeededRng,
    ) -> Vec<f32> {
        let a = self.spec.action_dim;
        if mode == Mode::Explore && self.exploring {
            return self.random_action(rng);
        }
        let mut obs = self.observation(step, state);
        obs.extend_from_slice(latent);
        if self.method == Method::Oracle {
            obs.extend_from_slice(oracle);
        }
        let x = matrix(obs.clone(), 1, obs.len(), &self.device);
        let action = match mode {
            Mode::Greedy => self.actor.greedy(x),
            Mode::Explore | Mode::Sample => {
                let eps = matrix(normal_vec(a, rng), 1, a, &self.device);
                self.actor.sample(x, eps).0
            }
        };
        values(action)
    }

    /// What the policy reads before the latent: the state, then with `time_input` the step's
    /// share of the interaction.
    fn observation(&self, step: usize, state: &[f32]) -> Vec<f32> {
        let mut obs = state.to_vec();
        if self.time_input {
            obs.push(time_share(step, self.spec.horizon));
        }
        obs
    }

    fn random_action(&self, rng: &mut SeededRng) -> Vec<f32> {
        let b = self.spec.action_bound;
        (0..self.spec.action_dim)
            .map(|_| rng.random_range(-b..=b))
            .collect()
    }

    /// [`Planner::act`] without the Oracle's view, on the plain-array actor: the same
    /// actions to rounding, drawing the same random numbers.
    fn act_plain(
        &self,
        step: usize,
        state: &[f32],
        latent: &[f32],
        mode: Mode,
        rng: &mut SeededRng,
    ) -> Vec<f32> {
        if mode == Mode::Explore && self.exploring {
            return self.random_action(rng);
        }
        let actor = self.plain.get_or_init(|| self.actor.plain());
        let mut obs = self.observation(step, state);
        obs.extend_from_slice(latent);
        match mode {
            Mode::Greedy => actor.greedy(&obs),
            Mode::Explore | Mode::Sample => {
                actor.sample(&obs, &normal_vec(self.spec.action_dim, rng))
            }
        }
    }

    /// Plans a whole interaction before it starts (the study server stores this plan before
    /// the participant chooses). `transition` is the ego's own motion, `(state, action) -> state`.
    ///
    /// Not for the Oracle, whose view of the partner can change within an interaction.
    pub fn plan(
        &self,
        history: &[Interaction],
        transition: impl Fn(&[f32], &[f32]) -> Vec<f32>,
        mode: Mode,
        rng: &mut SeededRng,
    ) -> Plan {
        assert_ne!(
            self.method,
            Method::Oracle,
            "the Oracle cannot plan without the partner"
        );
        let latent = self.latent(history, rng);
        let mut state = self.spec.home.clone();
        let mut states = state.clone();
        let mut actions = Vec::new();
        for step in 0..self.spec.horizon {
            let a = self.act_plain(step, &state, &latent, mode, rng);
            state = transition(&state, &a);
            states.extend_from_slice(&state);
            actions.extend_from_slice(&a);
        }
        Plan {
            latent,
            states,
            actions,
        }
    }
}
