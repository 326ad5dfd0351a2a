//! Named sets of hyper-parameters (`paper`, `fast`) and configurations changed key by key.

use std::fmt;

use super::AgentConfig;

/// The named sets of hyper-parameters: the paper's, and the `fast` one meant to learn in fewer
/// interactions (docs/fast.md: its values and how far they are measured).
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Hash,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
    sqlx::Type,
)]
#[serde(rename_all = "kebab-case")]
#[sqlx(rename_all = "lowercase")]
pub enum Preset {
    /// The paper's settings (`spec/agents.md`), bit for bit.
    Paper,
    /// Settings meant to learn in fewer interactions (docs/fast.md).
    Fast,
}

impl Preset {
    /// Every preset.
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::Fast];

    /// The name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Fast => "fast",
        }
    }

    /// The hyper-parameters of the preset.
    pub fn config(self) -> AgentConfig {
        self.apply(AgentConfig::new())
    }

    /// `base` with the preset's changes over the paper's settings (`paper` changes nothing):
    /// a server whose base has smaller networks keeps them under either preset.
    pub fn apply(self, base: AgentConfig) -> AgentConfig {
        match self {
            Self::Paper => base,
            // The change of the fast experiment's ablation that learns faster on every seed,
            // and a representation that learns three times as fast (docs/fast.md).
            Self::Fast => base.with_rep_reward_scale(0.01).with_rep_lr(0.003),
        }
    }

    /// The preset of this name (`paper`, `fast`), or an error naming the ones there are.
    pub fn parse(name: &str) -> Result<Preset, String> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| format!("preset must be paper or fast, not {name:?}"))
    }
}

impl AgentConfig {
    /// The keys only a partner model reads (see [`super::Method::has_representation`]).
    pub const REPRESENTATION_KEYS: [&'static str; 10] = [
        "z_dim",
        "p_dim",
        "rep_hidden",
        "rep_lr",
        "rep_reward_scale",
        "sili_beta",
        "sili_scale",
        "latent_means",
        "rep_updates",
        "rep_tau",
    ];

