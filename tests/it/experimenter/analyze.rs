//! `rili analyze`, a study without pairs, and bad input to both commands.

use serde_json::Value;

use super::Studies;
use super::helpers::{Csv, options, rili_err, rili_ok};

fn analyze_json(dir: &str, study: &str, bots: bool) -> Value {
    let mut args = vec!["analyze", "--data-dir", dir, "--study", study, "--json"];
    if bots {
        args.push("--include-bots");
    }
    let stdout = rili_ok(&args);
    assert_eq!(stdout.lines().count(), 1, "one JSON object: {stdout}");
    serde_json::from_str(&stdout).unwrap()
}

fn finite(v: &Value, at: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{at}: {v} is not a number"));
    assert!(x.is_finite(), "{at}");
    x
}

pub fn analyze_json_has_every_field_with_finite_numbers(s: &Studies) {
    let a = analyze_json(s.dir(), "tag", true);
    assert_eq!(a["completed_pairs"], 4);
    assert_eq!(a["note"], Value::Null);
    assert_eq!(a["convention"], rili::stats::wilcoxon::CONVENTION);
    assert!(a["upper_half_window"].as_str().unwrap().contains("4-6"));
    let measures = a["measures"].as_array().unwrap();
    let keys: Vec<&str> = measures
        .iter()
        .map(|m| m["measure"].as_str().unwrap())
        .collect();
    assert_eq!(keys, ["distance", "times_caught", "upper_half"]);
    for (m, per_index_pairs) in measures.iter().zip([6, 6, 3]) {
        for (how, pairs) in [("per_participant", 4), ("per_interaction", per_index_pairs)] {
            let c = &m[how];
            let at = format!("{} {how}", m["measure"]);
            assert_eq!(c["pairs"], pairs, "{at}");
            for method in ["rili", "lili"] {
                finite(&c[method]["mean"], &at);
                finite(&c[method]["sd"], &at);
            }
            let w = &c["wilcoxon"];
            if w.is_null() {
                assert!(
                    c["note"].as_str().unwrap().contains("differences are zero"),
                    "{at}: {c}"
                );
                continue;
            }
            let n = w["n"].as_u64().unwrap();
            assert!(n >= 1 && n <= pairs, "{at}");
            let (wp, wm) = (finite(&w["w_plus"], &at), finite(&w["w_minus"], &at));
            assert_eq!(wp + wm, (n * (n + 1) / 2) as f64, "{at}");
            assert_eq!(finite(&w["statistic"], &at), wp.min(wm));
            assert!(finite(&w["z"], &at) <= 0.0);
            let p = finite(&w["p_approx"], &at);
            assert!((0.0..=1.0).contains(&p));
            assert!(w["p_exact"].is_null() || (0.0..=1.0).contains(&finite(&w["p_exact"], &at)));
            finite(&w["effect_size_r"], &at);
        }
    }
    // The per-participant means are those of the paired export.
    let out = tempfile::tempdir().unwrap();
    super::export(s, "tag", "csv", out.path(), true);
    let paired = Csv::read(&out.path().join("paired.csv"));
    let values: Vec<f64> = paired
        .column("distance_rili")
        .iter()
        .map(|v| v.parse().unwrap())
        .collect();
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let got = finite(&measures[0]["per_participant"]["rili"]["mean"], "mean");
    assert!((got - mean).abs() < 1e-12);
    // People only: the two who are not bots.
    assert_eq!(analyze_json(s.dir(), "tag", false)["completed_pairs"], 2);
}

pub fn the_report_names_the_measures_and_the_convention(s: &Studies) {
    let report = rili_ok(&[
        "analyze",
        "--data-dir",
        s.dir(),
        "--study",
        "tag",
        "--include-bots",
    ]);
    for needle in [
        "4 participants completed both robots",
        "Distance",
        "Times Caught",
        "Upper half",
        "paired per participant",
        "paired per interaction",
        "W+",
        "interactions 4-6",
        rili::stats::wilcoxon::CONVENTION,
    ] {
        assert!(
            report.contains(needle),
            "{needle:?} missing from:\n{report}"
        );
    }
}

