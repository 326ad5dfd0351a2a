//! Driving: the ego passes a car that may merge into its path (paper, "Driving").

use crate::rng::SeededRng;
use rand::Rng;

use super::{EnvConfig, EnvSpec, Environment, HORIZON, Outcome, Step, chance, clip};

/// The ego's home: lateral position 0, first row.
pub const HOME: [f32; 2] = [0.0, 0.0];
/// The lateral action is clipped to ±0.2 per step.
pub const ACTION_BOUND: f32 = 0.2;
/// The lanes used by the cycling partners, left to right.
pub const LANES: [f32; 4] = [-1.5, -0.5, 0.5, 1.5];
/// The ego collides when it ends closer than this to the other car, laterally.
pub const COLLISION_DISTANCE: f32 = 1.0;
/// Dynamics 2 and 3 react after this many moves of the ego.
pub const REACTION_MOVE: usize = 6;

/// The lane nearest to `x` (ties go to the lower index).
pub fn nearest_lane(x: f32) -> usize {
    let mut best = 0;
    for (i, lane) in LANES.iter().enumerate() {
        if (lane - x).abs() < (LANES[best] - x).abs() {
            best = i;
        }
    }
    best
}

partner_dynamics! {
    /// The five dynamics of the other car, in the paper's order.
    pub enum DrivingDynamics {
        /// Before the next interaction, merges to the ego's final lateral position.
        One,
        /// After the ego's 6th move: x > 0 gives x_o = 0.5, otherwise x_o = x (blocks the ego).
        Two,
        /// After the ego's 6th move: x < 0 gives x_o = −0.5, otherwise x_o = x.
        Three,
        /// Cycles one lane left each interaction.
        Four,
        /// Cycles one lane right each interaction.
        Five,
    }
}

impl DrivingDynamics {
    /// Where the other car moves during the interaction, seeing the ego at lateral `x`
    /// after its 6th move; `None` for dynamics that only move between interactions.
    pub fn react(self, x: f32) -> Option<f32> {
        match self {
            Self::Two if x > 0.0 => Some(0.5),
            Self::Three if x < 0.0 => Some(-0.5),
            Self::Two | Self::Three => Some(x),
            Self::One | Self::Four | Self::Five => None,
        }
    }
}

/// The Driving environment: state (x, y), 1-D lateral action.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Driving {
    #[serde(skip)]
    spec: EnvSpec,
    config: EnvConfig,
    state: Vec<f32>,
    t: usize,
    /// The other car's lateral position (it sits at y = 10).
    pub other_x: f32,
    /// The lane the cycling dynamics last used (an index into [`LANES`]).
    pub lane: usize,
    /// The other car's current dynamics.
    pub dynamics: DrivingDynamics,
}

impl Driving {
    /// A Driving environment; call [`Environment::reset`] before the first step.
    pub fn new(config: EnvConfig) -> Self {
        Self {
            spec: EnvSpec {
                name: "driving",
                state_dim: 2,
                action_dim: 1,
                horizon: HORIZON,
                action_bound: ACTION_BOUND,
                home: HOME.to_vec(),
                oracle_dim: 1,
                measures: &["collision", "other_x"],
            },
            config,
            state: HOME.to_vec(),
            t: 0,
            other_x: LANES[0],
            lane: 0,
            dynamics: DrivingDynamics::One,
        }
    }

    /// The rewards are given at scale 100; `reward_scale` rescales all of them together.
    fn unit(&self) -> f32 {
        self.config.reward_scale / 100.0
    }

    /// True when the ego's current lateral position hits the other car.
    fn collides(&self) -> bool {
        (self.state[0] - self.other_x).abs() < COLLISION_DISTANCE
    }

    /// Moves the other car one lane (`-1` left, `+1` right), starting from the nearest lane
    /// when it is not on one (after dynamics 1–3).
    fn cycle(&mut self, direction: isize) {
        if LANES[self.lane] != self.other_x {
            self.lane = nearest_lane(self.other_x);
        }
        self.lane = (self.lane as isize + direction).rem_euclid(LANES.len() as isize) as usize;
        self.other_x = LANES[self.lane];
    }
}

