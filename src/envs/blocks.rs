//! Blocks (study 2): the robot tries to pick the same block as the person, on a plane.

use crate::rng::SeededRng;
use rand::Rng;

use super::{Ego, EnvConfig, EnvSpec, Environment, Outcome, Step, chance, distance};

/// The number of blocks, index 0 (the person's far left) to 4 (far right).
pub const N_BLOCKS: usize = 5;
/// The robot's home: nearer the right end of the row.
pub const HOME: [f32; 2] = [0.5, 0.0];
/// Each action component is clipped to ±0.25 per step.
pub const ACTION_BOUND: f32 = 0.25;
/// The block whose choice earns the end bonus (the easiest for the arm).
pub const BONUS_BLOCK: usize = 4;
/// The order of the independent partner's cycle.
pub const INDEPENDENT_CYCLE: [usize; N_BLOCKS] = [0, 1, 2, 3, 4];
/// The order of the ends-inward partner's cycle.
pub const ENDS_INWARD_CYCLE: [usize; N_BLOCKS] = [0, 4, 1, 3, 2];
/// The reverse-order partner's cycle.
pub const REVERSE_CYCLE: [usize; N_BLOCKS] = [4, 3, 2, 1, 0];

/// The position of block `k`: (−1.0 + 0.5·k, 1.0).
pub fn block(k: usize) -> [f32; 2] {
    [-1.0 + 0.5 * k as f32, 1.0]
}

/// The step reward for an arm at `p` when the person chose block `h`: −scale per unit of
/// distance, and +scale on the last step for the block that is easiest for the arm.
pub fn reward(p: &[f32], h: usize, last: bool, scale: f32) -> f32 {
    let end = if last && h == BONUS_BLOCK { scale } else { 0.0 };
    end - scale * distance(p, &block(h))
}

/// The robot's pick: the block nearest its final position (ties go to the lower index).
pub fn pick(final_pos: &[f32]) -> usize {
    let mut best = 0;
    for k in 1..N_BLOCKS {
        if distance(final_pos, &block(k)) < distance(final_pos, &block(best)) {
            best = k;
        }
    }
    best
}

/// The block farthest from `k` along the row (ties go to the lower index).
pub fn farthest(k: usize) -> usize {
    (0..N_BLOCKS)
        .rev()
        .max_by_key(|j| j.abs_diff(k))
        .unwrap_or(0)
}

/// A simulated person choosing the next block.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum BlockPartner {
    /// Picks the block farthest from the robot's last pick.
    Competitive,
    /// Picks the robot's last pick.
    Collaborative,
    /// Cycles 0, 1, 2, 3, 4, 0, … ignoring the robot.
    Independent,
    /// Cycles 0, 4, 1, 3, 2, 0, … ignoring the robot.
    EndsInward,
    /// Picks uniformly at random.
    Random,
    /// Follows the inner partner, but with probability ε picks uniformly at random instead.
    Noisy(Box<BlockPartner>, f64),
    /// Cycles 4, 3, 2, 1, 0, 4, … ignoring the robot.
    Reverse,
    /// Alternates between two favourite blocks, ignoring the robot.
    Pair(usize, usize),
    /// Picks a favourite block unless the robot picked it last, then a second favourite.
    Avoid(usize, usize),
}

impl BlockPartner {
    /// The paper's pretraining partners, the default set of [`Blocks::new`].
    pub const PRETRAINING: [BlockPartner; 3] =
        [Self::Competitive, Self::Collaborative, Self::Independent];

    /// Every partner without noise.
    pub const ALL: [BlockPartner; 5] = [
        Self::Competitive,
        Self::Collaborative,
        Self::Independent,
        Self::EndsInward,
        Self::Random,
    ];

    /// Draws one of [`BlockPartner::ALL`] uniformly.
    pub fn random(rng: &mut SeededRng) -> Self {
        Self::ALL[rng.random_range(0..Self::ALL.len())].clone()
    }

    /// The id reported as the partner: 0 to 4 in the order of [`BlockPartner::ALL`];
    /// a noisy partner is 10 + its inner partner's id (ε is not part of the id).
    pub fn id(&self) -> u64 {
        match self {
            Self::Competitive => 0,
            Self::Collaborative => 1,
            Self::Independent => 2,
            Self::EndsInward => 3,
            Self::Random => 4,
            Self::Reverse => 5,
            Self::Pair(..) => 6,
            Self::Avoid(..) => 7,
            Self::Noisy(inner, _) => 10 + inner.id(),
        }
    }

