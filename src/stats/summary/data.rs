//! What an analysis is computed from, gathered one participant and one interaction at a time.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{Measure, upper_half_window};
use crate::agents::Method;
use crate::envs::blocks::N_BLOCKS;
use crate::study::Game;

/// Index of a compared method, `None` for the others.
fn slot(method: Method) -> Option<usize> {
    match method {
        Method::Rili => Some(0),
        Method::Lili => Some(1),
        _ => None,
    }
}

/// Per-interaction means, gathered one interaction at a time: per (measure, index), a sum and
/// a count for each method.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexMeans {
    sums: BTreeMap<(Measure, i64), [(f64, u64); 2]>,
}

impl IndexMeans {
    /// Adds one participant's value of interaction `idx` under `method`.
    pub fn add(&mut self, measure: Measure, method: Method, idx: i64, value: f64) {
        if let Some(s) = slot(method) {
            let cell = &mut self.sums.entry((measure, idx)).or_default()[s];
            cell.0 += value;
            cell.1 += 1;
        }
    }

    /// `(k, RILI mean, LILI mean)` for every index k with values under both methods, by k.
    pub fn pairs(&self, measure: Measure) -> Vec<(i64, f64, f64)> {
        self.sums
            .range((measure, i64::MIN)..=(measure, i64::MAX))
            .filter(|(_, [r, l])| r.1 > 0 && l.1 > 0)
            .map(|(&(_, k), [r, l])| (k, r.0 / r.1 as f64, l.0 / l.1 as f64))
            .collect()
    }
}

/// How often each block was picked, by the participants and by the robot, under one method.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BlockCounts {
    /// Count per block index 0–4 of the participants' picks.
    pub participant: [u64; N_BLOCKS],
    /// Count per block index of the robot's.
    pub robot: [u64; N_BLOCKS],
}

/// The Block Frequency of the complete participants.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BlockFrequency {
    /// Under RILI.
    pub rili: BlockCounts,
    /// Under LILI.
    pub lili: BlockCounts,
}

/// What an analysis is computed from: the participants with both methods complete.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyData {
    /// The study's slug.
    pub study: String,
    /// Its game.
    pub game: Game,
    /// Interactions per method.
    pub interactions_per_method: i64,
    /// Whether bots were counted.
    pub include_bots: bool,
    /// Participants with both methods complete.
    pub completed: usize,
    /// Per measure, the (RILI, LILI) values of those participants, paired by position.
    pub per_participant: BTreeMap<Measure, (Vec<f64>, Vec<f64>)>,
    /// Their interactions, by index.
    pub per_index: IndexMeans,
    /// Blocks: their picks and the robots'.
    pub block_frequency: BlockFrequency,
}

impl StudyData {
    /// No participants yet.
    pub fn new(study: &str, game: Game, interactions_per_method: i64, include_bots: bool) -> Self {
        StudyData {
            study: study.to_string(),
            game,
            interactions_per_method,
            include_bots,
            completed: 0,
            per_participant: BTreeMap::new(),
            per_index: IndexMeans::default(),
            block_frequency: BlockFrequency::default(),
        }
    }

    /// A complete participant's `(measure, RILI value, LILI value)`; a measure missing under
    /// either method leaves them out of that measure's test.
    pub fn add_participant(&mut self, values: &[(Measure, Option<f64>, Option<f64>)]) {
        self.completed += 1;
        for &(m, rili, lili) in values {
            if let (Some(r), Some(l)) = (rili, lili) {
                let (x, y) = self.per_participant.entry(m).or_default();
                x.push(r);
                y.push(l);
            }
        }
    }

    /// One interaction of a complete participant: the values of its measures (booleans as
    /// 0/1); those of the other game, and Upper half outside its window, are ignored.
    pub fn add_interaction(&mut self, method: Method, idx: i64, values: &[(Measure, Option<f64>)]) {
        let window = upper_half_window(self.interactions_per_method);
        for &(m, v) in values {
            let counted = Measure::of(self.game).contains(&m)
                && (m != Measure::UpperHalf || window.contains(&idx));
            if let (true, Some(v)) = (counted, v) {
                self.per_index.add(m, method, idx, v);
            }
        }
    }

    /// One blocks interaction's picks (block indices 0–4).
    pub fn add_blocks(&mut self, method: Method, participant: i64, robot: i64) {
        let counts = match slot(method) {
            Some(0) => &mut self.block_frequency.rili,
            Some(_) => &mut self.block_frequency.lili,
            None => return,
        };
        if let (Ok(h @ 0..N_BLOCKS), Ok(r @ 0..N_BLOCKS)) =
            (usize::try_from(participant), usize::try_from(robot))
        {
            counts.participant[h] += 1;
            counts.robot[r] += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interactions_are_paired_by_index_over_the_means_of_participants() {
        let mut m = IndexMeans::default();
        // Two participants under RILI at k = 1 and 2, one under LILI at k = 1 and 3.
        for (method, k, v) in [
            (Method::Rili, 1, 1.0),
            (Method::Rili, 1, 3.0),
            (Method::Rili, 2, 5.0),
            (Method::Lili, 1, 0.5),
            (Method::Lili, 3, 7.0),
            (Method::Sac, 2, 100.0),
        ] {
            m.add(Measure::Distance, method, k, v);
        }
        m.add(Measure::TimesCaught, Method::Lili, 2, 1.0);
        // Only k = 1 has both methods; other measures do not mix in.
        assert_eq!(m.pairs(Measure::Distance), vec![(1, 2.0, 0.5)]);
        m.add(Measure::Distance, Method::Lili, 2, 4.0);
        m.add(Measure::Distance, Method::Lili, 2, 6.0);
        assert_eq!(
            m.pairs(Measure::Distance),
            vec![(1, 2.0, 0.5), (2, 5.0, 5.0)]
        );
        assert!(m.pairs(Measure::UpperHalf).is_empty());
    }

    #[test]
    fn upper_half_counts_per_index_only_inside_its_window() {
        let mut d = StudyData::new("tag", Game::Tag, 4, false);
        for k in 1..=4 {
            for method in crate::study::ROBOTS {
                let values = [
                    (Measure::UpperHalf, Some(1.0)),
                    (Measure::MatchingBlocks, Some(1.0)),
                ];
                d.add_interaction(method, k, &values);
            }
        }
        let ks: Vec<i64> = d
            .per_index
            .pairs(Measure::UpperHalf)
            .iter()
            .map(|p| p.0)
            .collect();
        assert_eq!(ks, [3, 4]);
        assert!(
            d.per_index.pairs(Measure::MatchingBlocks).is_empty(),
            "not a tag measure"
        );
    }
}
