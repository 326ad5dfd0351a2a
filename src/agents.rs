//! The learning agents: RILI and its baselines LILI, SILI, SAC and Oracle, in burn.
//!
//! All share one soft actor-critic learner ([`sac`]); they differ in what the policy is
//! conditioned on and in the representation trained beside it ([`rili`], [`lili`]). The
//! numbers are those of `spec/agents.md`; every one is a field of [`AgentConfig`].

pub mod adam;
pub mod agent;
pub mod checkpoint;
#[cfg(not(feature = "flex"))]
pub mod dense;
pub mod lili;
pub mod memory;
pub mod nets;
pub mod planner;
pub mod preset;
pub mod rili;
pub mod sac;
mod slow;
mod split;

use std::fmt;

use burn::config::Config;

pub use agent::{Agent, Losses, Mode, Plan};
pub use memory::{Interaction, Memory, fill_memory};
pub use planner::Planner;
pub use preset::Preset;

/// The learning methods.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// RILI: latent strategy and strategy dynamics, then SAC on `[s, ẑ, σ, p]`.
    Rili,
    /// LILI: one fixed partner model, SAC on `[s, z]`.
    Lili,
    /// SILI: LILI plus a reward for keeping the partner's strategy stable.
    Sili,
    /// SAC on the state alone.
    Sac,
    /// SAC that also sees the partner's true strategy.
    Oracle,
}

impl Method {
    /// All five, in the paper's order.
    pub const ALL: [Method; 5] = [Self::Rili, Self::Lili, Self::Sili, Self::Sac, Self::Oracle];

    /// The name used on the command line and in checkpoints.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rili => "rili",
            Self::Lili => "lili",
            Self::Sili => "sili",
            Self::Sac => "sac",
            Self::Oracle => "oracle",
        }
    }

    /// True for the methods that learn a partner model (RILI, LILI, SILI); SAC and the Oracle
    /// learn none, and the hyper-parameters of [`AgentConfig::REPRESENTATION_KEYS`] change
    /// nothing they do.
    pub fn has_representation(self) -> bool {
        matches!(self, Self::Rili | Self::Lili | Self::Sili)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Every hyper-parameter of the agents; the defaults are the spec's. Saved with each checkpoint.
#[derive(Config, Debug, PartialEq)]
pub struct AgentConfig {
    /// Size of a strategy z.
    #[config(default = 10)]
    pub z_dim: usize,
    /// Size of a dynamics p (RILI).
    #[config(default = 10)]
    pub p_dim: usize,
    /// Hidden width of the representation networks (two tanh layers).
    #[config(default = 64)]
    pub rep_hidden: usize,
    /// Hidden width of actor and critics (two ReLU layers).
    #[config(default = 256)]
    pub sac_hidden: usize,
    /// Windows per update; SAC trains on every step of their last interaction.
    #[config(default = 50)]
    pub batch_windows: usize,
    /// Adam learning rate of the representation.
    #[config(default = 1e-3)]
    pub rep_lr: f64,
    /// Adam learning rate of actor and critics.
    #[config(default = 3e-4)]
    pub sac_lr: f64,
    /// Discount per timestep (never cut at an interaction boundary).
    #[config(default = 0.99)]
    pub gamma: f64,
    /// Polyak factor of the target critics, applied every update.
    #[config(default = 0.005)]
    pub tau: f64,
    /// Fixed entropy weight α.
    #[config(default = 0.2)]
    pub alpha: f64,
    /// Interactions of uniformly random actions at the start of a run from scratch.
    #[config(default = 300)]
    pub random_interactions: u64,
    /// Learning starts once more than this many interactions are stored.
    #[config(default = 50)]
    pub learn_after: usize,
    /// SILI: weight β of the stability term in `(1 − β)·r − β·w·‖z' − z‖`.
    #[config(default = 0.5)]
    pub sili_beta: f64,
    /// SILI: scale w of the stability term (the task's reward scale, so both are of one order).
    #[config(default = 100.0)]
    pub sili_scale: f64,
    /// Factor on the rewards of τ where they enter the representation's encoders (1: raw, as
    /// the paper; 0.01 brings the −100-per-unit rewards to the states' order). The decoders
    /// still reconstruct the raw rewards.
    #[config(default = 1.0)]
    pub rep_reward_scale: f64,
    /// Factor on the rewards SAC learns from (1: raw, as the paper).
    #[config(default = 1.0)]
    pub sac_reward_scale: f64,
    /// Layer normalisation after each hidden layer of the critics (before the ReLU).
    #[config(default = false)]
    pub critic_layer_norm: bool,
    /// Learn the entropy weight α (Haarnoja et al., 2018b) towards `target_entropy`, starting
    /// from `alpha`, instead of keeping it fixed.
    #[config(default = false)]
    pub auto_alpha: bool,
    /// The target entropy of automatic α; `None`: minus the action's size, in the units of the
    /// actions' box ([`agent::default_target_entropy`]).
    #[config(default = "None")]
    pub target_entropy: Option<f64>,
    /// Critic steps per update (1 as the paper; more critic steps on fresh batches per actor
    /// step raise the update-to-data ratio of the critics).
    #[config(default = 1)]
    pub critic_updates: usize,
    /// The policy and critics also read the step's share of the interaction, `t / H` (0 at
    /// home), after the state (time-aware values, Pardo et al. 2018): the state alone cannot
    /// tell the last step, after which the ego goes home, from the others.
    #[config(default = false)]
    pub time_input: bool,
    /// Steps of reward in each TD target before bootstrapping (1 as the paper, at least 1): the
    /// target of step t sums the discounted rewards of its k = min(n, H − t) steps, never past
    /// the interaction's end, and bootstraps with `γ^k` from where they stop (n-step returns).
    #[config(default = 1)]
    pub n_step: usize,
    /// RILI: the policy and critics read the means of ẑ and p where the paper gives them
    /// samples (`[μ_ẑ, σ of ẑ, μ_p]`), so the latent of a history is one vector rather than a
    /// draw; the representation still trains on samples.
    #[config(default = false)]
    pub latent_means: bool,
    /// Step size of the average reward per step that SAC subtracts from its rewards (reward
    /// centering, Naik et al. 2024; 0: none, as the paper). The estimate moves by this share
    /// of the batch's mean TD error each critic step, so the critics learn values relative to
    /// the policy's average reward rather than its `r̄ / (1 − γ)`, about −10⁴ in Circle. A
    /// constant subtracted from every reward of a task that never ends changes no policy's
    /// ranking.
    #[config(default = 0.0)]
    pub reward_centering: f64,
    /// Representation steps per update, each on a fresh batch of windows (1 as the paper): RILI
    /// and LILI learn their partner model from more of the memory per interaction.
    #[config(default = 1)]
    pub rep_updates: usize,
    /// Polyak factor of a slow copy of the representation from which the policy and critics
    /// read their latents (0: they read the representation itself, as the paper). With it the
    /// latents SAC learns from move by this share of the partner model's change each update,
    /// as the target critics do with the critics'.
    #[config(default = 0.0)]
    pub rep_tau: f64,
    /// Seed of the initial weights.
    #[config(default = 0)]
    pub seed: u64,
}

#[cfg(test)]
mod tests;
