//! The `interaction` table: one row per finished interaction, written before the response.

use sqlx::SqliteExecutor;

/// One stored interaction.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow, serde::Serialize)]
pub struct InteractionRow {
    /// Row id.
    pub id: i64,
    /// The participant.
    pub participant_id: i64,
    /// The study.
    pub study_id: i64,
    /// 0 practice, 1 or 2.
    pub block: i64,
    /// 1-based within the block.
    pub idx: i64,
    /// `rili`, `lili` or `scripted`.
    pub method: String,
    /// A practice interaction (never fed to the agents).
    pub practice: bool,
    /// Played by a bot.
    pub is_bot: bool,
    /// θ (tag) or the block index (blocks).
    pub choice: f64,
    /// JSON array of the 10 step rewards.
    pub rewards: String,
    /// Their total.
    pub reward: f64,
    /// Tag: final distance.
    pub distance: Option<f64>,
    /// Tag: caught.
    pub caught: Option<bool>,
    /// Tag: hid on the upper half.
    pub upper_half: Option<bool>,
    /// Blocks: the robot's block.
    pub robot_block: Option<i64>,
    /// Blocks: the participant's block.
    pub human_block: Option<i64>,
    /// Blocks: the two matched.
    pub matched: Option<bool>,
    /// The agent's update count when it planned.
    pub updates_at_plan: i64,
    /// Server receive time, epoch ms.
    pub received_ms: i64,
    /// Client-reported ms from showing the interaction to the choice.
    pub client_ms: Option<i64>,
}

impl InteractionRow {
    /// The step rewards as numbers.
    pub fn rewards(&self) -> Vec<f32> {
        serde_json::from_str(&self.rewards).expect("interactions store JSON arrays of numbers")
    }
}

/// Stores an interaction; `Ok(false)` when one exists already for the same (participant,
/// block, idx), which the caller then compares.
pub async fn insert(db: impl SqliteExecutor<'_>, r: &InteractionRow) -> sqlx::Result<bool> {
    Ok(!insert_many(db, std::slice::from_ref(r)).await?.is_empty())
}

/// Stores several interactions in one statement, skipping those whose (participant, block,
/// idx) is stored already; returns the keys of those it stored.
pub async fn insert_many(
    db: impl SqliteExecutor<'_>,
    rows: &[InteractionRow],
) -> sqlx::Result<Vec<(i64, i64, i64)>> {
    let mut q = sqlx::QueryBuilder::new(
        "insert into interaction (participant_id, study_id, block, idx, method, practice, is_bot, choice, rewards, \
         reward, distance, caught, upper_half, robot_block, human_block, matched, updates_at_plan, received_ms, \
         client_ms) ",
    );
    q.push_values(rows, |mut b, r| {
        b.push_bind(r.participant_id)
            .push_bind(r.study_id)
            .push_bind(r.block)
            .push_bind(r.idx)
            .push_bind(r.method.clone())
            .push_bind(r.practice)
            .push_bind(r.is_bot)
            .push_bind(r.choice)
            .push_bind(r.rewards.clone())
            .push_bind(r.reward)
            .push_bind(r.distance)
            .push_bind(r.caught)
            .push_bind(r.upper_half)
            .push_bind(r.robot_block)
            .push_bind(r.human_block)
            .push_bind(r.matched)
            .push_bind(r.updates_at_plan)
            .push_bind(r.received_ms)
            .push_bind(r.client_ms);
    });
    q.push(" on conflict do nothing returning participant_id, block, idx");
    q.build_query_as().fetch_all(db).await
}

/// One interaction of a participant.
pub async fn get(
    db: impl SqliteExecutor<'_>,
    participant_id: i64,
    block: i64,
    idx: i64,
) -> sqlx::Result<Option<InteractionRow>> {
    sqlx::query_as("select * from interaction where participant_id = ? and block = ? and idx = ?")
        .bind(participant_id)
        .bind(block)
        .bind(idx)
        .fetch_optional(db)
        .await
}

/// Where a participant is in a block: interactions finished, and the latest choice.
#[derive(Clone, Copy, Debug, PartialEq, sqlx::FromRow)]
pub struct Progress {
    /// Interactions stored in the block.
    pub done: i64,
    /// The choice of the last of them.
    pub last_choice: Option<f64>,
}

