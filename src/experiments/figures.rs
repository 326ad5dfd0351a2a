//! The report's figures in the paper's style: means over seeds with a shaded standard error,
//! smoothed over 100 interactions, dashed lines for references.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::style::{BLACK, RGBColor};

use super::plan::Experiment;
use super::report::{Report, RunRow, WINDOW, mean_se};
use crate::plot::{self, LineChart, Reference, Series, method_color, method_label};
use crate::sim::Player;

mod fast;
mod segments;

use fast::fast;
use segments::{bound, frozen_dynamics, ood, remember};

/// The reference figures of `spec/agents.md` for an environment: the authors' released RILI
/// after 30,000 interactions, and greedy pursuit of the true target.
fn references(env: &str) -> Vec<Reference> {
    let (rili, greedy) = match env {
        "circle" => (Some(-301.0), Some(-215.0)),
        "circle-n" => (Some(-367.0), Some(-217.0)),
        "driving" => (Some(-23.0), None),
        "robot" => (Some(-90.0), Some(-85.0)),
        _ => (None, None),
    };
    let mut out = Vec::new();
    if let Some(y) = rili {
        out.push(Reference {
            label: format!("authors' RILI after 30,000 ({y})"),
            y,
            color: method_color("rili"),
        });
    }
    if let Some(y) = greedy {
        out.push(Reference {
            label: format!("greedy to the true target ({y})"),
            y,
            color: BLACK,
        });
    }
    out
}

fn env_title(env: &str) -> &str {
    match env {
        "circle" => "Circle",
        "circle-n" => "Circle-N",
        "driving" => "Driving",
        "robot" => "Robot",
        "robot-subtasks" => "Robot with sub-tasks",
        other => other,
    }
}

/// Mean and standard error over seeds of each window of `phase`, for the runs `keep` selects:
/// (window middle, mean, standard error), in order.
fn curve(report: &Report, phase: &str, keep: &dyn Fn(&RunRow) -> bool) -> Vec<(f64, f64, f64)> {
    let runs: BTreeMap<&str, &RunRow> = report
        .runs
        .iter()
        .filter(|r| keep(r))
        .map(|r| (r.id.as_str(), r))
        .collect();
    let mut by_window: BTreeMap<u64, (u64, Vec<f64>)> = BTreeMap::new();
    for w in &report.windows {
        if w.phase == phase && runs.contains_key(w.id.as_str()) {
            let e = by_window
                .entry(w.window_start)
                .or_insert((w.window_end, Vec::new()));
            e.1.push(w.mean_reward);
        }
    }
    by_window
        .into_iter()
        .map(|(start, (end, v))| {
            let (m, se) = mean_se(&v);
            ((start + end) as f64 / 2.0, m, se)
        })
        .collect()
}

/// A method's curve, in its colour and under its name.
fn method_series(m: Player, points: Vec<(f64, f64, f64)>) -> Series {
    series(method_label(m.name()), method_color(m.name()), points)
}

/// Draws `chart` as `dir/name.{png,svg}` and answers its name; nothing when it has no line.
fn draw_lines(dir: &Path, name: String, chart: &LineChart) -> anyhow::Result<Option<String>> {
    if chart.series.is_empty() {
        return Ok(None);
    }
    plot::line_chart(&dir.join(&name), chart)?;
    Ok(Some(name))
}

fn series(label: String, color: RGBColor, points: Vec<(f64, f64, f64)>) -> Series {
    Series {
        label,
        color,
        err: Some(points.iter().map(|p| p.2).collect()),
        points: points.iter().map(|p| (p.0, p.1)).collect(),
        dashed: false,
        markers: false,
    }
}

/// The seeds the figures average: those of the finished runs, out of the plan's.
fn seeds_note(report: &Report) -> String {
    seeds_text(report, true)
}

/// [`seeds_note`] of a figure that draws only the runs in `env`: other environments' runs,
/// finished with fewer or more seeds, do not change what it says.
fn seeds_note_in(report: &Report, env: &str) -> String {
    seeds_text_of(report, true, &|e, _| e == env)
}

/// [`seeds_note`] of a figure that draws only the runs of `variant` in `env`.
fn seeds_note_of_variant(report: &Report, env: &str, variant: &str) -> String {
    seeds_text_of(report, true, &|e, v| e == env && v == Some(variant))
}

/// How many seeds a figure's curves are the mean of; `bands` when it draws their standard
/// error. A figure without bands may mix variants with fewer seeds, and says "up to" where some
/// group has fewer. Where groups have finished different numbers of seeds, a figure with bands
/// gives the range and says that the bands need two.
fn seeds_text(report: &Report, bands: bool) -> String {
    seeds_text_of(report, bands, &|_, _| true)
}

