//! The experiments of the paper as plans: which runs, in which order, with which sizes.

use std::fmt;

use serde::{Deserialize, Serialize};

pub use crate::agents::Preset;
use crate::envs::EnvKind;
use crate::sim::Player;

mod variants;

pub use variants::{fast_overrides, used_config};

/// The experiments of the paper's section "Simulations" and its Appendix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// Every method learning from scratch in Circle, Circle-N, Driving and Robot with 1%
    /// switches; each final Circle model then frozen with each of the four dynamics.
    Coordinate,
    /// RILI, SAC and Oracle trained on Circle-N, then frozen with the first five partners met.
    Remember,
    /// Every method trained on Circle-N, then learning with each crowd-sourced rule.
    Ood,
    /// RILI trained with 10, 20, 30 and 40 Circle-N partners: the PAC-Bayes bound against the
    /// cost measured with new partners.
    Bound,
    /// Every method in Circle with switch probabilities of 1%, 5%, 10% and 20%.
    Rapid,
    /// Every method learning from scratch in Robot with sub-tasks (the Appendix's harder task).
    Subtasks,
    /// RILI in Circle with each candidate change alone and all together (the ablation behind
    /// the `fast` preset), LILI, SAC and the Oracle with the paper's settings, LILI with the
    /// representation's reward scale, RILI and LILI with `fast`.
    Fast,
}

impl Experiment {
    /// Every experiment, in the order of `rili experiment list`.
    pub const ALL: [Experiment; 7] = [
        Self::Coordinate,
        Self::Remember,
        Self::Ood,
        Self::Bound,
        Self::Rapid,
        Self::Subtasks,
        Self::Fast,
    ];

    /// The name on the command line and in the files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Coordinate => "coordinate",
            Self::Remember => "remember",
            Self::Ood => "ood",
            Self::Bound => "bound",
            Self::Rapid => "rapid",
            Self::Subtasks => "subtasks",
            Self::Fast => "fast",
        }
    }

    /// Learning interactions per run unless `--interactions` says otherwise: the paper's
    /// 30,000 (50,000 in its sub-task figure), and the 4,000 the fast preset is measured at.
    pub fn default_interactions(self) -> u64 {
        match self {
            Self::Fast => 4_000,
            Self::Subtasks => 50_000,
            _ => 30_000,
        }
    }

    /// One line on what the experiment shows.
    pub fn about(self) -> &'static str {
        match self {
            Self::Coordinate => {
                "learning from scratch with a changing partner (1% switches); Circle's final models frozen with each dynamics"
            }
            Self::Remember => "Circle-N models frozen with the first five partners they met",
            Self::Ood => "Circle-N models learning with each of the four crowd-sourced rules",
            Self::Bound => {
                "RILI trained with N Circle-N partners: PAC-Bayes bound against the cost with new partners"
            }
            Self::Rapid => "Circle with partners switching with probability 1%, 5%, 10%, 20%",
            Self::Subtasks => {
                "Robot with eight goals and three sub-tasks of ten steps, learning from scratch (1% switches)"
            }
            Self::Fast => {
                "RILI in Circle with each candidate change alone and together; LILI, SAC, Oracle with paper; LILI with rep-scale; RILI and LILI with fast"
            }
        }
    }

    /// The methods it compares.
    pub fn methods(self) -> &'static [Player] {
        const ALL: &[Player] = &[
            Player::Rili,
            Player::Lili,
            Player::Sili,
            Player::Sac,
            Player::Oracle,
        ];
        match self {
            Self::Coordinate | Self::Ood | Self::Rapid | Self::Subtasks => ALL,
            Self::Remember => &[Player::Rili, Player::Sac, Player::Oracle],
            Self::Fast => &[Player::Rili, Player::Lili, Player::Sac, Player::Oracle],
            Self::Bound => &[Player::Rili],
        }
    }

    /// The environments it learns in.
    pub fn envs(self) -> &'static [EnvKind] {
        match self {
            Self::Coordinate => &[
                EnvKind::Circle,
                EnvKind::CircleN,
                EnvKind::Driving,
                EnvKind::Robot,
            ],
            Self::Remember | Self::Ood | Self::Bound => &[EnvKind::CircleN],
            Self::Rapid | Self::Fast => &[EnvKind::Circle],
            Self::Subtasks => &[EnvKind::RobotSubtasks],
        }
    }

    /// The phases after learning of a run in `env`.
    fn segments(self, env: EnvKind, pool: Option<usize>, eval: u64) -> Vec<Segment> {
        match (self, env) {
            (Self::Coordinate, EnvKind::Circle) => (1..=4)
                .map(|d| Segment {
                    name: format!("dynamics-{d}"),
                    partner: SegmentPartner::CircleDynamics(d),
                    learn: false,
                    interactions: eval,
                })
                .collect(),
            (Self::Remember, _) => (1..=5)
                .map(|k| Segment {
                    name: format!("partner-{k}"),
                    partner: SegmentPartner::CircleNMet(k),
                    learn: false,
                    interactions: eval,
                })
                .collect(),
            (Self::Ood, _) => (1..=4)
                .map(|r| Segment {
                    name: format!("new-{r}"),
                    partner: SegmentPartner::OodRule(r),
                    learn: true,
                    interactions: eval,
                })
                .collect(),
            (Self::Bound, _) => {
                let n = pool.expect("bound runs have a pool") as u64;
                vec![
                    Segment {
                        name: "train-partners".into(),
                        partner: SegmentPartner::CircleNPool,
                        learn: false,
                        interactions: n * BOUND_PER_PARTNER,
                    },
                    Segment {
                        name: "new-partners".into(),
                        partner: SegmentPartner::CircleNNew,
                        learn: false,
                        interactions: eval * BOUND_PER_PARTNER,
                    },
                ]
            }
            _ => Vec::new(),
        }
    }
}

