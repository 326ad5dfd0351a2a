//! `rili experiment`: every experiment runs and reports at a tiny size, and a plan's run learns
//! exactly what `rili simulate` learns; resuming, reports and Slurm in the modules below.

use std::path::Path;

use super::helpers::{csv_rows, rili_ok};

mod committed;
mod compare;
mod report;
mod resume;
mod reuse;
mod slurm;

/// `rili experiment run NAME --out DIR` with the given sizes and extra arguments.
pub(super) fn run_args<'a>(
    name: &'a str,
    dir: &'a Path,
    sizes: &[&'a str],
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec!["experiment", "run", name, "--out", dir.to_str().unwrap()];
    args.extend_from_slice(sizes);
    args.extend_from_slice(extra);
    args
}

pub(super) const TINY: &[&str] = &[
    "--seeds",
    "1",
    "--interactions",
    "60",
    "--eval-interactions",
    "6",
];

/// [`TINY`] but for 70 learning interactions: a plan at other sizes.
pub(super) const LONGER: &[&str] = &[
    "--seeds",
    "1",
    "--interactions",
    "70",
    "--eval-interactions",
    "6",
];

pub(super) fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// summary.json without its timing, which differs between runs of the same plan.
pub(super) fn summary_without_time(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    v.as_object_mut().unwrap().remove("elapsed_s");
    v
}

/// An experiment, its filters, the runs selected, the runs in its plan, and its figures.
type Case<'a> = (&'a str, &'a [&'a str], usize, usize, &'a [&'a str]);

