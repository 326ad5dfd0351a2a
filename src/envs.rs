//! Pure environments and partner rules: no async, no I/O, no burn; randomness is passed in.
//!
//! Every environment follows the conventions of `spec/environments.md`: an interaction is
//! [`HORIZON`] steps (thirty in Robot with sub-tasks: [`EnvSpec::horizon`]), each step clips the action to its box, moves the ego and scores the new
//! state; after the last step [`Environment::end_interaction`] may switch the partner's
//! dynamics (probability `p_switch`), lets the partner pick its next strategy from the ego's
//! final state, and puts the ego back home.

/// Implements [`Environment::save_state`] and [`Environment::load_state`] for an environment
/// that derives serde and keeps its spec in a skipped field `spec`.
macro_rules! serde_state {
    () => {
        fn save_state(&self) -> Vec<u8> {
            postcard::to_allocvec(self).expect("an environment's state always encodes")
        }

        fn load_state(&mut self, bytes: &[u8]) -> Result<(), postcard::Error> {
            let mut loaded: Self = postcard::from_bytes(bytes)?;
            loaded.spec = std::mem::take(&mut self.spec);
            *self = loaded;
            Ok(())
        }
    };
}

/// Implements [`Environment::spec`], [`Environment::state`] and [`Environment::timestep`] for
/// an environment with its spec in the field `spec` and its [`Ego`] at the field path given.
macro_rules! ego_env {
    ($($ego:ident).+) => {
        fn spec(&self) -> &EnvSpec {
            &self.spec
        }

        fn state(&self) -> &[f32] {
            &self.$($ego).+.state
        }

        fn timestep(&self) -> usize {
            self.$($ego).+.t
        }
    };
}

/// Implements the [`Environment`] methods that the games on the unit circle share, for an
/// environment with its spec in `spec` and its [`circle::Chase`] in `chase`.
macro_rules! chase_env {
    () => {
        ego_env!(chase.ego);

        fn step(&mut self, action: &[f32]) -> Step {
            self.chase.step(action)
        }

        fn oracle(&self) -> Vec<f32> {
            self.chase.oracle()
        }
    };
}

/// Defines a partner's dynamics as an enum in the paper's order, with `ALL`, `random` (one drawn
/// uniformly) and `id` (the index reported as the partner).
macro_rules! partner_dynamics {
    (
        $(#[$meta:meta])*
        pub enum $name:ident { $($(#[$vmeta:meta])* $v:ident,)+ }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        pub enum $name {
            $($(#[$vmeta])* $v,)+
        }

        impl $name {
            /// All of them, in the paper's order.
            pub const ALL: [$name; [$(stringify!($v)),+].len()] = [$(Self::$v),+];

            /// Draws one uniformly.
            pub fn random(rng: &mut crate::rng::SeededRng) -> Self {
                use rand::Rng;
                Self::ALL[rng.random_range(0..Self::ALL.len())]
            }

            /// The id reported as the partner: its place in [`Self::ALL`], from 0.
            pub fn id(self) -> u64 {
                self as u64
            }
        }
    };
}

pub mod blocks;
pub mod circle;
pub mod circle_n;
pub mod circle_ood;
pub mod driving;
pub mod robot;
pub mod robot_subtasks;
pub mod tag;

use std::fmt;
use std::str::FromStr;

use crate::rng::SeededRng;
use rand::Rng;

/// Timesteps in one interaction (H in the paper).
pub const HORIZON: usize = 10;

/// The default probability that the partner changes its dynamics at an interaction boundary.
pub const DEFAULT_P_SWITCH: f64 = 0.01;

/// The default probability of a random strategy reset at a boundary (Circle, Tag, Robot).
pub const DEFAULT_P_RESET: f64 = 0.001;

/// The default reward scale: −100 per unit of distance, as in the authors' code.
pub const DEFAULT_REWARD_SCALE: f32 = 100.0;

/// Settings shared by every environment.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvConfig {
    /// Probability of drawing new partner dynamics at each interaction boundary.
    pub p_switch: f64,
    /// Reward per unit of distance (the step reward is `-reward_scale * distance`).
    pub reward_scale: f32,
    /// Probability per boundary that the strategy is redrawn uniformly (Circle, Tag, Robot).
    pub p_reset: f64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            p_switch: DEFAULT_P_SWITCH,
            reward_scale: DEFAULT_REWARD_SCALE,
            p_reset: DEFAULT_P_RESET,
        }
    }
}

/// The fixed facts an agent needs about an environment.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnvSpec {
    /// Name used on the command line and in checkpoints.
    pub name: &'static str,
    /// Size of the ego's state.
    pub state_dim: usize,
    /// Size of the ego's action.
    pub action_dim: usize,
    /// Steps in one interaction ([`HORIZON`] but for Robot with sub-tasks).
    pub horizon: usize,
    /// Each action component is clipped to `[-action_bound, action_bound]`.
    pub action_bound: f32,
    /// The ego's home state, where every interaction starts.
    pub home: Vec<f32>,
    /// Size of the Oracle's view of the partner's strategy.
    pub oracle_dim: usize,
    /// Names of the per-interaction measures, in the order of [`Outcome::measures`].
    pub measures: &'static [&'static str],
}