    /// The cycle this partner follows, if it follows one.
    pub fn cycle(&self) -> Option<&'static [usize; N_BLOCKS]> {
        match self {
            Self::Independent => Some(&INDEPENDENT_CYCLE),
            Self::EndsInward => Some(&ENDS_INWARD_CYCLE),
            Self::Reverse => Some(&REVERSE_CYCLE),
            Self::Noisy(inner, _) => inner.cycle(),
            Self::Competitive
            | Self::Collaborative
            | Self::Random
            | Self::Pair(..)
            | Self::Avoid(..) => None,
        }
    }

    /// Where a cycling partner whose last pick was `block` stands in its cycle (0 otherwise).
    pub fn position_of(&self, block: usize) -> usize {
        self.cycle()
            .and_then(|c| c.iter().position(|&b| b == block))
            .unwrap_or(0)
    }

    /// The next block, given the robot's last pick.
    ///
    /// `position` is the partner's own place in its cycle (unused by the others); it advances
    /// even when a noisy partner picks at random, so the cycle goes on underneath the noise.
    pub fn next_block(
        &self,
        position: &mut usize,
        robot_pick: usize,
        rng: &mut SeededRng,
    ) -> usize {
        match self {
            Self::Competitive => farthest(robot_pick),
            Self::Collaborative => robot_pick,
            Self::Independent | Self::EndsInward | Self::Reverse => {
                let cycle = self.cycle().unwrap_or(&INDEPENDENT_CYCLE);
                *position = (*position + 1) % N_BLOCKS;
                cycle[*position]
            }
            Self::Pair(a, b) => {
                *position = (*position + 1) % 2;
                [*a, *b][*position]
            }
            Self::Avoid(first, second) => {
                if robot_pick == *first {
                    *second
                } else {
                    *first
                }
            }
            Self::Random => rng.random_range(0..N_BLOCKS),
            Self::Noisy(inner, epsilon) => {
                let rule = inner.next_block(position, robot_pick, rng);
                if chance(rng, *epsilon) {
                    rng.random_range(0..N_BLOCKS)
                } else {
                    rule
                }
            }
        }
    }
}

/// The Blocks environment.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Blocks {
    #[serde(skip)]
    spec: EnvSpec,
    config: EnvConfig,
    ego: Ego,
    partners: Vec<BlockPartner>,
    /// Each partner's own place in its cycle (see [`BlockPartner::next_block`]).
    positions: Vec<usize>,
    /// The person's block h for the current interaction.
    pub human_block: usize,
    /// The index of the current partner in [`Blocks::partners`].
    pub current: usize,
}

impl Blocks {
    /// Blocks with the paper's three pretraining partners; call [`Environment::reset`] first.
    pub fn new(config: EnvConfig) -> Self {
        Self::with_partners(config, BlockPartner::PRETRAINING.to_vec())
    }

    /// Blocks whose partner switches among `partners` with `config.p_switch`.
    ///
    /// Panics when `partners` is empty.
    pub fn with_partners(config: EnvConfig, partners: Vec<BlockPartner>) -> Self {
        assert!(!partners.is_empty(), "Blocks needs at least one partner");
        Self {
            spec: EnvSpec {
                name: "blocks",
                state_dim: 2,
                action_dim: 2,
                horizon: super::HORIZON,
                action_bound: ACTION_BOUND,
                home: HOME.to_vec(),
                oracle_dim: 2,
                measures: &["robot_block", "human_block", "match"],
            },
            config,
            ego: Ego::new(&HOME, ACTION_BOUND),
            positions: vec![0; partners.len()],
            partners,
            human_block: 0,
            current: 0,
        }
    }

    /// The set of partners this environment switches among.
    pub fn partners(&self) -> &[BlockPartner] {
        &self.partners
    }
}

impl Environment for Blocks {
    serde_state!();
    ego_env!(ego);

