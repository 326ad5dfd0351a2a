//! Circle with the four crowd-sourced out-of-distribution partners (paper, "New Dynamics").

use std::f32::consts::PI;

use crate::rng::SeededRng;
use rand::Rng;

use super::circle::{Chase, HOME, angle_of, circle_spec, point, wrap};
use super::{EnvConfig, EnvSpec, Environment, Outcome, Step, chance, distance};

partner_dynamics! {
    /// The four out-of-distribution rules; φ is the angle of the ego's final position.
    pub enum OodRule {
        /// If the ego ended closer to the partner than it started, θ += π/3; otherwise unchanged.
        New1,
        /// θ drawn uniformly in the quadrant opposite the ego: `[φ + 3π/4, φ + 5π/4]`.
        New2,
        /// θ = φ + π, the point opposite the ego.
        New3,
        /// If the ego ended at x > 0, θ = π; otherwise θ = 0.
        New4,
    }
}

impl OodRule {
    /// The next hiding angle, given the ego's final position of the interaction.
    ///
    /// Only [`OodRule::New2`] draws from `rng`.
    pub fn next_theta(self, theta: f32, ego_final: &[f32], rng: &mut SeededRng) -> f32 {
        let phi = angle_of(ego_final);
        match self {
            Self::New1 => {
                let partner = point(theta);
                if distance(ego_final, &partner) < distance(&HOME, &partner) {
                    wrap(theta + PI / 3.0)
                } else {
                    theta
                }
            }
            Self::New2 => wrap(rng.random_range(phi + 0.75 * PI..=phi + 1.25 * PI)),
            Self::New3 => wrap(phi + PI),
            Self::New4 if ego_final[0] > 0.0 => PI,
            Self::New4 => 0.0,
        }
    }
}

/// Circle with an out-of-distribution partner.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct CircleOod {
    #[serde(skip)]
    spec: EnvSpec,
    /// The ego and where the partner hides.
    pub chase: Chase,
    /// False for [`CircleOod::with_rule`]: the rule never changes.
    switching: bool,
    /// The partner's current rule.
    pub rule: OodRule,
}

impl CircleOod {
    /// Switches among the four rules with `config.p_switch`; call [`Environment::reset`] first.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            spec: circle_spec("circle-ood"),
            chase: Chase::new(config),
            switching: true,
            rule: OodRule::New1,
        }
    }

    /// Keeps `rule` for the whole run (`config.p_switch` is ignored).
    pub fn with_rule(config: EnvConfig, rule: OodRule) -> Self {
        Self {
            switching: false,
            rule,
            ..Self::new(config)
        }
    }
}

impl Environment for CircleOod {
    serde_state!();
    chase_env!();

    fn reset(&mut self, rng: &mut SeededRng) {
        // Draw even for a fixed rule so that both kinds of run consume the RNG alike.
        let rule = OodRule::random(rng);
        if self.switching {
            self.rule = rule;
        }
        self.chase.restart(rng);
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![self.chase.final_distance() as f64],
        };
        let c = &mut self.chase;
        let p_switch = if self.switching {
            c.config.p_switch
        } else {
            0.0
        };
        if chance(rng, p_switch) {
            self.rule = OodRule::random(rng);
        }
        // No random θ reset for these partners.
        c.theta = self.rule.next_theta(c.theta, &c.ego.state, rng);
        c.ego.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.rule.id()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{EPS, known_chase_reward, play_constant, rng, same_angle, steady};

    fn config() -> EnvConfig {
        steady()
    }

    /// Plays one interaction from θ = `theta` with a constant action; returns the new θ.
    fn after_one_interaction(rule: OodRule, theta: f32, action: [f32; 2], seed: u64) -> f32 {
        let mut env = CircleOod::with_rule(config(), rule);
        let mut r = rng(seed);
        env.reset(&mut r);
        env.chase.theta = theta;
        play_constant(&mut env, &action);
        env.end_interaction(&mut r);
        env.chase.theta
    }

