//! The `participant` table.

use sqlx::{SqliteConnection, SqliteExecutor};

use crate::study::{Arm, Phase};

/// One participant.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow, serde::Serialize)]
pub struct ParticipantRow {
    /// Row id (also the participant's stream in the agents' replay memories).
    pub id: i64,
    /// The study.
    pub study_id: i64,
    /// The opaque public id.
    pub code: String,
    /// sha256 of the bearer token, hex.
    #[serde(skip)]
    pub token_hash: String,
    /// `prolific:PID` or `label:NAME`, if the participant came with one.
    #[serde(skip)]
    pub external_key: Option<String>,
    /// Prolific's PROLIFIC_PID.
    pub prolific_pid: Option<String>,
    /// Prolific's STUDY_ID.
    pub prolific_study_id: Option<String>,
    /// Prolific's SESSION_ID.
    pub prolific_session_id: Option<String>,
    /// A label given in the entry link.
    pub label: Option<String>,
    /// A simulated participant.
    pub is_bot: bool,
    /// `AB` or `BA` once block 1 started.
    pub arm: Option<Arm>,
    /// The phase name.
    pub phase: Phase,
    /// The completion code once finished or declined.
    pub completion_code: Option<String>,
    /// Excluded from analysis (kept in the data).
    pub excluded: bool,
    /// Entry time, epoch ms.
    pub created_ms: i64,
    /// Last request, epoch ms.
    pub last_seen_ms: i64,
    /// Completion time, epoch ms.
    pub finished_ms: Option<i64>,
}

/// What a new participant needs.
#[derive(Clone, Debug, Default)]
pub struct NewParticipant {
    /// The study.
    pub study_id: i64,
    /// The opaque public id.
    pub code: String,
    /// sha256 of the token.
    pub token_hash: String,
    /// What brings them back, if anything.
    pub external_key: Option<String>,
    /// Prolific ids and label.
    pub prolific_pid: Option<String>,
    /// Prolific STUDY_ID.
    pub prolific_study_id: Option<String>,
    /// Prolific SESSION_ID.
    pub prolific_session_id: Option<String>,
    /// Label.
    pub label: Option<String>,
    /// A bot.
    pub is_bot: bool,
}

/// Inserts a participant in the consent phase; returns the row id.
pub async fn insert(
    db: impl SqliteExecutor<'_>,
    p: &NewParticipant,
    now_ms: i64,
) -> sqlx::Result<i64> {
    let done = sqlx::query(
        "insert into participant (study_id, code, token_hash, external_key, prolific_pid, prolific_study_id, \
         prolific_session_id, label, is_bot, phase, created_ms, last_seen_ms) \
         values (?, ?, ?, ?, ?, ?, ?, ?, ?, 'consent', ?, ?)",
    )
    .bind(p.study_id)
    .bind(&p.code)
    .bind(&p.token_hash)
    .bind(&p.external_key)
    .bind(&p.prolific_pid)
    .bind(&p.prolific_study_id)
    .bind(&p.prolific_session_id)
    .bind(&p.label)
    .bind(p.is_bot)
    .bind(now_ms)
    .bind(now_ms)
    .execute(db)
    .await?;
    Ok(done.last_insert_rowid())
}

/// The participant with this public code.
pub async fn by_code(
    db: impl SqliteExecutor<'_>,
    code: &str,
) -> sqlx::Result<Option<ParticipantRow>> {
    sqlx::query_as("select * from participant where code = ?")
        .bind(code)
        .fetch_optional(db)
        .await
}

/// The participant of a study who came with this external key.
pub async fn by_external_key(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
    key: &str,
) -> sqlx::Result<Option<ParticipantRow>> {
    sqlx::query_as("select * from participant where study_id = ? and external_key = ?")
        .bind(study_id)
        .bind(key)
        .fetch_optional(db)
        .await
}

