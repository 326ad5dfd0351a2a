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

/// Interactions stored per bot code: (block, index, choice), practice left out.
type Stored = BTreeMap<String, Vec<(i64, i64, f64)>>;

/// Compares the bots' acknowledged interactions with the database in `data_dir`.
pub async fn against_database(
    data_dir: &Path,
    outcomes: &[BotOutcome],
) -> anyhow::Result<Verification> {
    let db = crate::db::DataDir::new(data_dir).database();
    anyhow::ensure!(
        db.exists(),
        "--data-dir {}: no rili.db there",
        data_dir.display()
    );
    let pool = crate::db::connect(&db).await?;
    let mut stored = Stored::new();
    for code in outcomes.iter().filter_map(|o| o.code.as_ref()) {
        let rows = crate::db::tally::choices_of(&pool, code)
            .await
            .context("reading the stored interactions")?;
        stored.insert(code.clone(), rows);
    }
    pool.close().await;
    Ok(compare(outcomes, &stored))
}

/// Compares the bots' acknowledged interactions with the study's export, fetched from the
/// server with the admin token (`/api/admin/studies/{study}/export/interactions`).
pub async fn against_export(
    url: &str,
    study: &str,
    token: &str,
    outcomes: &[BotOutcome],
) -> anyhow::Result<Verification> {
    let res = reqwest::Client::new()
        .get(format!(
            "{}/api/admin/studies/{study}/export/interactions?format=json&include_bots=true",
            url.trim_end_matches('/')
        ))
        .bearer_auth(token)
        .send()
        .await
        .context("fetching the export")?;
    let status = res.status();
    let text = res.text().await.context("reading the export")?;
    anyhow::ensure!(
        status.is_success(),
        "the export answered {status}: {}",
        super::short(&serde_json::Value::String(text))
    );
    let mut stored = Stored::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let row: serde_json::Value =
            serde_json::from_str(line).context("an export line is not JSON")?;
        if row["practice"] == true {
            continue;
        }
        let code = row["participant"]
            .as_str()
            .context("an export row without a participant")?;
        let field = |k: &str| {
            row[k]
                .as_f64()
                .with_context(|| format!("an export row without {k}"))
        };
        stored.entry(code.to_string()).or_default().push((
            field("block")? as i64,
            field("idx")? as i64,
            field("choice")?,
        ));
    }
    Ok(compare(outcomes, &stored))
}

fn compare(outcomes: &[BotOutcome], stored_by_code: &Stored) -> Verification {
    let mut v = Verification::default();
    for o in outcomes {
        let Some(code) = &o.code else { continue };
        let mut stored: BTreeMap<(i64, i64), Vec<f64>> = BTreeMap::new();
        for &(b, k, c) in stored_by_code
            .get(code)
            .map(Vec::as_slice)
            .unwrap_or_default()
        {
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
    v
}
