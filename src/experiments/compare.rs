//! `rili experiment compare`: finished or running runs, grouped under labels, as one figure and
//! one table, each group's mean over its runs with the standard error.
//!
//! A run is any directory with an `interactions.csv` as `rili simulate` writes it: a run of
//! `simulate` (with `--agent-config`, say) or a plan's `runs/<id>/`. A group's runs are its
//! seeds; its mean needs them to be of one length, and every run compared must be of one
//! environment where its `summary.json` names it.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use anyhow::{Context, bail};

use super::report::{Rows, mean_se, read_rows, window_means};
use super::run::{INTERACTIONS_FILE, SUMMARY_FILE};
use crate::plot::{self, LineChart, Series, palette};

/// One group of runs: `LABEL=DIR[,DIR...]` on the command line.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// The group's name in the table and the legend.
    pub label: String,
    /// Its runs' directories.
    pub dirs: Vec<PathBuf>,
}

impl FromStr for Group {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let usage = || format!("{s:?} is not LABEL=DIR[,DIR...]");
        let (label, dirs) = s.split_once('=').ok_or_else(usage)?;
        let dirs: Vec<PathBuf> = dirs
            .split(',')
            .filter(|d| !d.is_empty())
            .map(PathBuf::from)
            .collect();
        if label.trim().is_empty() || dirs.is_empty() {
            return Err(usage());
        }
        Ok(Self {
            label: label.trim().to_string(),
            dirs,
        })
    }
}

/// Mean and standard error over a group's runs of the mean reward over interactions
/// `from..=to` (1-based).
#[derive(Clone, Debug, PartialEq)]
pub struct Span {
    /// First interaction.
    pub from: u64,
    /// Last interaction.
    pub to: u64,
    /// Mean over the runs.
    pub mean: f64,
    /// Standard error of that mean; `None` for a group of one run, which has none.
    pub se: Option<f64>,
}

/// A group's numbers.
#[derive(Clone, Debug)]
pub struct Compared {
    /// The group's label.
    pub label: String,
    /// Its runs.
    pub runs: usize,
    /// Interactions in each run.
    pub interactions: u64,
    /// The figure's points: each window of `window` interactions.
    pub windows: Vec<Span>,
    /// The table's columns: each block of `every` interactions, then the whole run.
    pub blocks: Vec<Span>,
    /// Each run's partners over its last block of `every` interactions.
    pub partners: Vec<PartnerSpan>,
}

/// The interactions of one run with one partner over a block, and their mean reward: which
/// partners a block holds differs between runs, and their rewards differ more than runs do.
#[derive(Clone, Debug, PartialEq)]
pub struct PartnerSpan {
    /// The run's directory.
    pub run: PathBuf,
    /// First interaction of the block.
    pub from: u64,
    /// Last interaction of the block.
    pub to: u64,
    /// The partner (the `partner` column of `interactions.csv`).
    pub partner: u64,
    /// Its interactions in the block.
    pub interactions: usize,
    /// Their mean reward.
    pub mean: f64,
}

/// Reads every group's runs and aggregates them; an error names the first thing wrong and
/// nothing is read further.
pub fn compare(groups: &[Group], window: u64, every: u64) -> anyhow::Result<Vec<Compared>> {
    let mut labels = BTreeSet::new();
    let mut env: Option<(String, PathBuf)> = None;
    let mut out = Vec::new();
    for group in groups {
        if !labels.insert(group.label.as_str()) {
            bail!("the label {:?} names two groups", group.label);
        }
        let mut runs = Vec::new();
        for (i, dir) in group.dirs.iter().enumerate() {
            if group.dirs[..i].contains(dir) {
                bail!("{} is listed twice in {:?}", dir.display(), group.label);
            }
            if let Some(e) = run_env(dir)? {
                match &env {
                    Some((first, at)) if *first != e => bail!(
                        "{} is a run in {first} and {} a run in {e}: compare runs of one environment",
                        at.display(),
                        dir.display()
                    ),
                    Some(_) => {}
                    None => env = Some((e, dir.clone())),
                }
            }
            runs.push(rows(dir)?);
        }
        let partners = runs
            .iter()
            .zip(&group.dirs)
            .flat_map(|(rows, dir)| partner_spans(rows, dir, every))
            .collect();
        let runs: Vec<Vec<f64>> = runs.into_iter().map(|r| r.rewards).collect();
        let n = runs[0].len();
        if let Some((j, other)) = runs.iter().enumerate().find(|(_, r)| r.len() != n) {
            bail!(
                "the runs of {:?} differ in length ({n} interactions in {}, {} in {}): a group's \
                 mean needs runs of one length",
                group.label,
                group.dirs[0].display(),
                other.len(),
                group.dirs[j].display()
            );
        }
        let mut blocks = spans(&runs, every);
        blocks.push(spans(&runs, n as u64).remove(0));
        out.push(Compared {
            label: group.label.clone(),
            runs: runs.len(),
            interactions: n as u64,
            windows: spans(&runs, window),
            blocks,
            partners,
        });
    }
    Ok(out)
}

