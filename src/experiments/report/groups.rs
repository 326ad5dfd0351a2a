//! Runs aggregated over seeds: a group per environment, method and variant.

use std::collections::BTreeMap;

use serde::Serialize;

use super::{Report, RunRow, mean_se};
use crate::experiments::plan::Plan;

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

fn group_key(r: &RunRow) -> (String, String, Option<String>) {
    (r.env.clone(), r.method.clone(), r.variant.clone())
}

/// The groups of `runs`, in the order the plan first names them.
pub(super) fn of(plan: &Plan, runs: &[RunRow]) -> Vec<Group> {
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
            // Mean and standard error of each named number (a phase's mean, the bound's terms)
            // over the members that have it.
            let per_name = |map: &dyn Fn(&RunRow) -> &BTreeMap<String, f64>| {
                let mut names: Vec<&String> = members.iter().flat_map(|r| map(r).keys()).collect();
                names.sort();
                names.dedup();
                names
                    .into_iter()
                    .map(|s| (s.clone(), of(&|r| map(r).get(s).copied())))
                    .collect::<BTreeMap<_, _>>()
            };
            let segments = per_name(&|r| &r.segments);
            let extra = per_name(&|r| &r.extra);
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
}