/// Interactions with each partner when the bound experiment measures a frozen model's cost.
pub const BOUND_PER_PARTNER: u64 = 10;

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The sizes a plan is made with; a plan's directory holds one set of sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sizes {
    /// Seeds 1 to `seeds`.
    pub seeds: u64,
    /// Learning interactions of each run.
    pub interactions: u64,
    /// Interactions of each phase after learning (per partner, rule or dynamics; the bound
    /// experiment's number of new partners).
    pub eval_interactions: u64,
    /// The agents' hyper-parameters.
    pub preset: Preset,
}

impl Sizes {
    /// The paper's sizes: 30,000 interactions, 3 seeds, 1,000 interactions per phase after.
    pub fn paper() -> Self {
        Self {
            seeds: 3,
            interactions: 30_000,
            eval_interactions: 1_000,
            preset: Preset::Paper,
        }
    }
}

/// Who the partner is in a phase after learning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SegmentPartner {
    /// Circle with one dynamics (1 to 4), never switching.
    CircleDynamics(u8),
    /// Circle-N with the k-th partner (1-based) the run met while learning.
    CircleNMet(usize),
    /// Circle with one crowd-sourced rule (1 to 4).
    OodRule(u8),
    /// Circle-N with each partner of the training pool in turn.
    CircleNPool,
    /// Circle-N with a new partner every [`BOUND_PER_PARTNER`] interactions.
    CircleNNew,
}

/// A phase after a run's learning, starting from its final model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Name of the phase; its rows go to `segment-<name>.csv`.
    pub name: String,
    /// The partner.
    pub partner: SegmentPartner,
    /// True when the agent keeps learning (from its final model and memory).
    pub learn: bool,
    /// Interactions played.
    pub interactions: u64,
}

