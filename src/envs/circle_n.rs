//! Circle-N: Circle geometry with a continuous distribution of partners, each a fixed step.

use std::f32::consts::PI;

use crate::rng::SeededRng;
use rand::Rng;

use super::circle::{Chase, circle_spec, wrap};
use super::{EnvConfig, EnvSpec, Environment, Outcome, Step, chance};

/// A new partner's fixed step, drawn uniformly in `[-π, π]`.
pub fn random_step(rng: &mut SeededRng) -> f32 {
    rng.random_range(-PI..=PI)
}

/// Where Circle-N's partners come from.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Partners {
    /// A brand-new partner with probability `p_switch` at each boundary (the paper's Circle-N).
    New,
    /// `n` partners drawn at the start; at each switch (probability `p_switch`) one of them,
    /// drawn uniformly, plays next (the bound experiment's training with N partners).
    Pool(usize),
    /// The given steps in turn, each for `every` interactions, whatever `p_switch` says.
    Sequence {
        /// The partners' steps.
        steps: Vec<f32>,
        /// Interactions with each.
        every: u64,
    },
    /// A brand-new partner every `every` interactions, whatever `p_switch` says.
    Every(u64),
}

/// The Circle-N environment.
///
/// The partner's "dynamics" is a single number, its step, so there is no enum of dynamics here:
/// a new partner is a new step and the next value of the counter [`CircleN::partner_id`].
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CircleN {
    #[serde(skip)]
    spec: EnvSpec,
    /// The ego and where the partner hides.
    pub chase: Chase,
    /// The current partner's fixed step: θ += step after every interaction.
    pub step: f32,
    /// How many partners have arrived since [`Environment::reset`] (0 for the first one); the
    /// index of the partner in the pool or the sequence for [`Partners::Pool`] and
    /// [`Partners::Sequence`].
    pub partner_id: u64,
    /// Where the partners come from.
    pub partners: Partners,
    /// The steps of the partners of a [`Partners::Pool`].
    pub pool: Vec<f32>,
    /// The step of every partner that arrived with [`Partners::New`], in order.
    pub met: Vec<f32>,
    /// Interactions finished since [`Environment::reset`].
    played: u64,
}

impl CircleN {
    /// A Circle-N environment; call [`Environment::reset`] before the first step.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            spec: circle_spec("circle-n"),
            chase: Chase::new(config),
            step: 0.0,
            partner_id: 0,
            partners: Partners::New,
            pool: Vec::new(),
            met: Vec::new(),
            played: 0,
        }
    }

    /// A Circle-N environment whose partners come from `partners`.
    pub fn with_partners(config: EnvConfig, partners: Partners) -> Self {
        Self {
            partners,
            ..Self::new(config)
        }
    }
}

impl Environment for CircleN {
    serde_state!();
    chase_env!();

    fn reset(&mut self, rng: &mut SeededRng) {
        self.step = match &self.partners {
            Partners::New | Partners::Every(_) => random_step(rng),
            Partners::Pool(n) => {
                self.pool = (0..*n).map(|_| random_step(rng)).collect();
                self.pool[0]
            }
            Partners::Sequence { steps, .. } => steps[0],
        };
        self.met = vec![self.step];
        self.partner_id = 0;
        self.played = 0;
        self.chase.restart(rng);
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![self.chase.final_distance() as f64],
        };
        let p_switch = self.chase.config.p_switch;
        self.played += 1;
        match &self.partners {
            Partners::New => {
                if chance(rng, p_switch) {
                    self.step = random_step(rng);
                    self.partner_id += 1;
                    self.met.push(self.step);
                }
            }
            Partners::Pool(n) => {
                if chance(rng, p_switch) {
                    let k = rng.random_range(0..*n);
                    self.step = self.pool[k];
                    self.partner_id = k as u64;
                }
            }
            Partners::Sequence { steps, every } => {
                if self.played.is_multiple_of(*every) {
                    let k = (self.played / every) as usize % steps.len();
                    self.step = steps[k];
                    self.partner_id = k as u64;
                }
            }
            Partners::Every(every) => {
                if self.played.is_multiple_of(*every) {
                    self.step = random_step(rng);
                    self.partner_id += 1;
                }
            }
        }
        // No random θ reset in Circle-N: the step alone moves the partner.
        self.chase.theta = wrap(self.chase.theta + self.step);
        self.chase.ego.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.partner_id
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{known_chase_reward, play_constant, rng, steady};

