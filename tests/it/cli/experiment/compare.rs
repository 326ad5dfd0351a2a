//! `rili experiment compare`: groups of runs as one table and one figure; bad groups are refused
//! by name and nothing is written.

use std::path::{Path, PathBuf};

use super::read;
use crate::cli::helpers::{csv_rows, rili_err, rili_ok, simulate};

/// `rili simulate` of `n` interactions in `env` with `method` and `seed`, into `root/name`.
fn run(root: &Path, name: &str, env: &str, method: &str, seed: &str, n: &str) -> PathBuf {
    let dir = root.join(name);
    rili_ok(&simulate(
        env,
        method,
        n,
        &dir,
        &["--seed", seed, "--threads", "1"],
    ));
    dir
}

/// The mean reward of interactions `from..=to` (1-based) of a run.
fn mean_of(dir: &Path, from: usize, to: usize) -> f64 {
    let rows = csv_rows(&dir.join("interactions.csv"));
    let rewards: Vec<f64> = rows[1..].iter().map(|r| r[2].parse().unwrap()).collect();
    let part = &rewards[from - 1..to];
    part.iter().sum::<f64>() / part.len() as f64
}

fn group(label: &str, dirs: &[&Path]) -> String {
    let dirs: Vec<&str> = dirs.iter().map(|d| d.to_str().unwrap()).collect();
    format!("{label}={}", dirs.join(","))
}

#[test]
fn compare_writes_each_groups_mean_over_its_runs_and_refuses_bad_groups() {
    let root = tempfile::tempdir().unwrap();
    let r = root.path();
    let sac = [1, 2].map(|s| {
        run(
            r,
            &format!("sac-s{s}"),
            "circle",
            "sac",
            &s.to_string(),
            "25",
        )
    });
    let oracle = run(r, "oracle-s1", "circle", "oracle", "1", "25");
    let short = run(r, "sac-short", "circle", "sac", "3", "20");
    let driving = run(r, "driving", "driving", "sac", "1", "25");
    let out = r.join("figures");
    let (g_sac, g_oracle) = (
        group("SAC", &[&sac[0], &sac[1]]),
        group("Oracle", &[&oracle]),
    );

    let stdout = rili_ok(&[
        "experiment",
        "compare",
        &g_sac,
        &g_oracle,
        "--out",
        out.to_str().unwrap(),
        "--every",
        "10",
        "--window",
        "5",
    ]);
    assert!(
        stdout.contains("SAC (2 runs, 25 interactions each)"),
        "{stdout}"
    );
    assert!(stdout.contains("whole run"), "{stdout}");
    let oracle_lines = stdout.split("Oracle (1 run").nth(1).unwrap();
    assert!(!oracle_lines.contains('±'), "{stdout}");

    // The table: blocks of 10 (the last one 21-25), then the whole run, per group; each the mean
    // over the group's runs of each run's mean, with the standard error.
    let table = csv_rows(&out.join("compare.csv"));
    assert_eq!(
        table[0],
        [
            "label",
            "runs",
            "from",
            "to",
            "mean_reward",
            "standard_error"
        ]
    );
    assert_eq!(table.len(), 1 + 2 * 4);
    let spans: Vec<(usize, usize)> = table[1..5]
        .iter()
        .map(|row| (row[2].parse().unwrap(), row[3].parse().unwrap()))
        .collect();
    assert_eq!(spans, [(1, 10), (11, 20), (21, 25), (1, 25)]);
    for row in &table[1..9] {
        let (from, to) = (row[2].parse().unwrap(), row[3].parse().unwrap());
        let got: f64 = row[4].parse().unwrap();
        if row[0] == "SAC" {
            let se: f64 = row[5].parse().unwrap();
            assert_eq!(row[1], "2");
            let (a, b) = (mean_of(&sac[0], from, to), mean_of(&sac[1], from, to));
            assert!((got - (a + b) / 2.0).abs() < 1e-3, "{row:?}: {a} {b}");
            // Two values: the standard error is half their distance.
            assert!((se - (a - b).abs() / 2.0).abs() < 1e-3, "{row:?}: {a} {b}");
        } else {
            assert_eq!((row[0].as_str(), row[1].as_str()), ("Oracle", "1"));
            assert!((got - mean_of(&oracle, from, to)).abs() < 1e-3, "{row:?}");
            // One run has no standard error: the cell is empty, not 0.
            assert_eq!(row[5], "", "{row:?}");
        }
    }
    // The figure's points: windows of 5.
    assert_eq!(csv_rows(&out.join("compare-windows.csv")).len(), 1 + 2 * 5);
    // Each run's partners over its last full block, 11-20: their interactions add up to the
    // block, and each partner's mean is that of its rows of interactions.csv.
    let partners = csv_rows(&out.join("compare-partners.csv"));
    assert_eq!(
        partners[0],
        [
            "label",
            "run",
            "from",
            "to",
            "partner",
            "interactions",
            "mean_reward"
        ]
    );
    for dir in [&sac[0], &sac[1], &oracle] {
        let mine: Vec<&Vec<String>> = partners[1..]
            .iter()
            .filter(|row| row[1] == dir.to_str().unwrap())
            .collect();
        assert!(!mine.is_empty(), "{}", dir.display());
        let count: usize = mine
            .iter()
            .map(|row| row[5].parse::<usize>().unwrap())
            .sum();
        assert_eq!(count, 10, "{}", dir.display());
        let rows = csv_rows(&dir.join("interactions.csv"));
        for row in mine {
            assert_eq!((row[2].as_str(), row[3].as_str()), ("11", "20"));
            let of: Vec<f64> = rows[11..21]
                .iter()
                .filter(|r| r[1] == row[4])
                .map(|r| r[2].parse().unwrap())
                .collect();
            let got: f64 = row[6].parse().unwrap();
            let want = of.iter().sum::<f64>() / of.len() as f64;
            assert_eq!(of.len().to_string(), row[5], "{row:?}");
            assert!((got - want).abs() < 1e-3, "{row:?}: {want}");
        }
    }
    assert!(read(&out.join("compare.svg")).contains("Oracle (1 run)"));
    assert!(std::fs::metadata(out.join("compare.png")).unwrap().len() > 1000);

    // Bad groups: each refused by name, nothing written.
    let before = read(&out.join("compare.csv"));
    let fresh = r.join("fresh");
    let s0 = sac[0].to_str().unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["SAC".into()], "is not LABEL=DIR"),
        (
            vec![format!("SAC={s0}"), format!("SAC={s0}")],
            "names two groups",
        ),
        (vec![format!("SAC={s0},{s0}")], "is listed twice"),
        (
            vec![group("SAC", &[&sac[0], &short])],
            "differ in length (25 interactions in",
        ),
        (
            vec![g_sac.clone(), group("Driving", &[&driving])],
            "compare runs of one environment",
        ),
        (
            vec![format!("none={}", r.display())],
            "has no interactions.csv",
        ),
    ];
    for (groups, message) in cases {
        for dir in [&out, &fresh] {
            let mut args = vec!["experiment", "compare", "--out", dir.to_str().unwrap()];
            args.extend(groups.iter().map(String::as_str));
            let err = rili_err(&args);
            assert!(err.contains(message), "{groups:?}: {err}");
        }
    }
    let err = rili_err(&[
        "experiment",
        "compare",
        &g_sac,
        "--out",
        fresh.to_str().unwrap(),
        "--name",
        "a/b",
    ]);
    assert!(err.contains("is not a file stem"), "{err}");
    assert_eq!(read(&out.join("compare.csv")), before);
    assert!(!fresh.exists(), "a refused comparison writes nothing");
}
