//! An earlier report's runs, standing in for runs a directory has not finished.

use std::fs;
use std::path::Path;

use anyhow::{Context, bail};
use serde::Deserialize;

use super::{RunRow, WindowRow};
use crate::experiments::plan::{Plan, RunSpec};

/// The runs of an earlier report, as its `summary.json` holds them.
#[derive(Deserialize)]
pub(super) struct Earlier {
    plan: Plan,
    runs: Vec<RunRow>,
    windows: Vec<WindowRow>,
}

/// Reads an earlier report and checks that it reports the experiment of `plan`, the plan of
/// `dir`, at its sizes.
pub(super) fn read(path: &Path, plan: &Plan, dir: &Path) -> anyhow::Result<Earlier> {
    let text = fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let earlier: Earlier = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not a report's summary.json (`rili experiment report` writes one)",
            path.display()
        )
    })?;
    if earlier.plan.experiment != plan.experiment {
        bail!(
            "{} reports the experiment {}, and {} holds {}",
            path.display(),
            earlier.plan.experiment,
            dir.display(),
            plan.experiment
        );
    }
    if earlier.plan.sizes != plan.sizes {
        bail!(
            "{} reports {} at other sizes than the plan in {}",
            path.display(),
            plan.experiment,
            dir.display()
        );
    }
    Ok(earlier)
}

impl Earlier {
    /// The earlier row and windows of `spec`, if this report has its run and the run was
    /// planned there exactly as now, or under another name (a variant renamed) with the same
    /// learning and phases after it, relabelled with `spec`'s name. A plan of another version
    /// of rili may differ in some runs (a variant added, a preset's keys changed); a run it
    /// planned otherwise learned something else and is not taken.
    pub(super) fn run(&self, spec: &RunSpec) -> Option<(RunRow, Vec<WindowRow>)> {
        let alike = |r: &&RunSpec| {
            RunSpec {
                index: spec.index,
                ..(*r).clone()
            } == *spec
        };
        let planned = (self.plan.runs.iter().find(|r| r.id == spec.id))
            .filter(alike)
            .or_else(|| self.plan.runs.iter().find(|r| spec.repeats(r)))?;
        let row = self.runs.iter().find(|r| r.id == planned.id)?;
        let row = RunRow {
            id: spec.id.clone(),
            variant: spec.variant.clone(),
            ..row.clone()
        };
        let windows = (self.windows.iter())
            .filter(|w| w.id == planned.id)
            .map(|w| WindowRow {
                id: spec.id.clone(),
                ..w.clone()
            })
            .collect();
        Some((row, windows))
    }
}
