//! How a simulated participant chooses: the partner rules of `spec/environments.md`.

use std::f32::consts::{PI, TAU};
use std::fmt;

use crate::rng::SeededRng;
use rand::Rng;

use crate::envs::blocks::{BlockPartner, N_BLOCKS};
use crate::envs::circle::{self, CircleDynamics};
use crate::envs::circle_ood::OodRule;
use crate::envs::tag::clamp_arc;
use crate::study::Game;

/// How a tag evader like the paper's players hides: adversarial rules of its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Evader {
    /// Hides on the allowed arc as far as it can from where the robot ended last time.
    Away,
    /// Keeps one strategy of [`STRATEGIES`] until caught [`CAUGHT_LIMIT`] times with it, then
    /// switches to another one.
    Stubborn,
}

/// The strategies a stubborn evader keeps: steps along the circle (counter-clockwise
/// positive), staying put, and running away from the robot (`None`).
pub const STRATEGIES: [Option<f32>; 6] = [
    Some(PI / 4.0),
    Some(-PI / 4.0),
    Some(PI / 2.0),
    Some(-PI / 2.0),
    Some(0.0),
    None,
];

/// Times a stubborn evader is caught with one strategy before it changes it.
pub const CAUGHT_LIMIT: u32 = 3;

/// Standard deviation of the hiding angle of `noisy-…` evaders, radians.
pub const EVADER_NOISE: f32 = 0.3;

/// The slips of people's block rules: a share drawn per bot in this range picks at random.
pub const SLIPS: std::ops::Range<f64> = 0.10..0.20;

/// A bot's rule, as named on the command line.
#[derive(Clone, Debug, PartialEq)]
pub enum Policy {
    /// Tag: one of the four Circle dynamics (`circle1` … `circle4`).
    Circle(CircleDynamics),
    /// Tag: a Circle-N partner, a fixed step drawn once per bot (`circle-n`).
    CircleN,
    /// Tag: a crowd-sourced out-of-distribution rule (`new1` … `new4`).
    Ood(OodRule),
    /// Blocks: `competitive`, `collaborative`, `independent`, `ends-inward`, `random`, or
    /// `noisy-NAME` (NAME with a 20% chance of a random pick).
    Blocks(BlockPartner),
    /// Tag: an adversarial evader (`away`, `stubborn`), with Gaussian noise on its hiding angle
    /// (`noisy-away`, `noisy-stubborn`).
    Evader(Evader, bool),
    /// One of the rules of the study's game, drawn per bot.
    Mixed,
    /// A population like the paper's people, drawn per bot: tag, adversarial evaders (half of
    /// them noisy); blocks, one persistent personal rule each, with 10–20% slips.
    People,
}

/// The noise of `noisy-…` policies.
pub const NOISE: f64 = 0.2;

impl Policy {
    /// Parses a policy name.
    pub fn parse(s: &str) -> Result<Policy, String> {
        let blocks = |name: &str| match name {
            "competitive" => Some(BlockPartner::Competitive),
            "collaborative" | "copy-robot" => Some(BlockPartner::Collaborative),
            "independent" | "in-order" => Some(BlockPartner::Independent),
            "ends-inward" => Some(BlockPartner::EndsInward),
            "random" => Some(BlockPartner::Random),
            "reverse-order" => Some(BlockPartner::Reverse),
            // A fixed choice for the named rule; `people` draws the blocks per bot.
            "favourite-pair" => Some(BlockPartner::Pair(1, 3)),
            "avoid-robot" => Some(BlockPartner::Avoid(2, 0)),
            _ => None,
        };
        let p = match s {
            "circle1" | "circle2" | "circle3" | "circle4" => {
                Policy::Circle(CircleDynamics::ALL[s[6..].parse::<usize>().expect("a digit") - 1])
            }
            "new1" | "new2" | "new3" | "new4" => {
                Policy::Ood(OodRule::ALL[s[3..].parse::<usize>().expect("a digit") - 1])
            }
            "circle-n" => Policy::CircleN,
            "mixed" => Policy::Mixed,
            "people" => Policy::People,
            "away" => Policy::Evader(Evader::Away, false),
            "stubborn" => Policy::Evader(Evader::Stubborn, false),
            "noisy-away" => Policy::Evader(Evader::Away, true),
            "noisy-stubborn" => Policy::Evader(Evader::Stubborn, true),
            _ => {
                if let Some(b) = blocks(s) {
                    Policy::Blocks(b)
                } else if let Some(b) = s.strip_prefix("noisy-").and_then(blocks) {
                    Policy::Blocks(BlockPartner::Noisy(Box::new(b), NOISE))
                } else {
                    return Err(format!(
                        "unknown policy {s:?}: circle1-4, circle-n, new1-4, away, stubborn, noisy-away, \
                         noisy-stubborn (tag); competitive, collaborative (copy-robot), independent \
                         (in-order), reverse-order, favourite-pair, avoid-robot, ends-inward, random, \
                         noisy-NAME (blocks); mixed or people (either)"
                    ));
                }
            }
        };
        Ok(p)
    }