impl Environment for Driving {
    serde_state!();

    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, rng: &mut SeededRng) {
        self.dynamics = DrivingDynamics::random(rng);
        self.lane = rng.random_range(0..LANES.len());
        self.other_x = LANES[self.lane];
        self.state.copy_from_slice(&HOME);
        self.t = 0;
    }

    fn state(&self) -> &[f32] {
        &self.state
    }

    fn timestep(&self) -> usize {
        self.t
    }

    fn step(&mut self, action: &[f32]) -> Step {
        // The state and action differ in size, so the ego moves here rather than in `Ego`.
        assert!(
            self.t < HORIZON,
            "step after the last step of an interaction: call end_interaction first"
        );
        assert_eq!(action.len(), 1, "action has the wrong size");
        let a = clip(action[0], ACTION_BOUND);
        self.state[0] += a;
        self.state[1] += 1.0;
        self.t += 1;
        if self.t == REACTION_MOVE
            && let Some(x) = self.dynamics.react(self.state[0])
        {
            self.other_x = x;
        }
        let last = self.t == HORIZON;
        let mut reward = -10.0 * self.unit() * a.abs();
        if last && self.collides() {
            reward -= 100.0 * self.unit();
        }
        Step {
            state: self.state.clone(),
            reward,
            last,
        }
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        assert_eq!(
            self.t, HORIZON,
            "end_interaction called before the last step of the interaction"
        );
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![f64::from(u8::from(self.collides())), self.other_x as f64],
        };
        if chance(rng, self.config.p_switch) {
            self.dynamics = DrivingDynamics::random(rng);
        }
        match self.dynamics {
            // The paper: the car merges where the ego "most recently passed". The authors'
            // code uses the ego's x from two interactions back; we follow the paper.
            DrivingDynamics::One => self.other_x = self.state[0],
            // These move during the interaction, after the ego's 6th move.
            DrivingDynamics::Two | DrivingDynamics::Three => {}
            DrivingDynamics::Four => self.cycle(-1),
            DrivingDynamics::Five => self.cycle(1),
        }
        self.state.copy_from_slice(&HOME);
        self.t = 0;
        outcome
    }

    fn partner(&self) -> u64 {
        self.dynamics.id()
    }

    fn oracle(&self) -> Vec<f32> {
        vec![self.other_x]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{play, play_constant, rng, steady};

    const EPS: f32 = 1e-5;

    /// An environment with the given dynamics and the other car at `other_x`, no switching.
    fn env_with(dynamics: DrivingDynamics, other_x: f32) -> (Driving, SeededRng) {
        let mut env = Driving::new(steady());
        let mut r = rng(3);
        env.reset(&mut r);
        env.dynamics = dynamics;
        env.other_x = other_x;
        env.lane = nearest_lane(other_x);
        (env, r)
    }

    /// Plays one interaction with a constant lateral action; returns x_o for the next one.
    fn after_one_interaction(dynamics: DrivingDynamics, other_x: f32, action: f32) -> f32 {
        let (mut env, mut r) = env_with(dynamics, other_x);
        play_constant(&mut env, &[action]);
        env.end_interaction(&mut r);
        env.other_x
    }

    /// The other car's position after the ego's `moves` first moves of one interaction.
    fn during_interaction(dynamics: DrivingDynamics, action: f32, moves: usize) -> f32 {
        let (mut env, _) = env_with(dynamics, -1.5);
        for _ in 0..moves {
            env.step(&[action]);
        }
        env.oracle()[0]
    }

    #[test]
    fn dynamics_one_merges_where_the_ego_last_passed() {
        let after = after_one_interaction(DrivingDynamics::One, -1.5, 0.1);
        assert!((after - 1.0).abs() < EPS, "{after}");
    }

    #[test]
    fn dynamics_two_takes_the_right_middle_lane_when_the_ego_is_right_after_six_moves() {
        assert_eq!(during_interaction(DrivingDynamics::Two, 0.1, 5), -1.5);
        assert_eq!(during_interaction(DrivingDynamics::Two, 0.1, 6), 0.5);
    }

    #[test]
    fn dynamics_two_blocks_the_ego_when_it_is_not_right_after_six_moves() {
        let x = during_interaction(DrivingDynamics::Two, -0.1, 6);
        assert!((x + 0.6).abs() < EPS, "{x}");
        assert_eq!(during_interaction(DrivingDynamics::Two, 0.0, 6), 0.0);
    }

    #[test]
    fn dynamics_three_takes_the_left_middle_lane_when_the_ego_is_left_after_six_moves() {
        assert_eq!(during_interaction(DrivingDynamics::Three, -0.1, 5), -1.5);
        assert_eq!(during_interaction(DrivingDynamics::Three, -0.1, 6), -0.5);
    }

    #[test]
    fn dynamics_three_blocks_the_ego_when_it_is_not_left_after_six_moves() {
        let x = during_interaction(DrivingDynamics::Three, 0.1, 6);
        assert!((x - 0.6).abs() < EPS, "{x}");
        assert_eq!(during_interaction(DrivingDynamics::Three, 0.0, 6), 0.0);
    }

    #[test]
    fn dynamics_four_cycles_one_lane_left_whatever_the_ego_does() {
        for action in [0.2, -0.2] {
            assert_eq!(
                after_one_interaction(DrivingDynamics::Four, 0.5, action),
                -0.5
            );
            assert_eq!(
                after_one_interaction(DrivingDynamics::Four, -1.5, action),
                1.5
            );
        }
    }

    #[test]
    fn dynamics_five_cycles_one_lane_right_whatever_the_ego_does() {
        for action in [0.2, -0.2] {
            assert_eq!(
                after_one_interaction(DrivingDynamics::Five, 0.5, action),
                1.5
            );
            assert_eq!(
                after_one_interaction(DrivingDynamics::Five, 1.5, action),
                -1.5
            );
        }
    }

    #[test]
    fn cycling_from_off_a_lane_starts_from_the_nearest_lane() {
        let (mut env, mut r) = env_with(DrivingDynamics::Four, 0.4);
        env.lane = 0;
        play_constant(&mut env, &[0.0]);
        env.end_interaction(&mut r);
        assert_eq!((env.lane, env.other_x), (1, -0.5));
        // Halfway between two lanes: the lower index wins.
        assert_eq!(nearest_lane(0.0), 1);
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        // Ten steps of 0.1 cost −10·0.1 each (−10 in all) and end at x = 1.0: with the other car
        // at −1.5 there is no collision; at 0.5 it is 0.5 away and the last step adds −100.
        let (mut env, _) = env_with(DrivingDynamics::Four, -1.5);
        let total = play_constant(&mut env, &[0.1]);
        assert!((total + 10.0).abs() < 1e-3, "{total}");
        let (mut env, _) = env_with(DrivingDynamics::Four, 0.5);
        let total = play_constant(&mut env, &[0.1]);
        assert!((total + 110.0).abs() < 1e-3, "{total}");
    }

    #[test]
    fn swerving_and_coming_back_pays_for_every_move() {
        // Five steps right and five left cost −10·0.2 each (−20) and end at x = 0, which is
        // 0.5 from the other car at 0.5: the last step adds −100.
        let (mut env, _) = env_with(DrivingDynamics::Four, 0.5);
        let actions: Vec<Vec<f32>> = (0..HORIZON)
            .map(|k| vec![if k < 5 { 0.2 } else { -0.2 }])
            .collect();
        let total = play(&mut env, &actions);
        assert!((total + 120.0).abs() < 1e-3, "{total}");
    }

    #[test]
    fn actions_are_clipped_and_y_counts_the_steps() {
        let (mut env, _) = env_with(DrivingDynamics::Four, 1.5);
        let step = env.step(&[5.0]);
        assert_eq!(step.state, vec![0.2, 1.0]);
        assert!((step.reward + 2.0).abs() < EPS, "{}", step.reward);
        for _ in 1..HORIZON {
            env.step(&[f32::NAN]);
        }
        assert_eq!(env.state(), &[0.2, 10.0]);
    }

    #[test]
    fn the_measures_are_the_collision_and_the_other_car() {
        let (mut env, mut r) = env_with(DrivingDynamics::Four, 0.5);
        play_constant(&mut env, &[0.0]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(outcome.measures, vec![1.0, 0.5]);
        assert_eq!(env.state(), &HOME);
        // The car has cycled to −0.5; ending at x = 1.0 passes it 1.5 away.
        play_constant(&mut env, &[0.1]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(outcome.measures, vec![0.0, -0.5]);
    }

    #[test]
    fn the_oracle_sees_the_other_car() {
        let (env, _) = env_with(DrivingDynamics::One, 0.7);
        assert_eq!(env.oracle(), vec![0.7]);
    }
}
