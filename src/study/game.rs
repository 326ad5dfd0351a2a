//! The two study games: what a choice is, what the robot's plan scores against it.

use std::f32::consts::TAU;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::agents::{Interaction, Plan};
use crate::envs::{DEFAULT_REWARD_SCALE, HORIZON, blocks, circle, clip, tag};

/// The game of a study.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum, sqlx::Type,
)]
#[serde(rename_all = "lowercase")]
#[sqlx(rename_all = "lowercase")]
pub enum Game {
    /// Study 1: the participant hides on a circle, the robot tries to catch them.
    Tag,
    /// Study 2: the participant picks a block, the robot tries to pick the same one.
    Blocks,
}

/// A participant's choice for one interaction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Choice {
    /// Tag: the hiding angle, radians.
    Theta(f32),
    /// Blocks: the block index, 0 (far left) to 4 (far right).
    Block(usize),
}

impl Choice {
    /// The number stored in the `choice` column.
    pub fn value(self) -> f64 {
        match self {
            Choice::Theta(t) => t as f64,
            Choice::Block(b) => b as f64,
        }
    }
}

/// Why a choice is refused.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum ChoiceError {
    /// A tag choice without a finite θ.
    #[error("theta must be a finite number of radians")]
    NotFinite,
    /// A blocks choice outside 0–4.
    #[error("block_index must be 0, 1, 2, 3 or 4, not {0}")]
    NoSuchBlock(i64),
    /// A move longer than the allowed arc.
    #[error("theta moves {moved:.3} rad from your last hiding place; at most {max:.3} is allowed")]
    TooFar {
        /// The arc asked for.
        moved: f32,
        /// The arc allowed.
        max: f32,
    },
    /// The wrong kind of choice for the game.
    #[error("this is a {0} study: send {1}")]
    WrongGame(Game, &'static str),
}

/// The robot's plan scored against a choice.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scored {
    /// The 10 step rewards.
    pub rewards: Vec<f32>,
    /// Their total.
    pub reward: f32,
    /// Tag: final distance between robot and participant.
    pub distance: Option<f32>,
    /// Tag: distance below 0.5.
    pub caught: Option<bool>,
    /// Tag: the participant hid on the upper half.
    pub upper_half: Option<bool>,
    /// Blocks: the block nearest the robot's final position.
    pub robot_block: Option<usize>,
    /// Blocks: the participant's block.
    pub human_block: Option<usize>,
    /// Blocks: the two are the same.
    pub matched: Option<bool>,
}

impl Game {
    /// The name used in the database and the API.
    pub fn name(self) -> &'static str {
        match self {
            Game::Tag => "tag",
            Game::Blocks => "blocks",
        }
    }

    /// The environment the agents of this game are built for.
    pub fn env(self) -> crate::envs::EnvKind {
        match self {
            Game::Tag => crate::envs::EnvKind::Tag,
            Game::Blocks => crate::envs::EnvKind::Blocks,
        }
    }

    fn bound(self) -> f32 {
        match self {
            Game::Tag => circle::ACTION_BOUND,
            Game::Blocks => blocks::ACTION_BOUND,
        }
    }

    /// The robot's own motion: `state + clip(action)`.
    pub fn transition(self, state: &[f32], action: &[f32]) -> Vec<f32> {
        let b = self.bound();
        state
            .iter()
            .zip(action)
            .map(|(s, a)| s + clip(*a, b))
            .collect()
    }

    /// The scripted robot of the practice interactions: it walks straight ahead, the same
    /// every time (tag: up towards the top of the circle; blocks: towards the middle block).
    pub fn scripted_plan(self) -> Plan {
        let (home, step): (Vec<f32>, [f32; 2]) = match self {
            Game::Tag => (circle::HOME.to_vec(), [0.0, 0.05]),
            Game::Blocks => (blocks::HOME.to_vec(), [-0.05, 0.1]),
        };
        let mut states = home.clone();
        let mut state = home;
        for _ in 0..HORIZON {
            state = self.transition(&state, &step);
            states.extend_from_slice(&state);
        }
        Plan {
            latent: Vec::new(),
            states,
            actions: step.repeat(HORIZON),
        }
    }

    /// Checks a choice against the game and, for tag, the allowed arc from `previous`.
    ///
    /// Returns the choice as stored: θ brought into `[0, 2π)`.
    pub fn validate(
        self,
        choice: Choice,
        previous: Option<f32>,
        max_step: f32,
    ) -> Result<Choice, ChoiceError> {
        match (self, choice) {
            (Game::Tag, Choice::Theta(t)) => {
                if !t.is_finite() {
                    return Err(ChoiceError::NotFinite);
                }
                let t = circle::wrap(t);
                if let Some(prev) = previous {
                    let moved = arc(prev, t);
                    // A little slack for a browser that snaps to the limit in f64.
                    if moved > max_step + 1e-4 {
                        return Err(ChoiceError::TooFar {
                            moved,
                            max: max_step,
                        });
                    }
                }
                Ok(Choice::Theta(t))
            }
            (Game::Blocks, Choice::Block(b)) if b < blocks::N_BLOCKS => Ok(choice),
            (Game::Blocks, Choice::Block(b)) => Err(ChoiceError::NoSuchBlock(b as i64)),
            (Game::Tag, Choice::Block(_)) => Err(ChoiceError::WrongGame(self, "theta")),
            (Game::Blocks, Choice::Theta(_)) => Err(ChoiceError::WrongGame(self, "block_index")),
        }
    }

    /// Scores the robot's planned states (home first, 11 of them) against a valid choice.
    pub fn score(self, states: &[f32], choice: Choice) -> Scored {
        let scale = DEFAULT_REWARD_SCALE;
        let after: Vec<&[f32]> = states.chunks_exact(2).skip(1).collect();
        let last = after[after.len() - 1];
        match (self, choice) {
            (Game::Tag, Choice::Theta(t)) => {
                let rewards: Vec<f32> = after.iter().map(|s| circle::reward(s, t, scale)).collect();
                let d = tag::distance_to(last, t);
                Scored {
                    reward: rewards.iter().sum(),
                    rewards,
                    distance: Some(d),
                    caught: Some(tag::caught(d)),
                    upper_half: Some(tag::upper_half(t)),
                    robot_block: None,
                    human_block: None,
                    matched: None,
                }
            }
            (Game::Blocks, Choice::Block(h)) => {
                let rewards: Vec<f32> = after
                    .iter()
                    .enumerate()
                    .map(|(t, s)| blocks::reward(s, h, t + 1 == HORIZON, scale))
                    .collect();
                let pick = blocks::pick(last);
                Scored {
                    reward: rewards.iter().sum(),
                    rewards,
                    distance: None,
                    caught: None,
                    upper_half: None,
                    robot_block: Some(pick),
                    human_block: Some(h),
                    matched: Some(pick == h),
                }
            }
            _ => unreachable!("choices are validated against the game first"),
        }
    }

    /// The interaction as the agent learns from it.
    pub fn interaction(states: &[f32], actions: &[f32], rewards: &[f32]) -> Interaction {
        Interaction {
            states: states[..HORIZON * 2].to_vec(),
            actions: actions.to_vec(),
            rewards: rewards.to_vec(),
            oracle: Vec::new(),
            next_oracle: Vec::new(),
        }
    }
}