/// What one step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The ego's state after the action.
    pub state: Vec<f32>,
    /// The step reward (the last step includes any end-of-interaction bonus or penalty).
    pub reward: f32,
    /// True after the last step of the interaction.
    pub last: bool,
}

/// What an interaction boundary reports about the interaction that just finished.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The partner that played the finished interaction.
    pub partner: u64,
    /// Values of [`EnvSpec::measures`] for the finished interaction.
    pub measures: Vec<f64>,
}

/// One environment with its simulated partner, driven the same way by every caller.
pub trait Environment: Send {
    /// Fixed facts about the environment.
    fn spec(&self) -> &EnvSpec;
    /// Starts a run: draws the first dynamics and strategy and puts the ego home.
    fn reset(&mut self, rng: &mut SeededRng);
    /// The ego's current state.
    fn state(&self) -> &[f32];
    /// Steps taken in the current interaction (0 right after a boundary).
    fn timestep(&self) -> usize;
    /// Clips `action` to the box, moves the ego and scores the new state.
    ///
    /// Panics when called after the last step without [`Environment::end_interaction`].
    fn step(&mut self, action: &[f32]) -> Step;
    /// Closes the interaction: measures, possible switch, the partner's next strategy, ego home.
    ///
    /// Panics when called before the last step.
    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome;
    /// An id for the partner's current dynamics (a counter for Circle-N).
    fn partner(&self) -> u64;
    /// The Oracle's view of the partner's current strategy (length [`EnvSpec::oracle_dim`]).
    fn oracle(&self) -> Vec<f32>;
    /// Everything about the environment that changes during a run, encoded exactly (a run's
    /// checkpoint holds it).
    fn save_state(&self) -> Vec<u8>;
    /// Puts back a state written by [`Environment::save_state`] of the same kind of
    /// environment; an error leaves the environment as it was.
    fn load_state(&mut self, bytes: &[u8]) -> Result<(), postcard::Error>;
}

/// The environments `rili simulate --env` accepts.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum EnvKind {
    /// Pursuit-evasion on a circle with four partner dynamics.
    Circle,
    /// Circle with a continuous distribution of partners (a fixed step each).
    CircleN,
    /// Circle with the four crowd-sourced out-of-distribution partners.
    CircleOod,
    /// Passing a car that may merge, with five partner dynamics.
    Driving,
    /// A reaching arm (kinematic end-effector) with three goals and four dynamics.
    Robot,
    /// The reaching arm with eight goals, three sub-tasks of ten steps and four dynamics.
    RobotSubtasks,
    /// The tag study game with simulated people (Circle rules within the allowed arc).
    Tag,
    /// The block study game with the simulated humans used for pretraining.
    Blocks,
}

impl EnvKind {
    /// All kinds, in the order of the command line help.
    pub const ALL: [EnvKind; 8] = [
        EnvKind::Circle,
        EnvKind::CircleN,
        EnvKind::CircleOod,
        EnvKind::Driving,
        EnvKind::Robot,
        EnvKind::RobotSubtasks,
        EnvKind::Tag,
        EnvKind::Blocks,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EnvKind::Circle => "circle",
            EnvKind::CircleN => "circle-n",
            EnvKind::CircleOod => "circle-ood",
            EnvKind::Driving => "driving",
            EnvKind::Robot => "robot",
            EnvKind::RobotSubtasks => "robot-subtasks",
            EnvKind::Tag => "tag",
            EnvKind::Blocks => "blocks",
        }
    }

    /// Builds the environment with its default partners.
    pub fn build(self, config: EnvConfig) -> Box<dyn Environment> {
        match self {
            EnvKind::Circle => Box::new(circle::Circle::new(config)),
            EnvKind::CircleN => Box::new(circle_n::CircleN::new(config)),
            EnvKind::CircleOod => Box::new(circle_ood::CircleOod::new(config)),
            EnvKind::Driving => Box::new(driving::Driving::new(config)),
            EnvKind::Robot => Box::new(robot::Robot::new(config)),
            EnvKind::RobotSubtasks => Box::new(robot_subtasks::RobotSubtasks::new(config)),
            EnvKind::Tag => Box::new(tag::Tag::new(config)),
            EnvKind::Blocks => Box::new(blocks::Blocks::new(config)),
        }
    }
}

impl fmt::Display for EnvKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EnvKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EnvKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown environment {s:?}"))
    }
}

/// The ego's part of an environment: a clipped, additive state and a step counter.
///
/// Environments whose ego moves by `state += clip(action)` hold one of these.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ego {
    /// Current state.
    pub state: Vec<f32>,
    /// Steps taken in the current interaction.
    pub t: usize,
    home: Vec<f32>,
    bound: f32,
    /// Steps in one interaction. Not in the encoded state (whose layout predates it): an
    /// environment with another horizon sets it again after loading.
    #[serde(skip, default = "default_horizon")]
    horizon: usize,
}