/// The environment a run's `summary.json` names, if it has one (a run still learning has none).
fn run_env(dir: &Path) -> anyhow::Result<Option<String>> {
    let path = dir.join(SUMMARY_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a run's summary.json", path.display()))?;
    Ok(summary["env"].as_str().map(str::to_string))
}

fn rows(dir: &Path) -> anyhow::Result<Rows> {
    let path = dir.join(INTERACTIONS_FILE);
    if !path.exists() {
        bail!(
            "{} has no {INTERACTIONS_FILE}: a run is a directory that `rili simulate` or \
             `rili experiment run` wrote",
            dir.display()
        );
    }
    let rows = read_rows(&path)?;
    if rows.rewards.is_empty() {
        bail!("{} holds no interaction yet", path.display());
    }
    Ok(rows)
}

/// A run's partners over its last block of `every` interactions (the last full one, or the
/// whole run when it is shorter), in the order of their numbers.
fn partner_spans(rows: &Rows, dir: &Path, every: u64) -> Vec<PartnerSpan> {
    let n = rows.rewards.len() as u64;
    let from = if n >= every {
        (n / every - 1) * every
    } else {
        0
    };
    let to = (from + every).min(n);
    let (from, to) = (from as usize, to as usize);
    let mut by: BTreeMap<u64, (usize, f64)> = BTreeMap::new();
    for (p, r) in rows.partners[from..to].iter().zip(&rows.rewards[from..to]) {
        let e = by.entry(*p).or_default();
        e.0 += 1;
        e.1 += r;
    }
    by.into_iter()
        .map(|(partner, (k, sum))| PartnerSpan {
            run: dir.to_path_buf(),
            from: from as u64 + 1,
            to: to as u64,
            partner,
            interactions: k,
            mean: sum / k as f64,
        })
        .collect()
}

/// Mean ± standard error over runs of each block of `width` interactions.
fn spans(runs: &[Vec<f64>], width: u64) -> Vec<Span> {
    let per_run: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| window_means(r, width as usize))
        .collect();
    let n = runs[0].len() as u64;
    (0..per_run[0].len())
        .map(|k| {
            let (mean, se) = mean_se(&per_run.iter().map(|w| w[k]).collect::<Vec<_>>());
            let from = k as u64 * width + 1;
            Span {
                from,
                to: (from + width - 1).min(n),
                mean,
                se: (runs.len() > 1).then_some(se),
            }
        })
        .collect()
}

/// Writes `dir/name.csv` (the table), `dir/name-windows.csv` (the figure's points),
/// `dir/name-partners.csv` (each run's partners over its last block) and the figure
/// `dir/name.{png,svg}`; answers the paths written.
pub fn write(
    dir: &Path,
    name: &str,
    title: &str,
    window: u64,
    compared: &[Compared],
) -> anyhow::Result<Vec<PathBuf>> {
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let table = dir.join(format!("{name}.csv"));
    let windows = dir.join(format!("{name}-windows.csv"));
    write_spans(&table, compared, |c| c.blocks.as_slice())?;
    write_spans(&windows, compared, |c| c.windows.as_slice())?;
    let partners = dir.join(format!("{name}-partners.csv"));
    write_partners(&partners, compared)?;
    let chart = LineChart {
        title: title.to_string(),
        x_label: "interaction".into(),
        y_label: format!("reward per interaction (mean over runs, windows of {window})"),
        series: compared
            .iter()
            .enumerate()
            .map(|(i, c)| Series {
                label: format!(
                    "{} ({} run{})",
                    c.label,
                    c.runs,
                    if c.runs == 1 { "" } else { "s" }
                ),
                color: palette(i),
                points: c
                    .windows
                    .iter()
                    .map(|s| ((s.from + s.to) as f64 / 2.0, s.mean))
                    .collect(),
                err: Some(c.windows.iter().map(|s| s.se.unwrap_or(0.0)).collect()),
                dashed: false,
                markers: false,
            })
            .collect(),
        ..LineChart::default()
    };
    let mut paths = vec![table, windows, partners];
    paths.extend(plot::line_chart(&dir.join(name), &chart)?);
    Ok(paths)
}

