//! The participant flow as a library: entering a study, consent, the practice, the two blocks
//! and their choices, over the database and the robots' learners. No HTTP here: `web` maps
//! requests to these functions and [`FlowError`]s to statuses.

mod choice;
mod entry;
pub mod error;
mod phase;
mod plan;
pub mod plays;
pub mod secret;
pub mod view;

use std::collections::HashMap;
use std::f32::consts::FRAC_PI_2;
use std::sync::{Arc, RwLock};

use sqlx::SqlitePool;

pub use choice::submit_choice;
pub use entry::{authorize, enter};
pub use error::FlowError;
pub use phase::{consent, proceed, skip_practice};
pub use plan::view;
pub use view::{ChoiceRequest, EntryRequest, ResultView, StateView, Waiting, result_view};

use crate::agents::Method;
use crate::db::participant::ParticipantRow;
use crate::db::study::StudyRow;
use crate::study::learner::Learner;

/// The default limit of a tag move: a quarter turn.
pub const DEFAULT_MAX_STEP: f32 = FRAC_PI_2;

/// Settings of the flow, fixed when the server starts.
#[derive(Clone, Debug)]
pub struct FlowConfig {
    /// Tag: the longest move allowed, radians.
    pub max_step: f32,
    /// Seed mixed into every plan's random draws.
    pub seed: u64,
    /// Lockstep learning: a robot plans only after every update its schedule asks for.
    pub lockstep: bool,
}

/// The two shared robots of one study.
#[derive(Clone)]
pub struct StudyAgents {
    /// The RILI agent.
    pub rili: Learner,
    /// The LILI agent.
    pub lili: Learner,
}

/// What the flow works on: the database, the writer, the robots and what is kept in memory;
/// cheap to clone.
#[derive(Clone)]
pub struct Participation {
    /// The database, for reads (and the experimenter's rare writes).
    pub pool: SqlitePool,
    /// The participants' writes, which queue for one connection.
    pub writer: crate::db::writer::Writer,
    /// The studies by id, as the flow reads them (filled on first use; a study's settings do
    /// not change once made, only whether it is open, which is read afresh).
    pub studies: Arc<RwLock<HashMap<i64, Arc<StudyRow>>>>,
    /// The participants by code, as the flow reads them.
    pub participants: Arc<ParticipantCache>,
    /// Where each participant is in their block (read once, then kept).
    pub plays: Arc<plays::Plays>,
    /// The robots of each study, by study id.
    pub agents: Arc<RwLock<HashMap<i64, StudyAgents>>>,
    /// Settings.
    pub config: Arc<FlowConfig>,
}

impl Participation {
    /// The flow over `pool` and `writer` with the robots `agents`, nothing kept yet.
    pub fn new(
        pool: SqlitePool,
        writer: crate::db::writer::Writer,
        agents: HashMap<i64, StudyAgents>,
        config: FlowConfig,
    ) -> Participation {
        Participation {
            pool,
            writer,
            studies: Arc::default(),
            participants: Arc::default(),
            plays: Arc::default(),
            agents: Arc::new(RwLock::new(agents)),
            config: Arc::new(config),
        }
    }

    /// The study `id` (cached after the first read).
    pub async fn study(&self, id: i64) -> sqlx::Result<Arc<StudyRow>> {
        if let Some(s) = self.studies.read().expect("studies lock").get(&id) {
            return Ok(s.clone());
        }
        let s = Arc::new(crate::db::study::by_id(&self.pool, id).await?);
        self.studies
            .write()
            .expect("studies lock")
            .insert(id, s.clone());
        Ok(s)
    }

    /// The learner of `method` in the study `study_id`.
    pub fn learner(&self, study_id: i64, method: Method) -> Option<Learner> {
        let agents = self.agents.read().expect("agents lock");
        let a = agents.get(&study_id)?;
        match method {
            Method::Rili => Some(a.rili.clone()),
            Method::Lili => Some(a.lili.clone()),
            _ => None,
        }
    }

    /// Every robot of every study.
    pub fn learners(&self) -> Vec<Learner> {
        let agents = self.agents.read().expect("agents lock");
        agents
            .values()
            .flat_map(|a| [a.rili.clone(), a.lili.clone()])
            .collect()
    }
}

/// The participants' rows by code, read once and then kept until one of them is written.
///
/// Every write of a participant row calls [`ParticipantCache::forget`] once it has committed,
/// before the request that wrote it answers; the next read fetches the row again. A read that
/// began before a forget does not fill the cache (the generation tells), so a row read just
/// before a commit cannot stay behind it.
#[derive(Debug, Default)]
pub struct ParticipantCache {
    inner: std::sync::Mutex<(u64, HashMap<String, ParticipantRow>)>,
}

impl ParticipantCache {
    /// The participant with `code`, from the cache or the database.
    pub async fn get(&self, pool: &SqlitePool, code: &str) -> sqlx::Result<Option<ParticipantRow>> {
        let generation = {
            let inner = self.inner.lock().expect("participant cache lock");
            if let Some(p) = inner.1.get(code) {
                return Ok(Some(p.clone()));
            }
            inner.0
        };
        let row = crate::db::participant::by_code(pool, code).await?;
        if let Some(p) = &row {
            let mut inner = self.inner.lock().expect("participant cache lock");
            if inner.0 == generation {
                inner.1.insert(code.to_string(), p.clone());
            }
        }
        Ok(row)
    }

    /// Drops the participant `code` after a write of their row.
    pub fn forget(&self, code: &str) {
        let mut inner = self.inner.lock().expect("participant cache lock");
        inner.0 += 1;
        inner.1.remove(code);
    }
}

fn block_size(s: &StudyRow, block: u8) -> i64 {
    if block == 0 {
        s.practice_interactions
    } else {
        s.interactions_per_method
    }
}
