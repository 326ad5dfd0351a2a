//! Errors at the HTTP boundary: a status per variant and a JSON body `{"error": "..."}`.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};

use crate::participation::FlowError;

/// Everything a handler can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// 400: the request cannot be read.
    #[error("{0}")]
    BadRequest(String),
    /// 401: no token, or not this participant's.
    #[error("a valid token is required: send it as `Authorization: Bearer TOKEN`")]
    Unauthorized,
    /// 403: the study does not take new participants.
    #[error("{0}")]
    Forbidden(String),
    /// 404: no such study or participant.
    #[error("{0}")]
    NotFound(String),
    /// 409: the request does not fit the participant's place in the study.
    #[error("{0}")]
    Conflict(String),
    /// 413: the body is too large.
    #[error("the request body is too large")]
    TooLarge,
    /// 422: readable but invalid.
    #[error("{0}")]
    Unprocessable(String),
    /// 503: not possible yet (the robots are still training).
    #[error("{0}")]
    Unavailable(String),
    /// 503: the server has more writes waiting than it takes; nothing was written.
    #[error("the server is busy: nothing was stored, try again shortly")]
    Busy,
    /// 500: our fault; logged, never described to the client.
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            // The writer's queue is full (`db::writer::QUEUE_CAPACITY`).
            sqlx::Error::PoolTimedOut => ApiError::Busy,
            e => ApiError::Internal(e.into()),
        }
    }
}

/// Seconds a client is told to wait after a 503.
pub const RETRY_AFTER_S: u64 = 1;

impl ApiError {
    /// The HTTP status of this error.
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) => StatusCode::FORBIDDEN,
            ApiError::NotFound(_) => StatusCode::NOT_FOUND,
            ApiError::Conflict(_) => StatusCode::CONFLICT,
            ApiError::TooLarge => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::Unprocessable(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::Unavailable(_) | ApiError::Busy => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(e) = &self {
            tracing::error!("internal error: {e:#}");
        }
        let body = Json(serde_json::json!({ "error": self.to_string() }));
        let mut response = (self.status(), body).into_response();
        if self.status() == StatusCode::SERVICE_UNAVAILABLE {
            response.headers_mut().insert(
                axum::http::header::RETRY_AFTER,
                axum::http::HeaderValue::from(RETRY_AFTER_S),
            );
        }
        response
    }
}

/// A JSON body whose rejections are [`ApiError`]s (so malformed JSON gets a JSON message).
pub struct ApiJson<T>(pub T);

impl<S, T> axum::extract::FromRequest<S> for ApiJson<T>
where
    T: serde::de::DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request(req: axum::extract::Request, state: &S) -> Result<Self, Self::Rejection> {
        match Json::<T>::from_request(req, state).await {
            Ok(Json(v)) => Ok(ApiJson(v)),
            Err(r) if r.status() == StatusCode::PAYLOAD_TOO_LARGE => Err(ApiError::TooLarge),
            Err(r) if r.status() == StatusCode::UNPROCESSABLE_ENTITY => {
                Err(ApiError::Unprocessable(r.body_text()))
            }
            Err(r) => Err(ApiError::BadRequest(r.body_text())),
        }
    }
}

impl From<FlowError> for ApiError {
    fn from(e: FlowError) -> Self {
        match e {
            FlowError::NotFound(m) => ApiError::NotFound(m),
            FlowError::Unauthorized => ApiError::Unauthorized,
            FlowError::Closed(m) => ApiError::Forbidden(m),
            FlowError::OutOfTurn(m) => ApiError::Conflict(m),
            FlowError::Invalid(m) => ApiError::Unprocessable(m),
            FlowError::NotReady(m) => ApiError::Unavailable(m),
            FlowError::Busy => ApiError::Busy,
            FlowError::Internal(e) => ApiError::Internal(e),
        }
    }
}
