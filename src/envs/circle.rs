//! Circle: the ego pursues a partner hiding on the unit circle (paper, "Circle").

use std::f32::consts::{PI, TAU};

use crate::rng::SeededRng;
use rand::Rng;

use super::{Ego, EnvConfig, EnvSpec, Environment, Outcome, Step, chance, distance};

/// The ego's home: inside the circle, on the upper half.
pub const HOME: [f32; 2] = [0.0, 0.5];
/// Each action component is clipped to ±0.2 per step.
pub const ACTION_BOUND: f32 = 0.2;

/// The partner's hiding place for angle `theta` on the unit circle.
pub fn point(theta: f32) -> [f32; 2] {
    [theta.cos(), theta.sin()]
}

/// `theta` brought into `[0, 2π)`.
pub fn wrap(theta: f32) -> f32 {
    let w = theta.rem_euclid(TAU);
    // rem_euclid can return TAU itself for tiny negative inputs in f32.
    if w >= TAU { 0.0 } else { w }
}

/// The angle of the point (x, y) in `[0, 2π)` (0 for the origin).
pub fn angle_of(p: &[f32]) -> f32 {
    wrap(p[1].atan2(p[0]))
}

/// True when the ego's position lies outside the unit circle.
pub fn outside(p: &[f32]) -> bool {
    p[0] * p[0] + p[1] * p[1] > 1.0
}

/// The step reward for an ego at `p` and a partner at angle `theta`.
pub fn reward(p: &[f32], theta: f32, scale: f32) -> f32 {
    -scale * distance(p, &point(theta))
}

partner_dynamics! {
    /// The four dynamics of the Circle partner (θ grows counter-clockwise).
    pub enum CircleDynamics {
        /// Outside: θ += π/10; inside: θ −= π/10.
        One,
        /// Outside: θ −= π/8; inside: θ unchanged.
        Two,
        /// θ += π/4 whatever the ego did.
        Three,
        /// θ −= π/2 whatever the ego did.
        Four,
    }
}

impl CircleDynamics {
    /// The next hiding angle, given the ego's final position of the interaction.
    pub fn next_theta(self, theta: f32, ego_final: &[f32]) -> f32 {
        let out = outside(ego_final);
        let step = match self {
            Self::One if out => PI / 10.0,
            Self::One => -PI / 10.0,
            Self::Two if out => -PI / 8.0,
            Self::Two => 0.0,
            Self::Three => PI / 4.0,
            Self::Four => -PI / 2.0,
        };
        wrap(theta + step)
    }
}

/// What the games on the unit circle share: the ego moving from [`HOME`] and the partner hiding
/// at an angle θ on the circle, each step scored by the ego's distance to it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Chase {
    /// The run's configuration.
    pub config: EnvConfig,
    /// The ego.
    pub ego: Ego,
    /// The partner's hiding angle, in `[0, 2π)`.
    pub theta: f32,
}

impl Chase {
    /// The ego at home, the partner at angle 0.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            config,
            ego: Ego::new(&HOME, ACTION_BOUND),
            theta: 0.0,
        }
    }

    /// The start of a run: the partner at a uniformly drawn angle, the ego at home.
    pub fn restart(&mut self, rng: &mut SeededRng) {
        self.theta = rng.random_range(0.0..TAU);
        self.ego.go_home();
    }

    /// One clipped step, scored by the distance to the partner.
    pub fn step(&mut self, action: &[f32]) -> Step {
        let (theta, scale) = (self.theta, self.config.reward_scale);
        self.ego.step(action, |s, _| reward(s, theta, scale))
    }

    /// The ego's distance to the partner at the end of an interaction (which it checks is over).
    pub fn final_distance(&self) -> f32 {
        self.ego.assert_finished();
        distance(&self.ego.state, &point(self.theta))
    }

    /// The Oracle's view of the partner: its point on the circle.
    pub fn oracle(&self) -> Vec<f32> {
        point(self.theta).to_vec()
    }
}

/// The Circle environment.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Circle {
    #[serde(skip)]
    spec: EnvSpec,
    /// The ego and where the partner hides.
    pub chase: Chase,
    /// The partner's current dynamics.
    pub dynamics: CircleDynamics,
    /// Set by [`Circle::with_dynamics`]: the dynamics for the whole run.
    fixed: Option<CircleDynamics>,
}

/// The spec shared by Circle, Circle-N and the out-of-distribution partners.
pub fn circle_spec(name: &'static str) -> EnvSpec {
    EnvSpec {
        name,
        state_dim: 2,
        action_dim: 2,
        horizon: super::HORIZON,
        action_bound: ACTION_BOUND,
        home: HOME.to_vec(),
        oracle_dim: 2,
        measures: &["distance"],
    }
}

impl Circle {
    /// A Circle environment; call [`Environment::reset`] before the first step.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            spec: circle_spec("circle"),
            chase: Chase::new(config),
            dynamics: CircleDynamics::One,
            fixed: None,
        }
    }

    /// A Circle environment whose partner keeps `dynamics` for the whole run, whatever
    /// `config.p_switch` says (random θ resets still happen).
    pub fn with_dynamics(config: EnvConfig, dynamics: CircleDynamics) -> Self {
        Self {
            fixed: Some(dynamics),
            ..Self::new(config)
        }
    }
}

impl Environment for Circle {
    serde_state!();
    chase_env!();

