//! Who plays a simulation: the baselines and the learning methods.

use serde::{Deserialize, Serialize};

use crate::agents::Method as AgentMethod;
use crate::envs::{EnvConfig, EnvKind, EnvSpec};

/// Who plays a simulation (`rili simulate --method`): a baseline that does not learn, or one of
/// the agents' methods ([`Player::learner`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Player {
    /// Always the zero action: the ego stays home.
    Zero,
    /// Uniformly random actions in the action box.
    Random,
    /// RILI, learning online.
    Rili,
    /// LILI, learning online.
    Lili,
    /// SILI, learning online.
    Sili,
    /// SAC without a partner model, learning online.
    Sac,
    /// SAC that sees the partner's true strategy, learning online.
    Oracle,
    /// Straight at the partner's true strategy each step (privileged, no learning): the
    /// yardstick for the Oracle, where the Oracle's view is a point of the ego's state.
    Greedy,
}

impl Player {
    /// The name used on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Player::Zero => "zero",
            Player::Random => "random",
            Player::Rili => "rili",
            Player::Lili => "lili",
            Player::Sili => "sili",
            Player::Sac => "sac",
            Player::Oracle => "oracle",
            Player::Greedy => "greedy",
        }
    }

    /// Whether this player can play an environment with `spec`: every one can but
    /// [`Player::Greedy`], which needs the Oracle's view to be a point of the ego's state and
    /// an action that moves the ego by itself.
    pub fn plays(self, spec: &EnvSpec) -> Result<(), String> {
        if self != Player::Greedy || greedy_fits(spec) {
            return Ok(());
        }
        let fits: Vec<&str> = EnvKind::ALL
            .into_iter()
            .filter(|k| greedy_fits(k.build(EnvConfig::default()).spec()))
            .map(EnvKind::name)
            .collect();
        Err(format!(
            "--method greedy moves the ego straight at the partner's true strategy, which in {} \
             is not a point of the ego's state ({} numbers, the state {}); it plays {}",
            spec.name,
            spec.oracle_dim,
            spec.state_dim,
            fits.join(", ")
        ))
    }

    /// The learning method behind this one, if it learns.
    pub fn learner(self) -> Option<AgentMethod> {
        match self {
            Player::Zero | Player::Random | Player::Greedy => None,
            Player::Rili => Some(AgentMethod::Rili),
            Player::Lili => Some(AgentMethod::Lili),
            Player::Sili => Some(AgentMethod::Sili),
            Player::Sac => Some(AgentMethod::Sac),
            Player::Oracle => Some(AgentMethod::Oracle),
        }
    }
}

/// True when the Oracle's view is a point of the ego's state that an action moves towards.
fn greedy_fits(spec: &EnvSpec) -> bool {
    spec.oracle_dim == spec.state_dim && spec.action_dim == spec.state_dim
}