    /// True when the policy plays the game `game`.
    pub fn fits(&self, game: Game) -> bool {
        match self {
            Policy::Circle(_) | Policy::CircleN | Policy::Ood(_) | Policy::Evader(..) => {
                game == Game::Tag
            }
            Policy::Blocks(_) => game == Game::Blocks,
            Policy::Mixed | Policy::People => true,
        }
    }

    /// A concrete policy for one bot: `mixed` draws one of the game's rules.
    pub fn for_bot(&self, game: Game, rng: &mut SeededRng) -> Policy {
        if *self == Policy::People {
            return people(game, rng);
        }
        if *self != Policy::Mixed {
            return self.clone();
        }
        if game == Game::Tag {
            match rng.random_range(0..9) {
                i @ 0..4 => Policy::Circle(CircleDynamics::ALL[i]),
                4 => Policy::CircleN,
                i => Policy::Ood(OodRule::ALL[i - 5]),
            }
        } else {
            let base = [
                BlockPartner::Competitive,
                BlockPartner::Collaborative,
                BlockPartner::Independent,
                BlockPartner::EndsInward,
                BlockPartner::Random,
            ][rng.random_range(0..5)]
            .clone();
            if rng.random_bool(0.3) {
                Policy::Blocks(BlockPartner::Noisy(Box::new(base), NOISE))
            } else {
                Policy::Blocks(base)
            }
        }
    }
}

/// The rule in the words of `--policy` (`favourite-pair 4 1 with 15% slips`): blocks numbered
/// 1–5 as the participants' page numbers them.
impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Policy::Circle(d) => write!(f, "circle{}", d.id() + 1),
            Policy::CircleN => f.write_str("circle-n"),
            Policy::Ood(r) => write!(f, "new{}", r.id() + 1),
            Policy::Blocks(p) => write_block_rule(f, p),
            Policy::Evader(kind, noisy) => {
                let kind = match kind {
                    Evader::Away => "away",
                    Evader::Stubborn => "stubborn",
                };
                write!(f, "{}{kind}", if *noisy { "noisy-" } else { "" })
            }
            Policy::Mixed => f.write_str("mixed"),
            Policy::People => f.write_str("people"),
        }
    }
}

fn write_block_rule(f: &mut fmt::Formatter<'_>, p: &BlockPartner) -> fmt::Result {
    match p {
        BlockPartner::Competitive => f.write_str("competitive"),
        BlockPartner::Collaborative => f.write_str("copy-robot"),
        BlockPartner::Independent => f.write_str("in-order"),
        BlockPartner::EndsInward => f.write_str("ends-inward"),
        BlockPartner::Random => f.write_str("random"),
        BlockPartner::Reverse => f.write_str("reverse-order"),
        BlockPartner::Pair(a, b) => write!(f, "favourite-pair {} {}", a + 1, b + 1),
        BlockPartner::Avoid(a, b) => write!(f, "avoid-robot {} else {}", a + 1, b + 1),
        BlockPartner::Noisy(inner, slips) => {
            write_block_rule(f, inner)?;
            write!(f, " with {:.0}% slips", slips * 100.0)
        }
    }
}

