//! The analysis of a study: each measure per method, and Wilcoxon tests of RILI against LILI
//! paired per participant and paired per interaction index.

mod data;
pub mod figures;

use std::ops::RangeInclusive;

use serde::Serialize;

pub use self::data::{BlockCounts, BlockFrequency, IndexMeans, StudyData};
use super::wilcoxon::{self, CONVENTION, Wilcoxon, WilcoxonError};
use crate::study::Game;

/// What the means and standard deviations are.
pub const DESCRIPTIVES: &str = "mean and sample standard deviation (n - 1) per method, over \
    participants (per participant) or over interaction indices (per interaction); the tests use \
    d = RILI - LILI";

/// A measure of the paper, compared between the two robots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// Tag: the final distance between robot and participant.
    Distance,
    /// Tag: interactions that ended with the participant caught.
    TimesCaught,
    /// Tag: hiding on the upper half, over [`upper_half_window`].
    UpperHalf,
    /// Blocks: interactions where the robot picked the participant's block.
    MatchingBlocks,
}

impl Measure {
    /// The measures of a game, in the paper's order.
    pub fn of(game: Game) -> &'static [Measure] {
        match game {
            Game::Tag => &[Measure::Distance, Measure::TimesCaught, Measure::UpperHalf],
            Game::Blocks => &[Measure::MatchingBlocks],
        }
    }

    /// The name in column names and JSON.
    pub fn key(self) -> &'static str {
        match self {
            Measure::Distance => "distance",
            Measure::TimesCaught => "times_caught",
            Measure::UpperHalf => "upper_half",
            Measure::MatchingBlocks => "matching_blocks",
        }
    }

    /// The paper's name.
    pub fn name(self) -> &'static str {
        match self {
            Measure::Distance => "Distance",
            Measure::TimesCaught => "Times Caught",
            Measure::UpperHalf => "Upper half",
            Measure::MatchingBlocks => "Matching Blocks",
        }
    }

    /// What one participant's value under one method is.
    pub fn per_participant(self) -> &'static str {
        match self {
            Measure::Distance => "mean final distance over the block",
            Measure::TimesCaught => "number of interactions of the block ending caught",
            Measure::UpperHalf => "share of the last half of the block hidden on the upper half",
            Measure::MatchingBlocks => "number of interactions of the block with matching blocks",
        }
    }

    /// What the value of interaction k under one method is.
    pub fn per_interaction(self) -> &'static str {
        match self {
            Measure::Distance => "mean over participants of the final distance of interaction k",
            Measure::TimesCaught => "share of participants caught in interaction k",
            Measure::UpperHalf => {
                "share of participants on the upper half in interaction k (k in the last half)"
            }
            Measure::MatchingBlocks => {
                "share of participants whose blocks matched in interaction k"
            }
        }
    }
}

/// The interactions of a block the Upper-half share is taken over: the last half, k = n/2 + 1
/// ..= n (for odd n the larger half), where the robots have had time to adapt; the paper
/// reports the share "over the last interactions".
pub fn upper_half_window(n: i64) -> RangeInclusive<i64> {
    n / 2 + 1..=n
}

/// The analysis of a study, for the report and the JSON output.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Analysis {
    /// The study's slug.
    pub study: String,
    /// Its game.
    pub game: Game,
    /// Interactions per method.
    pub interactions_per_method: i64,
    /// Whether bots were counted.
    pub include_bots: bool,
    /// Participants with both methods complete (not excluded).
    pub completed_pairs: usize,
    /// Set when there is nothing to test.
    pub note: Option<String>,
    /// Tag: the interactions the Upper-half share is taken over.
    pub upper_half_window: Option<String>,
    /// What the descriptives are.
    pub descriptives: &'static str,
    /// The Wilcoxon convention.
    pub convention: &'static str,
    /// One entry per measure of the game.
    pub measures: Vec<MeasureAnalysis>,
    /// Blocks: the Block Frequency.
    pub block_frequency: Option<BlockFrequency>,
}

/// One measure, tested two ways.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeasureAnalysis {
    /// Its key.
    pub measure: Measure,
    /// The paper's name.
    pub name: &'static str,
    /// Paired per participant.
    pub per_participant: Comparison,
    /// Paired per interaction index.
    pub per_interaction: Comparison,
}

/// RILI against LILI on paired values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// What one value is.
    pub value: &'static str,
    /// Number of pairs (before zero differences are dropped).
    pub pairs: usize,
    /// RILI's values.
    pub rili: Descriptive,
    /// LILI's values.
    pub lili: Descriptive,
    /// The test on d = RILI - LILI; `None` when it is not defined (see `note`).
    pub wilcoxon: Option<Wilcoxon>,
    /// Why there is no test.
    pub note: Option<String>,
}

/// Mean and sample standard deviation; `None` with too few values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Descriptive {
    /// The mean (none without values).
    pub mean: Option<f64>,
    /// The sample standard deviation (none below 2 values).
    pub sd: Option<f64>,
}

impl Descriptive {
    /// Of these values.
    pub fn of(values: &[f64]) -> Descriptive {
        let n = values.len() as f64;
        let mean = (!values.is_empty()).then(|| values.iter().sum::<f64>() / n);
        let sd = mean
            .filter(|_| values.len() > 1)
            .map(|m| (values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0)).sqrt());
        Descriptive { mean, sd }
    }
}

