//! `rili experiment report`: what a plan's finished runs show, as CSV, JSON and figures.
//!
//! `summary.csv` has one row per finished run, `windows.csv` one row per run and 100-interaction
//! window of its learning, `segments.csv` the same for the phases after learning, and
//! `summary.json` the same numbers with each group's mean and standard error over seeds and the
//! runs still missing. The figures are drawn from these numbers ([`super::figures`]).
//!
//! An earlier report of the same plan (its `summary.json`) can stand in for runs that the
//! directory has not finished, so that runs made in several directories, on several machines,
//! report as one plan: the files are those that one directory holding every run would give.
//!
//! The parts: `read` reads a finished run's files, `groups` aggregates runs over seeds,
//! `earlier` takes runs from an earlier report, `tables` writes the CSV files.

mod earlier;
mod groups;
mod read;
mod tables;

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::plan::Plan;
use super::run::is_done;
use super::{load_plan, run_dir};

pub use groups::Group;
pub use read::{CIRCLE_WORST_REWARD, Rows, read_rows};

/// Interactions per window of the learning curves (the paper smooths over 100).
pub const WINDOW: u64 = 100;

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

/// Mean and standard error of the mean (0 for a single value).
pub fn mean_se(xs: &[f64]) -> (f64, f64) {
    let m = mean(xs);
    if xs.len() < 2 {
        return (m, 0.0);
    }
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
    (m, (var / xs.len() as f64).sqrt())
}

/// Means of consecutive windows of `width` (the last one may be shorter).
pub fn window_means(xs: &[f64], width: usize) -> Vec<f64> {
    xs.chunks(width).map(mean).collect()
}

/// One finished run as `summary.csv` shows it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunRow {
    /// The run's id.
    pub id: String,
    /// Experiment name.
    pub experiment: String,
    /// Environment.
    pub env: String,
    /// Method.
    pub method: String,
    /// Variant within the experiment, if any.
    pub variant: Option<String>,
    /// Preset of hyper-parameters.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// Switch probability while learning.
    pub p_switch: f64,
    /// Learning interactions.
    pub interactions: u64,
    /// Mean reward over the whole learning phase.
    pub mean_reward: f64,
    /// Mean reward over its last 1,000 interactions.
    pub mean_reward_last_1000: f64,
    /// Seconds of learning.
    pub elapsed_s: f64,
    /// Mean reward of each phase after learning, by name.
    pub segments: BTreeMap<String, f64>,
    /// The experiment's own numbers (the bound's cost, KL and bound), by name.
    pub extra: BTreeMap<String, f64>,
}

/// A window of a learning curve (or of a phase after learning).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WindowRow {
    /// The run's id.
    pub id: String,
    /// The phase: `learning` or a segment's name.
    pub phase: String,
    /// First interaction of the window (1-based).
    pub window_start: u64,
    /// Last interaction of the window.
    pub window_end: u64,
    /// Mean reward over the window.
    pub mean_reward: f64,
}

/// What a report found.
#[derive(Debug, Serialize)]
pub struct Report {
    /// The plan reported on.
    pub plan: Plan,
    /// One row per finished run.
    pub runs: Vec<RunRow>,
    /// The windows of every finished run.
    pub windows: Vec<WindowRow>,
    /// Ids of the runs that have not finished.
    pub missing: Vec<String>,
    /// Mean and standard error over seeds, per environment, method and variant.
    pub groups: Vec<Group>,
    /// The figures written, relative to the plan's directory.
    pub figures: Vec<String>,
}

impl Report {
    /// What was written, a table of the finished groups ([`Report::groups_table`]) and what
    /// is missing.
    pub fn describe(&self, dir: &Path) -> String {
        let mut out = format!(
            "{}: {} of {} runs finished; wrote summary.csv, windows.csv, segments.csv, summary.json",
            self.plan.experiment,
            self.runs.len(),
            self.plan.runs.len()
        );
        for f in &self.figures {
            out += &format!(", {f}");
        }
        out += &format!(" in {}", dir.display());
        if !self.groups.is_empty() {
            out += "\n";
            out += &self.groups_table();
        }
        if !self.missing.is_empty() {
            let shown: Vec<&str> = self.missing.iter().take(8).map(String::as_str).collect();
            out += &format!(
                "\nmissing {} runs: {}{}",
                self.missing.len(),
                shown.join(", "),
                if self.missing.len() > shown.len() {
                    ", …"
                } else {
                    ""
                }
            );
        }
        out
    }
}

/// Aggregates the finished runs of the plan in `dir` and writes the report's files there. A run
/// `dir` has not finished is taken from the first of the `earlier` reports that has it, planned
/// as now (under its name or another); an earlier report of another experiment or other sizes
/// is refused before anything is written.
pub fn write(dir: &Path, earlier: &[PathBuf]) -> anyhow::Result<Report> {
    let plan = load_plan(dir)?;
    let earlier = earlier
        .iter()
        .map(|p| earlier::read(p, &plan, dir))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut runs = Vec::new();
    let mut windows = Vec::new();
    let mut missing = Vec::new();
    for spec in &plan.runs {
        let rd = run_dir(dir, spec);
        if is_done(&rd) {
            let (row, w) =
                read::run(&plan, spec, &rd).with_context(|| format!("run {}", spec.id))?;
            runs.push(row);
            windows.extend(w);
        } else if let Some((row, w)) = earlier.iter().find_map(|e| e.run(spec)) {
            runs.push(row);
            windows.extend(w);
        } else {
            missing.push(spec.id.clone());
        }
    }
    let groups = groups::of(&plan, &runs);
    let mut report = Report {
        plan,
        runs,
        windows,
        missing,
        groups,
        figures: Vec::new(),
    };
    tables::write_summary(&dir.join("summary.csv"), &report)?;
    tables::write_windows(&dir.join("windows.csv"), &report, true)?;
    tables::write_windows(&dir.join("segments.csv"), &report, false)?;
    report.figures = super::figures::draw(dir, &report)?;
    let json = dir.join("summary.json");
    fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", json.display()))?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn means_standard_errors_and_windows() {
        assert_eq!(mean_se(&[2.0]), (2.0, 0.0));
        let (m, se) = mean_se(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((se - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(window_means(&[1.0, 3.0, 5.0, 7.0, 9.0], 2), [2.0, 6.0, 9.0]);
    }
}
