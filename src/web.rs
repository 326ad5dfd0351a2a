//! The HTTP side: `app(state)` builds the router; handlers live in [`api`] and [`pages`].

pub mod admin;
pub mod api;
pub mod dashboard;
pub mod error;
pub mod manage;
pub mod pages;
pub mod server;

use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::StatusCode;
use axum::routing::{get, post};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::classify::ServerErrorsFailureClass;
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::TraceLayer;

use crate::participation::Participation;

/// Logs a failed response: an error, but for a 503 (a busy server shedding a request, which the
/// client sends again), which is only counted at debug level.
fn log_failure(class: ServerErrorsFailureClass, latency: Duration, _span: &tracing::Span) {
    match class {
        ServerErrorsFailureClass::StatusCode(StatusCode::SERVICE_UNAVAILABLE) => {
            tracing::debug!(?latency, "request shed: 503 Service Unavailable");
        }
        other => tracing::error!(classification = %other, ?latency, "response failed"),
    }
}

/// The largest request body accepted (the API's bodies are tiny).
pub const BODY_LIMIT: usize = 16 * 1024;

/// Everything a handler needs; cheap to clone.
#[derive(Clone)]
pub struct AppState {
    /// The participant flow: the database, the writer and the robots.
    pub flow: Participation,
    /// sha256 of the admin token, hex.
    pub admin_token_hash: Arc<String>,
    /// How the server was started (for the robots of studies created later).
    pub options: Arc<server::ServerOptions>,
}

/// The token of an `Authorization: Bearer` header, if the request has one.
pub fn bearer(headers: &axum::http::HeaderMap) -> Option<&str> {
    headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim)
}

/// The Content-Security-Policy of every response: the app's own scripts, styles and requests
/// only, no plugins, and no framing by any page.
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

/// The security headers set on every response: (name, value).
pub const SECURITY_HEADERS: [(&str, &str); 4] = [
    ("content-security-policy", CONTENT_SECURITY_POLICY),
    ("x-frame-options", "DENY"),
    ("x-content-type-options", "nosniff"),
    ("referrer-policy", "no-referrer"),
];

fn security_header(
    i: usize,
) -> tower_http::set_header::SetResponseHeaderLayer<axum::http::HeaderValue> {
    let (name, value) = SECURITY_HEADERS[i];
    tower_http::set_header::SetResponseHeaderLayer::overriding(
        axum::http::HeaderName::from_static(name),
        axum::http::HeaderValue::from_static(value),
    )
}

/// The router with every route and the middleware.
pub fn app(state: AppState) -> Router {
    Router::new()
        .route("/", get(pages::index))
        .route("/s/{study}", get(pages::enter_study))
        .route("/static/{file}", get(pages::static_file))
        .route(
            "/api/studies/{study}/participants",
            post(api::create_participant),
        )
        .route("/api/participants/{participant}", get(api::get_participant))
        .route(
            "/api/participants/{participant}/consent",
            post(api::submit_consent),
        )
        .route(
            "/api/participants/{participant}/continue",
            post(api::continue_participant),
        )
        .route(
            "/api/participants/{participant}/practice/skip",
            post(api::skip_practice),
        )
        .route(
            "/api/participants/{participant}/choices",
            post(api::submit_choice),
        )
        .route(
            "/api/admin/studies",
            get(admin::list_studies).post(manage::create_study),
        )
        .route("/api/admin/studies/{study}/open", post(manage::open_study))
        .route(
            "/api/admin/studies/{study}/close",
            post(manage::close_study),
        )
        .route(
            "/api/admin/participants/{participant}/exclude",
            post(manage::exclude_participant),
        )
        .route(
            "/api/admin/studies/{study}/analysis",
            get(admin::get_analysis),
        )
        .route(
            "/api/admin/studies/{study}/export/{table}",
            get(admin::export_table),
        )
        .route("/admin", get(dashboard::show_dashboard))
        .route("/admin/login", post(dashboard::log_in))
        .route("/admin/analysis/{study}", get(dashboard::show_analysis))
        .fallback(api::not_found)
        .layer((
            TraceLayer::new_for_http().on_failure(log_failure),
            (
                security_header(0),
                security_header(1),
                security_header(2),
                security_header(3),
            ),
            TimeoutLayer::with_status_code(StatusCode::REQUEST_TIMEOUT, Duration::from_secs(30)),
            DefaultBodyLimit::max(BODY_LIMIT),
            CatchPanicLayer::new(),
        ))
        .with_state(state)
}
