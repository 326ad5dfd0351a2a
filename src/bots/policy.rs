//! How a simulated participant chooses: the partner rules of `spec/environments.md`.

use std::f32::consts::{PI, TAU};

use crate::rng::SeededRng;
use rand::Rng;

use crate::envs::blocks::{BlockPartner, N_BLOCKS};
use crate::envs::circle::{self, CircleDynamics};
use crate::envs::circle_ood::OodRule;
use crate::envs::tag::clamp_arc;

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
    /// One of the rules of the study's game, drawn per bot.
    Mixed,
}

/// The noise of `noisy-…` policies.
pub const NOISE: f64 = 0.2;

impl Policy {
    /// Parses a policy name.
    pub fn parse(s: &str) -> Result<Policy, String> {
        let blocks = |name: &str| match name {
            "competitive" => Some(BlockPartner::Competitive),
            "collaborative" => Some(BlockPartner::Collaborative),
            "independent" => Some(BlockPartner::Independent),
            "ends-inward" => Some(BlockPartner::EndsInward),
            "random" => Some(BlockPartner::Random),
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
            _ => {
                if let Some(b) = blocks(s) {
                    Policy::Blocks(b)
                } else if let Some(b) = s.strip_prefix("noisy-").and_then(blocks) {
                    Policy::Blocks(BlockPartner::Noisy(Box::new(b), NOISE))
                } else {
                    return Err(format!(
                        "unknown policy {s:?}: circle1-4, circle-n, new1-4 (tag); competitive, collaborative, \
                         independent, ends-inward, random, noisy-NAME (blocks); or mixed"
                    ));
                }
            }
        };
        Ok(p)
    }

    /// True when the policy plays the game `game` (`tag` or `blocks`).
    pub fn fits(&self, game: &str) -> bool {
        match self {
            Policy::Circle(_) | Policy::CircleN | Policy::Ood(_) => game == "tag",
            Policy::Blocks(_) => game == "blocks",
            Policy::Mixed => true,
        }
    }

    /// A concrete policy for one bot: `mixed` draws one of the game's rules.
    pub fn for_bot(&self, game: &str, rng: &mut SeededRng) -> Policy {
        if *self != Policy::Mixed {
            return self.clone();
        }
        if game == "tag" {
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
}

/// The next tag choice: the rule applied to where the robot ended, within the allowed arc.
pub fn next_theta(
    p: &Policy,
    mem: &mut Memory,
    robot_final: Option<[f32; 2]>,
    max_step: f32,
    rng: &mut SeededRng,
) -> f32 {
    let Some(prev) = mem.theta else {
        let t = rng.random_range(0.0..TAU);
        mem.theta = Some(t);
        return t;
    };
    let ego = robot_final.unwrap_or(circle::HOME);
    let wanted = match p {
        Policy::Circle(d) => d.next_theta(prev, &ego),
        Policy::CircleN => {
            let s = *mem
                .step
                .get_or_insert_with(|| rng.random_range(-PI / 2.0..PI / 2.0));
            prev + s
        }
        Policy::Ood(rule) => rule.next_theta(prev, &ego, rng),
        Policy::Blocks(_) | Policy::Mixed => prev,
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
            partner
                .cycle()
                .map_or_else(|| rng.random_range(0..N_BLOCKS), |c| c[0])
        }
    };
    mem.block = Some(b);
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn every_named_policy_parses_and_fits_its_game() {
        for name in ["circle1", "circle4", "circle-n", "new1", "new4"] {
            assert!(Policy::parse(name).unwrap().fits("tag"), "{name}");
        }
        for name in [
            "competitive",
            "collaborative",
            "independent",
            "ends-inward",
            "random",
            "noisy-competitive",
        ] {
            assert!(Policy::parse(name).unwrap().fits("blocks"), "{name}");
        }
        assert!(
            Policy::parse("chess")
                .unwrap_err()
                .contains("unknown policy")
        );
        assert!(!Policy::parse("circle1").unwrap().fits("blocks"));
    }

    #[test]
    fn tag_bots_stay_within_the_arc() {
        let mut rng = SeededRng::seed_from_u64(1);
        for name in ["circle1", "circle4", "circle-n", "new2", "new3", "new4"] {
            let p = Policy::parse(name).unwrap();
            let mut mem = Memory::default();
            let mut prev = next_theta(&p, &mut mem, None, PI / 2.0, &mut rng);
            for _ in 0..50 {
                let robot = [rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)];
                let t = next_theta(&p, &mut mem, Some(robot), PI / 2.0, &mut rng);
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
}
