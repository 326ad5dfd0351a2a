//! The experimenter's side: the admin token and the admin JSON API under `/api/admin/`.

use std::path::Path;

use anyhow::Context;
use axum::Json;
use axum::extract::State;
use axum::http::HeaderMap;
use serde::Serialize;

use super::AppState;
use super::error::ApiError;
use crate::db::{participant, study};
use crate::study::learner::LearnerStatus;
use crate::study::{Arm, Phase};

/// The admin token: `given` (from `RILI_ADMIN_TOKEN`) if set, else the one stored in the data
/// directory, else a new one written there with mode 0600. Returns it and whether it is new
/// (a new token is printed once by the caller).
pub fn admin_token(data_dir: &Path, given: Option<&str>) -> anyhow::Result<(String, bool)> {
    if let Some(t) = given.map(str::trim).filter(|t| !t.is_empty()) {
        anyhow::ensure!(
            t.len() >= 16,
            "RILI_ADMIN_TOKEN must be at least 16 characters"
        );
        return Ok((t.to_string(), false));
    }
    let path = crate::db::DataDir::new(data_dir).admin_token();
    if let Ok(t) = std::fs::read_to_string(&path) {
        let t = t.trim().to_string();
        anyhow::ensure!(
            !t.is_empty(),
            "{} is empty: delete it to get a new token",
            path.display()
        );
        return Ok((t, false));
    }
    let token = crate::participation::secret::new_secret(48);
    write_private(&path, &token).with_context(|| format!("writing {}", path.display()))?;
    Ok((token, true))
}

#[cfg(unix)]
fn write_private(path: &Path, token: &str) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)?;
    writeln!(f, "{token}")
}

#[cfg(not(unix))]
fn write_private(path: &Path, token: &str) -> std::io::Result<()> {
    std::fs::write(path, format!("{token}\n"))
}

/// Lets the request through when it carries the admin token as `Authorization: Bearer`.
///
/// A participant's token is just another wrong token here.
pub fn require_admin(state: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    // The dashboard's links carry the login cookie instead of a header.
    if super::dashboard::logged_in(state, headers) {
        return Ok(());
    }
    match super::bearer(headers) {
        Some(token)
            if crate::participation::secret::token_matches(token, &state.admin_token_hash) =>
        {
            Ok(())
        }
        _ => Err(ApiError::Unauthorized),
    }
}

/// One study as the experimenter sees it.
#[derive(Serialize)]
pub struct StudySummary {
    /// The study.
    #[serde(flatten)]
    pub study: study::StudyRow,
    /// Participants entered (bots included).
    pub participants: usize,
    /// Of those, simulated ones.
    pub bots: usize,
    /// Participants who finished, per order.
    pub finished: Orders,
    /// Participants per phase.
    pub phases: std::collections::BTreeMap<String, usize>,
    /// How the robots learn (the server's `--learning`): `background` or `lockstep`.
    pub learning: crate::study::learner::LearningMode,
    /// The two robots' learning state.
    pub agents: Agents,
}

/// Counts per order of the robots.
#[derive(Serialize, Default)]
pub struct Orders {
    /// RILI first.
    #[serde(rename = "AB")]
    pub ab: usize,
    /// LILI first.
    #[serde(rename = "BA")]
    pub ba: usize,
}

/// The learners of a study.
#[derive(Serialize)]
pub struct Agents {
    /// The RILI robot.
    pub rili: Option<LearnerStatus>,
    /// The LILI robot.
    pub lili: Option<LearnerStatus>,
}

