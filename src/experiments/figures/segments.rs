//! The figures of the phases after learning: frozen models, remembered and new partners, the bound.

use std::path::Path;

use std::collections::BTreeMap;

use plotters::style::{BLACK, RGBColor};

use super::{curve, draw_lines, method_series, seeds_note_in, series};
use crate::experiments::report::{Report, WINDOW, mean_se};
use crate::plot::{self, BarChart, LineChart, Reference, method_color, method_label};

/// Coordinate: each final Circle model frozen with each dynamics, bars per method.
pub(super) fn frozen_dynamics(dir: &Path, report: &Report) -> anyhow::Result<Option<String>> {
    let mut chart = BarChart {
        title: format!(
            "Circle: final models frozen, {} interactions per dynamics ({})",
            report.plan.sizes.eval_interactions,
            seeds_note_in(report, "circle")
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
pub(super) fn remember(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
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
pub(super) fn ood(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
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
pub(super) fn bound(dir: &Path, report: &Report, note: &str) -> anyhow::Result<Option<String>> {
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
    let new_partners = report.plan.sizes.eval_interactions;
    let label = |k: &str| match k {
        "bound" => "PAC-Bayes bound (δ = 0.05)".to_string(),
        "cost_new" => format!("measured cost, {new_partners} new partners"),
        _ => "measured cost, training partners".to_string(),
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
                let mut s = series(label(k), color(k), pts);
                s.dashed = k == "bound";
                s.markers = true;
                s
            })
            .collect(),
        // Costs are normalised to [0, 1], so a bound above 1 says nothing.
        references: vec![Reference {
            label: "the worst cost (1): a bound above it says nothing".into(),
            y: 1.0,
            color: RGBColor(127, 127, 127),
        }],
        ..LineChart::default()
    };
    let name = "bound".to_string();
    plot::line_chart(&dir.join(&name), &chart)?;
    Ok(Some(name))
}
