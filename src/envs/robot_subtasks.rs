//! Robot with sub-tasks: the reaching arm with eight goals, an ordered sequence of three of them
//! each interaction, and three sub-tasks of ten steps (paper, Appendix, "Coordinating in
//! Environments with Sub-Tasks").
//!
//! The paper leaves the geometry open. Here the eight goals stand on a ring of radius 0.3 on the
//! table around (0.6, 0, 0), the middle of [`super::robot`]'s goals: goal k at angle k·π/4
//! (counter-clockwise seen from above, goal 0 at x = 0.9, goal 2 at y = 0.3). The partner's
//! sequence is three alternate goals of the ring, `(c, c + 2, c + 4) mod 8`, so its strategy is
//! the first goal c. The ego is the kinematic end-effector of Robot; its state adds the elapsed
//! share of the interaction `t / 30`, since the position alone cannot tell a sub-task from the
//! next.

use std::f32::consts::PI;

use crate::rng::SeededRng;
use rand::Rng;

use super::robot::{ACTION_BOUND, HOME};
use super::{Ego, EnvConfig, EnvSpec, Environment, Outcome, Step, chance, distance};

/// Goals on the ring.
pub const GOALS: usize = 8;
/// Goals in the partner's sequence, one per sub-task.
pub const SUBTASKS: usize = 3;
/// Steps in each sub-task.
pub const SUBTASK_STEPS: usize = 10;
/// Steps in one interaction.
pub const STEPS: usize = SUBTASKS * SUBTASK_STEPS;
/// The centre of the ring of goals, on the table.
pub const CENTRE: [f32; 3] = [0.6, 0.0, 0.0];
/// The radius of the ring of goals.
pub const RADIUS: f32 = 0.3;

/// Goal `k` of the ring (taken mod 8).
pub fn goal(k: usize) -> [f32; 3] {
    let a = (k % GOALS) as f32 * PI / 4.0;
    [
        CENTRE[0] + RADIUS * a.cos(),
        CENTRE[1] + RADIUS * a.sin(),
        0.0,
    ]
}

/// The partner's sequence starting at goal `c`: three alternate goals counter-clockwise.
pub fn sequence(c: usize) -> [usize; SUBTASKS] {
    [c % GOALS, (c + 2) % GOALS, (c + 4) % GOALS]
}

/// The ring goal nearest the point opposite `p` across the ring's centre (seen from above).
pub fn opposite(p: &[f32]) -> usize {
    let phi = (p[1] - CENTRE[1]).atan2(p[0] - CENTRE[0]) + PI;
    ((phi / (PI / 4.0)).round() as isize).rem_euclid(GOALS as isize) as usize
}

partner_dynamics! {
    /// The four dynamics of the partner.
    pub enum SubtaskDynamics {
        /// A new sequence away from the robot: it starts at the goal opposite the robot's final
        /// position.
        One,
        /// The same sequence while the robot ends to the left of its third goal (a lower y, as in
        /// Robot's dynamics 2); otherwise as [`SubtaskDynamics::One`].
        Two,
        /// Every goal of the sequence one place counter-clockwise (c += 1).
        Three,
        /// Every goal of the sequence one place clockwise (c −= 1).
        Four,
    }
}

impl SubtaskDynamics {
    /// The next first goal, given the current one and the end-effector's final position.
    pub fn next_start(self, c: usize, ee: &[f32]) -> usize {
        let third = goal(sequence(c)[SUBTASKS - 1]);
        match self {
            Self::Two if ee[1] < third[1] => c,
            Self::One | Self::Two => opposite(ee),
            Self::Three => (c + 1) % GOALS,
            Self::Four => (c + GOALS - 1) % GOALS,
        }
    }
}

/// The Robot environment with sub-tasks.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RobotSubtasks {
    #[serde(skip)]
    spec: EnvSpec,
    config: EnvConfig,
    ego: Ego,
    /// The ego's state as the agent sees it: the end-effector and `t / 30`.
    observed: Vec<f32>,
    /// The first goal c of the partner's sequence.
    pub start: usize,
    /// The partner's current dynamics.
    pub dynamics: SubtaskDynamics,
    /// The distance to each sub-task's goal at the sub-task's last step, this interaction.
    reached: Vec<f32>,
}