pub fn a_study_whose_finishers_are_all_bots_has_no_pairs_by_default(s: &Studies) {
    let report = rili_ok(&["analyze", "--data-dir", s.dir(), "--study", "blocks"]);
    assert!(report.contains("no completed pairs"), "{report}");
    assert_eq!(analyze_json(s.dir(), "blocks", false)["completed_pairs"], 0);
    let a = analyze_json(s.dir(), "blocks", true);
    assert_eq!(a["completed_pairs"], 3);
    let m = &a["measures"][0];
    assert_eq!(m["measure"], "matching_blocks");
    assert_eq!(
        (
            m["per_participant"]["pairs"].as_u64(),
            m["per_interaction"]["pairs"].as_u64()
        ),
        (Some(3), Some(3))
    );
    for method in ["rili", "lili"] {
        for who in ["participant", "robot"] {
            let counts = a["block_frequency"][method][who].as_array().unwrap();
            let total: u64 = counts.iter().map(|c| c.as_u64().unwrap()).sum();
            assert_eq!((counts.len(), total), (5, 9), "{method} {who}");
        }
    }
    // --figures draws the analysis's three blocks figures, blocks numbered as the page shows them.
    let out = tempfile::tempdir().unwrap();
    let figures = out.path().join("figures");
    let args = [
        "analyze",
        "--data-dir",
        s.dir(),
        "--study",
        "blocks",
        "--include-bots",
    ];
    rili_ok(&[&args[..], &["--figures", figures.to_str().unwrap()]].concat());
    for name in [
        "blocks-matching-blocks",
        "blocks-matching-blocks-by-interaction",
        "blocks-frequency",
    ] {
        for ext in ["png", "svg"] {
            let size =
                std::fs::metadata(figures.join(format!("{name}.{ext}"))).map_or(0, |m| m.len());
            assert!(size > 1000, "{name}.{ext} is missing or nearly empty");
        }
    }
    let svg = std::fs::read_to_string(figures.join("blocks-frequency.svg")).unwrap();
    assert!(
        svg.contains("block 1") && svg.contains("block 5") && !svg.contains("block 0"),
        "blocks 1 to 5"
    );
    // A --figures that is a file: refused, naming the flag, the file left as it was.
    let file = out.path().join("plain-file");
    std::fs::write(&file, "keep me").unwrap();
    let err = rili_err(&[&args[..], &["--figures", file.to_str().unwrap()]].concat());
    assert!(err.contains("--figures"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

/// A data directory with the default studies and nobody in them.
fn empty_studies() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let pool = rili::web::server::open(&options(dir.path().to_path_buf()))
            .await
            .unwrap();
        pool.close().await;
    });
    dir
}

#[test]
fn analyze_on_a_study_without_completed_pairs_says_so() {
    let dir = empty_studies();
    let d = dir.path().to_str().unwrap();
    for study in ["tag", "blocks"] {
        let report = rili_ok(&[
            "analyze",
            "--data-dir",
            d,
            "--study",
            study,
            "--include-bots",
        ]);
        assert!(report.contains("no completed pairs"), "{report}");
        let a = analyze_json(d, study, true);
        assert_eq!(a["completed_pairs"], 0);
        assert!(
            a["note"]
                .as_str()
                .unwrap()
                .starts_with("no completed pairs")
        );
        for m in a["measures"].as_array().unwrap() {
            assert_eq!(m["per_participant"]["wilcoxon"], Value::Null);
            assert_eq!(m["per_participant"]["rili"]["mean"], Value::Null);
        }
    }
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let stdout = rili_ok(&["export", "--data-dir", d, "--study", "tag", "--out", out_s]);
    assert_eq!(stdout.matches(": 0 rows").count(), 4, "{stdout}");
}

#[test]
fn bad_input_exits_non_zero_with_a_message_naming_the_flag() {
    let dir = empty_studies();
    let d = dir.path().to_str().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let nowhere = dir.path().join("nowhere");
    let empty = tempfile::tempdir().unwrap();
    for data_dir in [nowhere.to_str().unwrap(), empty.path().to_str().unwrap()] {
        for args in [
            vec![
                "export",
                "--data-dir",
                data_dir,
                "--study",
                "tag",
                "--out",
                out,
            ],
            vec!["analyze", "--data-dir", data_dir, "--study", "tag"],
        ] {
            let err = rili_err(&args);
            assert!(
                err.contains("--data-dir") && err.contains("rili.db"),
                "{err}"
            );
        }
    }
    assert!(!nowhere.exists(), "no database is created");
    assert!(
        !empty.path().join("rili.db").exists(),
        "no database is created"
    );
    for args in [
        vec!["export", "--data-dir", d, "--study", "nope", "--out", out],
        vec!["analyze", "--data-dir", d, "--study", "nope", "--json"],
    ] {
        let err = rili_err(&args);
        assert!(
            err.contains("--study \"nope\"") && err.contains("tag, blocks"),
            "{err}"
        );
    }
    let err = rili_err(&[
        "export",
        "--data-dir",
        d,
        "--study",
        "tag",
        "--format",
        "xml",
        "--out",
        out,
    ]);
    assert!(err.contains("--format"), "{err}");
    let err = rili_err(&["export", "--data-dir", d, "--study", "tag"]);
    assert!(err.contains("--out"), "{err}");
}
