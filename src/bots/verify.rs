//! The check after a run: every acknowledged interaction stored exactly once, nothing else.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use super::BotOutcome;

/// What the check found.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Verification {
    /// Acknowledged interactions looked for.
    pub acknowledged: u64,
    /// Of those, found stored with the same choice.
    pub found: u64,
    /// Acknowledged but missing or stored with another choice: `code block/index`.
    pub missing: Vec<String>,
    /// Stored for these bots but never acknowledged.
    pub unacknowledged: Vec<String>,
    /// Rows stored more than once for one interaction (the schema forbids it; checked anyway).
    pub duplicates: u64,
}

impl Verification {
    /// True when the database holds exactly what the server acknowledged.
    pub fn ok(&self) -> bool {
        self.missing.is_empty()
            && self.unacknowledged.is_empty()
            && self.duplicates == 0
            && self.found == self.acknowledged
    }
}

/// Compares the bots' acknowledged interactions with the database in `data_dir`.
pub async fn against_database(
    data_dir: &Path,
    outcomes: &[BotOutcome],
) -> anyhow::Result<Verification> {
    let db = crate::web::server::database_path(data_dir);
    anyhow::ensure!(
        db.exists(),
        "--data-dir {}: no rili.db there",
        data_dir.display()
    );
    let pool = crate::db::connect(&db).await?;
    let mut v = Verification::default();
    for o in outcomes {
        let Some(code) = &o.code else { continue };
        let rows: Vec<(i64, i64, f64)> = sqlx::query_as(
            "select i.block, i.idx, i.choice from interaction i join participant p on p.id = i.participant_id \
             where p.code = ? and i.practice = 0 order by i.block, i.idx",
        )
        .bind(code)
        .fetch_all(&pool)
        .await
        .context("reading the stored interactions")?;
        let mut stored: BTreeMap<(i64, i64), Vec<f64>> = BTreeMap::new();
        for (b, k, c) in rows {
            stored.entry((b, k)).or_default().push(c);
        }
        v.duplicates += stored.values().filter(|c| c.len() > 1).count() as u64;
        let mut seen = BTreeSet::new();
        for &(b, k, c) in &o.acknowledged {
            v.acknowledged += 1;
            seen.insert((b, k));
            match stored.get(&(b, k)) {
                Some(cs) if cs.iter().any(|s| (s - c).abs() < 1e-4) => v.found += 1,
                _ => v.missing.push(format!("{code} {b}/{k}")),
            }
        }
        for key in stored.keys().filter(|key| !seen.contains(key)) {
            v.unacknowledged.push(format!("{code} {}/{}", key.0, key.1));
        }
    }
    pool.close().await;
    Ok(v)
}
