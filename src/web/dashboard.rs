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
use super::service::token_matches;
use crate::db::{participant, study};
use crate::study::learner::LearnerStatus;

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
    fn of(slug: String, a: &crate::stats::summary::Analysis) -> AnalysisPage {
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
    let s = study::by_slug(&state.pool, &slug)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no study named {slug:?}")))?;
    let mut tx = state.pool.begin().await?;
    let data = crate::db::export::analysis_data(&mut tx, &s, q.include_bots).await?;
    tx.rollback().await?;
    let analysis = crate::stats::summary::analyze(&data);
    Ok(render(&AnalysisPage::of(slug, &analysis), StatusCode::OK))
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
    pub arm: String,
    /// Phase.
    pub phase: String,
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
    pub game: String,
    /// Interactions per robot.
    pub per_method: i64,
    /// Open for new participants.
    pub open: bool,
    /// How the robots learn.
    pub learning: &'static str,
    /// Participants.
    pub people: Vec<PersonRow>,
    /// Finished per order.
    pub finished_ab: usize,
    /// Finished per order.
    pub finished_ba: usize,
    /// The robots.
    pub robots: Vec<RobotRow>,
    /// The plot's name.
    pub plot_title: String,
    /// An SVG plot of the per-interaction mean measure per method.
    pub plot_svg: String,
    /// More plots: (title, SVG).
    pub more_plots: Vec<(String, String)>,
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
    for s in study::all(&state.pool).await? {
        let done: Vec<(i64, i64)> = sqlx::query_as(
            "select participant_id, count(*) from interaction where study_id = ? and practice = 0 group by participant_id",
        )
        .bind(s.id)
        .fetch_all(&state.pool)
        .await?;
        let done: std::collections::HashMap<i64, i64> = done.into_iter().collect();
        let rows = participant::of_study(&state.pool, s.id).await?;
        let count = |arm: &str| {
            rows.iter()
                .filter(|p| p.phase == "done" && p.arm.as_deref() == Some(arm))
                .count()
        };
        let (finished_ab, finished_ba) = (count("AB"), count("BA"));
        let people = rows
            .iter()
            .map(|p| PersonRow {
                code: p.code.clone(),
                arm: p.arm.clone().unwrap_or_else(|| "-".into()),
                phase: p.phase.clone(),
                done: done.get(&p.id).copied().unwrap_or(0),
                idle_min: (now - p.last_seen_ms) / 60_000,
                bot: p.is_bot,
            })
            .collect();
        let robots = [crate::agents::Method::Rili, crate::agents::Method::Lili]
            .into_iter()
            .filter_map(|m| {
                state.learner(s.id, m).map(|l| RobotRow {
                    method: m.name(),
                    status: l.status(),
                })
            })
            .collect();
        let (title, measure) = if s.game == "tag" {
            (
                "Distance (mean over participants) by interaction",
                "avg(distance)",
            )
        } else {
            ("Matching Blocks share by interaction", "avg(matched)")
        };
        let sql = format!(
            "select method, idx, {measure} from interaction where study_id = ? and practice = 0 group by method, idx order by idx"
        );
        let points: Vec<(String, i64, f64)> = sqlx::query_as(sqlx::AssertSqlSafe(sql))
            .bind(s.id)
            .fetch_all(&state.pool)
            .await?;
        let more_plots = more_plots(&state, &s).await?;
        studies.push(StudyView {
            more_plots,
            plot_svg: line_plot(&points, s.interactions_per_method),
            plot_title: title.to_string(),
            learning: match state.options.learning {
                crate::study::learner::LearningMode::Background => "background",
                crate::study::learner::LearningMode::Lockstep => "lockstep",
            },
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

/// Rows of `(label, method, value)` from a query with one bound study id.
async fn rows(
    state: &AppState,
    sql: &'static str,
    study_id: i64,
) -> Result<Vec<(String, String, f64)>, ApiError> {
    Ok(sqlx::query_as(sql)
        .bind(study_id)
        .fetch_all(&state.pool)
        .await?)
}

/// The per-participant and per-block plots of the spec: Times Caught per participant and the
/// Upper-half share (tag); Matching Blocks per participant and Block Frequency (blocks).
async fn more_plots(
    state: &AppState,
    s: &study::StudyRow,
) -> Result<Vec<(String, String)>, ApiError> {
    let mut out = Vec::new();
    if s.game == "tag" {
        let caught = rows(
            state,
            "select p.code, i.method, cast(sum(i.caught) as real) from interaction i join participant p \
             on p.id = i.participant_id where i.study_id = ? and i.practice = 0 group by p.code, i.method order by p.id",
            s.id,
        )
        .await?;
        out.push((
            "Times Caught per participant".to_string(),
            bar_plot(&caught),
        ));
        let half = (s.interactions_per_method / 2).to_string();
        let sql = format!(
            "select 'last half', method, avg(upper_half) from interaction where study_id = ? and practice = 0 \
             and idx > {half} group by method"
        );
        let upper: Vec<(String, String, f64)> = sqlx::query_as(sqlx::AssertSqlSafe(sql))
            .bind(s.id)
            .fetch_all(&state.pool)
            .await?;
        out.push((
            "Upper-half share over the last half of each block".to_string(),
            bar_plot(&upper),
        ));
    } else {
        let matched = rows(
            state,
            "select p.code, i.method, cast(sum(i.matched) as real) from interaction i join participant p \
             on p.id = i.participant_id where i.study_id = ? and i.practice = 0 group by p.code, i.method order by p.id",
            s.id,
        )
        .await?;
        out.push((
            "Matching Blocks per participant".to_string(),
            bar_plot(&matched),
        ));
        let people = rows(
            state,
            "select 'block ' || (human_block + 1), method, cast(count(*) as real) from interaction \
             where study_id = ? and practice = 0 group by human_block, method order by human_block",
            s.id,
        )
        .await?;
        out.push((
            "Block Frequency: the participants' picks".to_string(),
            bar_plot(&people),
        ));
        let robots = rows(
            state,
            "select 'block ' || (robot_block + 1), method, cast(count(*) as real) from interaction \
             where study_id = ? and practice = 0 group by robot_block, method order by robot_block",
            s.id,
        )
        .await?;
        out.push((
            "Block Frequency: the robots' picks".to_string(),
            bar_plot(&robots),
        ));
    }
    Ok(out)
}

/// A small SVG bar chart: per label, a RILI bar and a LILI bar.
fn bar_plot(rows: &[(String, String, f64)]) -> String {
    let mut labels: Vec<&str> = Vec::new();
    for r in rows {
        if !labels.contains(&r.0.as_str()) {
            labels.push(&r.0);
        }
    }
    let (w, h, pad) = (560.0, 200.0, 36.0);
    let max_y = rows.iter().map(|r| r.2).fold(0.0f64, f64::max).max(1e-9) * 1.1;
    let group = (w - 2.0 * pad) / labels.len().max(1) as f64;
    let bar = (group * 0.35).min(24.0);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\">\
         <line x1=\"{pad}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"#888\"/>\
         <text x=\"{pad}\" y=\"{t}\" font-size=\"11\">{max_y:.2}</text>",
        b = h - pad,
        r = w - pad,
        t = pad - 6.0
    );
    for (i, label) in labels.iter().enumerate() {
        let x0 = pad + group * i as f64 + group / 2.0 - bar;
        for (j, (method, color)) in [("rili", "#1f77b4"), ("lili", "#ff7f0e")]
            .into_iter()
            .enumerate()
        {
            if let Some(r) = rows.iter().find(|r| r.0 == *label && r.1 == method) {
                let hh = r.2 / max_y * (h - 2.0 * pad);
                svg.push_str(&format!(
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{bar:.1}\" height=\"{hh:.1}\" fill=\"{color}\"><title>{} {method}: {:.2}</title></rect>",
                    x0 + j as f64 * bar,
                    h - pad - hh,
                    label,
                    r.2
                ));
            }
        }
        if labels.len() <= 20 {
            svg.push_str(&format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"9\" text-anchor=\"middle\">{}</text>",
                x0 + bar,
                h - pad + 12.0,
                label.chars().take(9).collect::<String>()
            ));
        }
    }
    svg.push_str(&format!(
        "<text x=\"{}\" y=\"{pad}\" font-size=\"12\" fill=\"#1f77b4\">RILI</text><text x=\"{}\" y=\"{}\" font-size=\"12\" fill=\"#ff7f0e\">LILI</text></svg>",
        w - pad - 40.0,
        w - pad - 40.0,
        pad + 14.0
    ));
    svg
}

/// A small SVG line plot: one line per method over the interaction index.
fn line_plot(points: &[(String, i64, f64)], n: i64) -> String {
    let (w, h, pad) = (560.0, 220.0, 36.0);
    let max_y = points.iter().map(|p| p.2).fold(0.0f64, f64::max).max(1e-9) * 1.1;
    let x = |i: i64| pad + (i - 1) as f64 / (n.max(2) - 1) as f64 * (w - 2.0 * pad);
    let y = |v: f64| h - pad - v / max_y * (h - 2.0 * pad);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\">\
         <line x1=\"{pad}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"#888\"/><line x1=\"{pad}\" y1=\"{pad}\" x2=\"{pad}\" y2=\"{b}\" stroke=\"#888\"/>\
         <text x=\"{pad}\" y=\"{t}\" font-size=\"11\">{max_y:.2}</text><text x=\"{r}\" y=\"{l}\" font-size=\"11\" text-anchor=\"end\">interaction {n}</text>",
        b = h - pad,
        r = w - pad,
        t = pad - 6.0,
        l = h - pad + 16.0
    );
    for (method, color, dy) in [("rili", "#1f77b4", 0.0), ("lili", "#ff7f0e", 14.0)] {
        let pts: Vec<String> = points
            .iter()
            .filter(|p| p.0 == method)
            .map(|p| format!("{:.1},{:.1}", x(p.1), y(p.2)))
            .collect();
        if !pts.is_empty() {
            svg.push_str(&format!(
                "<polyline fill=\"none\" stroke=\"{color}\" stroke-width=\"2\" points=\"{}\"/>",
                pts.join(" ")
            ));
        }
        svg.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" font-size=\"12\" fill=\"{color}\">{}</text>",
            w - pad - 40.0,
            pad + dy,
            method.to_uppercase()
        ));
    }
    svg.push_str("</svg>");
    svg
}
