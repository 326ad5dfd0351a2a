//! Reading a finished run: its interactions, the phases after learning, and the bound
//! experiment's numbers.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::Context;

use super::{RunRow, WINDOW, WindowRow, mean, window_means};
use crate::experiments::plan::{Experiment, Plan, RunSpec};
use crate::experiments::run::{INTERACTIONS_FILE, KL_FILE, SUMMARY_FILE, segment_file};
use crate::stats::bound::pac_bayes_bound;

/// The rows of one CSV file of a run: interaction and reward, then the measures.
#[derive(Clone, Debug, Default)]
pub struct Rows {
    /// Rewards, in order.
    pub rewards: Vec<f64>,
    /// The partner of each interaction.
    pub partners: Vec<u64>,
}

/// Reads `interactions.csv` or a segment's CSV.
pub fn read_rows(path: &Path) -> anyhow::Result<Rows> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rows = Rows::default();
    for (i, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("{}: row {}", path.display(), i + 1))?;
        let field = |k: usize| -> anyhow::Result<&str> {
            record
                .get(k)
                .with_context(|| format!("{}: row {} is short", path.display(), i + 1))
        };
        rows.partners.push(field(1)?.parse()?);
        rows.rewards.push(field(2)?.parse()?);
    }
    Ok(rows)
}

/// Reads a finished run.
pub(super) fn run(
    plan: &Plan,
    spec: &RunSpec,
    dir: &Path,
) -> anyhow::Result<(RunRow, Vec<WindowRow>)> {
    let summary_path = dir.join(SUMMARY_FILE);
    let summary: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(&summary_path)
            .with_context(|| format!("reading {}", summary_path.display()))?,
    )
    .with_context(|| format!("{} is not JSON", summary_path.display()))?;
    let rows = read_rows(&dir.join(INTERACTIONS_FILE))?;
    let mut windows = Vec::new();
    push_windows(&mut windows, &spec.id, "learning", &rows.rewards);
    let mut segments = BTreeMap::new();
    let mut segment_rows = BTreeMap::new();
    for segment in &spec.segments {
        let rows = read_rows(&dir.join(segment_file(segment)))?;
        push_windows(&mut windows, &spec.id, &segment.name, &rows.rewards);
        // Empty for a partner a short run never met.
        if !rows.rewards.is_empty() {
            segments.insert(segment.name.clone(), mean(&rows.rewards));
        }
        segment_rows.insert(segment.name.clone(), rows);
    }
    let extra = match plan.experiment {
        Experiment::Bound => bound_numbers(spec, dir, &segment_rows)?,
        _ => BTreeMap::new(),
    };
    let last = &rows.rewards[rows.rewards.len().saturating_sub(1000)..];
    let row = RunRow {
        id: spec.id.clone(),
        experiment: plan.experiment.name().to_string(),
        env: spec.env.name().to_string(),
        method: spec.method.name().to_string(),
        variant: spec.variant.clone(),
        preset: plan.sizes.preset.name().to_string(),
        seed: spec.seed,
        p_switch: spec.p_switch,
        interactions: rows.rewards.len() as u64,
        mean_reward: mean(&rows.rewards),
        mean_reward_last_1000: mean(last),
        elapsed_s: summary["elapsed_s"].as_f64().unwrap_or(0.0),
        segments,
        extra,
    };
    Ok((row, windows))
}

fn push_windows(out: &mut Vec<WindowRow>, id: &str, phase: &str, rewards: &[f64]) {
    for (k, m) in window_means(rewards, WINDOW as usize)
        .into_iter()
        .enumerate()
    {
        let start = k as u64 * WINDOW + 1;
        out.push(WindowRow {
            id: id.to_string(),
            phase: phase.to_string(),
            window_start: start,
            window_end: (start + WINDOW - 1).min(rewards.len() as u64),
            mean_reward: m,
        });
    }
}

/// The worst total reward of an interaction in the circle family: the ego is never more than
/// 4.21 from the partner (10 steps of at most 0.2 per axis from (0, 0.5), partner on the unit
/// circle), so the cost `-reward / (100 · 10 · 4.21)` lies in [0, 1] as PAC-Bayes needs.
pub const CIRCLE_WORST_REWARD: f64 = 100.0 * 10.0 * 4.21;

/// The bound experiment's numbers: normalised cost with the training partners and with new
/// ones, the KL term and the bound.
fn bound_numbers(
    spec: &RunSpec,
    dir: &Path,
    segments: &BTreeMap<String, Rows>,
) -> anyhow::Result<BTreeMap<String, f64>> {
    let cost = |name: &str| -> anyhow::Result<f64> {
        let rows = segments
            .get(name)
            .with_context(|| format!("{}: no phase {name}", dir.display()))?;
        Ok(-mean(&rows.rewards) / CIRCLE_WORST_REWARD)
    };
    let n = spec.pool.unwrap_or(0) as f64;
    let kl = read_kl(dir)?;
    let cost_train = cost("train-partners")?;
    let mut out = BTreeMap::new();
    out.insert("partners".to_string(), n);
    out.insert("cost_train".to_string(), cost_train);
    out.insert("cost_new".to_string(), cost("new-partners")?);
    out.insert("kl".to_string(), kl);
    out.insert(
        "bound".to_string(),
        pac_bayes_bound(cost_train, kl, n, 0.05),
    );
    Ok(out)
}

/// The KL term a bound run measured with its training partners (`kl.json`).
fn read_kl(dir: &Path) -> anyhow::Result<f64> {
    let path = dir.join(KL_FILE);
    let value: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?,
    )?;
    value["kl"]
        .as_f64()
        .with_context(|| format!("{} has no kl", path.display()))
}
