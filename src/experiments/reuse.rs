//! Learning phases taken from another plan's directory: `rili experiment run --learned-in`.
//!
//! `remember`, `ood` and `coordinate` all learn Circle-N from scratch with the same runs (the
//! paper's "Circle-N models"), and a learning phase is a pure function of its run's learning
//! fields and the preset. A run whose learning some finished run of another plan has already
//! done takes that run's files instead of learning them again, and goes straight on to its
//! own phases after learning; what it writes is what it would have written by itself.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::plan::{Plan, RunSpec};
use super::run::{ENV_FILE, INTERACTIONS_FILE, SUMMARY_FILE};
use super::{load_plan, run_dir};
use crate::sim::{AGENT_FILE, MEMORY_FILE};

/// The files of a finished learning phase, with `summary.json` last: it marks the phase done.
const LEARNED: [&str; 5] = [
    INTERACTIONS_FILE,
    AGENT_FILE,
    MEMORY_FILE,
    ENV_FILE,
    SUMMARY_FILE,
];

/// Where each run's learning comes from.
#[derive(Debug, Default)]
pub struct Sources {
    /// Runs (by id) and the finished run directory of the other plan that learned what they learn.
    pub found: Vec<(String, PathBuf)>,
    /// Runs (by id) whose twin in the other plan has not finished learning: they learn here.
    pub unfinished: Vec<String>,
}

/// Matches the runs of `plan` in `runs` that have not finished learning in `dir` with the
/// finished runs of the plan in `source` that learn exactly what they learn. Changes nothing;
/// an error when `source` holds no plan, is `dir` itself, or learns none of them.
pub fn find(source: &Path, plan: &Plan, dir: &Path, runs: &[&RunSpec]) -> anyhow::Result<Sources> {
    let other = load_plan(source).with_context(|| format!("--learned-in {}", source.display()))?;
    if same_dir(source, dir) {
        bail!(
            "--learned-in {} is the --out directory itself",
            source.display()
        );
    }
    let mut sources = Sources::default();
    let mut twins = 0;
    for run in runs {
        let Some(twin) = other
            .runs
            .iter()
            .find(|r| other.sizes.preset == plan.sizes.preset && r.learns_as(run))
        else {
            continue;
        };
        twins += 1;
        if run_dir(dir, run).join(SUMMARY_FILE).exists() {
            continue;
        }
        let from = run_dir(source, twin);
        if from.join(SUMMARY_FILE).exists() {
            sources.found.push((run.id.clone(), from));
        } else {
            sources.unfinished.push(run.id.clone());
        }
    }
    if twins == 0 {
        bail!(
            "--learned-in {}: no run of its plan ({} with {} interactions per run, preset {}) learns what a run selected here learns ({} with {} interactions, preset {})",
            source.display(),
            other.experiment,
            other.sizes.interactions,
            other.sizes.preset.name(),
            plan.experiment,
            plan.sizes.interactions,
            plan.sizes.preset.name()
        );
    }
    Ok(sources)
}

/// Copies the learning of each run in `sources.found` into its directory under `dir`, dropping
/// any checkpoint of a learning begun there.
pub fn copy(sources: &Sources, dir: &Path) -> anyhow::Result<()> {
    for (id, from) in &sources.found {
        let to = dir.join("runs").join(id);
        fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
        for name in LEARNED {
            // Through a temporary name, so that a copy cut short is never taken for the file.
            let tmp = to.join(format!("{name}.copy.tmp"));
            fs::copy(from.join(name), &tmp).with_context(|| {
                format!("copying {} to {}", from.join(name).display(), to.display())
            })?;
            fs::rename(&tmp, to.join(name))
                .with_context(|| format!("writing {}", to.join(name).display()))?;
        }
        let _ = fs::remove_file(to.join(super::run::CHECKPOINT_FILE));
    }
    Ok(())
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (fs::canonicalize(a), fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
