//! The dashboard's figures of a study, drawn by plotters and embedded as SVG.

use crate::db::study;
use crate::db::tally::{self, Count, Curve, Picker};
use crate::plot;
use crate::study::{Game, ROBOTS};
use crate::web::AppState;
use crate::web::error::ApiError;

/// A figure of the dashboard, drawn by plotters.
pub struct Figure {
    /// Its title.
    pub title: String,
    /// The SVG as a `data:` URI, for an `<img>`.
    pub src: String,
}

impl Figure {
    pub(super) fn new(title: &str, svg: anyhow::Result<String>) -> Result<Figure, ApiError> {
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
            markers: false,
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
pub(super) async fn figures(
    state: &AppState,
    s: &study::StudyRow,
) -> Result<Vec<Figure>, ApiError> {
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