/// Compares paired values (x: RILI, y: LILI).
pub fn compare(value: &'static str, x: &[f64], y: &[f64]) -> Comparison {
    let (wilcoxon, note) = match wilcoxon::wilcoxon(x, y) {
        Ok(w) => (Some(w), None),
        Err(WilcoxonError::NoNonZeroDifferences { pairs: 0 }) => (None, Some("no pairs".into())),
        Err(WilcoxonError::NoNonZeroDifferences { pairs }) => (
            None,
            Some(format!(
                "all {pairs} differences are zero: the methods did not differ, there is nothing to rank"
            )),
        ),
        Err(e) => (None, Some(e.to_string())),
    };
    Comparison {
        value,
        pairs: x.len(),
        rili: Descriptive::of(x),
        lili: Descriptive::of(y),
        wilcoxon,
        note,
    }
}

/// The analysis of gathered data.
pub fn analyze(data: &StudyData) -> Analysis {
    let empty = (Vec::new(), Vec::new());
    let measures = Measure::of(data.game)
        .iter()
        .map(|&m| {
            let (x, y) = data.per_participant.get(&m).unwrap_or(&empty);
            let (ix, iy): (Vec<f64>, Vec<f64>) = data
                .per_index
                .pairs(m)
                .into_iter()
                .map(|(_, r, l)| (r, l))
                .unzip();
            MeasureAnalysis {
                measure: m,
                name: m.name(),
                per_participant: compare(m.per_participant(), x, y),
                per_interaction: compare(m.per_interaction(), &ix, &iy),
            }
        })
        .collect();
    let window = upper_half_window(data.interactions_per_method);
    Analysis {
        study: data.study.clone(),
        game: data.game,
        interactions_per_method: data.interactions_per_method,
        include_bots: data.include_bots,
        completed_pairs: data.completed,
        note: (data.completed == 0).then(|| {
            let who = if data.include_bots { "participant" } else { "participant (bots left out)" };
            format!("no completed pairs: no {who} has finished both robots' blocks, so there is nothing to test")
        }),
        upper_half_window: (data.game == Game::Tag).then(|| {
            format!(
                "interactions {}-{} of each block (the last half)",
                window.start(),
                window.end()
            )
        }),
        descriptives: DESCRIPTIVES,
        convention: CONVENTION,
        measures,
        block_frequency: (data.game == Game::Blocks).then(|| data.block_frequency.clone()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_upper_half_window_is_the_last_half_of_the_block() {
        assert_eq!(upper_half_window(6), 4..=6);
        assert_eq!(upper_half_window(5), 3..=5);
        assert_eq!(upper_half_window(100), 51..=100);
        assert_eq!(upper_half_window(1), 1..=1);
    }

    #[test]
    fn descriptives_use_the_sample_standard_deviation() {
        let d = Descriptive::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(d.mean, Some(2.5));
        assert!((d.sd.unwrap() - 1.290_994_448_735_805_6).abs() < 1e-15);
        assert_eq!(Descriptive::of(&[3.0]).sd, None);
        assert_eq!(
            Descriptive::of(&[]),
            Descriptive {
                mean: None,
                sd: None
            }
        );
    }

    #[test]
    fn all_zero_differences_are_reported_not_tested() {
        let c = compare("v", &[1.0, 2.0], &[1.0, 2.0]);
        assert_eq!(c.wilcoxon, None);
        assert!(c.note.unwrap().contains("all 2 differences are zero"));
        let c = compare("v", &[3.0, 1.0, 4.0], &[1.0, 1.0, 1.0]);
        assert_eq!(c.wilcoxon.unwrap().n, 2);
    }

    #[test]
    fn a_study_without_pairs_says_so() {
        let a = analyze(&StudyData::new("blocks", Game::Blocks, 30, false));
        assert_eq!(a.completed_pairs, 0);
        assert!(a.note.unwrap().starts_with("no completed pairs"));
        assert_eq!(a.measures.len(), 1);
        assert_eq!(
            a.measures[0].per_participant.note.as_deref(),
            Some("no pairs")
        );
        assert!(a.block_frequency.is_some() && a.upper_half_window.is_none());
    }

    #[test]
    fn complete_participants_are_paired_per_measure() {
        let mut d = StudyData::new("tag", Game::Tag, 6, true);
        for (r, l) in [(0.5, 1.0), (0.7, 1.5), (0.2, 0.4)] {
            d.add_participant(&[
                (Measure::Distance, Some(r), Some(l)),
                (Measure::TimesCaught, Some(3.0), None),
            ]);
        }
        let a = analyze(&d);
        assert_eq!((a.completed_pairs, a.note), (3, None));
        let distance = &a.measures[0].per_participant;
        assert_eq!(distance.pairs, 3);
        let w = distance.wilcoxon.as_ref().unwrap();
        assert_eq!((w.w_plus, w.w_minus, w.p_exact), (0.0, 6.0, Some(0.25)));
        assert_eq!(a.measures[1].per_participant.pairs, 0, "LILI missing");
        assert_eq!(
            a.upper_half_window.as_deref(),
            Some("interactions 4-6 of each block (the last half)")
        );
    }
}
