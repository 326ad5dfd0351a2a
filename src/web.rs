//! The HTTP side: `app(state)` builds the router; handlers live in [`api`] and [`pages`].

pub mod admin;
pub mod api;
pub mod dashboard;
pub mod error;
pub mod manage;
pub mod pages;
pub mod plays;
pub mod server;
pub mod service;

use std::collections::HashMap;
use std::sync::{Arc, RwLock};
use std::time::Duration;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::StatusCode;
use axum::routing::{get, post};
use sqlx::SqlitePool;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::TraceLayer;

use crate::agents::Method;
use crate::db::participant::ParticipantRow;
use crate::db::study::StudyRow;
use crate::study::learner::Learner;

/// The largest request body accepted (the API's bodies are tiny).
pub const BODY_LIMIT: usize = 16 * 1024;

/// Settings the handlers read.
#[derive(Clone, Debug)]
pub struct WebConfig {
    /// Tag: the longest move allowed, radians.
    pub max_step: f32,
    /// Seed mixed into every plan's random draws.
    pub seed: u64,
    /// Lockstep learning: a robot plans only after every update its schedule asks for.
    pub lockstep: bool,
}

/// The two shared robots of one study.
#[derive(Clone)]
pub struct StudyAgents {
    /// The RILI agent.
    pub rili: Learner,
    /// The LILI agent.
    pub lili: Learner,
}

/// Everything a handler needs; cheap to clone.
#[derive(Clone)]
pub struct AppState {
    /// The database, for reads (and the experimenter's rare writes).
    pub pool: SqlitePool,
    /// The participants' writes, which queue for one connection.
    pub writer: crate::db::writer::Writer,
    /// The studies by id, as the participant flow reads them (filled on first use; a study's
    /// settings do not change once made, only whether it is open, which is read afresh).
    pub studies: Arc<RwLock<HashMap<i64, Arc<StudyRow>>>>,
    /// The participants by code, as the participant flow reads them.
    pub participants: Arc<ParticipantCache>,
    /// Where each participant is in their block (read once, then kept).
    pub plays: Arc<plays::Plays>,
    /// The robots of each study, by study id.
    pub agents: Arc<RwLock<HashMap<i64, StudyAgents>>>,
    /// Settings.
    pub config: Arc<WebConfig>,
    /// sha256 of the admin token, hex.
    pub admin_token_hash: Arc<String>,
    /// How the server was started (for the robots of studies created later).
    pub options: Arc<server::ServerOptions>,
}

impl AppState {
    /// The study `id` (cached after the first read).
    pub async fn study(&self, id: i64) -> sqlx::Result<Arc<StudyRow>> {
        if let Some(s) = self.studies.read().expect("studies lock").get(&id) {
            return Ok(s.clone());
        }
        let s = Arc::new(crate::db::study::by_id(&self.pool, id).await?);
        self.studies
            .write()
            .expect("studies lock")
            .insert(id, s.clone());
        Ok(s)
    }

    /// The learner of `method` in the study `study_id`.
    pub fn learner(&self, study_id: i64, method: Method) -> Option<Learner> {
        let agents = self.agents.read().expect("agents lock");
        let a = agents.get(&study_id)?;
        match method {
            Method::Rili => Some(a.rili.clone()),
            Method::Lili => Some(a.lili.clone()),
            _ => None,
        }
    }
}

/// The participants' rows by code, read once and then kept until one of them is written.
///
/// Every write of a participant row calls [`ParticipantCache::forget`] once it has committed,
/// before the request that wrote it answers; the next read fetches the row again. A read that
/// began before a forget does not fill the cache (the generation tells), so a row read just
/// before a commit cannot stay behind it.
#[derive(Debug, Default)]
pub struct ParticipantCache {
    inner: std::sync::Mutex<(u64, HashMap<String, ParticipantRow>)>,
}

impl ParticipantCache {
    /// The participant with `code`, from the cache or the database.
    pub async fn get(&self, pool: &SqlitePool, code: &str) -> sqlx::Result<Option<ParticipantRow>> {
        let generation = {
            let inner = self.inner.lock().expect("participant cache lock");
            if let Some(p) = inner.1.get(code) {
                return Ok(Some(p.clone()));
            }
            inner.0
        };
        let row = crate::db::participant::by_code(pool, code).await?;
        if let Some(p) = &row {
            let mut inner = self.inner.lock().expect("participant cache lock");
            if inner.0 == generation {
                inner.1.insert(code.to_string(), p.clone());
            }
        }
        Ok(row)
    }

    /// Drops the participant `code` after a write of their row.
    pub fn forget(&self, code: &str) {
        let mut inner = self.inner.lock().expect("participant cache lock");
        inner.0 += 1;
        inner.1.remove(code);
    }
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
            TraceLayer::new_for_http(),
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
