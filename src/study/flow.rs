//! The participant flow: phases, the order of the two robots, and counterbalancing.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::agents::Method;

/// The two robots under study, RILI first: every participant meets both, one per block.
pub const ROBOTS: [Method; 2] = [Method::Rili, Method::Lili];

/// Where a participant is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, sqlx::Type)]
#[serde(rename_all = "lowercase")]
#[sqlx(rename_all = "lowercase")]
pub enum Phase {
    /// Reading the consent text.
    Consent,
    /// Reading how the game works.
    Instructions,
    /// A few interactions against a scripted robot (not data).
    Practice,
    /// N interactions against the first robot.
    Block1,
    /// A pause before the second robot.
    Break,
    /// N interactions against the second robot.
    Block2,
    /// Finished, with a completion code.
    Done,
    /// Declined consent, with its own completion code.
    Declined,
}

impl Phase {
    /// All phases, in flow order.
    pub const ALL: [Phase; 8] = [
        Phase::Consent,
        Phase::Instructions,
        Phase::Practice,
        Phase::Block1,
        Phase::Break,
        Phase::Block2,
        Phase::Done,
        Phase::Declined,
    ];

    /// The name stored in the database and sent in the API.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Consent => "consent",
            Phase::Instructions => "instructions",
            Phase::Practice => "practice",
            Phase::Block1 => "block1",
            Phase::Break => "break",
            Phase::Block2 => "block2",
            Phase::Done => "done",
            Phase::Declined => "declined",
        }
    }

    /// The block played in this phase: 0 for practice, 1 or 2, none elsewhere.
    pub fn block(self) -> Option<u8> {
        match self {
            Phase::Practice => Some(0),
            Phase::Block1 => Some(1),
            Phase::Block2 => Some(2),
            _ => None,
        }
    }

    /// True once the participant can do nothing more.
    pub fn is_final(self) -> bool {
        matches!(self, Phase::Done | Phase::Declined)
    }

    /// Where `continue` leads from here, if anywhere: the instructions lead to practice (or
    /// straight to block 1 when the study has none), the break to block 2.
    pub fn after_continue(self, practice_interactions: u32) -> Option<Phase> {
        match self {
            Phase::Instructions if practice_interactions > 0 => Some(Phase::Practice),
            Phase::Instructions => Some(Phase::Block1),
            Phase::Break => Some(Phase::Block2),
            _ => None,
        }
    }

    /// Where the last interaction of this phase's block leads.
    pub fn after_block(self) -> Option<Phase> {
        match self {
            Phase::Practice => Some(Phase::Block1),
            Phase::Block1 => Some(Phase::Break),
            Phase::Block2 => Some(Phase::Done),
            _ => None,
        }
    }
}

impl fmt::Display for Phase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Phase {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Phase::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| format!("unknown phase {s:?}"))
    }
}

/// The order of the two robots for one participant (stored as `AB` or `BA`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, sqlx::Type)]
pub enum Arm {
    /// RILI first, then LILI.
    AB,
    /// LILI first, then RILI.
    BA,
}

/// What a participant is told about the robot of a block: a neutral name and a colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct RobotLabel {
    /// "Robot A" for the first block, "Robot B" for the second, whatever the method.
    pub label: &'static str,
    /// A CSS colour for the robot.
    pub color: &'static str,
}

impl Arm {
    /// The name stored in the database.
    pub fn name(self) -> &'static str {
        match self {
            Arm::AB => "AB",
            Arm::BA => "BA",
        }
    }

    /// The method behind block 1 or 2.
    pub fn method(self, block: u8) -> Method {
        match (self, block) {
            (Arm::AB, 1) | (Arm::BA, 2) => Method::Rili,
            (Arm::AB, 2) | (Arm::BA, 1) => Method::Lili,
            _ => panic!("only blocks 1 and 2 have a robot under study, not {block}"),
        }
    }

    /// The order to give the next participant who starts block 1, so that the two orders stay
    /// balanced among those who finish: the order with fewer participants finished or still
    /// playing (those will mostly finish too); on a tie, the one with fewer finished; then AB.
    ///
    /// Counting only the finished would send every newcomer to the order behind until its
    /// finishers catch up, which, with many people playing at once, overshoots by about as
    /// many as are playing (the database's `arm_counts` says who counts as still playing;
    /// docs/study.md has the measurement).
    pub fn next(finished: [u64; 2], playing: [u64; 2]) -> Arm {
        let key = |i: usize| (finished[i] + playing[i], finished[i], i);
        if key(0) <= key(1) { Arm::AB } else { Arm::BA }
    }
}

/// The neutral name of a block's robot: the participant is never told the method.
pub fn robot_label(block: u8) -> RobotLabel {
    match block {
        0 => RobotLabel {
            label: "Practice robot",
            color: "#7f7f7f",
        },
        1 => RobotLabel {
            label: "Robot A",
            color: "#1f77b4",
        },
        _ => RobotLabel {
            label: "Robot B",
            color: "#ff7f0e",
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flow_goes_from_consent_to_done() {
        assert_eq!(Phase::Instructions.after_continue(3), Some(Phase::Practice));
        assert_eq!(Phase::Instructions.after_continue(0), Some(Phase::Block1));
        assert_eq!(Phase::Practice.after_block(), Some(Phase::Block1));
        assert_eq!(Phase::Block1.after_block(), Some(Phase::Break));
        assert_eq!(Phase::Break.after_continue(3), Some(Phase::Block2));
        assert_eq!(Phase::Block2.after_block(), Some(Phase::Done));
        assert_eq!(Phase::Block1.after_continue(3), None, "no skipping a block");
        for p in Phase::ALL {
            assert_eq!(p.name().parse::<Phase>(), Ok(p));
        }
    }

    #[test]
    fn each_order_meets_both_methods_once() {
        for arm in [Arm::AB, Arm::BA] {
            assert_ne!(arm.method(1), arm.method(2));
        }
        assert_eq!(Arm::AB.method(1), Method::Rili);
        assert_eq!(Arm::BA.method(1), Method::Lili);
    }

    #[test]
    fn the_next_order_balances_those_finished_or_still_playing() {
        assert_eq!(Arm::next([0, 0], [0, 0]), Arm::AB);
        assert_eq!(Arm::next([3, 2], [0, 0]), Arm::BA);
        // Five still playing AB will mostly finish: BA, although it has more finishers now.
        assert_eq!(Arm::next([2, 3], [5, 0]), Arm::BA);
        assert_eq!(Arm::next([2, 2], [0, 1]), Arm::AB);
        assert_eq!(Arm::next([2, 2], [1, 0]), Arm::BA);
        // A tie of finished and playing together: the order with fewer finished.
        assert_eq!(Arm::next([3, 2], [1, 2]), Arm::BA);
        assert_eq!(Arm::next([2, 3], [2, 1]), Arm::AB);
    }

    #[test]
    fn robots_have_neutral_names() {
        assert_eq!(robot_label(1).label, "Robot A");
        assert_eq!(robot_label(2).label, "Robot B");
    }
}
