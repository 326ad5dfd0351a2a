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

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::plan::{Experiment, Plan, RunSpec};
use super::run::{INTERACTIONS_FILE, SUMMARY_FILE, is_done, segment_file};
use super::{load_plan, run_dir};
use crate::stats::bound::pac_bayes_bound;

/// Interactions per window of the learning curves (the paper smooths over 100).
pub const WINDOW: u64 = 100;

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

/// One environment × method × variant over its seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Group {
    /// Environment.
    pub env: String,
    /// Method.
    pub method: String,
    /// Variant, if any.
    pub variant: Option<String>,
    /// Seeds finished.
    pub seeds: usize,
    /// Mean reward over the whole learning phase: mean over seeds and its standard error.
    pub mean_reward: (f64, f64),
    /// Mean reward over the last 1,000 learning interactions: mean and standard error.
    pub mean_reward_last_1000: (f64, f64),
    /// Each phase after learning: mean and standard error over seeds.
    pub segments: BTreeMap<String, (f64, f64)>,
    /// The experiment's own numbers: mean and standard error over seeds.
    pub extra: BTreeMap<String, (f64, f64)>,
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

    /// A line per environment, method and variant: the seeds finished, and the mean reward
    /// over the last 1,000 learning interactions and over the whole learning phase as mean ±
    /// standard error over those seeds (± only from two seeds on), in aligned columns.
    pub fn groups_table(&self) -> String {
        let pm = |(m, se): (f64, f64), seeds: usize| {
            if seeds > 1 {
                format!("{m:.1} ± {se:.1}")
            } else {
                format!("{m:.1}")
            }
        };
        let mut rows = vec![[
            "env".to_string(),
            "method".to_string(),
            "variant".to_string(),
            "seeds".to_string(),
            "last 1,000".to_string(),
            "whole run".to_string(),
        ]];
        for g in &self.groups {
            rows.push([
                g.env.clone(),
                g.method.clone(),
                g.variant.clone().unwrap_or_else(|| "-".to_string()),
                g.seeds.to_string(),
                pm(g.mean_reward_last_1000, g.seeds),
                pm(g.mean_reward, g.seeds),
            ]);
        }
        let widths: Vec<usize> = (0..6)
            .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
            .collect();
        let lines: Vec<String> = rows
            .iter()
            .map(|r| {
                let cells: Vec<String> = r
                    .iter()
                    .zip(&widths)
                    .map(|(cell, w)| format!("{cell:<w$}"))
                    .collect();
                cells.join("  ").trim_end().to_string()
            })
            .collect();
        lines.join("\n")
    }
}

/// Reads a finished run.
fn read_run(plan: &Plan, spec: &RunSpec, dir: &Path) -> anyhow::Result<(RunRow, Vec<WindowRow>)> {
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
    let path = dir.join(super::run::KL_FILE);
    let value: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?,
    )?;
    value["kl"]
        .as_f64()
        .with_context(|| format!("{} has no kl", path.display()))
}

fn group_key(r: &RunRow) -> (String, String, Option<String>) {
    (r.env.clone(), r.method.clone(), r.variant.clone())
}

fn groups(plan: &Plan, runs: &[RunRow]) -> Vec<Group> {
    let mut order: Vec<(String, String, Option<String>)> = Vec::new();
    for spec in &plan.runs {
        let key = (
            spec.env.name().to_string(),
            spec.method.name().to_string(),
            spec.variant.clone(),
        );
        if !order.contains(&key) {
            order.push(key);
        }
    }
    order
        .into_iter()
        .filter_map(|key| {
            let members: Vec<&RunRow> = runs.iter().filter(|r| group_key(r) == key).collect();
            if members.is_empty() {
                return None;
            }
            let of = |f: &dyn Fn(&RunRow) -> Option<f64>| {
                mean_se(&members.iter().filter_map(|r| f(r)).collect::<Vec<_>>())
            };
            let names = |f: &dyn Fn(&RunRow) -> Vec<String>| {
                let mut all: Vec<String> = members.iter().flat_map(|r| f(r)).collect();
                all.sort();
                all.dedup();
                all
            };
            let segments = names(&|r| r.segments.keys().cloned().collect())
                .into_iter()
                .map(|s| {
                    let v = of(&|r| r.segments.get(&s).copied());
                    (s, v)
                })
                .collect();
            let extra = names(&|r| r.extra.keys().cloned().collect())
                .into_iter()
                .map(|s| {
                    let v = of(&|r| r.extra.get(&s).copied());
                    (s, v)
                })
                .collect();
            Some(Group {
                env: key.0,
                method: key.1,
                variant: key.2,
                seeds: members.len(),
                mean_reward: of(&|r| Some(r.mean_reward)),
                mean_reward_last_1000: of(&|r| Some(r.mean_reward_last_1000)),
                segments,
                extra,
            })
        })
        .collect()
}

