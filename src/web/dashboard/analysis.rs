//! The Wilcoxon analysis of one study as a page, at `/admin/analysis/{study}`.

use askama::Template;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Redirect, Response};

use super::{Figure, logged_in, render};
use crate::db::study;
use crate::web::AppState;
use crate::web::error::ApiError;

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
    axum::extract::Query(q): axum::extract::Query<crate::web::admin::ExportQuery>,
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