impl RobotSubtasks {
    /// A Robot environment with sub-tasks; call [`Environment::reset`] before the first step.
    pub fn new(config: EnvConfig) -> Self {
        let mut home = HOME.to_vec();
        home.push(0.0);
        Self {
            spec: EnvSpec {
                name: "robot-subtasks",
                state_dim: 4,
                action_dim: 3,
                horizon: STEPS,
                action_bound: ACTION_BOUND,
                home: home.clone(),
                oracle_dim: 3 * SUBTASKS,
                measures: &["start", "subtask_distance"],
            },
            config,
            ego: Ego::with_horizon(&HOME, ACTION_BOUND, STEPS),
            observed: home,
            start: 0,
            dynamics: SubtaskDynamics::One,
            reached: Vec::with_capacity(SUBTASKS),
        }
    }

    fn observe(&mut self) {
        self.observed[..3].copy_from_slice(&self.ego.state);
        self.observed[3] = self.ego.t as f32 / STEPS as f32;
    }

    fn go_home(&mut self) {
        self.ego.go_home();
        self.reached.clear();
        self.observe();
    }
}

impl Environment for RobotSubtasks {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn state(&self) -> &[f32] {
        &self.observed
    }

    fn timestep(&self) -> usize {
        self.ego.t
    }

    fn reset(&mut self, rng: &mut SeededRng) {
        self.dynamics = SubtaskDynamics::random(rng);
        self.start = rng.random_range(0..GOALS);
        self.go_home();
    }

