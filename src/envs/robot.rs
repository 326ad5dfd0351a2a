//! Robot: a reaching arm whose partner wants one of three goals (paper, "Robot").
//!
//! The authors moved a simulated Franka arm by inverse kinematics; here the ego is a kinematic
//! end-effector point (`ee += clip(action)`), the honest simplification without a physics engine.

use crate::rng::SeededRng;
use rand::Rng;

use super::{Ego, EnvConfig, EnvSpec, Environment, Outcome, Step, chance, distance};

/// The end-effector's home position.
pub const HOME: [f32; 3] = [0.43, 0.0, 0.53];
/// Each action component is clipped to ±0.1 per step.
pub const ACTION_BOUND: f32 = 0.1;
/// The three goals g0, g1, g2 on the table.
pub const GOALS: [[f32; 3]; 3] = [[0.6, 0.3, 0.0], [0.8, 0.0, 0.0], [0.6, -0.3, 0.0]];

partner_dynamics! {
    /// The four dynamics of the partner (goal indices are taken mod 3).
    pub enum RobotDynamics {
        /// If the final y is below the goal's y, c += 1, else c −= 1 (moves away from the robot).
        One,
        /// If the final y is below the goal's y, c stays, else c += 1.
        Two,
        /// c += 1 whatever the robot did.
        Three,
        /// c −= 1 whatever the robot did.
        Four,
    }
}

impl RobotDynamics {
    /// The goal that earns the end bonus under these dynamics (the easiest for the arm).
    pub fn bonus_goal(self) -> usize {
        match self {
            Self::One | Self::Two | Self::Three => 0,
            Self::Four => 1,
        }
    }

    /// The next goal, given the current one and the end-effector's final y.
    pub fn next_goal(self, goal: usize, ee_y: f32) -> usize {
        let below = ee_y < GOALS[goal][1];
        let shift = match self {
            Self::One if below => 1,
            Self::One => -1,
            Self::Two if below => 0,
            Self::Two => 1,
            Self::Three => 1,
            Self::Four => -1,
        };
        (goal as isize + shift).rem_euclid(GOALS.len() as isize) as usize
    }
}

/// The Robot environment.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Robot {
    #[serde(skip)]
    spec: EnvSpec,
    config: EnvConfig,
    ego: Ego,
    /// The index c of the goal the partner wants.
    pub goal: usize,
    /// The partner's current dynamics.
    pub dynamics: RobotDynamics,
}

impl Robot {
    /// A Robot environment; call [`Environment::reset`] before the first step.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            spec: EnvSpec {
                name: "robot",
                state_dim: 3,
                action_dim: 3,
                horizon: super::HORIZON,
                action_bound: ACTION_BOUND,
                home: HOME.to_vec(),
                oracle_dim: 3,
                measures: &["goal", "final_distance"],
            },
            config,
            ego: Ego::new(&HOME, ACTION_BOUND),
            goal: 0,
            dynamics: RobotDynamics::One,
        }
    }
}

impl Environment for Robot {
    serde_state!();
    ego_env!(ego);