    fn no_switch() -> EnvConfig {
        steady()
    }

    #[test]
    fn the_partner_adds_its_fixed_step_whatever_the_ego_does() {
        for action in [[0.2, 0.2], [0.0, 0.0]] {
            let mut env = CircleN::new(no_switch());
            let mut r = rng(3);
            env.reset(&mut r);
            env.chase.theta = 1.0;
            env.step = -0.7;
            play_constant(&mut env, &action);
            env.end_interaction(&mut r);
            assert!((env.chase.theta - 0.3).abs() < 1e-5, "{}", env.chase.theta);
        }
    }

    #[test]
    fn new_steps_lie_within_a_half_turn_either_way() {
        let mut r = rng(5);
        let steps: Vec<f32> = (0..1000).map(|_| random_step(&mut r)).collect();
        assert!(steps.iter().all(|s| (-PI..=PI).contains(s)));
        assert!(steps.iter().any(|s| *s < -2.5) && steps.iter().any(|s| *s > 2.5));
    }

    #[test]
    fn a_new_partner_gets_the_next_id_and_a_new_step() {
        let mut env = CircleN::new(EnvConfig {
            p_switch: 1.0,
            ..no_switch()
        });
        let mut r = rng(4);
        env.reset(&mut r);
        assert_eq!(env.partner(), 0);
        let first = env.step;
        play_constant(&mut env, &[0.0, 0.0]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(
            outcome.partner, 0,
            "the outcome belongs to the finished interaction"
        );
        assert_eq!(env.partner(), 1);
        assert_ne!(env.step, first);
    }

    /// Plays `n` interactions standing still; returns the partner and step of each.
    fn partners_over(env: &mut CircleN, n: usize, r: &mut SeededRng) -> Vec<(u64, f32)> {
        (0..n)
            .map(|_| {
                let now = (env.partner(), env.step);
                play_constant(env, &[0.0, 0.0]);
                env.end_interaction(r);
                now
            })
            .collect()
    }

    #[test]
    fn new_partners_are_remembered_in_the_order_they_arrived() {
        let mut env = CircleN::new(EnvConfig {
            p_switch: 0.3,
            ..no_switch()
        });
        let mut r = rng(8);
        env.reset(&mut r);
        let seen = partners_over(&mut env, 200, &mut r);
        assert_eq!(env.met.len() as u64, env.partner() + 1);
        for (id, step) in seen {
            assert_eq!(env.met[id as usize], step);
        }
    }

    #[test]
    fn a_pool_draws_its_partners_once_and_only_they_return() {
        let mut env = CircleN::with_partners(
            EnvConfig {
                p_switch: 0.5,
                ..no_switch()
            },
            Partners::Pool(3),
        );
        let mut r = rng(2);
        env.reset(&mut r);
        assert_eq!(env.pool.len(), 3);
        let seen = partners_over(&mut env, 300, &mut r);
        for k in 0..3u64 {
            assert!(
                seen.iter().any(|(id, _)| *id == k),
                "partner {k} never played"
            );
        }
        assert!(
            seen.iter()
                .all(|(id, step)| env.pool[*id as usize] == *step)
        );
    }

    #[test]
    fn a_sequence_plays_each_partner_for_its_share_and_every_brings_new_ones() {
        let steps = vec![0.1, -0.2, 0.3];
        let mut env = CircleN::with_partners(
            EnvConfig::default(),
            Partners::Sequence {
                steps: steps.clone(),
                every: 4,
            },
        );
        let mut r = rng(2);
        env.reset(&mut r);
        let seen = partners_over(&mut env, 12, &mut r);
        let expected: Vec<(u64, f32)> = (0..12).map(|i| ((i / 4) as u64, steps[i / 4])).collect();
        assert_eq!(seen, expected);

        let mut env = CircleN::with_partners(EnvConfig::default(), Partners::Every(5));
        env.reset(&mut r);
        let seen = partners_over(&mut env, 15, &mut r);
        let ids: Vec<u64> = seen.iter().map(|(id, _)| *id).collect();
        assert_eq!(ids, [0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2, 2, 2, 2]);
        assert_ne!(seen[0].1, seen[5].1);
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        known_chase_reward(CircleN::new(EnvConfig::default()), |e| &mut e.chase);
    }

    #[test]
    fn the_measure_is_the_final_distance_to_the_partner() {
        // The ego stays home at (0, 0.5); the partner at (1, 0) is √1.25 away.
        let mut env = CircleN::new(no_switch());
        let mut r = rng(1);
        env.reset(&mut r);
        env.chase.theta = 0.0;
        play_constant(&mut env, &[0.0, 0.0]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(env.spec().measures, ["distance"]);
        assert!((outcome.measures[0] - 1.25f64.sqrt()).abs() < 1e-5);
    }

    #[test]
    fn the_oracle_sees_the_hiding_place() {
        let mut env = CircleN::new(EnvConfig::default());
        env.reset(&mut rng(1));
        env.chase.theta = PI / 2.0;
        let o = env.oracle();
        assert!(o[0].abs() < 1e-5 && (o[1] - 1.0).abs() < 1e-5);
    }
}

/// Checks that hold for every environment: switching frequency and seeding.
#[cfg(test)]
mod cross_environment_tests {
    use super::*;
    use crate::envs::testing::rng;
    use crate::envs::{EnvKind, HORIZON};

    /// Counts the partners that arrived over `boundaries` interactions of Circle-N.
    fn new_partners(p_switch: f64, boundaries: usize) -> u64 {
        let mut env = CircleN::new(EnvConfig {
            p_switch,
            ..EnvConfig::default()
        });
        let mut r = rng(11);
        env.reset(&mut r);
        for _ in 0..boundaries {
            for _ in 0..HORIZON {
                env.step(&[0.0, 0.0]);
            }
            env.end_interaction(&mut r);
        }
        env.partner()
    }

    #[test]
    fn partners_switch_as_often_as_p_switch_says() {
        // Binomial(5000, 0.2): mean 1000, standard deviation √800 ≈ 28.3.
        let n = new_partners(0.2, 5000) as f64;
        assert!((n - 1000.0).abs() < 4.0 * 800f64.sqrt(), "{n}");
        assert_eq!(new_partners(0.0, 5000), 0);
    }

    /// Rewards and measures of 200 interactions with random actions from a fixed seed.
    fn run(kind: EnvKind, env_seed: u64) -> (Vec<f32>, Vec<Vec<f64>>) {
        let mut env = kind.build(EnvConfig::default());
        let mut r = rng(env_seed);
        let mut actions = rng(99);
        let dim = env.spec().action_dim;
        env.reset(&mut r);
        let (mut rewards, mut measures) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            for _ in 0..env.spec().horizon {
                let a: Vec<f32> = (0..dim).map(|_| actions.random_range(-1.0..=1.0)).collect();
                rewards.push(env.step(&a).reward);
            }
            measures.push(env.end_interaction(&mut r).measures);
        }
        (rewards, measures)
    }

    #[test]
    fn the_same_seed_gives_the_same_run_in_every_environment() {
        for kind in EnvKind::ALL {
            assert_eq!(run(kind, 1), run(kind, 1), "{kind}");
            assert_ne!(run(kind, 1), run(kind, 2), "{kind}");
        }
    }
}
