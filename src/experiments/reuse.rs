//! Learning phases taken from another plan's directory: `rili experiment run --learned-in`.
//!
//! `remember`, `ood` and `coordinate` all learn Circle-N from scratch with the same runs (the
//! paper's "Circle-N models"), and a learning phase is a pure function of its run's learning
//! fields and the preset. A run whose learning some finished run of another plan has already
//! done takes that run's files instead of learning them again, and goes straight on to its
//! own phases after learning; what it writes is what it would have written by itself.
//!
//! A finished run of the same learning over fewer interactions serves too: its learning is the
//! first part of the longer run's, row for row, so the longer run carries on from its end
//! (`end.bin`) instead of learning those interactions again.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::plan::{Plan, RunSpec};
use super::run::{
    END_FILE, ENV_FILE, INTERACTIONS_FILE, SUMMARY_FILE, carry_on, checkpointed_to, learned_to,
};
use super::{load_plan, run_dir};
use crate::sim::{AGENT_FILE, MEMORY_FILE};

/// The files of a finished learning phase, with `summary.json` last: it marks the phase done.
/// `end.bin` is copied where the source has it (a run finished by an older `rili` has not).
const LEARNED: [&str; 6] = [
    INTERACTIONS_FILE,
    AGENT_FILE,
    MEMORY_FILE,
    ENV_FILE,
    END_FILE,
    SUMMARY_FILE,
];

/// Where each run's learning comes from.
#[derive(Debug, Default)]
pub struct Sources {
    /// Runs (by id) and the finished run directory of the other plan that learned what they learn.
    pub found: Vec<(String, PathBuf)>,
    /// Runs (by id) whose twin in the other plan has not finished learning: they learn here.
    pub unfinished: Vec<String>,
    /// Runs (by id) that carry on from the end of a finished run of the other plan that
    /// learned the first of their interactions: its directory and how many it learned.
    pub carried: Vec<(String, PathBuf, u64)>,
    /// Runs (by id) whose shorter twin finished before runs kept the end of their learning
    /// (no `end.bin`): they learn here from the start.
    pub no_end: Vec<(String, PathBuf)>,
}

/// Matches the runs of `plan` in `runs` that have not finished learning in `dir` with the
/// finished runs of the plan in `source` that learn exactly what they learn, or the first part
/// of it. Changes nothing; an error when `source` holds no plan, is `dir` itself, or learns
/// none of them.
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
    let same_preset = other.sizes.preset == plan.sizes.preset;
    for run in runs {
        let twin = other.runs.iter().find(|r| same_preset && r.learns_as(run));
        let shorter = other.runs.iter().find(|r| same_preset && run.carries_on(r));
        let Some(twin) = twin.or(shorter) else {
            continue;
        };
        twins += 1;
        let here = run_dir(dir, run);
        if here.join(SUMMARY_FILE).exists() {
            continue;
        }
        let from = run_dir(source, twin);
        if !from.join(SUMMARY_FILE).exists() {
            sources.unfinished.push(run.id.clone());
        } else if twin.interactions == run.interactions {
            sources.found.push((run.id.clone(), from));
        } else {
            match learned_to(&from)? {
                None => sources.no_end.push((run.id.clone(), from)),
                // A learning begun here that is as far along already goes on as it is.
                Some(n) if checkpointed_to(&here)?.is_some_and(|at| at >= n) => {}
                Some(n) => sources.carried.push((run.id.clone(), from, n)),
            }
        }
    }
    if twins == 0 {
        bail!(
            "--learned-in {}: no run of its plan ({} with {} interactions per run, preset {}) learns what a run selected here learns, or its first part ({} with {} interactions, preset {})",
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
/// any checkpoint of a learning begun there, and starts each run of `sources.carried` from the
/// end of its shorter twin.
pub fn copy(sources: &Sources, dir: &Path) -> anyhow::Result<()> {
    for (id, from) in &sources.found {
        let to = dir.join("runs").join(id);
        fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
        for name in LEARNED {
            if name == END_FILE && !from.join(name).exists() {
                continue;
            }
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
    for (id, from, _) in &sources.carried {
        let to = dir.join("runs").join(id);
        fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
        carry_on(from, &to, id)
            .with_context(|| format!("{id}: carrying on from {}", from.display()))?;
    }
    Ok(())
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (fs::canonicalize(a), fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