/// The runs of an earlier report, as its `summary.json` holds them.
#[derive(Deserialize)]
struct Earlier {
    plan: Plan,
    runs: Vec<RunRow>,
    windows: Vec<WindowRow>,
}

/// Reads an earlier report and checks that it reports the experiment of `plan`, the plan of
/// `dir`, at its sizes.
fn read_earlier(path: &Path, plan: &Plan, dir: &Path) -> anyhow::Result<Earlier> {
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
    /// planned there exactly as now (a plan of another version of rili may differ in some runs:
    /// a variant added, a preset's keys changed; only the runs it planned alike are taken).
    fn run(&self, spec: &RunSpec) -> Option<(&RunRow, impl Iterator<Item = &WindowRow>)> {
        let alike = |r: &&RunSpec| {
            RunSpec {
                index: spec.index,
                ..(*r).clone()
            } == *spec
        };
        self.plan
            .runs
            .iter()
            .find(|r| r.id == spec.id)
            .filter(alike)?;
        let row = self.runs.iter().find(|r| r.id == spec.id)?;
        Some((row, self.windows.iter().filter(|w| w.id == spec.id)))
    }
}

/// Aggregates the finished runs of the plan in `dir` and writes the report's files there. A run
/// `dir` has not finished is taken from the first of the `earlier` reports that has it, planned
/// as now; an earlier report of another experiment or other sizes is refused before anything is
/// written.
pub fn write(dir: &Path, earlier: &[PathBuf]) -> anyhow::Result<Report> {
    let plan = load_plan(dir)?;
    let earlier = earlier
        .iter()
        .map(|p| read_earlier(p, &plan, dir))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut runs = Vec::new();
    let mut windows = Vec::new();
    let mut missing = Vec::new();
    for spec in &plan.runs {
        let rd = run_dir(dir, spec);
        if is_done(&rd) {
            let (row, w) =
                read_run(&plan, spec, &rd).with_context(|| format!("run {}", spec.id))?;
            runs.push(row);
            windows.extend(w);
        } else if let Some((row, w)) = earlier.iter().find_map(|e| e.run(spec)) {
            runs.push(row.clone());
            windows.extend(w.cloned());
        } else {
            missing.push(spec.id.clone());
        }
    }
    let groups = groups(&plan, &runs);
    let mut report = Report {
        plan,
        runs,
        windows,
        missing,
        groups,
        figures: Vec::new(),
    };
    write_summary_csv(&dir.join("summary.csv"), &report)?;
    write_windows_csv(&dir.join("windows.csv"), &report, true)?;
    write_windows_csv(&dir.join("segments.csv"), &report, false)?;
    report.figures = super::figures::draw(dir, &report)?;
    let json = dir.join("summary.json");
    fs::write(&json, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("writing {}", json.display()))?;
    Ok(report)
}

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

fn write_summary_csv(path: &Path, report: &Report) -> anyhow::Result<()> {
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

fn write_windows_csv(path: &Path, report: &Report, learning: bool) -> anyhow::Result<()> {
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

/// The report's directory for figures (the plan's directory itself).
pub fn figure_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_groups_table_gives_each_group_its_seeds_and_means_in_columns() {
        use crate::experiments::plan::{Experiment, Plan, Sizes};
        let group = |variant: Option<&str>, seeds, last, whole| Group {
            env: "circle".into(),
            method: "rili".into(),
            variant: variant.map(String::from),
            seeds,
            mean_reward: whole,
            mean_reward_last_1000: last,
            segments: BTreeMap::new(),
            extra: BTreeMap::new(),
        };
        let report = Report {
            plan: Plan::new(Experiment::Fast, Sizes::paper()),
            runs: Vec::new(),
            windows: Vec::new(),
            missing: Vec::new(),
            groups: vec![
                group(Some("paper"), 3, (-684.25, 71.32), (-815.6, 16.44)),
                group(Some("explore-100"), 1, (-497.14, 0.0), (-739.1, 0.0)),
                group(None, 2, (-5.0, 0.5), (-6.0, 0.25)),
            ],
            figures: Vec::new(),
        };
        assert_eq!(
            report.groups_table(),
            [
                "env     method  variant      seeds  last 1,000     whole run",
                "circle  rili    paper        3      -684.2 ± 71.3  -815.6 ± 16.4",
                "circle  rili    explore-100  1      -497.1         -739.1",
                "circle  rili    -            2      -5.0 ± 0.5     -6.0 ± 0.2",
            ]
            .join("\n")
        );
    }

    #[test]
    fn means_standard_errors_and_windows() {
        assert_eq!(mean_se(&[2.0]), (2.0, 0.0));
        let (m, se) = mean_se(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((se - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(window_means(&[1.0, 3.0, 5.0, 7.0, 9.0], 2), [2.0, 6.0, 9.0]);
    }
}