/// One of the paper-like people of [`Policy::People`].
fn people(game: Game, rng: &mut SeededRng) -> Policy {
    if game == Game::Tag {
        let kind = [Evader::Away, Evader::Stubborn][rng.random_range(0..2)];
        return Policy::Evader(kind, rng.random_bool(0.5));
    }
    let two = |rng: &mut SeededRng| {
        let a = rng.random_range(0..N_BLOCKS);
        let b = (a + rng.random_range(1..N_BLOCKS)) % N_BLOCKS;
        (a, b)
    };
    let rule = match rng.random_range(0..5) {
        0 => BlockPartner::Independent,
        1 => BlockPartner::Reverse,
        2 => {
            let (a, b) = two(rng);
            BlockPartner::Pair(a, b)
        }
        3 => BlockPartner::Collaborative,
        _ => {
            let (a, b) = two(rng);
            BlockPartner::Avoid(a, b)
        }
    };
    Policy::Blocks(BlockPartner::Noisy(Box::new(rule), rng.random_range(SLIPS)))
}

/// A bot's memory between interactions of a block.
#[derive(Clone, Debug, Default)]
pub struct Memory {
    /// Tag: the last hiding place.
    pub theta: Option<f32>,
    /// Tag: the Circle-N step of this bot.
    pub step: Option<f32>,
    /// Blocks: the place in a cycle.
    pub position: usize,
    /// Blocks: the last block picked.
    pub block: Option<usize>,
    /// Tag, stubborn evaders: the strategy kept (an index into [`STRATEGIES`]).
    pub strategy: Option<usize>,
    /// Tag, stubborn evaders: times caught with the strategy kept.
    pub caught: u32,
}

/// The next tag choice: the rule applied to where the robot ended (and whether it caught the
/// bot), within the allowed arc.
pub fn next_theta(
    p: &Policy,
    mem: &mut Memory,
    robot_final: Option<[f32; 2]>,
    caught: bool,
    max_step: f32,
    rng: &mut SeededRng,
) -> f32 {
    let Some(prev) = mem.theta else {
        let t = rng.random_range(0.0..TAU);
        mem.theta = Some(t);
        return t;
    };
    let ego = robot_final.unwrap_or(circle::HOME);
    let away = circle::angle_of(&ego) + PI;
    let wanted = match p {
        Policy::Evader(kind, noisy) => {
            let planned = match kind {
                Evader::Away => away,
                Evader::Stubborn => {
                    let k = *mem
                        .strategy
                        .get_or_insert_with(|| rng.random_range(0..STRATEGIES.len()));
                    let k = if caught {
                        mem.caught += 1;
                        if mem.caught >= CAUGHT_LIMIT {
                            mem.caught = 0;
                            let other =
                                (k + rng.random_range(1..STRATEGIES.len())) % STRATEGIES.len();
                            mem.strategy = Some(other);
                            other
                        } else {
                            k
                        }
                    } else {
                        k
                    };
                    STRATEGIES[k].map_or(away, |step| prev + step)
                }
            };
            if *noisy {
                let n: f32 = rng.sample(rand_distr::StandardNormal);
                planned + EVADER_NOISE * n
            } else {
                planned
            }
        }
        Policy::Circle(d) => d.next_theta(prev, &ego),
        Policy::CircleN => {
            let s = *mem
                .step
                .get_or_insert_with(|| rng.random_range(-PI / 2.0..PI / 2.0));
            prev + s
        }
        Policy::Ood(rule) => rule.next_theta(prev, &ego, rng),
        Policy::Blocks(_) | Policy::Mixed | Policy::People => prev,
    };
    let t = circle::wrap(clamp_arc(prev, circle::wrap(wanted), max_step));
    mem.theta = Some(t);
    t
}

/// The next blocks choice, given the robot's last pick.
pub fn next_block(
    p: &Policy,
    mem: &mut Memory,
    robot_pick: Option<usize>,
    rng: &mut SeededRng,
) -> usize {
    let Policy::Blocks(partner) = p else {
        return rng.random_range(0..N_BLOCKS);
    };
    let b = match (mem.block, robot_pick) {
        (Some(_), Some(pick)) => partner.next_block(&mut mem.position, pick, rng),
        _ => {
            mem.position = 0;
            first_block(partner, rng)
        }
    };
    mem.block = Some(b);
    b
}

