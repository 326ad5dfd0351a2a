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
use crate::db::tally::{self, Count, Curve, Picker};
use crate::db::{participant, study};
use crate::participation::secret::token_matches;
use crate::plot;
use crate::study::learner::LearnerStatus;
use crate::study::{Arm, Game, Phase, ROBOTS};

const COOKIE: &str = "rili_admin";

/// The analysis of one study as a page.
#[derive(Template)]
#[template(path = "admin_analysis.html")]
pub struct AnalysisPage {
    /// The study.
    pub slug: String,
    /// What was analysed: the game, the sizes, whether bots count.
    pub summary: String,
    /// Why there is nothing to test, when there is not.
    pub note: Option<String>,
    /// Tag: the interactions the Upper-half share is taken over.
    pub upper_half_window: Option<String>,
    /// A row per measure and pairing.
    pub rows: Vec<AnalysisRow>,
    /// Blocks: the picks of each block (robot, whose picks, counts of blocks 1–5).
    pub block_frequency: Vec<(&'static str, &'static str, Vec<u64>)>,
    /// What the descriptives are.
    pub descriptives: &'static str,
    /// The Wilcoxon convention.
    pub convention: &'static str,
    /// The figures of the analysed data.
    pub figures: Vec<Figure>,
}

/// One measure tested one way, as the analysis table shows it.
pub struct AnalysisRow {
    /// The paper's name of the measure.
    pub measure: &'static str,
    /// Paired per participant or per interaction, and what one value is.
    pub pairing: String,
    /// Pairs, before zero differences are dropped.
    pub pairs: usize,
    /// The test's numbers as shown, or `None` with the reason in `note`.
    pub test: Option<TestCells>,
    /// Why there is no test.
    pub note: String,
    /// Mean ± sd under RILI and LILI.
    pub rili: String,
    /// Mean ± sd under LILI.
    pub lili: String,
}

/// The Wilcoxon test's cells of an analysis row.
pub struct TestCells {
    /// Non-zero differences ranked.
    pub n: usize,
    /// Rank sums of positive and negative differences.
    pub w_plus: String,
    /// The negative differences' rank sum.
    pub w_minus: String,
    /// The normal approximation's Z.
    pub z: String,
    /// The p value, exact when it could be computed.
    pub p: String,
    /// The effect size r = Z / √n.
    pub r: String,
}

impl AnalysisPage {
    fn of(slug: String, a: &crate::stats::summary::Analysis, figures: Vec<Figure>) -> AnalysisPage {
        use crate::stats::summary::Descriptive;
        use crate::stats::wilcoxon::format_p;
        let descriptive = |d: &Descriptive| match (d.mean, d.sd) {
            (Some(m), Some(sd)) => format!("{m:.3} ± {sd:.3}"),
            (Some(m), None) => format!("{m:.3}"),
            _ => "n/a".into(),
        };
        let rows = a
            .measures
            .iter()
            .flat_map(|m| {
                [
                    ("per participant", &m.per_participant),
                    ("per interaction", &m.per_interaction),
                ]
                .map(|(how, c)| AnalysisRow {
                    measure: m.name,
                    pairing: format!("{how} ({})", c.value),
                    pairs: c.pairs,
                    test: c.wilcoxon.as_ref().map(|w| TestCells {
                        n: w.n,
                        w_plus: format!("{}", w.w_plus),
                        w_minus: format!("{}", w.w_minus),
                        z: format!("{:.3}", w.z),
                        p: match w.p_exact {
                            Some(p) => format!("{} (exact)", format_p(p)),
                            None => format_p(w.p_approx),
                        },
                        r: format!("{:.3}", w.effect_size_r),
                    }),
                    note: c.note.clone().unwrap_or_default(),
                    rili: descriptive(&c.rili),
                    lili: descriptive(&c.lili),
                })
            })
            .collect();
        let block_frequency = a
            .block_frequency
            .iter()
            .flat_map(|f| {
                [("RILI", &f.rili), ("LILI", &f.lili)]
                    .into_iter()
                    .flat_map(|(robot, c)| {
                        [
                            (robot, "participants", c.participant.to_vec()),
                            (robot, "robot", c.robot.to_vec()),
                        ]
                    })
            })
            .collect();
        AnalysisPage {
            slug,
            summary: format!(
                "{}, {} interactions per robot, bots {}: {} participants completed both robots.",
                a.game.name(),
                a.interactions_per_method,
                if a.include_bots {
                    "included"
                } else {
                    "left out"
                },
                a.completed_pairs
            ),
            note: a.note.clone(),
            upper_half_window: a.upper_half_window.clone(),
            rows,
            block_frequency,
            descriptives: a.descriptives,
            convention: a.convention,
            figures,
        }
    }
}