#[test]
fn every_experiment_runs_and_reports_at_a_tiny_size() {
    let root = tempfile::tempdir().unwrap();
    let cases: [Case; 7] = [
        (
            "coordinate",
            &["--method", "rili,oracle"],
            8,
            20,
            &[
                "coordinate-circle",
                "coordinate-robot",
                "coordinate-circle-frozen",
            ],
        ),
        ("remember", &[], 3, 3, &["remember"]),
        ("ood", &["--method", "rili,sac"], 2, 5, &["ood"]),
        ("bound", &[], 4, 4, &["bound"]),
        (
            "rapid",
            &["--method", "lili"],
            4,
            20,
            &["rapid-p01", "rapid-p20", "rapid-rates"],
        ),
        // Thirty-step interactions through every learner that reads them whole.
        (
            "subtasks",
            &["--method", "rili,lili,oracle"],
            3,
            5,
            &["subtasks"],
        ),
        // One seed of 14 runs: RILI, LILI and SAC with the paper's settings, and RILI and
        // LILI with rep-scale and with fast (SAC's fast run is its paper run).
        (
            "fast",
            &[
                "--variant",
                "paper,rep-scale,fast",
                "--method",
                "rili,lili,sac",
            ],
            7,
            14,
            &["fast-rili-ablation", "fast-presets"],
        ),
    ];
    for (name, filters, selected, planned, figures) in cases {
        let dir = root.path().join(name);
        rili_ok(&run_args(name, &dir, TINY, filters));
        let out = rili_ok(&["experiment", "report", dir.to_str().unwrap()]);
        assert!(
            out.contains(&format!("{selected} of {planned} runs finished")),
            "{out}"
        );

        let rows = csv_rows(&dir.join("summary.csv"));
        let header = &rows[0];
        assert_eq!(
            header[..10],
            [
                "experiment",
                "env",
                "method",
                "preset",
                "seed",
                "p_switch",
                "interactions",
                "mean_reward",
                "mean_reward_last_1000",
                "elapsed_s"
            ],
            "{name}"
        );
        assert_eq!(rows.len(), 1 + selected, "{name}: a row per finished run");
        for row in &rows[1..] {
            assert_eq!(row.len(), header.len(), "{name}: {row:?}");
            assert_eq!(row[0], name);
            assert_eq!(row[3], "paper");
            assert_eq!(row[6], "60");
            let reward: f64 = row[7].parse().unwrap();
            assert!((-5000.0..0.0).contains(&reward), "{name}: {reward}");
        }
        // 60 interactions make one window of 100 per run.
        let windows = csv_rows(&dir.join("windows.csv"));
        assert_eq!(
            windows[0],
            [
                "experiment",
                "env",
                "method",
                "preset",
                "seed",
                "window_start",
                "window_end",
                "mean_reward",
                "variant"
            ]
        );
        assert_eq!(windows.len(), 1 + selected, "{name}");
        assert!(windows[1..].iter().all(|w| w[5] == "1" && w[6] == "60"));

        let summary: serde_json::Value =
            serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
        assert_eq!(summary["runs"].as_array().unwrap().len(), selected);
        assert_eq!(
            summary["missing"].as_array().unwrap().len(),
            planned - selected
        );
        // The printed table: a line per group of summary.json, its seeds and its means.
        let lines: Vec<Vec<&str>> = out
            .lines()
            .map(|l| {
                l.split("  ")
                    .map(str::trim)
                    .filter(|c| !c.is_empty())
                    .collect()
            })
            .collect();
        let head = [
            "env",
            "method",
            "variant",
            "seeds",
            "last 1,000",
            "whole run",
        ];
        assert!(lines.iter().any(|l| l[..] == head), "{name}: {out}");
        for g in summary["groups"].as_array().unwrap() {
            let mean = |key: &str| {
                let (m, se) = (g[key][0].as_f64().unwrap(), g[key][1].as_f64().unwrap());
                if g["seeds"].as_u64().unwrap() > 1 {
                    format!("{m:.1} ± {se:.1}")
                } else {
                    format!("{m:.1}")
                }
            };
            let want = [
                g["env"].as_str().unwrap().to_string(),
                g["method"].as_str().unwrap().to_string(),
                g["variant"].as_str().unwrap_or("-").to_string(),
                g["seeds"].to_string(),
                mean("mean_reward_last_1000"),
                mean("mean_reward"),
            ];
            assert!(
                lines.iter().any(|l| l[..] == want),
                "{name}: no {want:?} in {out}"
            );
        }
        for f in figures {
            for ext in ["png", "svg"] {
                let path = dir.join(format!("{f}.{ext}"));
                let size = std::fs::metadata(&path)
                    .unwrap_or_else(|_| panic!("{name}: no {}", path.display()))
                    .len();
                assert!(size > 2000, "{}: {size} bytes", path.display());
            }
        }
    }

    // Each method's fast curve: RILI's and LILI's are their fast runs, SAC reads no key of the
    // preset.
    let presets = read(&root.path().join("fast/fast-presets.svg"));
    for label in [
        "RILI paper",
        "RILI fast",
        "LILI paper",
        "LILI fast",
        "SAC paper = fast",
    ] {
        assert!(presets.contains(label), "fast-presets has no {label:?}");
    }
    assert!(!presets.contains("SAC fast"));

    // The bound's figure names the plan's number of new partners and marks the worst cost.
    let bound_svg = read(&root.path().join("bound/bound.svg"));
    for label in [
        "measured cost, 6 new partners",
        "the worst cost (1): a bound above it says nothing",
    ] {
        assert!(bound_svg.contains(label), "bound.svg has no {label:?}");
    }

    // Rapid's rates: a dot for each of LILI's four switch probabilities, the only method run.
    let rates = read(&root.path().join("rapid/rapid-rates.svg"));
    assert!(rates.contains("LILI") && !rates.contains("RILI"));
    assert!(rates.contains("probability that the partner switches after an interaction (%)"));
    assert_eq!(rates.matches("<circle").count(), 4, "{rates}");

    // The experiments' own columns: frozen dynamics for coordinate, the bound's numbers.
    let coordinate = csv_rows(&root.path().join("coordinate/summary.csv"));
    assert!(coordinate[0].contains(&"mean_reward_dynamics_4".to_string()));
    let circle = coordinate[1..].iter().find(|r| r[1] == "circle").unwrap();
    assert!(!circle[coordinate[0].len() - 1].is_empty());
    let bound = csv_rows(&root.path().join("bound/summary.csv"));
    for col in ["partners", "cost_train", "cost_new", "kl", "bound"] {
        let k = bound[0]
            .iter()
            .position(|h| h == col)
            .unwrap_or_else(|| panic!("{col}"));
        for row in &bound[1..] {
            let v: f64 = row[k].parse().unwrap();
            assert!(v.is_finite() && v >= 0.0, "{col} = {v}");
        }
        if col == "bound" {
            let cost = bound[0].iter().position(|h| h == "cost_train").unwrap();
            for row in &bound[1..] {
                assert!(row[k].parse::<f64>().unwrap() > row[cost].parse::<f64>().unwrap());
            }
        }
    }
}

#[test]
fn a_run_learns_exactly_what_simulate_learns() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan");
    let sizes = [
        "--seeds",
        "2",
        "--interactions",
        "120",
        "--eval-interactions",
        "5",
    ];
    rili_ok(&run_args(
        "rapid",
        &plan,
        &sizes,
        &["--method", "sili", "--seed", "2"],
    ));
    for (variant, p) in [("p01", "0.01"), ("p20", "0.2")] {
        let sim = dir.path().join(variant);
        rili_ok(&[
            "simulate",
            "--env",
            "circle",
            "--method",
            "sili",
            "--seed",
            "2",
            "--switch",
            p,
            "--interactions",
            "120",
            "--threads",
            "1",
            "--out",
            sim.to_str().unwrap(),
        ]);
        let run = plan.join(format!("runs/circle-sili-{variant}-s2"));
        assert_eq!(
            read(&sim.join("interactions.csv")),
            read(&run.join("interactions.csv")),
            "{variant}"
        );
        assert_eq!(summary_without_time(&sim), summary_without_time(&run));
    }
}