    fn reset(&mut self, rng: &mut SeededRng) {
        self.dynamics = RobotDynamics::random(rng);
        self.goal = rng.random_range(0..GOALS.len());
        self.ego.go_home();
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let (goal, scale) = (self.goal, self.config.reward_scale);
        let bonus = goal == self.dynamics.bonus_goal();
        self.ego.step(action, |s, last| {
            // +100 at the default scale on the last step for the easy goal.
            let end = if last && bonus { scale } else { 0.0 };
            end - scale * distance(s, &GOALS[goal])
        })
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        self.ego.assert_finished();
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![
                self.goal as f64,
                distance(&self.ego.state, &GOALS[self.goal]) as f64,
            ],
        };
        if chance(rng, self.config.p_switch) {
            self.dynamics = RobotDynamics::random(rng);
        }
        if chance(rng, self.config.p_reset) {
            self.goal = rng.random_range(0..GOALS.len());
        }
        self.goal = self.dynamics.next_goal(self.goal, self.ego.state[1]);
        self.ego.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.dynamics.id()
    }

    fn oracle(&self) -> Vec<f32> {
        GOALS[self.goal].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{play_constant, rng, steady};

    /// Ends at y = 0, below g0 (y 0.3) and above g2 (y −0.3).
    const STAY: [f32; 3] = [0.0, 0.0, 0.0];
    /// Ends at y = 1.0, above every goal.
    const LEFT: [f32; 3] = [0.0, 0.1, 0.0];
    /// Ends at y = −1.0, below every goal.
    const RIGHT: [f32; 3] = [0.0, -0.1, 0.0];

    fn after_one_interaction(dynamics: RobotDynamics, goal: usize, action: [f32; 3]) -> usize {
        let mut env = Robot::new(steady());
        let mut r = rng(3);
        env.reset(&mut r);
        env.dynamics = dynamics;
        env.goal = goal;
        play_constant(&mut env, &action);
        env.end_interaction(&mut r);
        env.goal
    }

    #[test]
    fn dynamics_one_moves_up_a_goal_when_the_robot_ends_below_its_y() {
        assert_eq!(after_one_interaction(RobotDynamics::One, 0, STAY), 1);
        assert_eq!(after_one_interaction(RobotDynamics::One, 2, RIGHT), 0);
    }

    #[test]
    fn dynamics_one_moves_down_a_goal_when_the_robot_does_not_end_below_its_y() {
        assert_eq!(after_one_interaction(RobotDynamics::One, 2, STAY), 1);
        assert_eq!(after_one_interaction(RobotDynamics::One, 0, LEFT), 2);
    }

    #[test]
    fn dynamics_two_stays_while_the_robot_ends_below_its_y() {
        assert_eq!(after_one_interaction(RobotDynamics::Two, 0, STAY), 0);
        assert_eq!(after_one_interaction(RobotDynamics::Two, 1, RIGHT), 1);
    }

    #[test]
    fn dynamics_two_moves_up_a_goal_when_the_robot_does_not_end_below_its_y() {
        assert_eq!(after_one_interaction(RobotDynamics::Two, 2, STAY), 0);
        assert_eq!(after_one_interaction(RobotDynamics::Two, 1, LEFT), 2);
    }

    #[test]
    fn dynamics_three_moves_up_a_goal_whatever_the_robot_does() {
        for action in [STAY, LEFT, RIGHT] {
            assert_eq!(after_one_interaction(RobotDynamics::Three, 0, action), 1);
            assert_eq!(after_one_interaction(RobotDynamics::Three, 2, action), 0);
        }
    }

    #[test]
    fn dynamics_four_moves_down_a_goal_whatever_the_robot_does() {
        for action in [STAY, LEFT, RIGHT] {
            assert_eq!(after_one_interaction(RobotDynamics::Four, 1, action), 0);
            assert_eq!(after_one_interaction(RobotDynamics::Four, 0, action), 2);
        }
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        // Goal g1 = (0.8, 0, 0) is d = √(0.37² + 0.53²) = √0.4178 ≈ 0.646375 from home. Moving
        // (0.037, 0, −0.053) per step leaves d·(1 − k/10) after step k: −100·d·4.5 ≈ −290.869.
        // Under dynamics 4, g1 earns the +100 bonus; under dynamics 1 it does not.
        let d = 0.4178f32.sqrt();
        for (dynamics, bonus) in [(RobotDynamics::Four, 100.0), (RobotDynamics::One, 0.0)] {
            let mut env = Robot::new(EnvConfig::default());
            env.reset(&mut rng(1));
            env.dynamics = dynamics;
            env.goal = 1;
            let total = play_constant(&mut env, &[0.037, 0.0, -0.053]);
            assert!((total - (bonus - 450.0 * d)).abs() < 1e-2, "{total}");
        }
    }

    #[test]
    fn the_measures_are_the_goal_and_the_final_distance() {
        // Staying home, g0 = (0.6, 0.3, 0) is √(0.17² + 0.3² + 0.53²) = √0.3998 away.
        let mut env = Robot::new(EnvConfig::default());
        let mut r = rng(1);
        env.reset(&mut r);
        env.goal = 0;
        play_constant(&mut env, &STAY);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(outcome.measures[0], 0.0);
        assert!((outcome.measures[1] - 0.3998f64.sqrt()).abs() < 1e-5);
        assert_eq!(env.state(), &HOME);
    }

    #[test]
    fn the_oracle_sees_the_goal() {
        let mut env = Robot::new(EnvConfig::default());
        env.reset(&mut rng(1));
        env.goal = 2;
        assert_eq!(env.oracle(), GOALS[2].to_vec());
    }

    #[test]
    fn actions_are_clipped_to_the_box() {
        let mut env = Robot::new(EnvConfig::default());
        env.reset(&mut rng(1));
        let step = env.step(&[1.0, -1.0, 0.05]);
        let expected = [0.53, -0.1, 0.58];
        assert!(
            step.state
                .iter()
                .zip(expected)
                .all(|(s, e)| (s - e).abs() < 1e-6)
        );
    }
}