/// `GET /admin/analysis/{study}`: the Wilcoxon analysis of a study (bots included when
/// `?include_bots=true`).
pub async fn show_analysis(
    State(state): State<AppState>,
    axum::extract::Path(slug): axum::extract::Path<String>,
    axum::extract::Query(q): axum::extract::Query<super::admin::ExportQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    if !logged_in(&state, &headers) {
        return Ok(Redirect::to("/admin").into_response());
    }
    let s = study::by_slug(&state.flow.pool, &slug)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no study named {slug:?}")))?;
    let mut tx = state.flow.pool.begin().await?;
    let data = crate::db::export::analysis_data(&mut tx, &s, q.include_bots).await?;
    tx.rollback().await?;
    let analysis = crate::stats::summary::analyze(&data);
    let figures = crate::stats::summary::figures::of(&data)
        .iter()
        .map(|f| Figure::new(f.chart.title(), f.chart.svg()))
        .collect::<Result<_, _>>()?;
    Ok(render(
        &AnalysisPage::of(slug, &analysis, figures),
        StatusCode::OK,
    ))
}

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

/// A figure of the dashboard, drawn by plotters.
pub struct Figure {
    /// Its title.
    pub title: String,
    /// The SVG as a `data:` URI, for an `<img>`.
    pub src: String,
}

impl Figure {
    fn new(title: &str, svg: anyhow::Result<String>) -> Result<Figure, ApiError> {
        use base64::Engine;
        let svg = svg.map_err(ApiError::Internal)?;
        Ok(Figure {
            title: title.to_string(),
            src: format!(
                "data:image/svg+xml;base64,{}",
                base64::engine::general_purpose::STANDARD.encode(svg)
            ),
        })
    }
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

fn render(t: &impl Template, status: StatusCode) -> Response {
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

/// A curve per robot over the interactions of a block.
fn curve(rows: &[(String, i64, f64)], y_label: &str) -> plot::LineChart {
    let series = ROBOTS
        .map(|m| plot::Series {
            label: plot::method_label(m.name()),
            color: plot::method_color(m.name()),
            points: rows
                .iter()
                .filter(|r| r.0 == m.name())
                .map(|r| (r.1 as f64, r.2))
                .collect(),
            err: None,
            dashed: false,
        })
        .to_vec();
    plot::LineChart {
        x_label: "interaction in the block".to_string(),
        y_label: y_label.to_string(),
        series,
        ..Default::default()
    }
}

/// A bar per label and robot, labels in the order of the rows.
fn bars(rows: &tally::Bars, y_label: &str) -> plot::BarChart {
    let mut categories: Vec<String> = Vec::new();
    for r in rows {
        if !categories.contains(&r.0) {
            categories.push(r.0.clone());
        }
    }
    let groups = ROBOTS
        .iter()
        .map(|m| {
            let values: Vec<f64> = categories
                .iter()
                .map(|c| {
                    rows.iter()
                        .find(|r| &r.0 == c && r.1 == m.name())
                        .map_or(f64::NAN, |r| r.2)
                })
                .collect();
            let errs = vec![0.0; values.len()];
            (
                plot::method_label(m.name()),
                plot::method_color(m.name()),
                values,
                errs,
            )
        })
        .collect();
    plot::BarChart {
        y_label: y_label.to_string(),
        categories,
        groups,
        ..Default::default()
    }
}

/// The figures of the spec: the per-interaction curve, Times Caught per participant and the
/// Upper-half share (tag); the curve, Matching Blocks per participant and Block Frequency
/// (blocks).
async fn figures(state: &AppState, s: &study::StudyRow) -> Result<Vec<Figure>, ApiError> {
    let pool = &state.flow.pool;
    let line =
        |title: &str, rows, y: &str| Figure::new(title, plot::line_chart_svg(&curve(rows, y)));
    let bar = |title: &str, rows, y: &str| Figure::new(title, plot::bar_chart_svg(&bars(rows, y)));
    Ok(match s.game {
        Game::Tag => vec![
            line(
                "Distance (mean over participants) by interaction",
                &tally::by_interaction(pool, s.id, Curve::Distance).await?,
                "final distance (circle radius 1)",
            )?,
            bar(
                "Times Caught per participant",
                &tally::per_participant(pool, s.id, Count::Caught).await?,
                "times caught",
            )?,
            bar(
                "Upper-half share over the last half of each block",
                &tally::upper_half_after(pool, s.id, s.interactions_per_method / 2).await?,
                "share of hiding places on the upper half",
            )?,
        ],
        Game::Blocks => vec![
            line(
                "Matching Blocks share by interaction",
                &tally::by_interaction(pool, s.id, Curve::Matched).await?,
                "share of participants matched",
            )?,
            bar(
                "Matching Blocks per participant",
                &tally::per_participant(pool, s.id, Count::Matched).await?,
                "blocks matched",
            )?,
            bar(
                "Block Frequency: the participants' picks",
                &tally::block_frequency(pool, s.id, Picker::People).await?,
                "picks",
            )?,
            bar(
                "Block Frequency: the robots' picks",
                &tally::block_frequency(pool, s.id, Picker::Robots).await?,
                "picks",
            )?,
        ],
    })
}
