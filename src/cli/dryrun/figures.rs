//! The figures of a dry run: the paper's figures of the study as the analysis draws them, and
//! for tag the robots' Distance over the whole study.

use std::collections::BTreeSet;
use std::path::Path;

use crate::db::interaction::PlayedRow;
use crate::plot::{self, LineChart, Series, method_color, method_label};
use crate::stats::summary::StudyData;
use crate::stats::summary::figures;
use crate::study::{Game, ROBOTS};

/// Draws the dry run's figures into `dir`: the analysis's (as `rili analyze --figures` draws
/// them) and, for tag, each robot's Distance over the whole study; returns their names (each as
/// .png and .svg).
pub fn draw(
    dir: &Path,
    data: &StudyData,
    rows: &[PlayedRow],
    per_robot: i64,
) -> anyhow::Result<Vec<String>> {
    let mut out = Vec::new();
    for f in figures::of(data) {
        f.write(dir)?;
        out.push(f.name);
    }
    if data.game == Game::Tag {
        plot::line_chart(
            &dir.join("tag-distance"),
            &distance_over_the_study(rows, per_robot),
        )?;
        out.push("tag-distance".to_string());
    }
    Ok(out)
}

/// Each robot's final Distance in the order it played its interactions, across participants
/// (a line after every fifth participant): how the shared robots learned over the study.
fn distance_over_the_study(rows: &[PlayedRow], per_robot: i64) -> LineChart {
    let n = rows
        .iter()
        .map(|r| r.participant.as_str())
        .collect::<BTreeSet<_>>()
        .len();
    let window = (per_robot as usize).clamp(1, 100);
    let mut chart = LineChart {
        title: format!(
            "Tag: Distance at the end of each interaction ({n} participants; a line every 5)"
        ),
        x_label: format!("the robot's interaction (mean of each {window})"),
        y_label: "distance (radius 1)".into(),
        verticals: (1..=n / 5)
            .map(|k| (k * 5) as f64 * per_robot as f64)
            .collect(),
        ..LineChart::default()
    };
    for m in ROBOTS.map(|m| m.name()) {
        let d: Vec<f64> = rows
            .iter()
            .filter(|r| r.method == m)
            .filter_map(|r| r.distance)
            .collect();
        let points: Vec<(f64, f64)> = d
            .chunks(window)
            .enumerate()
            .map(|(k, c)| {
                let x = (k * window) as f64 + c.len() as f64 / 2.0;
                (x, c.iter().sum::<f64>() / c.len() as f64)
            })
            .collect();
        chart.series.push(Series {
            label: method_label(m),
            color: method_color(m),
            points,
            err: None,
            dashed: false,
            markers: false,
        });
    }
    chart
}
