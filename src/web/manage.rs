//! Study management for the experimenter: create a study, open or close it, exclude a
//! participant from analysis (kept in the data, flagged).

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use serde::Deserialize;

use super::AppState;
use super::admin::require_admin;
use super::error::{ApiError, ApiJson};
use crate::agents::{Method, Preset};
use crate::db::{participant, study};
use crate::study::Game;

/// The body of `POST /api/admin/studies`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewStudyRequest {
    /// The name in URLs: 1–40 of `a-z`, `0-9`, `-`.
    pub slug: String,
    /// `tag` or `blocks`.
    pub game: String,
    /// Interactions per robot, 1–5000.
    pub interactions_per_method: i64,
    /// Practice interactions, 0–50 (default 3).
    pub practice_interactions: Option<i64>,
    /// The consent text (default: the server's).
    pub consent_text: Option<String>,
    /// Where finished participants go; the completion code is appended.
    pub completion_url: Option<String>,
    /// The robots' hyper-parameters: `paper` (default) or `fast`.
    pub preset: Option<String>,
}

/// `POST /api/admin/studies`: creates a study and starts its two robots (a blocks study's are
/// pretrained first, in the background).
pub async fn create_study(
    State(state): State<AppState>,
    headers: HeaderMap,
    ApiJson(req): ApiJson<NewStudyRequest>,
) -> Result<(StatusCode, Json<study::StudyRow>), ApiError> {
    require_admin(&state, &headers)?;
    let bad = |m: String| Err(ApiError::Unprocessable(m));
    let slug_ok = !req.slug.is_empty()
        && req.slug.len() <= 40
        && req
            .slug
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
    if !slug_ok {
        return bad(format!(
            "slug must be 1 to 40 of a-z, 0-9 and -, not {:?}",
            req.slug
        ));
    }
    let game = match req.game.as_str() {
        "tag" => Game::Tag,
        "blocks" => Game::Blocks,
        _ => return bad(format!("game must be tag or blocks, not {:?}", req.game)),
    };
    if !(1..=5000).contains(&req.interactions_per_method) {
        return bad("interactions_per_method must be 1 to 5000".into());
    }
    let practice = req.practice_interactions.unwrap_or(3);
    if !(0..=50).contains(&practice) {
        return bad("practice_interactions must be 0 to 50".into());
    }
    if let Some(url) = &req.completion_url
        && !(url.starts_with("https://") || url.starts_with("http://"))
    {
        return bad("completion_url must start with http:// or https://".into());
    }
    let preset = match req.preset.as_deref().map(Preset::parse).transpose() {
        Ok(p) => p.unwrap_or(Preset::Paper),
        Err(m) => return bad(m),
    };
    let consent = req
        .consent_text
        .as_deref()
        .unwrap_or(super::server::DEFAULT_CONSENT);
    let new = study::NewStudy {
        slug: &req.slug,
        game,
        interactions_per_method: req.interactions_per_method,
        practice_interactions: practice,
        consent_text: consent,
        completion_url: req.completion_url.as_deref(),
        preset,
    };
    if !study::insert_if_absent(&state.flow.pool, &new, crate::db::now_ms()).await? {
        return Err(ApiError::Conflict(format!(
            "a study named {:?} exists already",
            req.slug
        )));
    }
    let s = study::by_slug(&state.flow.pool, &req.slug)
        .await?
        .expect("just created");
    let rili =
        super::server::start_learner(&state.flow.pool, &state.options, &s, Method::Rili).await?;
    let lili =
        super::server::start_learner(&state.flow.pool, &state.options, &s, Method::Lili).await?;
    state
        .flow
        .agents
        .write()
        .expect("agents lock")
        .insert(s.id, crate::participation::StudyAgents { rili, lili });
    Ok((StatusCode::CREATED, Json(s)))
}

async fn set_open(
    state: &AppState,
    headers: &HeaderMap,
    slug: &str,
    open: bool,
) -> Result<Json<study::StudyRow>, ApiError> {
    require_admin(state, headers)?;
    let s = study::by_slug(&state.flow.pool, slug)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no study named {slug:?}")))?;
    study::set_open(&state.flow.pool, s.id, open).await?;
    state
        .flow
        .studies
        .write()
        .expect("studies lock")
        .remove(&s.id);
    Ok(Json(study::by_id(&state.flow.pool, s.id).await?))
}

/// `POST /api/admin/studies/{study}/open`
pub async fn open_study(
    State(state): State<AppState>,
    Path(slug): Path<String>,
    headers: HeaderMap,
) -> Result<Json<study::StudyRow>, ApiError> {
    set_open(&state, &headers, &slug, true).await
}

/// `POST /api/admin/studies/{study}/close`: new participants are refused (403); those
/// already in carry on.
pub async fn close_study(
    State(state): State<AppState>,
    Path(slug): Path<String>,
    headers: HeaderMap,
) -> Result<Json<study::StudyRow>, ApiError> {
    set_open(&state, &headers, &slug, false).await
}

/// The body of `exclude`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExcludeRequest {
    /// True to leave the participant out of the analysis.
    pub excluded: bool,
}

/// `POST /api/admin/participants/{participant}/exclude`
pub async fn exclude_participant(
    State(state): State<AppState>,
    Path(code): Path<String>,
    headers: HeaderMap,
    ApiJson(req): ApiJson<ExcludeRequest>,
) -> Result<Json<participant::ParticipantRow>, ApiError> {
    require_admin(&state, &headers)?;
    let p = participant::by_code(&state.flow.pool, &code)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no participant {code:?}")))?;
    participant::set_excluded(&state.flow.pool, p.id, req.excluded).await?;
    state.flow.participants.forget(&code);
    Ok(Json(
        participant::by_code(&state.flow.pool, &code)
            .await?
            .expect("participants are never deleted"),
    ))
}