/// One run of a plan: a method learning in an environment, then its phases after learning.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Position in the plan (0-based), for `--task`.
    pub index: usize,
    /// `<env>-<method>[-<variant>]-s<seed>`, the run's directory under `runs/`.
    pub id: String,
    /// The environment learned in.
    pub env: EnvKind,
    /// The method.
    pub method: Player,
    /// The variant within the experiment (`p05`, `n20`), if it has variants.
    pub variant: Option<String>,
    /// Seed of every random draw of the learning phase.
    pub seed: u64,
    /// Probability that the partner switches at each boundary.
    pub p_switch: f64,
    /// Circle-N only: the number of partners in the training pool (the bound experiment).
    pub pool: Option<usize>,
    /// Hyper-parameters over the plan's preset (the fast experiment's variants).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<serde_json::Map<String, serde_json::Value>>,
    /// Learning interactions.
    pub interactions: u64,
    /// The phases after learning.
    pub segments: Vec<Segment>,
}

/// An experiment's runs at given sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The experiment.
    pub experiment: Experiment,
    /// The sizes.
    pub sizes: Sizes,
    /// Every run, in order.
    pub runs: Vec<RunSpec>,
}

impl Plan {
    /// The plan of `experiment` at `sizes`: for each environment, seed, variant and method,
    /// in that order, so that a partial sweep has every method of the first seeds. A run that
    /// would learn exactly what an earlier run of the plan learns is left out (SAC and the
    /// Oracle read none of the fast preset's keys).
    pub fn new(experiment: Experiment, sizes: Sizes) -> Self {
        let mut runs = Vec::new();
        for &env in experiment.envs() {
            for seed in 1..=sizes.seeds {
                for v in experiment.variants() {
                    let methods = v.methods.as_deref().unwrap_or(experiment.methods());
                    for &method in methods {
                        let mut id = format!("{}-{}", env.name(), method.name());
                        if let Some(name) = &v.name {
                            id = format!("{id}-{name}");
                        }
                        let run = RunSpec {
                            index: runs.len(),
                            id: format!("{id}-s{seed}"),
                            env,
                            method,
                            variant: v.name.clone(),
                            seed,
                            p_switch: v.p_switch,
                            pool: v.pool,
                            config: v.config.clone(),
                            interactions: sizes.interactions,
                            segments: experiment.segments(env, v.pool, sizes.eval_interactions),
                        };
                        if !runs.iter().any(|r| run.repeats(r)) {
                            runs.push(run);
                        }
                    }
                }
            }
        }
        Self {
            experiment,
            sizes,
            runs,
        }
    }

    /// Learning and later interactions of every run, for progress and estimates.
    pub fn total_interactions(&self) -> u64 {
        self.runs.iter().map(RunSpec::total_interactions).sum()
    }
}

impl RunSpec {
    /// The hyper-parameters over the preset that this run's method reads.
    pub fn used_config(&self) -> serde_json::Map<String, serde_json::Value> {
        used_config(self.method, self.config.as_ref())
    }

    /// True when this run repeats `other`: it learns what `other` learns and has the same
    /// phases after learning.
    pub fn repeats(&self, other: &RunSpec) -> bool {
        self.learns_as(other) && self.segments == other.segments
    }

    /// True when this run's learning phase is exactly `other`'s under one preset: every field
    /// of the two runs the same but their place, name, variant and phases after learning, and
    /// the hyper-parameters compared as the method reads them.
    pub fn learns_as(&self, other: &RunSpec) -> bool {
        let learned = |r: &RunSpec| RunSpec {
            index: 0,
            id: String::new(),
            variant: None,
            config: Some(r.used_config()),
            segments: Vec::new(),
            ..r.clone()
        };
        learned(self) == learned(other)
    }

    /// True when `shorter` learns what this run learns, over fewer interactions: its learning
    /// is the first part of this run's, which can carry on from where it ended.
    pub fn carries_on(&self, shorter: &RunSpec) -> bool {
        shorter.interactions < self.interactions
            && self.learns_as(&RunSpec {
                interactions: self.interactions,
                ..shorter.clone()
            })
    }