/// A rule's first pick of a block, before the robot has picked.
fn first_block(partner: &BlockPartner, rng: &mut SeededRng) -> usize {
    match partner {
        BlockPartner::Pair(a, _) | BlockPartner::Avoid(a, _) => *a,
        BlockPartner::Noisy(inner, _) => first_block(inner, rng),
        p => p
            .cycle()
            .map_or_else(|| rng.random_range(0..N_BLOCKS), |c| c[0]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn every_named_policy_parses_and_fits_its_game() {
        for name in [
            "circle1",
            "circle4",
            "circle-n",
            "new1",
            "new4",
            "away",
            "stubborn",
            "noisy-away",
            "noisy-stubborn",
        ] {
            assert!(Policy::parse(name).unwrap().fits(Game::Tag), "{name}");
        }
        for name in [
            "in-order",
            "reverse-order",
            "favourite-pair",
            "copy-robot",
            "avoid-robot",
        ] {
            assert!(Policy::parse(name).unwrap().fits(Game::Blocks), "{name}");
        }
        assert!(Policy::parse("people").unwrap().fits(Game::Tag));
        for name in [
            "competitive",
            "collaborative",
            "independent",
            "ends-inward",
            "random",
            "noisy-competitive",
        ] {
            assert!(Policy::parse(name).unwrap().fits(Game::Blocks), "{name}");
        }
        assert!(
            Policy::parse("chess")
                .unwrap_err()
                .contains("unknown policy")
        );
        assert!(!Policy::parse("circle1").unwrap().fits(Game::Blocks));
    }

    #[test]
    fn a_rule_is_named_in_the_words_of_policy_with_blocks_numbered_from_one() {
        // A rule without parameters reads as its command-line name.
        for name in [
            "circle1",
            "circle4",
            "circle-n",
            "new3",
            "away",
            "noisy-stubborn",
            "competitive",
            "copy-robot",
            "in-order",
            "ends-inward",
            "random",
            "reverse-order",
            "mixed",
            "people",
        ] {
            assert_eq!(Policy::parse(name).unwrap().to_string(), name);
        }
        assert_eq!(
            Policy::parse("collaborative").unwrap().to_string(),
            "copy-robot"
        );
        assert_eq!(
            Policy::parse("noisy-independent").unwrap().to_string(),
            "in-order with 20% slips"
        );
        // Blocks 0 and 4 in code are the page's 1 and 5.
        let pair = Policy::Blocks(BlockPartner::Noisy(
            Box::new(BlockPartner::Pair(0, 4)),
            0.149,
        ));
        assert_eq!(pair.to_string(), "favourite-pair 1 5 with 15% slips");
        assert_eq!(
            Policy::parse("avoid-robot").unwrap().to_string(),
            "avoid-robot 3 else 1"
        );
    }

    #[test]
    fn tag_bots_stay_within_the_arc() {
        let mut rng = SeededRng::seed_from_u64(1);
        for name in [
            "circle1",
            "circle4",
            "circle-n",
            "new2",
            "new3",
            "new4",
            "away",
            "noisy-stubborn",
        ] {
            let p = Policy::parse(name).unwrap();
            let mut mem = Memory::default();
            let mut prev = next_theta(&p, &mut mem, None, false, PI / 2.0, &mut rng);
            for _ in 0..50 {
                let robot = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
                let t = next_theta(&p, &mut mem, Some(robot), false, PI / 2.0, &mut rng);
                assert!(
                    crate::study::game::arc(prev, t) <= PI / 2.0 + 1e-4,
                    "{name}"
                );
                prev = t;
            }
        }
    }

    #[test]
    fn a_collaborative_bot_follows_the_robot() {
        let p = Policy::parse("collaborative").unwrap();
        let mut mem = Memory::default();
        let mut rng = SeededRng::seed_from_u64(1);
        next_block(&p, &mut mem, None, &mut rng);
        assert_eq!(next_block(&p, &mut mem, Some(3), &mut rng), 3);
        let c = Policy::parse("competitive").unwrap();
        assert_eq!(next_block(&c, &mut mem, Some(0), &mut rng), 4);
    }

    /// Plays `n` tag rounds against a robot that always ends at `robot`, catching when asked.
    fn evade(name: &str, robot: [f32; 2], caught: &dyn Fn(usize) -> bool, n: usize) -> Vec<f32> {
        let p = Policy::parse(name).unwrap();
        let mut mem = Memory::default();
        let mut rng = SeededRng::seed_from_u64(4);
        let mut out = vec![next_theta(&p, &mut mem, None, false, PI, &mut rng)];
        for i in 0..n {
            out.push(next_theta(
                &p,
                &mut mem,
                Some(robot),
                caught(i),
                PI,
                &mut rng,
            ));
        }
        out
    }

    #[test]
    fn an_away_evader_hides_opposite_the_robots_last_place() {
        // The robot ends at (0, 1): the far side of the circle is θ = 3π/2.
        for t in &evade("away", [0.0, 1.0], &|_| false, 5)[1..] {
            assert!((t - 3.0 * PI / 2.0).abs() < 1e-4, "{t}");
        }
        // Noisy, it scatters around that place.
        let noisy = evade("noisy-away", [0.0, 1.0], &|_| false, 400);
        let off: Vec<f32> = noisy[1..].iter().map(|t| t - 3.0 * PI / 2.0).collect();
        let mean = off.iter().sum::<f32>() / off.len() as f32;
        let sd = (off.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / off.len() as f32).sqrt();
        assert!(
            mean.abs() < 0.05 && (sd - EVADER_NOISE).abs() < 0.05,
            "{mean} {sd}"
        );
    }

    #[test]
    fn a_stubborn_evader_keeps_its_strategy_until_caught_three_times() {
        let p = Policy::parse("stubborn").unwrap();
        let mut mem = Memory::default();
        let mut rng = SeededRng::seed_from_u64(9);
        next_theta(&p, &mut mem, None, false, PI, &mut rng);
        next_theta(&p, &mut mem, Some([0.5, 0.0]), false, PI, &mut rng);
        let first = mem.strategy.unwrap();
        for _ in 0..10 {
            next_theta(&p, &mut mem, Some([0.5, 0.0]), false, PI, &mut rng);
            assert_eq!(mem.strategy, Some(first), "not caught: no change");
        }
        for k in 1..CAUGHT_LIMIT {
            next_theta(&p, &mut mem, Some([0.5, 0.0]), true, PI, &mut rng);
            assert_eq!((mem.strategy, mem.caught), (Some(first), k));
        }
        next_theta(&p, &mut mem, Some([0.5, 0.0]), true, PI, &mut rng);
        assert_ne!(
            mem.strategy,
            Some(first),
            "caught three times: a new strategy"
        );
        assert_eq!(mem.caught, 0);
    }

    #[test]
    fn persistent_block_rules_follow_their_rule_and_people_slip_now_and_then() {
        let run = |name: &str, robot: usize| -> Vec<usize> {
            let p = Policy::parse(name).unwrap();
            let mut mem = Memory::default();
            let mut rng = SeededRng::seed_from_u64(2);
            let mut out = vec![next_block(&p, &mut mem, None, &mut rng)];
            for _ in 0..6 {
                out.push(next_block(&p, &mut mem, Some(robot), &mut rng));
            }
            out
        };
        assert_eq!(run("in-order", 0), [0, 1, 2, 3, 4, 0, 1]);
        assert_eq!(run("reverse-order", 0), [4, 3, 2, 1, 0, 4, 3]);
        assert_eq!(run("favourite-pair", 0), [1, 3, 1, 3, 1, 3, 1]);
        assert_eq!(run("copy-robot", 4)[1..], [4; 6]);
        // The favourite block (2) unless the robot took it, then the second favourite (0).
        assert_eq!(run("avoid-robot", 1)[1..], [2; 6]);
        assert_eq!(run("avoid-robot", 2)[1..], [0; 6]);

        let mut rng = SeededRng::seed_from_u64(5);
        for _ in 0..50 {
            let Policy::Blocks(BlockPartner::Noisy(rule, slips)) =
                Policy::People.for_bot(Game::Blocks, &mut rng)
            else {
                panic!("people's block rules slip");
            };
            assert!(SLIPS.contains(&slips), "{slips}");
            if let BlockPartner::Pair(a, b) | BlockPartner::Avoid(a, b) = *rule {
                assert_ne!(a, b);
            }
        }
        assert!(matches!(
            Policy::People.for_bot(Game::Tag, &mut rng),
            Policy::Evader(..)
        ));
    }
}
