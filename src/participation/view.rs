//! What the flow answers and takes: a participant's state, a choice's result, the bodies.

use serde::{Deserialize, Serialize};

use crate::db::interaction::InteractionRow;
use crate::db::plan::PlanRow;
use crate::envs::circle;
use crate::study::{Game, Phase, RobotLabel};

/// What a participant's page needs to show where they are (read back by the bots, which do
/// without the robot's label).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateView {
    /// The participant's public code.
    pub participant: String,
    /// The study's slug.
    pub study: String,
    /// `tag` or `blocks`.
    pub game: Game,
    /// The phase.
    pub phase: Phase,
    /// The consent text.
    pub consent_text: String,
    /// The block being played (0 = practice).
    pub block: Option<u8>,
    /// The interaction to play now, 1-based.
    pub interaction: Option<i64>,
    /// Interactions in this block.
    pub of: Option<i64>,
    /// The robot's neutral name and colour.
    #[serde(skip_deserializing)]
    pub robot: Option<RobotLabel>,
    /// Tag: the last hiding place in this block.
    pub previous_theta: Option<f64>,
    /// Tag: the longest move allowed.
    pub max_step: f32,
    /// sha256 of the robot's stored plan for this interaction.
    pub plan_digest: Option<String>,
    /// Why the participant must wait, if they must.
    pub waiting: Option<Waiting>,
    /// The completion code, once finished or declined.
    pub completion_code: Option<String>,
    /// Where to go with it, once finished.
    pub completion_url: Option<String>,
}

/// Why a participant must wait.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Waiting {
    /// In words.
    pub reason: String,
    /// How far along, 0 to 1, if known.
    pub progress: Option<f64>,
}

/// The body of `POST /api/studies/{study}/participants`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryRequest {
    /// Prolific's PROLIFIC_PID.
    pub prolific_pid: Option<String>,
    /// Prolific's STUDY_ID.
    pub study_id: Option<String>,
    /// Prolific's SESSION_ID.
    pub session_id: Option<String>,
    /// A label (brings the same participant back).
    pub label: Option<String>,
    /// A simulated participant.
    #[serde(default)]
    pub bot: bool,
}

/// The body of `POST /api/participants/{participant}/choices`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChoiceRequest {
    /// 0 (practice), 1 or 2.
    pub block: u8,
    /// 1-based interaction within the block.
    pub interaction: i64,
    /// Tag: where the participant hides, radians.
    pub theta: Option<f64>,
    /// Blocks: the block picked, 0–4.
    pub block_index: Option<i64>,
    /// Milliseconds from showing the interaction to the choice, as the browser measured.
    pub client_ms: Option<i64>,
}

/// What a choice got: the robot's path and the measures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultView {
    /// The block.
    pub block: i64,
    /// The interaction.
    pub interaction: i64,
    /// The robot's 11 positions, home first.
    pub path: Vec<[f32; 2]>,
    /// Tag: the hiding place as stored.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<f64>,
    /// Tag: where that is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub person: Option<[f32; 2]>,
    /// Tag: final distance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// Tag: caught.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub caught: Option<bool>,
    /// Tag: hid on the upper half.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upper_half: Option<bool>,
    /// Blocks: the block picked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub block_index: Option<i64>,
    /// Blocks: the robot's block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robot_block: Option<i64>,
    /// Blocks: the participant's block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub human_block: Option<i64>,
    /// Blocks: matched.
    #[serde(rename = "match", skip_serializing_if = "Option::is_none")]
    pub matched: Option<bool>,
}

/// The result of a stored interaction, as the page shows it.
pub fn result_view(game: Game, row: &InteractionRow, plan: &PlanRow) -> ResultView {
    let path = plan
        .states()
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let tag = game == Game::Tag;
    ResultView {
        block: row.block,
        interaction: row.idx,
        path,
        theta: tag.then_some(row.choice),
        person: tag.then(|| circle::point(row.choice as f32)),
        distance: row.distance,
        caught: row.caught,
        upper_half: row.upper_half,
        block_index: (!tag).then_some(row.choice as i64),
        robot_block: row.robot_block,
        human_block: row.human_block,
        matched: row.matched,
    }
}
