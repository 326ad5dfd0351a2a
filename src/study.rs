//! What a study is: the two games, the participant flow and counterbalancing (no HTTP, no SQL).

pub mod flow;
pub mod game;
pub mod learner;

pub use flow::{Arm, Phase, ROBOTS, RobotLabel, robot_label};
pub use game::{Choice, ChoiceError, Game, Scored};