/// [`seeds_text`] over the runs and groups whose environment and variant `keep` accepts.
fn seeds_text_of(
    report: &Report,
    bands: bool,
    keep: &dyn Fn(&str, Option<&str>) -> bool,
) -> String {
    let finished: std::collections::BTreeSet<u64> = report
        .runs
        .iter()
        .filter(|r| keep(&r.env, r.variant.as_deref()))
        .map(|r| r.seed)
        .collect();
    let (seeds, planned) = (finished.len(), report.plan.sizes.seeds);
    let of = if (seeds as u64) < planned {
        format!(" of {planned}")
    } else {
        String::new()
    };
    let fewest = report
        .groups
        .iter()
        .filter(|g| keep(&g.env, g.variant.as_deref()))
        .map(|g| g.seeds)
        .min()
        .unwrap_or(seeds);
    match (seeds, bands) {
        (1, _) => format!("1 seed{of}"),
        (_, true) if fewest < seeds => {
            format!("mean of {fewest}–{seeds} seeds{of}, ± standard error from 2")
        }
        (_, true) => format!("mean of {seeds} seeds{of} ± standard error"),
        (_, false) if fewest < seeds => format!("mean of up to {seeds} seeds{of}"),
        (_, false) => format!("mean of {seeds} seeds{of}"),
    }
}

/// The learning curves of every method in `env` (and `variant`), one figure.
fn learning_figure(
    dir: &Path,
    report: &Report,
    env: &str,
    variant: Option<&str>,
    title: String,
    name: String,
    refs: bool,
) -> anyhow::Result<Option<String>> {
    let mut chart = LineChart {
        title,
        x_label: format!("interaction (mean of each {WINDOW})"),
        y_label: "reward per interaction".into(),
        references: if refs { references(env) } else { Vec::new() },
        ..LineChart::default()
    };
    for &m in report.plan.experiment.methods() {
        let points = curve(report, "learning", &|r| {
            r.env == env && r.method == m.name() && r.variant.as_deref() == variant
        });
        if !points.is_empty() {
            chart.series.push(method_series(m, points));
        }
    }
    draw_lines(dir, name, &chart)
}

/// Rapid: each method's mean over its last 1,000 interactions of learning against the switch
/// probability, a point per probability with a finished run.
fn rapid_rates(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
    let mut chart = LineChart {
        title: format!("Circle: the last 1,000 interactions of learning by switch rate ({note})"),
        x_label: "probability that the partner switches after an interaction (%)".into(),
        y_label: "reward per interaction".into(),
        ..LineChart::default()
    };
    for &m in report.plan.experiment.methods() {
        let mut by_rate: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for r in report.runs.iter().filter(|r| r.method == m.name()) {
            // In tenths of a percent, so that 5% and 20% are keys without rounding.
            let key = (r.p_switch * 1000.0).round() as u64;
            by_rate
                .entry(key)
                .or_default()
                .push(r.mean_reward_last_1000);
        }
        let points: Vec<(f64, f64, f64)> = by_rate
            .into_iter()
            .map(|(k, v)| {
                let (mean, se) = mean_se(&v);
                (k as f64 / 10.0, mean, se)
            })
            .collect();
        if !points.is_empty() {
            let mut s = method_series(m, points);
            s.markers = true;
            chart.series.push(s);
        }
    }
    draw_lines(dir, "rapid-rates".into(), &chart)
}