    /// The keys whose values differ from `base`'s, with this configuration's values: the
    /// overrides that make `base` into this one.
    pub fn differences(&self, base: &AgentConfig) -> serde_json::Map<String, serde_json::Value> {
        let (mine, base) = (
            serde_json::to_value(self).expect("configs serialise"),
            serde_json::to_value(base).expect("configs serialise"),
        );
        let (Some(mine), Some(base)) = (mine.as_object(), base.as_object()) else {
            unreachable!("a config serialises to an object");
        };
        mine.iter()
            .filter(|(k, v)| base.get(*k) != Some(*v))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// This configuration with the keys of `overrides` replaced; a key `AgentConfig` does not
    /// have is an error naming it (rather than a silent typo).
    pub fn with_overrides(
        &self,
        overrides: &serde_json::Map<String, serde_json::Value>,
    ) -> Result<AgentConfig, String> {
        let mut merged = serde_json::to_value(self).map_err(|e| e.to_string())?;
        let fields = merged
            .as_object_mut()
            .expect("a config serialises to an object");
        for (key, value) in overrides {
            if !fields.contains_key(key) {
                let known: Vec<&String> = fields.keys().collect();
                return Err(format!(
                    "unknown hyper-parameter {key:?} (known: {known:?})"
                ));
            }
            fields.insert(key.clone(), value.clone());
        }
        let config: AgentConfig = serde_json::from_value(merged)
            .map_err(|e| format!("a hyper-parameter has the wrong type: {e}"))?;
        for (key, value) in [
            ("z_dim", config.z_dim),
            ("p_dim", config.p_dim),
            ("rep_hidden", config.rep_hidden),
            ("sac_hidden", config.sac_hidden),
            ("batch_windows", config.batch_windows),
            ("critic_updates", config.critic_updates),
            ("n_step", config.n_step),
            ("rep_updates", config.rep_updates),
        ] {
            if value == 0 {
                return Err(format!("{key} must be at least 1, not 0"));
            }
        }
        for (key, value) in [("rep_lr", config.rep_lr), ("sac_lr", config.sac_lr)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(format!("{key} must be a positive number, not {value}"));
            }
        }
        // At tau 0 the target critics would keep their first weights for good (a `rep_tau` of 0,
        // by contrast, means no slow copy at all).
        if !(config.tau > 0.0 && config.tau <= 1.0) {
            return Err(format!(
                "tau must lie above 0 and at most 1, not {}",
                config.tau
            ));
        }
        // Returns are never cut at an interaction's end, so γ = 1 would sum without end.
        if !(0.0..1.0).contains(&config.gamma) {
            return Err(format!(
                "gamma must be at least 0 and below 1, not {}",
                config.gamma
            ));
        }
        if !(0.0..=1.0).contains(&config.rep_tau) {
            return Err(format!(
                "rep_tau must lie between 0 and 1, not {}",
                config.rep_tau
            ));
        }
        Ok(config)
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use rand::SeedableRng;

    use super::super::agent::Representation;
    use super::super::{Agent, Interaction, Method};
    use super::*;
    use crate::agents::fill_memory;
    use crate::agents::tests::small;
    use crate::envs::{EnvConfig, EnvKind};
    use crate::rng::SeededRng;

    fn filled(method: Method, config: AgentConfig, n: usize) -> (Agent, SeededRng) {
        let spec = EnvKind::Circle.build(EnvConfig::default()).spec().clone();
        let mut a = Agent::new(method, &spec, config);
        let mut rng = SeededRng::seed_from_u64(7);
        fill_memory(&mut a, EnvKind::Circle, n, &mut rng);
        (a, rng)
    }

    #[test]
    fn a_configuration_saved_before_the_new_options_loads_with_the_papers_values() {
        let mut old = serde_json::to_value(AgentConfig::new()).unwrap();
        for key in [
            "rep_reward_scale",
            "sac_reward_scale",
            "critic_layer_norm",
            "auto_alpha",
            "target_entropy",
            "critic_updates",
            "time_input",
            "n_step",
            "latent_means",
            "reward_centering",
            "rep_updates",
            "rep_tau",
        ] {
            assert!(old.as_object_mut().unwrap().remove(key).is_some(), "{key}");
        }
        let loaded = AgentConfig::new()
            .with_overrides(old.as_object().unwrap())
            .unwrap();
        assert_eq!(loaded, Preset::Paper.config());
        // And as a checkpoint's header stores it.
        let header = serde_json::json!({
            "method": "rili", "env": "circle", "updates": 3, "interactions_seen": 9, "config": old
        });
        let header =
            super::super::checkpoint::parse_header(&serde_json::to_vec(&header).unwrap()).unwrap();
        assert_eq!(header.config, Preset::Paper.config());
    }

    #[test]
    fn a_preset_applies_its_changes_over_any_base() {
        assert_eq!(Preset::Paper.apply(small()), small());
        let fast = Preset::Fast.apply(small());
        assert_eq!(fast.sac_hidden, small().sac_hidden);
        let changed = fast_keys(&small(), &fast);
        assert_eq!(
            changed,
            fast_keys(&AgentConfig::new(), &Preset::Fast.config())
        );
        assert_eq!(changed, ["rep_lr", "rep_reward_scale"]);
        assert_eq!(Preset::parse("fast"), Ok(Preset::Fast));
        let err = Preset::parse("Fast").unwrap_err();
        assert_eq!(err, "preset must be paper or fast, not \"Fast\"");
    }

    #[test]
    fn the_representation_keys_are_keys_of_the_configuration() {
        let c = serde_json::to_value(AgentConfig::new()).unwrap();
        for key in AgentConfig::REPRESENTATION_KEYS {
            assert!(c.get(key).is_some(), "{key}");
        }
    }

    /// The keys where two configurations differ.
    fn fast_keys(a: &AgentConfig, b: &AgentConfig) -> Vec<String> {
        let (a, b) = (
            serde_json::to_value(a).unwrap(),
            serde_json::to_value(b).unwrap(),
        );
        let (a, b) = (a.as_object().unwrap(), b.as_object().unwrap());
        a.keys().filter(|k| a[*k] != b[*k]).cloned().collect()
    }

    #[test]
    fn overrides_replace_keys_and_name_an_unknown_one() {
        let over = serde_json::json!({"critic_updates": 3, "auto_alpha": true});
        let c = AgentConfig::new()
            .with_overrides(over.as_object().unwrap())
            .unwrap();
        assert_eq!((c.critic_updates, c.auto_alpha, c.z_dim), (3, true, 10));
        let bad = serde_json::json!({"critic_update": 3});
        let err = AgentConfig::new()
            .with_overrides(bad.as_object().unwrap())
            .unwrap_err();
        assert!(
            err.contains("unknown hyper-parameter \"critic_update\""),
            "{err}"
        );
        let wrong = serde_json::json!({"critic_updates": "three"});
        let err = AgentConfig::new()
            .with_overrides(wrong.as_object().unwrap())
            .unwrap_err();
        assert!(err.contains("wrong type"), "{err}");
        let refused = |overrides: serde_json::Value| {
            AgentConfig::new()
                .with_overrides(overrides.as_object().unwrap())
                .unwrap_err()
        };
        for key in [
            "z_dim",
            "p_dim",
            "rep_hidden",
            "sac_hidden",
            "batch_windows",
            "critic_updates",
            "n_step",
            "rep_updates",
        ] {
            let err = refused(serde_json::json!({ key: 0 }));
            assert_eq!(err, format!("{key} must be at least 1, not 0"));
        }
        let mut out_of_range = Vec::new();
        for v in [-0.1, 1.5] {
            let expected = format!("rep_tau must lie between 0 and 1, not {v}");
            out_of_range.push(("rep_tau", v, expected));
        }
        for v in [-0.1, 1.0] {
            let expected = format!("gamma must be at least 0 and below 1, not {v}");
            out_of_range.push(("gamma", v, expected));
        }
        for v in [0.0, -0.1, 1.5] {
            let expected = format!("tau must lie above 0 and at most 1, not {v}");
            out_of_range.push(("tau", v, expected));
        }
        for key in ["rep_lr", "sac_lr"] {
            for v in [0.0, -0.001] {
                out_of_range.push((key, v, format!("{key} must be a positive number, not {v}")));
            }
        }
        for (key, value, expected) in out_of_range {
            assert_eq!(refused(serde_json::json!({ key: value })), expected);
        }
        let edge = serde_json::json!({"tau": 1.0, "gamma": 0.0, "rep_tau": 1.0});
        let config = AgentConfig::new()
            .with_overrides(edge.as_object().unwrap())
            .expect("the ends of the ranges are allowed");
        assert_eq!((config.tau, config.gamma, config.rep_tau), (1.0, 0.0, 1.0));
    }

    #[test]
    fn the_differences_from_a_base_are_the_overrides_that_make_it() {
        let paper = Preset::Paper.config();
        assert!(paper.differences(&paper).is_empty());
        let fast = Preset::Fast.config().differences(&paper);
        assert_eq!(
            serde_json::Value::Object(fast),
            serde_json::json!({"rep_lr": 0.003, "rep_reward_scale": 0.01})
        );
        let over = serde_json::json!({"critic_updates": 2, "time_input": true, "alpha": 0.05});
        let c = paper.with_overrides(over.as_object().unwrap()).unwrap();
        let back = c.differences(&paper);
        assert_eq!(serde_json::Value::Object(back.clone()), over);
        assert_eq!(paper.with_overrides(&back).unwrap(), c);
    }
    #[test]
    fn the_representations_inputs_scale_the_rewards_of_tau_only() {
        let i = Interaction {
            states: vec![1.0, 2.0, 3.0, 4.0],
            actions: vec![0.0; 4],
            rewards: vec![-50.0, -80.0],
            oracle: Vec::new(),
            next_oracle: Vec::new(),
        };
        let (mut raw, mut scaled) = (Vec::new(), Vec::new());
        i.tau_into(&mut raw, 1.0);
        i.tau_into(&mut scaled, 0.01);
        assert_eq!(raw, [1.0, 2.0, -50.0, 3.0, 4.0, -80.0]);
        assert_eq!(scaled, [1.0, 2.0, -50.0 * 0.01, 3.0, 4.0, -80.0 * 0.01]);
    }

    #[test]
    fn sac_learns_from_scaled_rewards() {
        let (a, mut rng) = filled(Method::Sac, small(), 60);
        let (b, _) = filled(Method::Sac, small().with_sac_reward_scale(0.01), 60);
        let windows = a.memory.sample(4, &mut rng);
        let (ta, tb) = (a.transitions(&windows, &[]), b.transitions(&windows, &[]));
        for (x, y) in ta.rewards.iter().zip(&tb.rewards) {
            assert_eq!(*y, x * 0.01);
        }
        assert_eq!(ta.obs, tb.obs);
    }

    #[test]
    fn the_options_learn_and_come_back_from_a_checkpoint() {
        let config = small()
            .with_critic_layer_norm(true)
            .with_auto_alpha(true)
            .with_critic_updates(2)
            .with_rep_reward_scale(0.01)
            .with_sac_reward_scale(0.01)
            .with_reward_centering(0.01)
            .with_rep_updates(2)
            .with_rep_tau(0.05);
        for method in [Method::Rili, Method::Lili, Method::Oracle] {
            let (mut a, mut rng) = filled(method, config.clone(), 60);
            assert_eq!(a.sac.alpha(), 0.2f32.ln().exp());
            for _ in 0..5 {
                let losses = a.update(&mut rng).expect("ready");
                assert!(losses.sac.critic.is_finite() && losses.sac.actor.is_finite());
            }
            // Five updates, each of two critic steps; α has moved and stays positive.
            assert_eq!(a.updates(), 5);
            let alpha = a.sac.alpha();
            assert!(alpha > 0.0 && alpha != 0.2, "{method}: α = {alpha}");
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("agent.ckpt");
            a.save(&path).unwrap();
            let spec = EnvKind::Circle.build(EnvConfig::default()).spec().clone();
            let mut b = Agent::load(&path, method, &spec).unwrap();
            b.set_memory(a.memory().clone());
            assert_eq!(b.sac.alpha(), alpha);
            let center = a.sac.reward_center();
            assert!(center < 0.0, "{method}: the average reward {center}");
            assert_eq!(b.sac.reward_center(), center);
            let (mut ra, mut rb) = (SeededRng::seed_from_u64(3), SeededRng::seed_from_u64(3));
            let (la, lb) = (a.update(&mut ra).unwrap(), b.update(&mut rb).unwrap());
            assert_eq!(la, lb, "{method}: the next update after a reload");
            assert_eq!(a.sac.alpha(), b.sac.alpha());
            if let (Representation::Rili(_), Representation::Rili(_)) = (&a.rep, &b.rep) {
                let history: Vec<Interaction> =
                    a.memory().iter().take(4).map(|(_, i)| i.clone()).collect();
                let latent = |x: &Agent| x.latent(&history, &mut SeededRng::seed_from_u64(2));
                assert_eq!(latent(&a), latent(&b));
            }
        }
    }

    #[test]
    fn without_reward_centering_a_checkpoint_has_no_average_reward() {
        for (config, stored) in [
            (small(), None),
            (small().with_reward_centering(0.1), Some(0.0)),
        ] {
            let (a, _) = filled(Method::Sac, config, 1);
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("agent.ckpt");
            a.save(&path).unwrap();
            assert_eq!(Agent::read_header(&path).unwrap().reward_center, stored);
            let bytes = std::fs::read(&path).unwrap();
            let written = bytes.windows(16).any(|w| w == b"\"reward_center\":");
            assert_eq!(written, stored.is_some());
        }
    }

    #[test]
    fn automatic_alpha_aims_below_the_largest_entropy_of_the_action_box() {
        use crate::agents::agent::default_target_entropy;
        // Actions in [-1, 1]: the usual -dim(A).
        assert_eq!(default_target_entropy(2, 1.0), -2.0);
        // Circle's ±0.2: -2 + 2 ln 0.2, well below the uniform's 2 ln 0.4 = -1.83.
        let circle = default_target_entropy(2, 0.2);
        assert!(
            (circle - (-2.0 + 2.0 * 0.2f64.ln())).abs() < 1e-6,
            "{circle}"
        );
        let uniform = 2.0 * 0.4f64.ln();
        assert!(circle < uniform - 3.0, "{circle} against {uniform}");
    }

    #[test]
    fn more_critic_steps_change_the_update_but_not_the_count() {
        let (mut one, mut r1) = filled(Method::Sac, small(), 60);
        let (mut two, mut r2) = filled(Method::Sac, small().with_critic_updates(2), 60);
        one.update(&mut r1).unwrap();
        two.update(&mut r2).unwrap();
        assert_eq!((one.updates(), two.updates()), (1, 1));
        let (l1, l2) = (one.update(&mut r1).unwrap(), two.update(&mut r2).unwrap());
        assert_ne!(l1.sac.critic, l2.sac.critic);
    }

    #[test]
    fn layer_normalisation_changes_only_the_critics() {
        let (a, _) = filled(Method::Sac, small(), 1);
        let (b, _) = filled(Method::Sac, small().with_critic_layer_norm(true), 1);
        // The same actor for the same seed; the critics carry norms besides.
        let mut rng = SeededRng::seed_from_u64(1);
        let act = |x: &Agent, rng: &mut SeededRng| {
            x.act(0, &[0.3, -0.2], &[], &[], super::super::Mode::Greedy, rng)
        };
        assert_eq!(act(&a, &mut rng), act(&b, &mut rng));
        assert!(b.sac.critics.num_params() > a.sac.critics.num_params());
    }
}
