//! The report's figures in the paper's style: means over seeds with a shaded standard error,
//! smoothed over 100 interactions, dashed lines for references.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::style::{BLACK, RGBColor};

use super::plan::{Experiment, fast_overrides, used_config};
use super::report::{Report, RunRow, WINDOW, mean_se};
use crate::plot::{self, BarChart, LineChart, Reference, Series, method_color, method_label};
use crate::sim::Player;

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
    }
}

/// The seeds the figures average: those of the finished runs, out of the plan's.
fn seeds_note(report: &Report) -> String {
    seeds_text(report, true)
}

/// How many seeds a figure's curves are the mean of; `bands` when it draws their standard
/// error (a figure without bands may mix variants with fewer seeds: "up to"). Where groups have
/// finished different numbers of seeds, a figure with bands gives the range and says that the
/// bands need two.
fn seeds_text(report: &Report, bands: bool) -> String {
    let finished: std::collections::BTreeSet<u64> = report.runs.iter().map(|r| r.seed).collect();
    let (seeds, planned) = (finished.len(), report.plan.sizes.seeds);
    let of = if (seeds as u64) < planned {
        format!(" of {planned}")
    } else {
        String::new()
    };
    let fewest = report.groups.iter().map(|g| g.seeds).min().unwrap_or(seeds);
    match (seeds, bands) {
        (1, _) => format!("1 seed{of}"),
        (_, true) if fewest < seeds => {
            format!("mean of {fewest}–{seeds} seeds{of}, ± standard error from 2")
        }
        (_, true) => format!("mean of {seeds} seeds{of} ± standard error"),
        (_, false) => format!("mean of up to {seeds} seeds{of}"),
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
                    "{}: learning from scratch, 1% switches ({note})",
                    env_title(env)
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
                    "Circle, partners switching with probability {:.0}% ({note})",
                    spec.p_switch * 100.0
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

/// A distinct colour for each of several variants.
fn palette(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 10] = [
        RGBColor(127, 127, 127),
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(214, 39, 40),
    ];
    COLORS[i % COLORS.len()]
}

/// Fast: RILI's curve with each change and all of them, and each method with both presets.
fn fast(dir: &Path, report: &Report) -> anyhow::Result<Vec<String>> {
    let mut variants: Vec<String> = Vec::new();
    for r in &report.plan.runs {
        if let Some(v) = &r.variant
            && !variants.contains(v)
        {
            variants.push(v.clone());
        }
    }
    let mut out = Vec::new();
    let mut ablation = LineChart {
        title: format!(
            "RILI in Circle, each change alone and together ({})",
            seeds_text(report, false)
        ),
        x_label: format!("interaction (mean of each {WINDOW})"),
        y_label: "reward per interaction".into(),
        ..LineChart::default()
    };
    for (i, v) in variants.iter().enumerate() {
        let points = curve(report, "learning", &|r| {
            r.method == "rili" && r.variant.as_deref() == Some(v)
        });
        if !points.is_empty() {
            let mut s = series(v.clone(), palette(i), points);
            s.err = None;
            s.dashed = v == "paper";
            ablation.series.push(s);
        }
    }
    if !ablation.series.is_empty() {
        plot::line_chart(&dir.join("fast-rili-ablation"), &ablation)?;
        out.push("fast-rili-ablation".to_string());
    }
    let mut presets = LineChart {
        // Methods have run different numbers of seeds here: the title says "up to".
        title: format!(
            "Circle, the paper's settings (dashed) against fast ({}, bands ± SE)",
            seeds_text(report, false)
        ),
        x_label: format!("interaction (mean of each {WINDOW})"),
        y_label: "reward per interaction".into(),
        ..LineChart::default()
    };
    // A method's fast runs are those with the preset's keys it reads: RILI's are the runs of
    // the change it makes alone, and SAC's and the Oracle's are their paper runs.
    let fast = fast_overrides();
    for &m in report.plan.experiment.methods() {
        let fast = used_config(m, Some(&fast));
        let same = fast.is_empty();
        let mut wanted = vec![("paper", serde_json::Map::new())];
        if !same {
            wanted.push(("fast", fast));
        }
        for (v, config) in wanted {
            let points = curve(report, "learning", &|r| {
                report
                    .plan
                    .runs
                    .iter()
                    .any(|s| s.id == r.id && s.method == m && s.used_config() == config)
            });
            if !points.is_empty() {
                let label = if same { "paper = fast" } else { v };
                let mut s = series(
                    format!("{} {label}", method_label(m.name())),
                    method_color(m.name()),
                    points,
                );
                s.dashed = v == "paper" && !same;
                presets.series.push(s);
            }
        }
    }
    if !presets.series.is_empty() {
        plot::line_chart(&dir.join("fast-presets"), &presets)?;
        out.push("fast-presets".to_string());
    }
    Ok(out)
}

/// Coordinate: each final Circle model frozen with each dynamics, bars per method.
fn frozen_dynamics(dir: &Path, report: &Report) -> anyhow::Result<Option<String>> {
    let mut chart = BarChart {
        title: format!(
            "Circle: final models frozen, {} interactions per dynamics ({})",
            report.plan.sizes.eval_interactions,
            seeds_note(report)
        ),
        y_label: "reward per interaction".into(),
        categories: (1..=4).map(|d| format!("Dynamics {d}")).collect(),
        groups: Vec::new(),
    };
    for g in report.groups.iter().filter(|g| g.env == "circle") {
        let (vals, errs): (Vec<f64>, Vec<f64>) = (1..=4)
            .map(|d| {
                g.segments
                    .get(&format!("dynamics-{d}"))
                    .copied()
                    .unwrap_or((f64::NAN, 0.0))
            })
            .unzip();
        chart
            .groups
            .push((method_label(&g.method), method_color(&g.method), vals, errs));
    }
    if chart.groups.is_empty() {
        return Ok(None);
    }
    let name = "coordinate-circle-frozen".to_string();
    plot::bar_chart(&dir.join(&name), &chart)?;
    Ok(Some(name))
}

/// Remember: the frozen models with the first five partners in turn.
fn remember(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
    let eval = report.plan.sizes.eval_interactions as f64;
    let mut chart = LineChart {
        title: format!("Circle-N: frozen with the first five partners met ({note})"),
        x_label: format!("interaction (mean of each {WINDOW}); a partner every {eval}"),
        y_label: "reward per interaction".into(),
        verticals: (1..5).map(|k| k as f64 * eval).collect(),
        ..LineChart::default()
    };
    for &m in report.plan.experiment.methods() {
        let mut points = Vec::new();
        for k in 1..=5 {
            let phase = format!("partner-{k}");
            let offset = (k - 1) as f64 * eval;
            points.extend(
                curve(report, &phase, &|r| r.method == m.name())
                    .into_iter()
                    .map(|(x, y, e)| (x + offset, y, e)),
            );
        }
        if points.is_empty() {
            continue;
        }
        // As in the paper, Oracle and SAC also appear as their average over all five.
        if matches!(m.name(), "oracle" | "sac") {
            let avg = points.iter().map(|p| p.1).sum::<f64>() / points.len() as f64;
            chart.references.push(Reference {
                label: format!("{} average ({avg:.0})", method_label(m.name())),
                y: avg,
                color: method_color(m.name()),
            });
        }
        chart.series.push(method_series(m, points));
    }
    draw_lines(dir, "remember".to_string(), &chart)
}

/// OOD: learning with the four crowd-sourced rules, averaged over the rules and seeds.
fn ood(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
    let mut chart = LineChart {
        title: format!(
            "Circle-N models learning with new partners (the four rules averaged; {note})"
        ),
        x_label: format!("interaction with the new partner (mean of each {WINDOW})"),
        y_label: "reward per interaction".into(),
        ..LineChart::default()
    };
    for &m in report.plan.experiment.methods() {
        let per_rule: Vec<Vec<(f64, f64, f64)>> = (1..=4)
            .map(|k| curve(report, &format!("new-{k}"), &|r| r.method == m.name()))
            .filter(|c| !c.is_empty())
            .collect();
        let Some(first) = per_rule.first() else {
            continue;
        };
        let points = (0..first.len())
            .map(|i| {
                let ys: Vec<f64> = per_rule
                    .iter()
                    .filter_map(|c| c.get(i).map(|p| p.1))
                    .collect();
                let (m, se) = mean_se(&ys);
                (first[i].0, m, se)
            })
            .collect();
        chart.series.push(method_series(m, points));
    }
    draw_lines(dir, "ood".to_string(), &chart)
}

/// Bound: the PAC-Bayes bound on cost against the cost measured with new partners.
fn bound(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
    let mut by_key: BTreeMap<&str, Vec<(f64, f64, f64)>> = BTreeMap::new();
    for g in &report.groups {
        let Some(n) = g.extra.get("partners") else {
            continue;
        };
        for key in ["bound", "cost_new", "cost_train"] {
            if let Some((m, se)) = g.extra.get(key) {
                by_key.entry(key).or_default().push((n.0, *m, *se));
            }
        }
    }
    if by_key.is_empty() {
        return Ok(None);
    }
    let label = |k: &str| match k {
        "bound" => "PAC-Bayes bound (δ = 0.05)",
        "cost_new" => "measured cost, 1,000 new partners",
        _ => "measured cost, training partners",
    };
    let color = |k: &str| match k {
        "bound" => BLACK,
        "cost_new" => method_color("lili"),
        _ => method_color("rili"),
    };
    let chart = LineChart {
        title: format!("RILI on Circle-N: bound against measured cost ({note})"),
        x_label: "partners trained with (N)".into(),
        y_label: "normalised cost (0 best, 1 worst)".into(),
        series: by_key
            .into_iter()
            .map(|(k, mut pts)| {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut s = series(label(k).into(), color(k), pts);
                s.dashed = k == "bound";
                s
            })
            .collect(),
        ..LineChart::default()
    };
    let name = "bound".to_string();
    plot::line_chart(&dir.join(&name), &chart)?;
    Ok(Some(name))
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
    }
}
