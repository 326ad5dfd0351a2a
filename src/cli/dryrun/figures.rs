//! The figures of the paper's user studies, from a dry run's stored interactions: tag's Times
//! Caught per participant and Distance per interaction, blocks' Matching Blocks per participant
//! and Block Frequency.

use std::collections::BTreeMap;
use std::path::Path;

use crate::db::interaction::PlayedRow;
use crate::envs::blocks::N_BLOCKS;
use crate::plot::{self, BarChart, LineChart, Series, method_color, method_label};
use crate::study::Game;

const METHODS: [&str; 2] = ["rili", "lili"];

/// Each participant in the order they played, with their interactions per method.
fn by_participant(rows: &[PlayedRow]) -> Vec<(String, BTreeMap<&str, Vec<&PlayedRow>>)> {
    let mut order: Vec<String> = Vec::new();
    let mut map: BTreeMap<String, BTreeMap<&str, Vec<&PlayedRow>>> = BTreeMap::new();
    for r in rows {
        if !map.contains_key(&r.participant) {
            order.push(r.participant.clone());
        }
        let m = METHODS.iter().find(|m| **m == r.method).copied();
        if let Some(m) = m {
            map.entry(r.participant.clone())
                .or_default()
                .entry(m)
                .or_default()
                .push(r);
        }
    }
    order
        .into_iter()
        .map(|p| {
            let v = map.remove(&p).unwrap_or_default();
            (p, v)
        })
        .collect()
}

/// A count per participant and method, as bars.
fn per_participant_bars(
    title: &str,
    y_label: &str,
    people: &[(String, BTreeMap<&str, Vec<&PlayedRow>>)],
    count: impl Fn(&PlayedRow) -> bool,
) -> BarChart {
    BarChart {
        title: title.to_string(),
        y_label: y_label.to_string(),
        categories: (1..=people.len()).map(|i| i.to_string()).collect(),
        groups: METHODS
            .iter()
            .map(|m| {
                let vals = people
                    .iter()
                    .map(|(_, by)| {
                        by.get(m)
                            .map_or(0, |rows| rows.iter().filter(|r| count(r)).count())
                            as f64
                    })
                    .collect::<Vec<_>>();
                let errs = vec![0.0; vals.len()];
                (method_label(m), method_color(m), vals, errs)
            })
            .collect(),
    }
}

/// Draws the dry run's figures into `dir`; returns their names (each as .png and .svg).
pub fn draw(
    dir: &Path,
    game: Game,
    rows: &[PlayedRow],
    per_robot: i64,
) -> anyhow::Result<Vec<String>> {
    let people = by_participant(rows);
    let n = people.len();
    let mut out = Vec::new();
    match game {
        Game::Tag => {
            let caught = per_participant_bars(
                &format!("Tag: Times Caught per participant (of {per_robot} per robot)"),
                "times caught",
                &people,
                |r| r.caught == Some(true),
            );
            plot::bar_chart(&dir.join("tag-times-caught"), &caught)?;
            out.push("tag-times-caught".to_string());

            // Each robot's interactions in the order they were played, across participants.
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
            for m in METHODS {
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
                });
            }
            plot::line_chart(&dir.join("tag-distance"), &chart)?;
            out.push("tag-distance".to_string());
        }
        Game::Blocks => {
            let matching = per_participant_bars(
                &format!("Blocks: Matching Blocks per participant (of {per_robot} per robot)"),
                "matching blocks",
                &people,
                |r| r.matched == Some(true),
            );
            plot::bar_chart(&dir.join("blocks-matching"), &matching)?;
            out.push("blocks-matching".to_string());

            // How often each block was chosen: by the people with each robot, and by the robots.
            let share = |m: &str, pick: &dyn Fn(&PlayedRow) -> Option<i64>| -> Vec<f64> {
                let picks: Vec<i64> = rows
                    .iter()
                    .filter(|r| r.method == m)
                    .filter_map(pick)
                    .collect();
                (0..N_BLOCKS as i64)
                    .map(|b| {
                        picks.iter().filter(|p| **p == b).count() as f64 / picks.len().max(1) as f64
                    })
                    .collect()
            };
            let mut groups = Vec::new();
            for m in METHODS {
                groups.push((
                    format!("people with {}", method_label(m)),
                    plot::lighter(method_color(m)),
                    share(m, &|r| r.human_block),
                    vec![0.0; N_BLOCKS],
                ));
                groups.push((
                    format!("{} picks", method_label(m)),
                    method_color(m),
                    share(m, &|r| r.robot_block),
                    vec![0.0; N_BLOCKS],
                ));
            }
            let chart = BarChart {
                title: format!("Blocks: Block Frequency ({n} participants)"),
                y_label: "share of picks".into(),
                categories: (0..N_BLOCKS).map(|b| format!("block {b}")).collect(),
                groups,
            };
            plot::bar_chart(&dir.join("blocks-frequency"), &chart)?;
            out.push("blocks-frequency".to_string());
        }
    }
    Ok(out)
}
