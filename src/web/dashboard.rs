//! The experimenter's dashboard at `/admin`: log in with the admin token (an HttpOnly,
//! SameSite=Strict cookie), then each study's participants, orders, robots and learning curves,
//! refreshed every 10 seconds.

use askama::Template;
use axum::Form;
use axum::extract::State;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{Html, IntoResponse, Redirect, Response};
use serde::Deserialize;

use super::AppState;
use super::error::ApiError;
use crate::db::tally;
use crate::db::{participant, study};
use crate::participation::secret::token_matches;
use crate::study::learner::LearnerStatus;
use crate::study::{Arm, Game, Phase, ROBOTS};

mod analysis;
mod figures;

pub use analysis::{AnalysisPage, AnalysisRow, TestCells, show_analysis};
pub use figures::Figure;
use figures::figures;

const COOKIE: &str = "rili_admin";

/// The login form.
#[derive(Template)]
#[template(path = "admin_login.html")]
pub struct LoginPage {
    /// A message after a failed attempt.
    pub message: Option<String>,
}

/// One participant's row.
pub struct PersonRow {
    /// Public code.
    pub code: String,
    /// AB, BA or "-".
    pub arm: &'static str,
    /// Phase.
    pub phase: Phase,
    /// Interactions done (not practice).
    pub done: i64,
    /// Minutes since last seen.
    pub idle_min: i64,
    /// A bot.
    pub bot: bool,
}

/// One robot's state as shown.
pub struct RobotRow {
    /// `A`-side name is not used here: the experimenter sees the method.
    pub method: &'static str,
    /// The learner's status.
    pub status: LearnerStatus,
}

/// One study on the dashboard.
pub struct StudyView {
    /// Slug.
    pub slug: String,
    /// Game.
    pub game: Game,
    /// Interactions per robot.
    pub per_method: i64,
    /// Open for new participants.
    pub open: bool,
    /// How the robots learn.
    pub learning: &'static str,
    /// The robots' hyper-parameters.
    pub preset: &'static str,
    /// Participants.
    pub people: Vec<PersonRow>,
    /// Finished per order.
    pub finished_ab: usize,
    /// Finished per order.
    pub finished_ba: usize,
    /// The robots.
    pub robots: Vec<RobotRow>,
    /// The figures: the per-interaction curve, then the per-participant and per-block bars.
    pub figures: Vec<Figure>,
}

/// The dashboard.
#[derive(Template)]
#[template(path = "admin.html")]
pub struct DashboardPage {
    /// Every study.
    pub studies: Vec<StudyView>,
}

/// True when the request carries the admin login cookie.
pub fn logged_in(state: &AppState, headers: &HeaderMap) -> bool {
    let Some(cookies) = headers.get(header::COOKIE).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    cookies
        .split(';')
        .filter_map(|c| c.trim().strip_prefix(&format!("{COOKIE}=")))
        .any(|t| token_matches(t, &state.admin_token_hash))
}

pub(super) fn render(t: &impl Template, status: StatusCode) -> Response {
    match t.render() {
        Ok(html) => (status, Html(html)).into_response(),
        Err(e) => ApiError::Internal(e.into()).into_response(),
    }
}

/// `GET /admin`: the dashboard, or the login form.
pub async fn show_dashboard(
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    if !logged_in(&state, &headers) {
        return Ok(render(&LoginPage { message: None }, StatusCode::OK));
    }
    let mut studies = Vec::new();
    let now = crate::db::now_ms();
    for s in study::all(&state.flow.pool).await? {
        let done = tally::done_per_participant(&state.flow.pool, s.id).await?;
        let rows = participant::of_study(&state.flow.pool, s.id).await?;
        let count = |arm: Arm| {
            rows.iter()
                .filter(|p| p.phase == Phase::Done && p.arm == Some(arm))
                .count()
        };
        let (finished_ab, finished_ba) = (count(Arm::AB), count(Arm::BA));
        let people = rows
            .iter()
            .map(|p| PersonRow {
                code: p.code.clone(),
                arm: p.arm.map_or("-", Arm::name),
                phase: p.phase,
                done: done.get(&p.id).copied().unwrap_or(0),
                idle_min: (now - p.last_seen_ms) / 60_000,
                bot: p.is_bot,
            })
            .collect();
        let robots = ROBOTS
            .into_iter()
            .filter_map(|m| {
                state.flow.learner(s.id, m).map(|l| RobotRow {
                    method: m.name(),
                    status: l.status(),
                })
            })
            .collect();
        let figures = figures(&state, &s).await?;
        studies.push(StudyView {
            figures,
            learning: match state.options.learning {
                crate::study::learner::LearningMode::Background => "background",
                crate::study::learner::LearningMode::Lockstep => "lockstep",
            },
            preset: s.preset.name(),
            slug: s.slug,
            game: s.game,
            per_method: s.interactions_per_method,
            open: s.open,
            people,
            finished_ab,
            finished_ba,
            robots,
        });
    }
    Ok(render(&DashboardPage { studies }, StatusCode::OK))
}

/// The login form's body.
#[derive(Deserialize)]
pub struct Login {
    /// The admin token.
    pub token: String,
}

/// `POST /admin/login`: sets the cookie when the token is right.
pub async fn log_in(State(state): State<AppState>, Form(form): Form<Login>) -> Response {
    if !token_matches(&form.token, &state.admin_token_hash) {
        return render(
            &LoginPage {
                message: Some("That is not the admin token.".into()),
            },
            StatusCode::UNAUTHORIZED,
        );
    }
    let cookie = format!(
        "{COOKIE}={}; HttpOnly; SameSite=Strict; Path=/",
        form.token.trim()
    );
    let mut res = Redirect::to("/admin").into_response();
    if let Ok(v) = HeaderValue::from_str(&cookie) {
        res.headers_mut().insert(header::SET_COOKIE, v);
    }
    res
}