    fn step(&mut self, action: &[f32]) -> Step {
        // The sub-task of this step, counted before the step is taken.
        let j = self.ego.t / SUBTASK_STEPS;
        let target = goal(sequence(self.start)[j.min(SUBTASKS - 1)]);
        let last = self.ego.apply(action);
        let d = distance(&self.ego.state, &target);
        if self.ego.t.is_multiple_of(SUBTASK_STEPS) {
            self.reached.push(d);
        }
        self.observe();
        Step {
            state: self.observed.clone(),
            reward: -self.config.reward_scale * d,
            last,
        }
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        self.ego.assert_finished();
        let mean = self.reached.iter().sum::<f32>() / SUBTASKS as f32;
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![self.start as f64, mean as f64],
        };
        if chance(rng, self.config.p_switch) {
            self.dynamics = SubtaskDynamics::random(rng);
        }
        if chance(rng, self.config.p_reset) {
            self.start = rng.random_range(0..GOALS);
        }
        self.start = self.dynamics.next_start(self.start, &self.ego.state);
        self.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.dynamics.id()
    }

    fn oracle(&self) -> Vec<f32> {
        sequence(self.start).into_iter().flat_map(goal).collect()
    }

    fn save_state(&self) -> Vec<u8> {
        postcard::to_allocvec(self).expect("an environment's state always encodes")
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), postcard::Error> {
        let mut loaded: Self = postcard::from_bytes(bytes)?;
        loaded.spec = std::mem::take(&mut self.spec);
        loaded.ego.set_horizon(STEPS);
        *self = loaded;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{EPS, play_constant, rng, steady};

    fn env(dynamics: SubtaskDynamics, start: usize) -> RobotSubtasks {
        let mut env = RobotSubtasks::new(steady());
        env.reset(&mut rng(5));
        env.dynamics = dynamics;
        env.start = start;
        env
    }

    /// Plays one interaction that moves straight to `to` and stays; returns the next start.
    fn after_ending_at(dynamics: SubtaskDynamics, start: usize, to: [f32; 3]) -> usize {
        let mut e = env(dynamics, start);
        for _ in 0..STEPS {
            let a: Vec<f32> = e.state()[..3].iter().zip(to).map(|(s, g)| g - s).collect();
            e.step(&a);
        }
        e.end_interaction(&mut rng(1));
        e.start
    }

    #[test]
    fn the_goals_stand_on_a_ring_and_the_sequence_takes_alternate_ones() {
        let g2 = goal(2);
        assert!((g2[0] - 0.6).abs() < EPS && (g2[1] - 0.3).abs() < EPS && g2[2] == 0.0);
        assert!((goal(4)[0] - 0.3).abs() < EPS);
        assert_eq!(sequence(0), [0, 2, 4]);
        assert_eq!(sequence(6), [6, 0, 2]);
        for k in 0..GOALS {
            assert!((distance(&goal(k), &CENTRE) - RADIUS).abs() < EPS);
        }
    }

    #[test]
    fn the_opposite_goal_is_across_the_centre() {
        for k in 0..GOALS {
            assert_eq!(opposite(&goal(k)), (k + 4) % GOALS);
        }
    }

    #[test]
    fn dynamics_one_starts_the_next_sequence_opposite_where_the_robot_ended() {
        // Ending on goal 1 sends the partner to goal 5.
        assert_eq!(after_ending_at(SubtaskDynamics::One, 0, goal(1)), 5);
        assert_eq!(after_ending_at(SubtaskDynamics::One, 3, goal(6)), 2);
    }

    #[test]
    fn dynamics_two_keeps_its_sequence_while_the_robot_ends_left_of_the_third_goal() {
        // Start 0: the third goal is goal 4 at y = 0; ending at goal 6 (y = −0.3) is to its left.
        assert_eq!(after_ending_at(SubtaskDynamics::Two, 0, goal(6)), 0);
        // Ending at goal 2 (y = 0.3) is not: away from the robot, to goal 6.
        assert_eq!(after_ending_at(SubtaskDynamics::Two, 0, goal(2)), 6);
    }

    #[test]
    fn dynamics_three_and_four_turn_the_sequence_one_place_each_way() {
        for to in [goal(0), goal(3), HOME] {
            assert_eq!(after_ending_at(SubtaskDynamics::Three, 7, to), 0);
            assert_eq!(after_ending_at(SubtaskDynamics::Four, 0, to), 7);
        }
    }

    #[test]
    fn each_sub_task_scores_the_distance_to_its_own_goal() {
        let mut e = env(SubtaskDynamics::Three, 0);
        let mut rewards = Vec::new();
        for _ in 0..STEPS {
            rewards.push(e.step(&[0.0, 0.0, 0.0]).reward);
        }
        for (j, k) in sequence(0).into_iter().enumerate() {
            let d = distance(&HOME, &goal(k));
            for r in &rewards[j * SUBTASK_STEPS..(j + 1) * SUBTASK_STEPS] {
                assert!((r + 100.0 * d).abs() < 1e-3, "sub-task {j}: {r}");
            }
        }
        let outcome = e.end_interaction(&mut rng(1));
        let mean = sequence(0)
            .iter()
            .map(|&k| distance(&HOME, &goal(k)) as f64)
            .sum::<f64>()
            / 3.0;
        assert_eq!(outcome.measures[0], 0.0);
        assert!((outcome.measures[1] - mean).abs() < 1e-5);
    }

    #[test]
    fn the_state_counts_the_share_of_the_interaction_and_goes_home_after_it() {
        let mut e = env(SubtaskDynamics::One, 0);
        assert_eq!(e.state(), &[HOME[0], HOME[1], HOME[2], 0.0]);
        let s = e.step(&[0.1, 0.0, 0.0]).state;
        assert!((s[0] - 0.53).abs() < EPS && (s[3] - 1.0 / 30.0).abs() < EPS);
        for _ in 1..STEPS {
            e.step(&[0.0, 0.0, 0.0]);
        }
        e.end_interaction(&mut rng(1));
        assert_eq!(e.state(), &e.spec().home[..]);
        assert_eq!(e.timestep(), 0);
    }

    #[test]
    #[should_panic(expected = "step after the last step")]
    fn an_interaction_has_thirty_steps() {
        let mut e = env(SubtaskDynamics::One, 0);
        play_constant(&mut e, &[0.0, 0.0, 0.0]);
        assert_eq!(e.timestep(), STEPS);
        e.step(&[0.0, 0.0, 0.0]);
    }

    #[test]
    fn the_oracle_sees_the_three_goals_in_order() {
        let e = env(SubtaskDynamics::One, 5);
        let o = e.oracle();
        assert_eq!(o.len(), 9);
        for (j, k) in [5, 7, 1].into_iter().enumerate() {
            assert_eq!(&o[3 * j..3 * j + 3], &goal(k));
        }
    }

    #[test]
    fn a_saved_state_loads_with_its_thirty_step_horizon() {
        let mut e = env(SubtaskDynamics::Two, 3);
        for _ in 0..12 {
            e.step(&[0.05, -0.02, -0.1]);
        }
        let bytes = e.save_state();
        let mut other = RobotSubtasks::new(EnvConfig::default());
        other.load_state(&bytes).unwrap();
        assert_eq!(other.state(), e.state());
        assert_eq!((other.start, other.dynamics), (3, SubtaskDynamics::Two));
        for _ in 12..STEPS {
            other.step(&[0.0, 0.0, 0.0]);
        }
        other.end_interaction(&mut rng(1));
    }
}