fn write_spans(
    path: &Path,
    compared: &[Compared],
    spans: impl Fn(&Compared) -> &[Span],
) -> anyhow::Result<()> {
    let header = [
        "label",
        "runs",
        "from",
        "to",
        "mean_reward",
        "standard_error",
    ];
    let rows = compared.iter().flat_map(|c| {
        spans(c).iter().map(|s| {
            vec![
                c.label.clone(),
                c.runs.to_string(),
                s.from.to_string(),
                s.to.to_string(),
                format!("{:.4}", s.mean),
                s.se.map_or_else(String::new, |se| format!("{se:.4}")),
            ]
        })
    });
    write_csv(path, &header, rows)
}

fn write_partners(path: &Path, compared: &[Compared]) -> anyhow::Result<()> {
    let header = [
        "label",
        "run",
        "from",
        "to",
        "partner",
        "interactions",
        "mean_reward",
    ];
    let rows = compared.iter().flat_map(|c| {
        c.partners.iter().map(|p| {
            vec![
                c.label.clone(),
                p.run.display().to_string(),
                p.from.to_string(),
                p.to.to_string(),
                p.partner.to_string(),
                p.interactions.to_string(),
                format!("{:.4}", p.mean),
            ]
        })
    });
    write_csv(path, &header, rows)
}

fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) -> anyhow::Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    w.write_record(header)?;
    for row in rows {
        w.write_record(row)?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The table as text: a row per group, a column per block and one for the whole run.
pub fn table(compared: &[Compared]) -> String {
    let mut out = String::new();
    for c in compared {
        let _ = writeln!(
            out,
            "{} ({} run{}, {} interactions each):",
            c.label,
            c.runs,
            if c.runs == 1 { "" } else { "s" },
            c.interactions
        );
        let last = c.blocks.len() - 1;
        for (k, s) in c.blocks.iter().enumerate() {
            let what = if k == last {
                "whole run".to_string()
            } else {
                format!("{}-{}", s.from, s.to)
            };
            match s.se {
                Some(se) => writeln!(out, "  {what:>13}  {:9.1} ± {se:.1}", s.mean),
                None => writeln!(out, "  {what:>13}  {:9.1}", s.mean),
            }
            .ok();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_group_is_a_label_and_its_directories() {
        let g: Group = "fast=a/s1,a/s2".parse().unwrap();
        assert_eq!(g.label, "fast");
        assert_eq!(g.dirs, [PathBuf::from("a/s1"), PathBuf::from("a/s2")]);
        for bad in ["fast", "=a", "fast=", " =a"] {
            let err = bad.parse::<Group>().unwrap_err();
            assert!(err.contains("is not LABEL=DIR"), "{bad}: {err}");
        }
    }

    #[test]
    fn spans_are_means_over_runs_of_each_block() {
        let runs = vec![vec![1.0, 2.0, 3.0, 4.0, 5.0], vec![3.0, 4.0, 5.0, 6.0, 7.0]];
        let s = spans(&runs, 2);
        assert_eq!(s.len(), 3);
        assert_eq!(
            (s[0].from, s[0].to, s[0].mean, s[0].se),
            (1, 2, 2.5, Some(1.0))
        );
        assert_eq!((s[2].from, s[2].to, s[2].mean), (5, 5, 6.0));
    }

    #[test]
    fn a_runs_partners_are_counted_over_its_last_full_block() {
        let rows = Rows {
            rewards: vec![-1.0, -2.0, -3.0, -4.0, -5.0, -6.0, -7.0],
            partners: vec![0, 1, 2, 2, 0, 2, 1],
        };
        // Blocks of 3: 1-3, 4-6, then 7 alone; the last full one is 4-6.
        let got = partner_spans(&rows, Path::new("r"), 3);
        let seen: Vec<(u64, u64, u64, usize, f64)> = got
            .iter()
            .map(|p| (p.from, p.to, p.partner, p.interactions, p.mean))
            .collect();
        assert_eq!(seen, [(4, 6, 0, 1, -5.0), (4, 6, 2, 2, -5.0)]);
        // A run shorter than a block: the whole run.
        let got = partner_spans(&rows, Path::new("r"), 10);
        assert_eq!((got[0].from, got[0].to), (1, 7));
        assert_eq!(got.iter().map(|p| p.interactions).sum::<usize>(), 7);
    }

    #[test]
    fn one_run_has_no_standard_error() {
        let s = spans(&[vec![1.0, 2.0, 3.0]], 2);
        assert_eq!((s[0].mean, s[0].se), (1.5, None));
        assert_eq!((s[1].mean, s[1].se), (3.0, None));
    }
}
