//! SQLite storage: the connection pool, the embedded migrations, one small module per table.

mod data_dir;
pub mod export;
pub mod interaction;
pub mod participant;
pub mod plan;
pub mod study;
pub mod tally;
pub mod writer;

pub use data_dir::DataDir;

use std::path::Path;
use std::time::Duration;

use anyhow::Context;
use sqlx::SqlitePool;
use sqlx::migrate::Migrator;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};

/// The migrations of `migrations/`, embedded in the binary.
pub static MIGRATOR: Migrator = sqlx::migrate!();

fn options(path: &Path) -> SqliteConnectOptions {
    SqliteConnectOptions::new()
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        // NORMAL in WAL mode loses nothing when the process dies, only on power loss.
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(10))
}

/// Opens (creating if needed) the SQLite file at `path` in WAL mode with foreign keys on, and
/// runs the migrations.
pub async fn connect(path: &Path) -> anyhow::Result<SqlitePool> {
    let pool = SqlitePoolOptions::new()
        .max_connections(4)
        .connect_with(options(path))
        .await
        .with_context(|| format!("opening the database {}", path.display()))?;
    MIGRATOR
        .run(&pool)
        .await
        .with_context(|| format!("migrating the database {}", path.display()))?;
    Ok(pool)
}

/// Checkpoints the write-ahead log every `every` on a connection of `pool` (not the writer's),
/// without blocking writers (`PASSIVE`), until the pool closes.
pub async fn checkpoints(pool: SqlitePool, every: Duration) {
    let mut tick = tokio::time::interval(every);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    while !pool.is_closed() {
        tick.tick().await;
        if let Err(e) = sqlx::query("pragma wal_checkpoint(passive)")
            .execute(&pool)
            .await
            && !pool.is_closed()
        {
            tracing::warn!("checkpointing the database: {e}");
        }
    }
}

/// A write transaction on `conn` that takes SQLite's write lock at once (`begin immediate`).
///
/// A deferred transaction that reads before it writes fails with "database is locked" when
/// another connection (the experimenter's, on the pool) writes in between, whatever the busy
/// timeout; an immediate one waits.
pub async fn begin_write(
    conn: &mut sqlx::SqliteConnection,
) -> sqlx::Result<sqlx::Transaction<'_, sqlx::Sqlite>> {
    sqlx::Connection::begin_with(conn, "begin immediate").await
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}
