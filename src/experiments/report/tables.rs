//! `summary.csv`, `windows.csv` and `segments.csv`.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;

use super::{Report, RunRow};

/// The phases after learning and the experiment's own columns of `summary.csv`.
fn extra_columns(report: &Report) -> (Vec<String>, Vec<String>) {
    let mut segments: Vec<String> = Vec::new();
    for spec in &report.plan.runs {
        for s in &spec.segments {
            if !segments.contains(&s.name) {
                segments.push(s.name.clone());
            }
        }
    }
    let mut extra: Vec<String> = report
        .runs
        .iter()
        .flat_map(|r| r.extra.keys().cloned())
        .collect();
    extra.sort();
    extra.dedup();
    (segments, extra)
}

/// The columns that name a run, first in both CSV files.
const RUN_COLUMNS: [&str; 5] = ["experiment", "env", "method", "preset", "seed"];

/// The values of [`RUN_COLUMNS`] for `r`.
fn run_values(r: &RunRow) -> Vec<String> {
    vec![
        r.experiment.clone(),
        r.env.clone(),
        r.method.clone(),
        r.preset.clone(),
        r.seed.to_string(),
    ]
}

/// Writes `summary.csv`: a row per run.
pub(super) fn write_summary(path: &Path, report: &Report) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let (segments, extra) = extra_columns(report);
    let mut header: Vec<String> = RUN_COLUMNS
        .into_iter()
        .chain([
            "p_switch",
            "interactions",
            "mean_reward",
            "mean_reward_last_1000",
            "elapsed_s",
            "variant",
        ])
        .map(str::to_string)
        .collect();
    header.extend(
        segments
            .iter()
            .map(|s| format!("mean_reward_{}", s.replace('-', "_"))),
    );
    header.extend(extra.iter().cloned());
    w.write_record(&header)?;
    for r in &report.runs {
        let mut rec = run_values(r);
        rec.extend([
            r.p_switch.to_string(),
            r.interactions.to_string(),
            r.mean_reward.to_string(),
            r.mean_reward_last_1000.to_string(),
            format!("{:.1}", r.elapsed_s),
            r.variant.clone().unwrap_or_default(),
        ]);
        let opt = |v: Option<&f64>| v.map(f64::to_string).unwrap_or_default();
        rec.extend(segments.iter().map(|s| opt(r.segments.get(s))));
        rec.extend(extra.iter().map(|s| opt(r.extra.get(s))));
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(())
}

/// Writes the windows of learning (`windows.csv`) or of the phases after it (`segments.csv`).
pub(super) fn write_windows(path: &Path, report: &Report, learning: bool) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut header = RUN_COLUMNS.to_vec();
    header.extend(["window_start", "window_end", "mean_reward", "variant"]);
    if !learning {
        header.insert(5, "segment");
    }
    w.write_record(&header)?;
    let by_id: BTreeMap<&str, &RunRow> = report.runs.iter().map(|r| (r.id.as_str(), r)).collect();
    for win in &report.windows {
        if (win.phase == "learning") != learning {
            continue;
        }
        let r = by_id[win.id.as_str()];
        let mut rec = run_values(r);
        rec.extend([
            win.window_start.to_string(),
            win.window_end.to_string(),
            win.mean_reward.to_string(),
            r.variant.clone().unwrap_or_default(),
        ]);
        if !learning {
            rec.insert(5, win.phase.clone());
        }
        w.write_record(&rec)?;
    }
    w.flush()?;
    Ok(())
}