    #[test]
    fn new_one_moves_a_sixth_turn_when_the_ego_ended_closer() {
        // Partner at (0, 1); the ego climbs from (0, 0.5) to (0, 1).
        let after = after_one_interaction(OodRule::New1, PI / 2.0, [0.0, 0.05], 1);
        assert!(same_angle(after, PI / 2.0 + PI / 3.0), "{after}");
    }

    #[test]
    fn new_one_stays_when_the_ego_did_not_end_closer() {
        for action in [[0.0, -0.05], [0.0, 0.0]] {
            let after = after_one_interaction(OodRule::New1, PI / 2.0, action, 1);
            assert!(same_angle(after, PI / 2.0), "{after}");
        }
    }

    #[test]
    fn new_two_hides_in_the_quadrant_opposite_the_ego() {
        // The ego ends at (2, 0.5): φ = atan2(0.5, 2).
        let phi = 0.5f32.atan2(2.0);
        for seed in 0..50 {
            let after = after_one_interaction(OodRule::New2, 1.0, [0.2, 0.0], seed);
            let offset = wrap(after - phi);
            assert!(
                (0.75 * PI - EPS..=1.25 * PI + EPS).contains(&offset),
                "{offset}"
            );
        }
    }

    #[test]
    fn new_three_hides_opposite_the_ego() {
        // The ego ends at (−1, 0.5): the opposite point is at angle atan2(−0.5, 1).
        let after = after_one_interaction(OodRule::New3, 1.0, [-0.1, 0.0], 1);
        assert!(same_angle(after, (-0.5f32).atan2(1.0)), "{after}");
    }

    #[test]
    fn new_four_hides_at_pi_when_the_ego_ends_right_of_the_centre() {
        let after = after_one_interaction(OodRule::New4, 1.0, [0.05, 0.0], 1);
        assert!(same_angle(after, PI), "{after}");
    }

    #[test]
    fn new_four_hides_at_zero_when_the_ego_does_not_end_right_of_the_centre() {
        for action in [[-0.05, 0.0], [0.0, 0.0]] {
            let after = after_one_interaction(OodRule::New4, 1.0, action, 1);
            assert!(same_angle(after, 0.0), "{after}");
        }
    }

    #[test]
    fn a_fixed_rule_never_switches() {
        let mut env = CircleOod::with_rule(
            EnvConfig {
                p_switch: 1.0,
                ..config()
            },
            OodRule::New3,
        );
        let mut r = rng(2);
        env.reset(&mut r);
        for _ in 0..20 {
            play_constant(&mut env, &[0.1, 0.1]);
            env.end_interaction(&mut r);
            assert_eq!(env.rule, OodRule::New3);
        }
    }

    #[test]
    fn the_default_environment_switches_among_all_four_rules() {
        let mut env = CircleOod::new(EnvConfig {
            p_switch: 1.0,
            ..config()
        });
        let mut r = rng(2);
        env.reset(&mut r);
        let mut seen = [false; 4];
        for _ in 0..100 {
            play_constant(&mut env, &[0.1, 0.1]);
            env.end_interaction(&mut r);
            seen[env.partner() as usize] = true;
        }
        assert_eq!(seen, [true; 4]);
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        known_chase_reward(CircleOod::new(EnvConfig::default()), |e| &mut e.chase);
    }

    #[test]
    fn the_measure_is_the_final_distance_to_the_partner() {
        // The ego ends at (0, 1) and the partner hides at (0, −1): distance 2.
        let mut env = CircleOod::with_rule(config(), OodRule::New3);
        let mut r = rng(1);
        env.reset(&mut r);
        env.chase.theta = 1.5 * PI;
        play_constant(&mut env, &[0.0, 0.05]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(outcome.partner, OodRule::New3.id());
        assert!((outcome.measures[0] - 2.0).abs() < 1e-5);
    }

    #[test]
    fn the_oracle_sees_the_hiding_place() {
        let mut env = CircleOod::new(EnvConfig::default());
        env.reset(&mut rng(1));
        env.chase.theta = PI;
        let o = env.oracle();
        assert!((o[0] + 1.0).abs() < EPS && o[1].abs() < EPS);
    }
}