/// The length of the shorter arc between two angles.
pub fn arc(a: f32, b: f32) -> f32 {
    let d = (b - a).rem_euclid(TAU);
    d.min(TAU - d)
}

impl fmt::Display for Game {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Game {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tag" => Ok(Game::Tag),
            "blocks" => Ok(Game::Blocks),
            _ => Err(format!("unknown game {s:?}: tag or blocks")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::distance;
    use std::f32::consts::PI;

    #[test]
    fn a_tag_move_beyond_the_arc_is_refused() {
        let g = Game::Tag;
        assert!(g.validate(Choice::Theta(0.3), Some(0.0), PI / 2.0).is_ok());
        // Across zero the shorter arc counts: from 0.2 to 2π − 0.2 is 0.4.
        assert!(
            g.validate(Choice::Theta(TAU - 0.2), Some(0.2), PI / 2.0)
                .is_ok()
        );
        let err = g
            .validate(Choice::Theta(2.0), Some(0.0), PI / 2.0)
            .unwrap_err();
        assert!(matches!(err, ChoiceError::TooFar { .. }), "{err}");
        assert!(
            g.validate(Choice::Theta(3.0), None, PI / 2.0).is_ok(),
            "the first is free"
        );
        assert_eq!(
            g.validate(Choice::Theta(f32::NAN), None, 1.0),
            Err(ChoiceError::NotFinite)
        );
        assert_eq!(
            g.validate(Choice::Theta(-PI), None, 1.0),
            Ok(Choice::Theta(PI))
        );
    }

    #[test]
    fn a_block_outside_zero_to_four_is_refused() {
        assert!(Game::Blocks.validate(Choice::Block(4), None, 0.0).is_ok());
        assert_eq!(
            Game::Blocks.validate(Choice::Block(5), None, 0.0),
            Err(ChoiceError::NoSuchBlock(5))
        );
        assert!(
            Game::Blocks
                .validate(Choice::Theta(1.0), None, 0.0)
                .is_err()
        );
    }

    #[test]
    fn the_scripted_tag_robot_catches_a_person_at_the_top() {
        let plan = Game::Tag.scripted_plan();
        let s = Game::Tag.score(&plan.states, Choice::Theta(PI / 2.0));
        // It ends at (0, 1): distance 0, caught; each step k is 0.5 − 0.05k away.
        assert!(s.distance.unwrap() < 1e-5);
        assert_eq!(s.caught, Some(true));
        assert!((s.reward + 225.0).abs() < 1e-3, "{}", s.reward);
    }

    #[test]
    fn blocks_score_the_pick_and_the_bonus() {
        let plan = Game::Blocks.scripted_plan();
        // From (0.5, 0) by (−0.05, 0.1) ten times: (0, 1), the middle block.
        let s = Game::Blocks.score(&plan.states, Choice::Block(2));
        assert_eq!((s.robot_block, s.matched), (Some(2), Some(true)));
        let far = Game::Blocks.score(&plan.states, Choice::Block(4));
        assert_eq!(far.matched, Some(false));
        let plain = -100.0 * distance(&plan.states[20..22], &blocks::block(4));
        assert!(
            (far.rewards[9] - (plain + 100.0)).abs() < 1e-3,
            "the +100 for block 4"
        );
    }
}
