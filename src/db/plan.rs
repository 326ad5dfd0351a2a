//! The `plan` table: the robot's plan of an interaction, stored before the choice.

use sqlx::SqliteExecutor;

/// One stored plan.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct PlanRow {
    /// The participant.
    pub participant_id: i64,
    /// 0 practice, 1 or 2.
    pub block: i64,
    /// 1-based within the block.
    pub idx: i64,
    /// `rili`, `lili` or `scripted`.
    pub method: String,
    /// JSON array of the 11 states (flattened x, y pairs).
    pub states: String,
    /// JSON array of the 10 actions (flattened).
    pub actions: String,
    /// JSON array of the latent.
    pub latent: String,
    /// The agent's update count at planning time.
    pub updates: i64,
    /// sha256 of `states`, hex.
    pub digest: String,
    /// Planning time, epoch ms.
    pub created_ms: i64,
}

impl PlanRow {
    /// The states as numbers.
    pub fn states(&self) -> Vec<f32> {
        serde_json::from_str(&self.states).expect("plans store JSON arrays of numbers")
    }

    /// The actions as numbers.
    pub fn actions(&self) -> Vec<f32> {
        serde_json::from_str(&self.actions).expect("plans store JSON arrays of numbers")
    }
}

/// Stores a plan unless one exists for the same interaction (a concurrent request made it
/// first); either way returns the stored one, so every caller sees the same plan.
pub async fn insert_or_get(db: &mut sqlx::SqliteConnection, p: &PlanRow) -> sqlx::Result<PlanRow> {
    match insert_many(&mut *db, std::slice::from_ref(p)).await?.pop() {
        Some(row) => Ok(row),
        None => Ok(get(&mut *db, p.participant_id, p.block, p.idx)
            .await?
            .expect("the conflicting plan exists")),
    }
}

/// Stores several plans in one statement, skipping those whose interaction has a plan
/// already; returns the rows it stored.
pub async fn insert_many(
    db: impl SqliteExecutor<'_>,
    plans: &[PlanRow],
) -> sqlx::Result<Vec<PlanRow>> {
    let mut q = sqlx::QueryBuilder::new(
        "insert into plan (participant_id, block, idx, method, states, actions, latent, updates, digest, created_ms) ",
    );
    q.push_values(plans, |mut b, p| {
        b.push_bind(p.participant_id)
            .push_bind(p.block)
            .push_bind(p.idx)
            .push_bind(p.method.clone())
            .push_bind(p.states.clone())
            .push_bind(p.actions.clone())
            .push_bind(p.latent.clone())
            .push_bind(p.updates)
            .push_bind(p.digest.clone())
            .push_bind(p.created_ms);
    });
    q.push(" on conflict do nothing returning *");
    q.build_query_as().fetch_all(db).await
}

/// The plan of one interaction.
pub async fn get(
    db: impl SqliteExecutor<'_>,
    participant_id: i64,
    block: i64,
    idx: i64,
) -> sqlx::Result<Option<PlanRow>> {
    sqlx::query_as("select * from plan where participant_id = ? and block = ? and idx = ?")
        .bind(participant_id)
        .bind(block)
        .bind(idx)
        .fetch_optional(db)
        .await
}