    fn reset(&mut self, rng: &mut SeededRng) {
        self.dynamics = match self.fixed {
            Some(d) => d,
            None => CircleDynamics::random(rng),
        };
        self.chase.restart(rng);
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![self.chase.final_distance() as f64],
        };
        let c = &mut self.chase;
        if chance(rng, c.config.p_switch) && self.fixed.is_none() {
            self.dynamics = CircleDynamics::random(rng);
        }
        if chance(rng, c.config.p_reset) {
            c.theta = rng.random_range(0.0..TAU);
        }
        c.theta = self.dynamics.next_theta(c.theta, &c.ego.state);
        c.ego.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.dynamics.id()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{EPS, known_chase_reward, play_constant, rng, same_angle, steady};

    /// An ego that ends outside the circle: ten steps of (0.2, 0.2) from (0, 0.5) end at (2, 2.5).
    const OUT: [f32; 2] = [0.2, 0.2];
    /// An ego that never moves ends at its home (0, 0.5), inside.
    const IN: [f32; 2] = [0.0, 0.0];

    fn after_one_interaction(dynamics: CircleDynamics, action: [f32; 2]) -> (f32, f32) {
        let mut env = Circle::new(steady());
        let mut r = rng(3);
        env.reset(&mut r);
        env.dynamics = dynamics;
        env.chase.theta = 1.0;
        play_constant(&mut env, &action);
        env.end_interaction(&mut r);
        (1.0, env.chase.theta)
    }

    #[test]
    fn a_fixed_dynamics_never_switches() {
        let mut env = Circle::with_dynamics(
            EnvConfig {
                p_switch: 1.0,
                ..EnvConfig::default()
            },
            CircleDynamics::Three,
        );
        let mut r = rng(4);
        env.reset(&mut r);
        for _ in 0..50 {
            assert_eq!(env.dynamics, CircleDynamics::Three);
            play_constant(&mut env, &IN);
            env.end_interaction(&mut r);
        }
        assert_eq!(env.partner(), CircleDynamics::Three.id());
    }

    #[test]
    fn dynamics_one_moves_counter_clockwise_when_the_ego_ends_outside() {
        let (before, after) = after_one_interaction(CircleDynamics::One, OUT);
        assert!(same_angle(after, before + PI / 10.0), "{after}");
    }

    #[test]
    fn dynamics_one_moves_clockwise_when_the_ego_ends_inside() {
        let (before, after) = after_one_interaction(CircleDynamics::One, IN);
        assert!(same_angle(after, before - PI / 10.0), "{after}");
    }

    #[test]
    fn dynamics_two_moves_clockwise_by_an_eighth_when_the_ego_ends_outside() {
        let (before, after) = after_one_interaction(CircleDynamics::Two, OUT);
        assert!(same_angle(after, before - PI / 8.0), "{after}");
    }

    #[test]
    fn dynamics_two_stays_when_the_ego_ends_inside() {
        let (before, after) = after_one_interaction(CircleDynamics::Two, IN);
        assert!(same_angle(after, before), "{after}");
    }

    #[test]
    fn dynamics_three_moves_a_quarter_turn_whatever_the_ego_does() {
        for action in [OUT, IN] {
            let (before, after) = after_one_interaction(CircleDynamics::Three, action);
            assert!(same_angle(after, before + PI / 4.0), "{after}");
        }
    }

    #[test]
    fn dynamics_four_moves_back_a_half_turn_whatever_the_ego_does() {
        for action in [OUT, IN] {
            let (before, after) = after_one_interaction(CircleDynamics::Four, action);
            assert!(same_angle(after, before - PI / 2.0), "{after}");
        }
    }

    #[test]
    fn a_point_exactly_on_the_circle_counts_as_inside() {
        assert!(!outside(&[1.0, 0.0]));
        assert!(outside(&[1.0, 0.01]));
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        known_chase_reward(Circle::new(EnvConfig::default()), |e| &mut e.chase);
    }

    #[test]
    fn actions_are_clipped_to_the_box() {
        let mut env = Circle::new(EnvConfig::default());
        env.reset(&mut rng(1));
        let step = env.step(&[5.0, -5.0]);
        assert_eq!(step.state, vec![0.2, 0.3]);
        let step = env.step(&[f32::NAN, 0.0]);
        assert_eq!(step.state, vec![0.2, 0.3]);
    }

    #[test]
    fn the_ego_returns_home_after_each_interaction() {
        let mut env = Circle::new(EnvConfig::default());
        let mut r = rng(1);
        env.reset(&mut r);
        play_constant(&mut env, &OUT);
        assert_eq!(env.timestep(), 10);
        env.end_interaction(&mut r);
        assert_eq!(env.state(), &HOME);
        assert_eq!(env.timestep(), 0);
    }

    #[test]
    fn the_oracle_sees_the_hiding_place() {
        let mut env = Circle::new(EnvConfig::default());
        env.reset(&mut rng(1));
        env.chase.theta = PI;
        let o = env.oracle();
        assert!((o[0] + 1.0).abs() < EPS && o[1].abs() < EPS);
    }

    #[test]
    #[should_panic(expected = "before the last step")]
    fn ending_an_interaction_early_is_a_bug() {
        let mut env = Circle::new(EnvConfig::default());
        let mut r = rng(1);
        env.reset(&mut r);
        env.step(&IN);
        env.end_interaction(&mut r);
    }
}