/// Draws the figures of `report` into `dir`; returns their names (each as .png and .svg).
pub fn draw(dir: &Path, report: &Report) -> anyhow::Result<Vec<String>> {
    let mut out = Vec::new();
    let e = report.plan.experiment;
    let note = seeds_note(report);
    match e {
        Experiment::Coordinate => {
            for env in e.envs() {
                let env = env.name();
                let title = format!(
                    "{}: learning from scratch, 1% switches ({})",
                    env_title(env),
                    seeds_note_in(report, env)
                );
                out.extend(learning_figure(
                    dir,
                    report,
                    env,
                    None,
                    title,
                    format!("coordinate-{env}"),
                    true,
                )?);
            }
            out.extend(frozen_dynamics(dir, report)?);
        }
        Experiment::Rapid => {
            for spec in report
                .plan
                .runs
                .iter()
                .filter(|r| r.seed == 1 && r.method == e.methods()[0])
            {
                let v = spec.variant.as_deref().unwrap_or_default();
                let title = format!(
                    "Circle, partners switching with probability {:.0}% ({})",
                    spec.p_switch * 100.0,
                    seeds_note_of_variant(report, "circle", v)
                );
                out.extend(learning_figure(
                    dir,
                    report,
                    "circle",
                    Some(v),
                    title,
                    format!("rapid-{v}"),
                    false,
                )?);
            }
            out.extend(rapid_rates(dir, report, &note)?);
        }
        Experiment::Subtasks => out.extend(learning_figure(
            dir,
            report,
            "robot-subtasks",
            None,
            format!("Robot with sub-tasks: learning from scratch, 1% switches ({note})"),
            "subtasks".into(),
            false,
        )?),
        Experiment::Remember => out.extend(remember(dir, report, &note)?),
        Experiment::Ood => out.extend(ood(dir, report, &note)?),
        Experiment::Bound => out.extend(bound(dir, report, &note)?),
        Experiment::Fast => out.extend(fast(dir, report)?),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::plan::{Plan, Sizes};
    use crate::experiments::report::Group;

    /// A report of `seeds` finished runs in groups of the given sizes.
    fn report(seeds: &[u64], groups: &[usize]) -> Report {
        let run = |seed: u64| RunRow {
            id: format!("circle-sac-s{seed}"),
            experiment: "coordinate".into(),
            env: "circle".into(),
            method: "sac".into(),
            variant: None,
            preset: "paper".into(),
            seed,
            p_switch: 0.01,
            interactions: 10,
            mean_reward: -1000.0,
            mean_reward_last_1000: -1000.0,
            elapsed_s: 1.0,
            segments: BTreeMap::new(),
            extra: BTreeMap::new(),
        };
        let group = |seeds: usize| Group {
            env: "circle".into(),
            method: "sac".into(),
            variant: None,
            seeds,
            mean_reward: (-1000.0, 0.0),
            mean_reward_last_1000: (-1000.0, 0.0),
            segments: BTreeMap::new(),
            extra: BTreeMap::new(),
        };
        Report {
            plan: Plan::new(Experiment::Coordinate, Sizes::paper()),
            runs: seeds.iter().map(|&s| run(s)).collect(),
            windows: Vec::new(),
            missing: Vec::new(),
            groups: groups.iter().map(|&k| group(k)).collect(),
            figures: Vec::new(),
        }
    }

    #[test]
    fn the_seeds_note_gives_the_range_when_groups_have_finished_different_numbers() {
        assert_eq!(seeds_note(&report(&[1], &[1, 1])), "1 seed of 3");
        assert_eq!(
            seeds_note(&report(&[1, 2], &[2, 2])),
            "mean of 2 seeds of 3 ± standard error"
        );
        assert_eq!(
            seeds_note(&report(&[1, 2], &[1, 2])),
            "mean of 1–2 seeds of 3, ± standard error from 2"
        );
        assert_eq!(
            seeds_text(&report(&[1, 2, 3], &[1, 3]), false),
            "mean of up to 3 seeds"
        );
        assert_eq!(
            seeds_text(&report(&[1, 2, 3], &[3, 3]), false),
            "mean of 3 seeds"
        );
    }

    #[test]
    fn a_figure_of_one_environment_counts_the_seeds_of_that_environment() {
        let mut r = report(&[1, 2, 3], &[3]);
        let mut other = r.runs[0].clone();
        other.env = "circle-n".into();
        r.runs.push(other);
        let mut group = r.groups[0].clone();
        (group.env, group.seeds) = ("circle-n".into(), 1);
        r.groups.push(group);
        assert_eq!(seeds_note(&r), "mean of 1–3 seeds, ± standard error from 2");
        assert_eq!(
            seeds_note_in(&r, "circle"),
            "mean of 3 seeds ± standard error"
        );
        assert_eq!(seeds_note_in(&r, "circle-n"), "1 seed of 3");
    }

    #[test]
    fn a_figure_of_one_variant_counts_the_seeds_of_that_variant() {
        let mut r = report(&[1, 2, 3], &[3]);
        for row in &mut r.runs {
            row.variant = Some("p01".into());
        }
        r.groups[0].variant = Some("p01".into());
        let mut other = r.runs[0].clone();
        other.variant = Some("p20".into());
        r.runs.push(other);
        let mut group = r.groups[0].clone();
        (group.variant, group.seeds) = (Some("p20".into()), 1);
        r.groups.push(group);
        assert_eq!(
            seeds_note_of_variant(&r, "circle", "p01"),
            "mean of 3 seeds ± standard error"
        );
        assert_eq!(seeds_note_of_variant(&r, "circle", "p20"), "1 seed of 3");
    }
}