/// `GET /api/admin/studies`
pub async fn list_studies(
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<Json<Vec<StudySummary>>, ApiError> {
    require_admin(&state, &headers)?;
    let mut out = Vec::new();
    for s in study::all(&state.flow.pool).await? {
        let people = participant::of_study(&state.flow.pool, s.id).await?;
        let mut finished = Orders::default();
        let mut phases = std::collections::BTreeMap::new();
        for p in &people {
            *phases.entry(p.phase.name().to_string()).or_insert(0) += 1;
            match (p.phase, p.arm) {
                (Phase::Done, Some(Arm::AB)) => finished.ab += 1,
                (Phase::Done, Some(Arm::BA)) => finished.ba += 1,
                _ => {}
            }
        }
        let status = |m| state.flow.learner(s.id, m).map(|l| l.status());
        out.push(StudySummary {
            participants: people.len(),
            bots: people.iter().filter(|p| p.is_bot).count(),
            finished,
            phases,
            learning: state.options.learning,
            agents: Agents {
                rili: status(crate::agents::Method::Rili),
                lili: status(crate::agents::Method::Lili),
            },
            study: s,
        });
    }
    Ok(Json(out))
}

/// The query of the export and analysis calls.
#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ExportQuery {
    /// `csv` (default) or `json` (JSON Lines).
    pub format: Option<String>,
    /// Include simulated participants.
    #[serde(default)]
    pub include_bots: bool,
}

async fn study_by_slug(state: &AppState, slug: &str) -> Result<study::StudyRow, ApiError> {
    study::by_slug(&state.flow.pool, slug)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no study named {slug:?}")))
}

/// `GET /api/admin/studies/{study}/analysis[?include_bots=true]`: the Wilcoxon analysis.
pub async fn get_analysis(
    State(state): State<AppState>,
    axum::extract::Path(slug): axum::extract::Path<String>,
    axum::extract::Query(q): axum::extract::Query<ExportQuery>,
    headers: HeaderMap,
) -> Result<Json<crate::stats::summary::Analysis>, ApiError> {
    require_admin(&state, &headers)?;
    let s = study_by_slug(&state, &slug).await?;
    let mut tx = state.flow.pool.begin().await?;
    let data = crate::db::export::analysis_data(&mut tx, &s, q.include_bots).await?;
    tx.rollback().await?;
    Ok(Json(crate::stats::summary::analyze(&data)))
}

/// `GET /api/admin/studies/{study}/export/{table}[?format=csv|json&include_bots=true]`:
/// `interactions`, `participants`, `participants_external` or `paired`, streamed: the export
/// is written to a temporary file (not memory) and sent from there.
pub async fn export_table(
    State(state): State<AppState>,
    axum::extract::Path((slug, table)): axum::extract::Path<(String, String)>,
    axum::extract::Query(q): axum::extract::Query<ExportQuery>,
    headers: HeaderMap,
) -> Result<axum::response::Response, ApiError> {
    use crate::db::export::{Export, Format};
    use axum::response::IntoResponse;
    require_admin(&state, &headers)?;
    let s = study_by_slug(&state, &slug).await?;
    let format = match q.format.as_deref() {
        None | Some("csv") => Format::Csv,
        Some("json") => Format::Json,
        Some(other) => {
            return Err(ApiError::Unprocessable(format!(
                "format must be csv or json, not {other:?}"
            )));
        }
    };
    let table = Export::parse(&table).map_err(ApiError::NotFound)?;
    let path = std::env::temp_dir().join(format!(
        "rili-export-{}",
        crate::participation::secret::new_secret(16)
    ));
    let file = std::fs::File::create(&path).map_err(anyhow::Error::from)?;
    let out = std::io::BufWriter::new(file);
    let mut tx = state.flow.pool.begin().await?;
    let written = table.write(&mut *tx, &s, q.include_bots, format, out).await;
    tx.rollback().await?;
    let opened = tokio::fs::File::open(&path).await;
    // Unlinked now, the open file is still read to the end; nothing is left behind.
    let _ = std::fs::remove_file(&path);
    written?;
    let body = axum::body::Body::from_stream(tokio_util::io::ReaderStream::new(
        opened.map_err(anyhow::Error::from)?,
    ));
    let kind = match format {
        Format::Csv => "text/csv; charset=utf-8",
        Format::Json => "application/jsonl; charset=utf-8",
    };
    let name = format!(
        "attachment; filename=\"{slug}-{table}.{}\"",
        format.extension()
    );
    Ok((
        [
            (axum::http::header::CONTENT_TYPE, kind.to_string()),
            (axum::http::header::CONTENT_DISPOSITION, name),
        ],
        body,
    )
        .into_response())
}