    /// Learning interactions plus those of the phases after learning.
    pub fn total_interactions(&self) -> u64 {
        self.interactions + self.segments.iter().map(|s| s.interactions).sum::<u64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinate_lists_circle_first_with_every_method_of_a_seed_together() {
        let plan = Plan::new(Experiment::Coordinate, Sizes::paper());
        assert_eq!(plan.runs.len(), 4 * 3 * 5);
        let ids: Vec<&str> = plan.runs.iter().take(6).map(|r| r.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "circle-rili-s1",
                "circle-lili-s1",
                "circle-sili-s1",
                "circle-sac-s1",
                "circle-oracle-s1",
                "circle-rili-s2"
            ]
        );
        assert!(plan.runs.iter().enumerate().all(|(i, r)| r.index == i));
        // Circle's runs end with the four frozen dynamics; the others have no later phase.
        assert_eq!(plan.runs[0].segments.len(), 4);
        assert!(plan.runs[0].segments.iter().all(|s| !s.learn));
        assert!(plan.runs[15].segments.is_empty());
        assert_eq!(plan.runs[15].id, "circle-n-rili-s1");
    }

    #[test]
    fn the_fast_plan_leaves_out_runs_that_repeat_another() {
        let plan = Plan::new(Experiment::Fast, Sizes::paper());
        let ids: Vec<&str> = plan.runs.iter().map(|r| r.id.as_str()).collect();
        // Per seed: the paper's settings for four methods, six changes and all of them for
        // RILI, the representation's reward scale for LILI too, and the fast preset for RILI
        // and LILI: SAC and the Oracle read no key of the preset.
        assert_eq!(plan.runs.len(), 3 * (4 + 7 + 1 + 2));
        for kept in [
            "circle-rili-rep-scale-s1",
            "circle-lili-rep-scale-s1",
            "circle-rili-fast-s1",
            "circle-lili-fast-s3",
        ] {
            assert!(ids.contains(&kept), "{kept}");
        }
        for gone in ["circle-sac-fast-s1", "circle-oracle-fast-s1"] {
            assert!(!ids.contains(&gone), "{gone}");
        }
        assert_eq!(ids[4], "circle-rili-rep-scale-s1");
        assert_eq!(ids[14 + 4], "circle-rili-rep-scale-s2");
        assert!(plan.runs.iter().enumerate().all(|(i, r)| r.index == i));
        let sac = plan
            .runs
            .iter()
            .find(|r| r.id == "circle-sac-paper-s1")
            .unwrap();
        let with_rep = serde_json::json!({"rep_reward_scale": 0.01, "critic_updates": 2});
        assert_eq!(
            used_config(sac.method, with_rep.as_object()),
            *serde_json::json!({"critic_updates": 2})
                .as_object()
                .unwrap()
        );
    }

    #[test]
    fn a_run_carries_on_from_the_same_learning_over_fewer_interactions_only() {
        let at = |interactions| {
            let sizes = Sizes {
                interactions,
                ..Sizes::paper()
            };
            Plan::new(Experiment::Coordinate, sizes).runs
        };
        let (short, long) = (at(10_000), at(30_000));
        assert!(long[0].carries_on(&short[0]));
        assert!(!short[0].carries_on(&long[0]), "a longer run cannot serve");
        assert!(!long[0].carries_on(&long[0]), "the same length is a twin");
        assert!(!long[0].carries_on(&short[1]), "another method");
        assert!(!long[0].carries_on(&short[5]), "another seed");
    }

    #[test]
    fn variants_name_their_runs() {
        let rapid = Plan::new(Experiment::Rapid, Sizes::paper());
        assert_eq!(rapid.runs[5].id, "circle-rili-p05-s1");
        assert_eq!(rapid.runs[5].p_switch, 0.05);
        let bound = Plan::new(Experiment::Bound, Sizes::paper());
        assert_eq!(bound.runs[1].id, "circle-n-rili-n20-s1");
        assert_eq!(bound.runs[1].pool, Some(20));
        assert_eq!(
            bound.runs[1].segments[0].interactions,
            20 * BOUND_PER_PARTNER
        );
    }
}