/// Where a participant is in a block and the stored plan of interaction `idx` of it (`None`:
/// of the next interaction to play), in one query.
pub async fn progress_and_plan(
    db: impl SqliteExecutor<'_>,
    participant_id: i64,
    block: i64,
    idx: Option<i64>,
) -> sqlx::Result<(Progress, Option<super::plan::PlanRow>)> {
    use sqlx::{FromRow, Row};
    let row = sqlx::query(
        "with done as (select count(*) as n from interaction where participant_id = ?1 and block = ?2) \
         select done.n as done, (select choice from interaction where participant_id = ?1 \
         and block = ?2 order by idx desc limit 1) as last_choice, p.* \
         from done left join plan p on p.participant_id = ?1 and p.block = ?2 \
         and p.idx = coalesce(?3, done.n + 1)",
    )
    .bind(participant_id)
    .bind(block)
    .bind(idx)
    .fetch_one(db)
    .await?;
    let progress = Progress::from_row(&row)?;
    let plan = match row.try_get::<Option<i64>, _>("participant_id")? {
        Some(_) => Some(super::plan::PlanRow::from_row(&row)?),
        None => None,
    };
    Ok((progress, plan))
}

/// The last `k` interactions of a participant in a block, oldest first, with their plans'
/// states and actions (what the agent needs for the latent).
pub async fn recent_with_plans(
    db: impl SqliteExecutor<'_>,
    participant_id: i64,
    block: i64,
    k: i64,
) -> sqlx::Result<Vec<(String, String, String)>> {
    let mut rows: Vec<(String, String, String)> = sqlx::query_as(
        "select p.states, p.actions, i.rewards from interaction i join plan p \
         on p.participant_id = i.participant_id and p.block = i.block and p.idx = i.idx \
         where i.participant_id = ? and i.block = ? order by i.idx desc limit ?",
    )
    .bind(participant_id)
    .bind(block)
    .bind(k)
    .fetch_all(db)
    .await?;
    rows.reverse();
    Ok(rows)
}

/// Every non-practice interaction of a study and method with its plan, in storage order:
/// `(participant, states, actions, rewards)`, to rebuild an agent's replay memory.
pub async fn for_replay(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
    method: &str,
) -> sqlx::Result<Vec<(i64, String, String, String)>> {
    sqlx::query_as(
        "select i.participant_id, p.states, p.actions, i.rewards from interaction i join plan p \
         on p.participant_id = i.participant_id and p.block = i.block and p.idx = i.idx \
         where i.study_id = ? and i.method = ? and i.practice = 0 order by i.id",
    )
    .bind(study_id)
    .bind(method)
    .fetch_all(db)
    .await
}

/// One interaction of a study as the dry run's figures show it.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow)]
pub struct PlayedRow {
    /// The participant's code.
    pub participant: String,
    /// The participant's order of the robots (`AB`, `BA`).
    pub arm: Option<String>,
    /// `rili` or `lili`.
    pub method: String,
    /// 1-based within the block.
    pub idx: i64,
    /// Tag: final distance.
    pub distance: Option<f64>,
    /// Tag: caught.
    pub caught: Option<bool>,
    /// Blocks: the robot's block.
    pub robot_block: Option<i64>,
    /// Blocks: the participant's block.
    pub human_block: Option<i64>,
    /// Blocks: the two matched.
    pub matched: Option<bool>,
}

/// Every non-practice interaction of a study in storage order (participants in the order they
/// played), bots included, excluded participants left out.
pub async fn played(db: impl SqliteExecutor<'_>, study_id: i64) -> sqlx::Result<Vec<PlayedRow>> {
    sqlx::query_as(
        "select p.code as participant, p.arm, i.method, i.idx, i.distance, i.caught, \
         i.robot_block, i.human_block, i.matched \
         from interaction i join participant p on p.id = i.participant_id \
         where i.study_id = ? and i.practice = 0 and p.excluded = 0 order by i.id",
    )
    .bind(study_id)
    .fetch_all(db)
    .await
}
