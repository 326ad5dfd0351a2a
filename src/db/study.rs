//! The `study` table.

use sqlx::SqliteExecutor;

use crate::agents::Preset;
use crate::study::Game;

/// One study.
#[derive(Clone, Debug, PartialEq, sqlx::FromRow, serde::Serialize)]
pub struct StudyRow {
    /// Row id.
    pub id: i64,
    /// The name in URLs (`/s/{slug}`).
    pub slug: String,
    /// `tag` or `blocks`.
    pub game: Game,
    /// Interactions per method (per block).
    pub interactions_per_method: i64,
    /// Practice interactions against the scripted robot.
    pub practice_interactions: i64,
    /// The consent text shown first.
    pub consent_text: String,
    /// Where to send a finished participant (the completion code is appended), if anywhere.
    pub completion_url: Option<String>,
    /// Whether new participants may enter.
    pub open: bool,
    /// Creation time, epoch ms.
    pub created_ms: i64,
    /// The hyper-parameters its robots learn with.
    pub preset: Preset,
}

/// What a new study needs.
#[derive(Clone, Debug)]
pub struct NewStudy<'a> {
    /// The name in URLs.
    pub slug: &'a str,
    /// `tag` or `blocks`.
    pub game: Game,
    /// Interactions per method.
    pub interactions_per_method: i64,
    /// Practice interactions.
    pub practice_interactions: i64,
    /// Consent text.
    pub consent_text: &'a str,
    /// Completion URL.
    pub completion_url: Option<&'a str>,
    /// The robots' hyper-parameters.
    pub preset: Preset,
}

/// Inserts a study unless one with that slug exists; returns whether it was new.
pub async fn insert_if_absent(
    db: impl SqliteExecutor<'_>,
    s: &NewStudy<'_>,
    now_ms: i64,
) -> sqlx::Result<bool> {
    let done = sqlx::query(
        "insert into study (slug, game, interactions_per_method, practice_interactions, consent_text, \
         completion_url, open, created_ms, preset) values (?, ?, ?, ?, ?, ?, 1, ?, ?) \
         on conflict (slug) do nothing",
    )
    .bind(s.slug)
    .bind(s.game)
    .bind(s.interactions_per_method)
    .bind(s.practice_interactions)
    .bind(s.consent_text)
    .bind(s.completion_url)
    .bind(now_ms)
    .bind(s.preset)
    .execute(db)
    .await?;
    Ok(done.rows_affected() == 1)
}

/// The study with this slug.
pub async fn by_slug(db: impl SqliteExecutor<'_>, slug: &str) -> sqlx::Result<Option<StudyRow>> {
    sqlx::query_as("select * from study where slug = ?")
        .bind(slug)
        .fetch_optional(db)
        .await
}

/// The study with this id.
pub async fn by_id(db: impl SqliteExecutor<'_>, id: i64) -> sqlx::Result<StudyRow> {
    sqlx::query_as("select * from study where id = ?")
        .bind(id)
        .fetch_one(db)
        .await
}

/// Every study, oldest first.
pub async fn all(db: impl SqliteExecutor<'_>) -> sqlx::Result<Vec<StudyRow>> {
    sqlx::query_as("select * from study order by id")
        .fetch_all(db)
        .await
}

/// Opens or closes a study to new participants.
pub async fn set_open(db: impl SqliteExecutor<'_>, id: i64, open: bool) -> sqlx::Result<()> {
    sqlx::query("update study set open = ? where id = ?")
        .bind(open)
        .bind(id)
        .execute(db)
        .await?;
    Ok(())
}
