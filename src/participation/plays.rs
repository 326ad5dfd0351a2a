//! Where each participant is in their block, kept in memory so that a choice reads nothing.
//!
//! A participant's requests that touch their block take the participant's lock for as long as
//! they read and write it, so what a [`Play`] holds is what the database holds: interactions
//! and plans are written only under that lock, and both are never changed once written. A
//! request whose read or write fails empties the slot, and the next one reads the block from
//! the database again.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex};

use tokio::sync::{Mutex as AsyncMutex, OwnedMutexGuard};

use crate::agents::Interaction;
use crate::db::interaction::Progress;
use crate::db::plan::PlanRow;

/// How many of the latest interactions a play keeps (at least every agent's history).
pub const RECENT: usize = 8;

/// Slots kept before idle ones are dropped.
const MAX_SLOTS: usize = 4_096;

/// One participant's block as stored.
#[derive(Clone, Debug)]
pub struct Play {
    /// The block.
    pub block: i64,
    /// Interactions stored in it, and the last choice.
    pub progress: Progress,
    /// The last `min(done, RECENT)` interactions, oldest first, once read (`None`: not read).
    pub recent: Option<VecDeque<Interaction>>,
    /// The stored plan of interaction `done + 1`, once read or made.
    pub next_plan: Option<PlanRow>,
}

impl Play {
    /// A block as read from the database: its progress and the next interaction's plan.
    pub fn read(block: i64, progress: Progress, next_plan: Option<PlanRow>) -> Play {
        Play {
            block,
            progress,
            recent: (progress.done == 0).then(VecDeque::new),
            next_plan,
        }
    }

    /// The play after interaction `done + 1` was stored with `choice`.
    pub fn stored(&mut self, choice: f64, interaction: Interaction) {
        self.progress = Progress {
            done: self.progress.done + 1,
            last_choice: Some(choice),
        };
        if let Some(recent) = &mut self.recent {
            recent.push_back(interaction);
            if recent.len() > RECENT {
                recent.pop_front();
            }
        }
        self.next_plan = None;
    }

    /// The last `k` interactions, if kept (`k` must be at most [`RECENT`]).
    pub fn last(&self, k: usize) -> Option<Vec<Interaction>> {
        let recent = self.recent.as_ref()?;
        (k <= RECENT).then(|| {
            recent
                .iter()
                .skip(recent.len().saturating_sub(k))
                .cloned()
                .collect()
        })
    }
}

/// A participant's play, locked.
pub type Slot = OwnedMutexGuard<Option<Play>>;

/// Every participant's play, by participant id.
#[derive(Debug, Default)]
pub struct Plays {
    slots: Mutex<HashMap<i64, Arc<AsyncMutex<Option<Play>>>>>,
}

impl Plays {
    /// Waits for the participant's lock and hands over their play (`None` until read).
    pub async fn lock(&self, participant_id: i64) -> Slot {
        let slot = {
            let mut slots = self.slots.lock().expect("plays lock");
            if slots.len() >= MAX_SLOTS {
                // Nobody holds or waits for an idle slot; it is read again when needed.
                slots.retain(|_, s| Arc::strong_count(s) > 1);
            }
            slots.entry(participant_id).or_default().clone()
        };
        slot.lock_owned().await
    }

    /// How many slots are kept.
    #[cfg(test)]
    fn slots(&self) -> usize {
        self.slots.lock().expect("plays lock").len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interaction(x: f32) -> Interaction {
        Interaction {
            states: vec![x],
            actions: vec![x],
            rewards: vec![x],
            oracle: Vec::new(),
            next_oracle: Vec::new(),
        }
    }

    #[test]
    fn a_play_keeps_the_latest_interactions_only_when_it_knows_all_of_them() {
        let progress = |done| Progress {
            done,
            last_choice: None,
        };
        let mut fresh = Play::read(1, progress(0), None);
        for i in 0..10 {
            fresh.stored(i as f64, interaction(i as f32));
        }
        assert_eq!(fresh.progress.done, 10);
        assert_eq!(fresh.progress.last_choice, Some(9.0));
        let last: Vec<f32> = fresh
            .last(4)
            .unwrap()
            .iter()
            .map(|i| i.rewards[0])
            .collect();
        assert_eq!(last, [6.0, 7.0, 8.0, 9.0]);
        assert_eq!(fresh.last(RECENT).unwrap().len(), RECENT);
        assert!(fresh.last(RECENT + 1).is_none());
        // Read mid-block: the earlier interactions are not known, so none are offered.
        let mut resumed = Play::read(1, progress(3), None);
        resumed.stored(3.0, interaction(3.0));
        assert!(resumed.last(1).is_none());
        assert_eq!(resumed.progress.done, 4);
    }

    #[tokio::test]
    async fn one_request_at_a_time_holds_a_participants_play() {
        let plays = Arc::new(Plays::default());
        let mut first = plays.lock(7).await;
        *first = Some(Play::read(
            1,
            Progress {
                done: 0,
                last_choice: None,
            },
            None,
        ));
        let waiting = tokio::spawn({
            let plays = plays.clone();
            async move { plays.lock(7).await.as_ref().map(|p| p.progress.done) }
        });
        // Another participant is not held up.
        assert!(plays.lock(8).await.is_none());
        tokio::task::yield_now().await;
        assert!(!waiting.is_finished());
        first.as_mut().unwrap().stored(0.5, interaction(0.5));
        drop(first);
        assert_eq!(waiting.await.unwrap(), Some(1));
        assert_eq!(plays.slots(), 2);
    }
}
