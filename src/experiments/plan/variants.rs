//! The variants of an experiment's learning runs: switch probabilities, pool sizes, and the
//! `fast` experiment's hyper-parameters.

use super::{Experiment, Preset};
use crate::agents::AgentConfig;
use crate::sim::Player;

impl Experiment {
    /// The learning runs' variants: (name, switch probability, partner pool size).
    pub(super) fn variants(self) -> Vec<Variant> {
        let plain = Variant {
            name: None,
            p_switch: crate::envs::DEFAULT_P_SWITCH,
            pool: None,
            methods: None,
            config: None,
        };
        match self {
            Self::Coordinate | Self::Remember | Self::Ood | Self::Subtasks => vec![plain],
            Self::Rapid => [0.01, 0.05, 0.10, 0.20]
                .into_iter()
                .map(|p: f64| Variant {
                    name: Some(format!("p{:02}", (p * 100.0).round() as u32)),
                    p_switch: p,
                    ..plain.clone()
                })
                .collect(),
            Self::Bound => [10, 20, 30, 40]
                .into_iter()
                .map(|n| Variant {
                    name: Some(format!("n{n}")),
                    pool: Some(n),
                    ..plain.clone()
                })
                .collect(),
            Self::Fast => ablations()
                .into_iter()
                .map(|(name, methods, config)| Variant {
                    name: Some(name.to_string()),
                    methods,
                    config: Some(config),
                    ..plain.clone()
                })
                .collect(),
        }
    }
}

#[derive(Clone, Debug)]
pub(super) struct Variant {
    pub(super) name: Option<String>,
    pub(super) p_switch: f64,
    pub(super) pool: Option<usize>,
    /// The methods of this variant when not all of the experiment's.
    pub(super) methods: Option<Vec<Player>>,
    /// Hyper-parameters over the plan's preset.
    pub(super) config: Option<serde_json::Map<String, serde_json::Value>>,
}

/// A variant of the fast experiment: its name, its methods when not all of the experiment's,
/// and its hyper-parameters over the paper's.
type Ablation = (
    &'static str,
    Option<Vec<Player>>,
    serde_json::Map<String, serde_json::Value>,
);

/// The fast experiment's variants: each change alone for RILI (the representation's
/// reward scale for LILI too, the other partner model), then all of them, then the `fast`
/// preset for every method beside the paper's settings.
fn ablations() -> Vec<Ablation> {
    let json = |v: serde_json::Value| match v {
        serde_json::Value::Object(m) => m,
        _ => unreachable!("the variants are objects"),
    };
    let rili = || Some(vec![Player::Rili]);
    let alone = [
        (
            "rep-scale",
            Some(vec![Player::Rili, Player::Lili]),
            serde_json::json!({"rep_reward_scale": 0.01}),
        ),
        (
            "sac-scale",
            rili(),
            serde_json::json!({"sac_reward_scale": 0.01}),
        ),
        (
            "layer-norm",
            rili(),
            serde_json::json!({"critic_layer_norm": true}),
        ),
        (
            "auto-alpha",
            rili(),
            serde_json::json!({"auto_alpha": true}),
        ),
        (
            "critics-2",
            rili(),
            serde_json::json!({"critic_updates": 2}),
        ),
        (
            "explore-100",
            rili(),
            serde_json::json!({"random_interactions": 100}),
        ),
    ];
    let mut all = serde_json::Map::new();
    for (_, _, v) in &alone {
        all.extend(json(v.clone()));
    }
    let mut out = vec![("paper", None, serde_json::Map::new())];
    out.extend(alone.into_iter().map(|(n, m, v)| (n, m, json(v))));
    out.push(("all", rili(), all));
    out.push(("fast", None, fast_overrides()));
    out
}

/// The `fast` preset as hyper-parameters over the paper's (the keys where they differ).
pub fn fast_overrides() -> serde_json::Map<String, serde_json::Value> {
    Preset::Fast.config().differences(&Preset::Paper.config())
}

/// The keys of `config` that `method` reads: those of a partner model only for the methods
/// that learn one.
pub fn used_config(
    method: Player,
    config: Option<&serde_json::Map<String, serde_json::Value>>,
) -> serde_json::Map<String, serde_json::Value> {
    let modelled = method.learner().is_some_and(|m| m.has_representation());
    config
        .into_iter()
        .flatten()
        .filter(|(k, _)| modelled || !AgentConfig::REPRESENTATION_KEYS.contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect()
}