    fn reset(&mut self, rng: &mut SeededRng) {
        self.current = rng.random_range(0..self.partners.len());
        self.human_block = rng.random_range(0..N_BLOCKS);
        // Every cycling partner starts as if its last pick were the first block.
        for (position, partner) in self.positions.iter_mut().zip(&self.partners) {
            *position = partner.position_of(self.human_block);
        }
        self.ego.go_home();
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let (h, scale) = (self.human_block, self.config.reward_scale);
        self.ego.step(action, |s, last| reward(s, h, last, scale))
    }

    fn end_interaction(&mut self, rng: &mut SeededRng) -> Outcome {
        self.ego.assert_finished();
        let robot = pick(&self.ego.state);
        let outcome = Outcome {
            partner: self.partner(),
            measures: vec![
                robot as f64,
                self.human_block as f64,
                f64::from(u8::from(robot == self.human_block)),
            ],
        };
        if chance(rng, self.config.p_switch) {
            self.current = rng.random_range(0..self.partners.len());
        }
        let i = self.current;
        self.human_block = self.partners[i].next_block(&mut self.positions[i], robot, rng);
        self.ego.go_home();
        outcome
    }

    fn partner(&self) -> u64 {
        self.partners[self.current].id()
    }

    fn oracle(&self) -> Vec<f32> {
        block(self.human_block).to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::testing::{play_constant, rng, steady};

    /// Constant actions whose ten steps from (0.5, 0) end on block k.
    const TO_BLOCK: [[f32; 2]; N_BLOCKS] = [
        [-0.15, 0.1],
        [-0.1, 0.1],
        [-0.05, 0.1],
        [0.0, 0.1],
        [0.05, 0.1],
    ];

    fn env_with(partners: Vec<BlockPartner>, human_block: usize) -> (Blocks, SeededRng) {
        let mut env = Blocks::with_partners(steady(), partners);
        let mut r = rng(3);
        env.reset(&mut r);
        env.current = 0;
        env.human_block = human_block;
        env.positions[0] = env.partners[0].position_of(human_block);
        (env, r)
    }

    /// The person's blocks over `n` interactions while the robot always ends on `robot`.
    fn picks(partner: BlockPartner, first: usize, robot: usize, n: usize) -> Vec<usize> {
        let (mut env, mut r) = env_with(vec![partner], first);
        (0..n)
            .map(|_| {
                play_constant(&mut env, &TO_BLOCK[robot]);
                env.end_interaction(&mut r);
                env.human_block
            })
            .collect()
    }

    #[test]
    fn competitive_picks_the_block_farthest_from_the_robot() {
        assert_eq!(picks(BlockPartner::Competitive, 2, 0, 1), [4]);
        assert_eq!(picks(BlockPartner::Competitive, 2, 1, 1), [4]);
        assert_eq!(picks(BlockPartner::Competitive, 2, 3, 1), [0]);
        assert_eq!(picks(BlockPartner::Competitive, 2, 4, 1), [0]);
        // From the middle both ends are as far: the lower index wins.
        assert_eq!(picks(BlockPartner::Competitive, 0, 2, 1), [0]);
    }

    #[test]
    fn collaborative_picks_the_robots_block() {
        for robot in 0..N_BLOCKS {
            assert_eq!(picks(BlockPartner::Collaborative, 0, robot, 1), [robot]);
        }
    }

    #[test]
    fn independent_cycles_through_the_blocks_ignoring_the_robot() {
        assert_eq!(
            picks(BlockPartner::Independent, 3, 0, 6),
            [4, 0, 1, 2, 3, 4]
        );
        assert_eq!(
            picks(BlockPartner::Independent, 3, 4, 6),
            [4, 0, 1, 2, 3, 4]
        );
    }

    #[test]
    fn ends_inward_cycles_from_the_ends_to_the_middle() {
        assert_eq!(picks(BlockPartner::EndsInward, 0, 3, 6), [4, 1, 3, 2, 0, 4]);
    }

    #[test]
    fn random_picks_every_block_about_equally() {
        let mut counts = [0; N_BLOCKS];
        for b in picks(BlockPartner::Random, 0, 3, 5000) {
            counts[b] += 1;
        }
        // Each count is Binomial(5000, 0.2): mean 1000, standard deviation ≈ 28.3.
        assert!(
            counts.iter().all(|c| (c - 1000i32).abs() < 120),
            "{counts:?}"
        );
    }

    #[test]
    fn a_noisy_partner_follows_its_rule_unless_the_noise_strikes() {
        let quiet = BlockPartner::Noisy(Box::new(BlockPartner::Collaborative), 0.0);
        assert!(picks(quiet, 0, 2, 100).iter().all(|&b| b == 2));
        let loud = BlockPartner::Noisy(Box::new(BlockPartner::Collaborative), 0.5);
        let agree = picks(loud, 0, 2, 2000).iter().filter(|&&b| b == 2).count();
        // Agrees with probability 0.5 + 0.5·0.2 = 0.6.
        assert!(
            (agree as f64 - 1200.0).abs() < 4.0 * 480f64.sqrt(),
            "{agree}"
        );
    }

    #[test]
    fn cycling_partners_keep_their_own_place_in_the_cycle() {
        let partners = vec![BlockPartner::Independent, BlockPartner::Collaborative];
        let (mut env, mut r) = env_with(partners, 0);
        env.positions[1] = 0;
        play_constant(&mut env, &TO_BLOCK[3]);
        env.end_interaction(&mut r);
        assert_eq!(env.human_block, 1);
        env.current = 1;
        play_constant(&mut env, &TO_BLOCK[3]);
        env.end_interaction(&mut r);
        assert_eq!(env.human_block, 3);
        env.current = 0;
        play_constant(&mut env, &TO_BLOCK[3]);
        env.end_interaction(&mut r);
        assert_eq!(
            env.human_block, 2,
            "independent goes on from its own last pick"
        );
    }

    #[test]
    fn the_pick_is_the_nearest_block_with_ties_to_the_lower_index() {
        assert_eq!(pick(&HOME), 3);
        assert_eq!(pick(&[-3.0, 0.0]), 0);
        assert_eq!(pick(&[3.0, 5.0]), 4);
        assert_eq!(pick(&[-0.75, 1.0]), 0);
        assert_eq!(pick(&[0.25, 0.0]), 2);
        for (k, action) in TO_BLOCK.iter().enumerate() {
            let end = [HOME[0] + 10.0 * action[0], HOME[1] + 10.0 * action[1]];
            assert_eq!(pick(&end), k);
        }
    }

    #[test]
    fn reward_of_a_known_trajectory() {
        // Block 3 is at (0.5, 1.0), straight ahead: climbing 0.1 per step leaves 1 − 0.1k after
        // step k, so the total is −100·Σ(1 − 0.1k) = −450. Staying home with block 4 at (1, 1)
        // costs −100·√1.25 per step and earns the +100 bonus: −1000·√1.25 + 100 ≈ −1018.03.
        let (mut env, _) = env_with(BlockPartner::PRETRAINING.to_vec(), 3);
        let total = play_constant(&mut env, &[0.0, 0.1]);
        assert!((total + 450.0).abs() < 1e-2, "{total}");
        let (mut env, _) = env_with(BlockPartner::PRETRAINING.to_vec(), 4);
        let total = play_constant(&mut env, &[0.0, 0.0]);
        assert!(
            (total - (100.0 - 1000.0 * 1.25f32.sqrt())).abs() < 1e-2,
            "{total}"
        );
    }

    #[test]
    fn the_measures_are_both_blocks_and_whether_they_match() {
        let (mut env, mut r) = env_with(vec![BlockPartner::Competitive], 1);
        play_constant(&mut env, &TO_BLOCK[1]);
        assert_eq!(env.end_interaction(&mut r).measures, vec![1.0, 1.0, 1.0]);
        // The competitive partner now holds block 4; the robot ends on block 0.
        play_constant(&mut env, &TO_BLOCK[0]);
        let outcome = env.end_interaction(&mut r);
        assert_eq!(outcome.measures, vec![0.0, 4.0, 0.0]);
        assert_eq!(outcome.partner, BlockPartner::Competitive.id());
    }

    #[test]
    fn the_oracle_sees_the_persons_block() {
        let (env, _) = env_with(BlockPartner::PRETRAINING.to_vec(), 0);
        assert_eq!(env.oracle(), vec![-1.0, 1.0]);
    }

    #[test]
    fn the_default_partners_are_the_three_pretraining_ones() {
        let env = Blocks::new(EnvConfig::default());
        assert_eq!(env.partners(), BlockPartner::PRETRAINING);
        let noisy = BlockPartner::Noisy(Box::new(BlockPartner::Independent), 0.1);
        assert_eq!(noisy.id(), 12);
    }
}
