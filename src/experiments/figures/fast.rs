//! The `fast` experiment's figures: RILI with each change, each method with both presets.

use std::path::Path;

use super::{curve, seeds_text, series};
use crate::experiments::plan::{fast_overrides, used_config};
use crate::experiments::report::{Report, WINDOW};
use crate::plot::{self, LineChart, method_color, method_label, palette};

/// Fast: RILI's curve with each change and all of them, and each method with both presets.
pub(super) fn fast(dir: &Path, report: &Report) -> anyhow::Result<Vec<String>> {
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
    // Methods have run different numbers of seeds here: the title says "up to". A report
    // without the paper's runs (a sweep of `fast` runs alone) draws no dashed curve.
    let against = if presets.series.iter().any(|s| s.dashed) {
        "the paper's settings (dashed) against fast"
    } else {
        "the fast preset"
    };
    presets.title = format!(
        "Circle, {against} ({}, bands ± SE)",
        seeds_text(report, false)
    );
    if !presets.series.is_empty() {
        plot::line_chart(&dir.join("fast-presets"), &presets)?;
        out.push("fast-presets".to_string());
    }
    Ok(out)
}
