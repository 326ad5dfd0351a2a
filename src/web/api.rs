//! The JSON API used by the pages and the bots (documented in docs/api.md).

use axum::Json;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use serde::{Deserialize, Serialize};

use super::AppState;
use super::error::{ApiError, ApiJson};
use crate::participation::{self as flow, ChoiceRequest, EntryRequest, ResultView, StateView};

/// How stale a participant's `last_seen_ms` may get before a state request refreshes it.
const TOUCH_EVERY_MS: i64 = 5_000;

/// The answer to entering a study.
#[derive(Serialize, Deserialize)]
pub struct Entered {
    /// The participant's public code.
    pub participant: String,
    /// The bearer token for every further call.
    pub token: String,
    /// Where they are.
    pub state: StateView,
}

/// `POST /api/studies/{study}/participants`
pub async fn create_participant(
    State(state): State<AppState>,
    Path(study): Path<String>,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Result<(StatusCode, Json<Entered>), ApiError> {
    // The body is optional: an empty one enters without any external id.
    let body = body.map_err(|r| match r.status() {
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::TooLarge,
        _ => ApiError::BadRequest(r.body_text()),
    })?;
    let req: EntryRequest = if body.iter().all(u8::is_ascii_whitespace) {
        EntryRequest::default()
    } else {
        serde_json::from_slice(&body)
            .map_err(|e| ApiError::Unprocessable(format!("invalid entry body: {e}")))?
    };
    let (p, token) = flow::enter(&state.flow, &study, req).await?;
    let view = flow::view(&state.flow, &p).await?;
    Ok((
        StatusCode::CREATED,
        Json(Entered {
            participant: p.code,
            token,
            state: view,
        }),
    ))
}

/// `GET /api/participants/{participant}`
pub async fn get_participant(
    State(state): State<AppState>,
    Path(code): Path<String>,
    headers: HeaderMap,
) -> Result<Json<StateView>, ApiError> {
    let p = flow::authorize(&state.flow, &code, super::bearer(&headers)).await?;
    // Seen again: noted at most every few seconds, which is all the dashboard needs.
    let now = crate::db::now_ms();
    if now - p.last_seen_ms >= TOUCH_EVERY_MS {
        let id = p.id;
        state
            .flow
            .writer
            .run(move |c| Box::pin(async move { crate::db::participant::touch(c, id, now).await }))
            .await?;
        state.flow.participants.forget(&p.code);
    }
    Ok(Json(flow::view(&state.flow, &p).await?))
}

/// The body of `consent`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConsentRequest {
    /// True to take part.
    pub agree: bool,
}

/// `POST /api/participants/{participant}/consent`
pub async fn submit_consent(
    State(state): State<AppState>,
    Path(code): Path<String>,
    headers: HeaderMap,
    ApiJson(body): ApiJson<ConsentRequest>,
) -> Result<Json<StateView>, ApiError> {
    let p = flow::authorize(&state.flow, &code, super::bearer(&headers)).await?;
    let p = flow::consent(&state.flow, &p, body.agree).await?;
    Ok(Json(flow::view(&state.flow, &p).await?))
}

/// `POST /api/participants/{participant}/continue`
pub async fn continue_participant(
    State(state): State<AppState>,
    Path(code): Path<String>,
    headers: HeaderMap,
) -> Result<Json<StateView>, ApiError> {
    let p = flow::authorize(&state.flow, &code, super::bearer(&headers)).await?;
    let p = flow::proceed(&state.flow, &p).await?;
    Ok(Json(flow::view(&state.flow, &p).await?))
}

/// `POST /api/participants/{participant}/practice/skip`
pub async fn skip_practice(
    State(state): State<AppState>,
    Path(code): Path<String>,
    headers: HeaderMap,
) -> Result<Json<StateView>, ApiError> {
    let p = flow::authorize(&state.flow, &code, super::bearer(&headers)).await?;
    let p = flow::skip_practice(&state.flow, &p).await?;
    Ok(Json(flow::view(&state.flow, &p).await?))
}

/// The answer to a choice.
#[derive(Serialize, Deserialize)]
pub struct Chosen {
    /// The robot's path and the measures.
    pub result: ResultView,
    /// Where the participant is now.
    pub state: StateView,
}

/// `POST /api/participants/{participant}/choices`
pub async fn submit_choice(
    State(state): State<AppState>,
    Path(code): Path<String>,
    headers: HeaderMap,
    ApiJson(body): ApiJson<ChoiceRequest>,
) -> Result<Json<Chosen>, ApiError> {
    let p = flow::authorize(&state.flow, &code, super::bearer(&headers)).await?;
    let (result, state) = flow::submit_choice(&state.flow, &p, body).await?;
    Ok(Json(Chosen { result, state }))
}

/// Unknown routes get a JSON 404.
pub async fn not_found() -> ApiError {
    ApiError::NotFound("no such page or endpoint".to_string())
}