/// Replaces the token of a returning participant.
pub async fn set_token(db: impl SqliteExecutor<'_>, id: i64, token_hash: &str) -> sqlx::Result<()> {
    sqlx::query("update participant set token_hash = ? where id = ?")
        .bind(token_hash)
        .bind(id)
        .execute(db)
        .await?;
    Ok(())
}

/// Moves a participant to `phase` (with a completion code for the final ones).
pub async fn set_phase(
    db: impl SqliteExecutor<'_>,
    id: i64,
    phase: Phase,
    completion_code: Option<&str>,
    now_ms: i64,
) -> sqlx::Result<()> {
    let finished = completion_code.map(|_| now_ms);
    sqlx::query(
        "update participant set phase = ?, completion_code = coalesce(?, completion_code), \
         finished_ms = coalesce(?, finished_ms), last_seen_ms = ? where id = ?",
    )
    .bind(phase)
    .bind(completion_code)
    .bind(finished)
    .bind(now_ms)
    .bind(id)
    .execute(db)
    .await?;
    Ok(())
}

/// Notes that the participant was seen.
pub async fn touch(db: impl SqliteExecutor<'_>, id: i64, now_ms: i64) -> sqlx::Result<()> {
    sqlx::query("update participant set last_seen_ms = ? where id = ?")
        .bind(now_ms)
        .bind(id)
        .execute(db)
        .await?;
    Ok(())
}

/// How long a participant who has not finished may go without being seen or planned for
/// before the counterbalancing stops counting them as still playing: fifteen minutes.
pub const PLAYING_WITHIN_MS: i64 = 15 * 60_000;

/// Per order, how many participants of the study finished and how many started block 1, have
/// not finished, and were active in the last [`PLAYING_WITHIN_MS`] before `now_ms` (seen, or
/// given a plan, which every choice is): `([AB, BA] finished, [AB, BA] playing)`. A dropout
/// stops counting once idle that long.
pub async fn arm_counts(
    db: &mut SqliteConnection,
    study_id: i64,
    now_ms: i64,
) -> sqlx::Result<([u64; 2], [u64; 2])> {
    // The latest plan of a participant is the last row of the plan table's key for them.
    let rows: Vec<(Arm, bool, i64)> = sqlx::query_as(
        "select arm, phase = 'done', count(*) from participant p \
         where study_id = ?1 and arm is not null and (phase = 'done' or max(last_seen_ms, \
         coalesce((select created_ms from plan where participant_id = p.id \
         order by block desc, idx desc limit 1), 0)) >= ?2) \
         group by arm, phase = 'done'",
    )
    .bind(study_id)
    .bind(now_ms - PLAYING_WITHIN_MS)
    .fetch_all(db)
    .await?;
    let (mut finished, mut playing) = ([0u64; 2], [0u64; 2]);
    for (arm, done, n) in rows {
        let i = usize::from(arm == Arm::BA);
        if done {
            finished[i] += n as u64;
        } else {
            playing[i] += n as u64;
        }
    }
    Ok((finished, playing))
}

/// Sets the order of a participant who has none yet.
pub async fn set_arm(db: impl SqliteExecutor<'_>, id: i64, arm: Arm) -> sqlx::Result<()> {
    sqlx::query("update participant set arm = ? where id = ? and arm is null")
        .bind(arm)
        .bind(id)
        .execute(db)
        .await?;
    Ok(())
}

/// Every participant of a study, oldest first.
pub async fn of_study(
    db: impl SqliteExecutor<'_>,
    study_id: i64,
) -> sqlx::Result<Vec<ParticipantRow>> {
    sqlx::query_as("select * from participant where study_id = ? order by id")
        .bind(study_id)
        .fetch_all(db)
        .await
}

/// Flags a participant as excluded from analysis (or not); the data stays.
pub async fn set_excluded(
    db: impl SqliteExecutor<'_>,
    id: i64,
    excluded: bool,
) -> sqlx::Result<()> {
    sqlx::query("update participant set excluded = ? where id = ?")
        .bind(excluded)
        .bind(id)
        .execute(db)
        .await?;
    Ok(())
}