fn default_horizon() -> usize {
    HORIZON
}

impl Ego {
    /// An ego at `home` whose actions are clipped to `[-bound, bound]`, for [`HORIZON`] steps.
    pub fn new(home: &[f32], bound: f32) -> Self {
        Self::with_horizon(home, bound, HORIZON)
    }

    /// An ego at `home` whose actions are clipped to `[-bound, bound]`, for `horizon` steps.
    pub fn with_horizon(home: &[f32], bound: f32, horizon: usize) -> Self {
        Self {
            state: home.to_vec(),
            t: 0,
            home: home.to_vec(),
            bound,
            horizon,
        }
    }

    /// Steps in one interaction.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Sets the steps in one interaction (after loading a state, which does not hold them).
    pub fn set_horizon(&mut self, horizon: usize) {
        self.horizon = horizon;
    }

    /// Applies one clipped action; returns true when it was the last step of the interaction.
    pub fn apply(&mut self, action: &[f32]) -> bool {
        assert!(
            self.t < self.horizon,
            "step after the last step of an interaction: call end_interaction first"
        );
        assert_eq!(action.len(), self.state.len(), "action has the wrong size");
        for (s, a) in self.state.iter_mut().zip(action) {
            *s += clip(*a, self.bound);
        }
        self.t += 1;
        self.t == self.horizon
    }

    /// Applies one clipped action and scores the new state with `reward(state, last)`.
    pub fn step(&mut self, action: &[f32], reward: impl FnOnce(&[f32], bool) -> f32) -> Step {
        let last = self.apply(action);
        Step {
            reward: reward(&self.state, last),
            state: self.state.clone(),
            last,
        }
    }

    /// Checks that the interaction is over, as every boundary requires.
    pub fn assert_finished(&self) {
        assert_eq!(
            self.t, self.horizon,
            "end_interaction called before the last step of the interaction"
        );
    }

    /// Puts the ego back home for the next interaction.
    pub fn go_home(&mut self) {
        self.state.clone_from(&self.home);
        self.t = 0;
    }
}

/// Clips `x` to `[-bound, bound]`; NaN becomes 0 so that a broken policy cannot poison a run.
pub fn clip(x: f32, bound: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-bound, bound)
    }
}

/// Euclidean distance between two points of the same size.
pub fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f32>()
        .sqrt()
}

/// True with probability `p`; always draws exactly one number so runs stay aligned.
pub fn chance(rng: &mut SeededRng, p: f64) -> bool {
    rng.random::<f64>() < p
}

#[cfg(test)]
pub(crate) mod testing {
    //! Helpers shared by the environments' unit tests.
    use super::*;
    use rand::SeedableRng;

    /// A seeded RNG for tests.
    pub fn rng(seed: u64) -> SeededRng {
        SeededRng::seed_from_u64(seed)
    }

    /// Plays one interaction with the same action at every step; returns the total reward.
    pub fn play_constant(env: &mut dyn Environment, action: &[f32]) -> f32 {
        let mut total = 0.0;
        for _ in 0..env.spec().horizon {
            total += env.step(action).reward;
        }
        total
    }

    /// Checks the reward of a known chase: the partner at θ = π/2, i.e. (0, 1); the ego climbs
    /// 0.05 per step from (0, 0.5), so its distance after step k is 0.5 − 0.05·k and the total
    /// is −100·Σ(0.5 − 0.05k) = −225. `chase` finds the environment's [`circle::Chase`].
    pub fn known_chase_reward<E: Environment>(mut env: E, chase: fn(&mut E) -> &mut circle::Chase) {
        env.reset(&mut rng(1));
        chase(&mut env).theta = std::f32::consts::FRAC_PI_2;
        let total = play_constant(&mut env, &[0.0, 0.05]);
        assert!((total + 225.0).abs() < 1e-3, "{total}");
    }

    /// No switches and no random resets: the partner follows its rule alone.
    pub fn steady() -> EnvConfig {
        EnvConfig {
            p_switch: 0.0,
            p_reset: 0.0,
            ..EnvConfig::default()
        }
    }

    /// The tolerance of the environments' tests.
    pub const EPS: f32 = 1e-5;

    /// True when two angles are the same point of the circle, to [`EPS`] radians.
    pub fn same_angle(a: f32, b: f32) -> bool {
        let pi = std::f32::consts::PI;
        (circle::wrap(a - b + pi) - pi).abs() < EPS
    }

    /// Plays the given actions (one per step) and returns the total reward.
    pub fn play(env: &mut dyn Environment, actions: &[Vec<f32>]) -> f32 {
        assert_eq!(actions.len(), env.spec().horizon);
        actions.iter().map(|a| env.step(a).reward).sum()
    }
}
