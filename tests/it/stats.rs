//! The Wilcoxon test against SciPy's numbers (tests/data/wilcoxon), and `rili stats wilcoxon`.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rili::stats::wilcoxon::{CONVENTION, Wilcoxon, wilcoxon};
use serde_json::Value;

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/wilcoxon")
}

/// expected.json, as written by make_cases.py.
fn expected() -> Value {
    let text = fs::read_to_string(data_dir().join("expected.json")).expect("expected.json");
    serde_json::from_str(&text).expect("expected.json is JSON")
}

fn cases() -> Vec<Value> {
    let cases = expected()["cases"]
        .as_array()
        .expect("a cases array")
        .clone();
    assert!(cases.len() >= 12, "only {} cases", cases.len());
    cases
}

/// The x and y columns of a case file (header `x,y`).
fn read_case(file: &str) -> (Vec<f64>, Vec<f64>) {
    let text = fs::read_to_string(data_dir().join(file)).expect("case file");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,y"), "{file}: header");
    lines
        .map(|line| {
            let (a, b) = line.split_once(',').expect("two fields");
            (a.parse::<f64>().unwrap(), b.parse::<f64>().unwrap())
        })
        .unzip()
}

/// 1e-9 relative, or 1e-12 absolute near 0.
fn assert_close(what: &str, ours: f64, scipy: f64) {
    let diff = (ours - scipy).abs();
    assert!(
        diff <= 1e-9 * scipy.abs() || diff <= 1e-12,
        "{what}: ours {ours:e}, SciPy {scipy:e}"
    );
}

/// Compares one result, in the shape of `Wilcoxon`'s JSON, with SciPy's.
fn assert_matches(file: &str, ours: &Value, case: &Value) {
    assert_eq!(ours["n"], case["n"], "{file}: n");
    for field in ["w_plus", "w_minus", "statistic", "z", "p_approx"] {
        let (a, b) = (ours[field].as_f64(), case[field].as_f64());
        assert_close(&format!("{file}: {field}"), a.unwrap(), b.unwrap());
    }
    match (ours["p_exact"].as_f64(), case["p_exact"].as_f64()) {
        (Some(a), Some(b)) => assert_close(&format!("{file}: p_exact"), a, b),
        (None, None) => assert!(ours["p_exact"].is_null()),
        (a, b) => panic!("{file}: p_exact ours {a:?}, SciPy {b:?}"),
    }
}

#[test]
fn every_case_matches_scipy() {
    for case in cases() {
        let file = case["file"].as_str().unwrap();
        let (x, y) = read_case(file);
        assert_eq!(
            x.len() as u64,
            case["pairs"].as_u64().unwrap(),
            "{file}: pairs"
        );
        let ours: Wilcoxon = wilcoxon(&x, &y).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(ours.z <= 0.0);
        assert_close(
            &format!("{file}: effect_size_r"),
            ours.effect_size_r,
            case["z"].as_f64().unwrap().abs() / (ours.n as f64).sqrt(),
        );
        assert_matches(file, &serde_json::to_value(&ours).unwrap(), &case);
    }
}

#[test]
fn the_cases_cover_exact_approximate_ties_and_zeros() {
    let cases = cases();
    let has = |f: &dyn Fn(&Value) -> bool| cases.iter().any(f);
    assert!(has(&|c| c["p_exact"].is_number() && c["n"] == 50));
    assert!(has(&|c| c["p_exact"].is_null() && c["n"] == 51));
    assert!(has(&|c| c["ties"] == true && c["zeros"] == 0));
    assert!(has(&|c| c["zeros"].as_u64() > Some(0)));
    assert!(has(&|c| c["w_minus"] == 0.0));
    assert!(has(&|c| c["w_plus"] == 0.0));
    assert!(has(&|c| c["n"] == 2000));
}

fn rili(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the rili binary runs")
}

/// Runs `rili stats wilcoxon` on `file` and returns stdout, insisting on success.
fn wilcoxon_ok(file: &Path, json: bool) -> String {
    let file = file.to_str().unwrap();
    let args: &[&str] = if json {
        &["stats", "wilcoxon", file, "--json"]
    } else {
        &["stats", "wilcoxon", file]
    };
    let out = rili(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rili {args:?} failed: {stderr}");
    String::from_utf8(out.stdout).unwrap()
}

/// Runs `rili stats wilcoxon` on a file holding `csv`, insisting on failure; returns stderr.
fn wilcoxon_err(csv: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("data.csv");
    fs::write(&path, csv).unwrap();
    let out = rili(&["stats", "wilcoxon", path.to_str().unwrap()]);
    assert!(!out.status.success(), "rili should fail on {csv:?}");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn the_command_prints_scipys_numbers_as_json() {
    for case in cases() {
        let file = case["file"].as_str().unwrap();
        let stdout = wilcoxon_ok(&data_dir().join(file), true);
        let json: Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
        let mut keys: Vec<&str> = json.as_object().unwrap().keys().map(|k| &**k).collect();
        keys.sort_unstable();
        let fields = [
            "convention",
            "effect_size_r",
            "n",
            "p_approx",
            "p_exact",
            "statistic",
            "w_minus",
            "w_plus",
            "z",
        ];
        assert_eq!(keys, fields, "{file}");
        assert_eq!(json["convention"], CONVENTION);
        assert_matches(file, &json, &case);
    }
}

#[test]
fn the_command_prints_a_table_with_the_convention() {
    let stdout = wilcoxon_ok(&data_dir().join("case_01.csv"), false);
    for label in [
        "W+",
        "W-",
        "statistic",
        "Z",
        "p approximate",
        "p exact",
        "r",
    ] {
        assert!(stdout.contains(label), "no {label} in {stdout}");
    }
    assert!(stdout.contains("0.0625"), "{stdout}");
    assert!(stdout.contains(CONVENTION));
    let stdout = wilcoxon_ok(&data_dir().join("case_10.csv"), false);
    assert!(stdout.contains("n/a (ties/zeros or n > 50)"), "{stdout}");
    assert!(
        stdout.contains("25 pairs, 4 zero differences dropped"),
        "{stdout}"
    );
}

#[test]
fn other_columns_are_ignored_and_columns_are_found_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("data.csv");
    fs::write(
        &path,
        "who,y,x\na,8,10\nb,12.5,12\nc,6,9\nd,13,14\ne,7,11\n",
    )
    .unwrap();
    let json: Value = serde_json::from_str(&wilcoxon_ok(&path, true)).unwrap();
    assert_eq!(
        (&json["w_plus"], &json["w_minus"], &json["p_exact"]),
        (&Value::from(14.0), &Value::from(1.0), &Value::from(0.125))
    );
}

#[test]
fn a_missing_file_is_named() {
    let out = rili(&["stats", "wilcoxon", "no/such/file.csv"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("cannot read no/such/file.csv"), "{stderr}");
}

#[test]
fn a_missing_column_is_named() {
    let stderr = wilcoxon_err("a,y\n1,2\n");
    assert!(stderr.contains("no column named x"), "{stderr}");
    let stderr = wilcoxon_err("x,b\n1,2\n");
    assert!(stderr.contains("no column named y"), "{stderr}");
}

#[test]
fn a_non_numeric_cell_names_its_row_and_column() {
    let stderr = wilcoxon_err("x,y\n1,2\n3,4\n5,six\n");
    assert!(
        stderr.contains(r#"row 3 (line 4), column y: "six" is not a number"#),
        "{stderr}"
    );
}

#[test]
fn all_zero_differences_are_refused() {
    let stderr = wilcoxon_err("x,y\n1,1\n2.5,2.5\n");
    assert!(
        stderr.contains("no non-zero differences among 2 pairs"),
        "{stderr}"
    );
    assert!(stderr.contains("at least 1 pair with x != y"), "{stderr}");
}

#[test]
fn the_bound_adds_the_pac_bayes_term_and_refuses_impossible_numbers() {
    let out = rili(&[
        "stats", "bound", "--cost", "0.2", "--kl", "3", "--n", "40", "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    // 0.2 + sqrt((3 + ln(2·√40 / 0.05)) / 80)
    let expected = 0.2 + ((3.0 + (2.0 * 40f64.sqrt() / 0.05).ln()) / 80.0).sqrt();
    assert!(
        (v["bound"].as_f64().unwrap() - expected).abs() < 1e-12,
        "{v}"
    );
    assert_eq!(v["delta"], 0.05);
    let text = rili(&["stats", "bound", "--cost", "0.2", "--kl", "3", "--n", "40"]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("at most 0.5266"));

    for (args, says) in [
        (
            ["--cost", "1.5", "--kl", "3", "--n", "40"],
            "outside [0, 1]",
        ),
        (["--cost", "0.2", "--kl", "-1", "--n", "40"], "is negative"),
        (["--cost", "0.2", "--kl", "3", "--n", "0"], "--n"),
    ] {
        let out = rili(&[&["stats", "bound"][..], &args[..]].concat());
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let out = rili(&[
        "stats", "bound", "--cost", "0.2", "--kl", "3", "--n", "40", "--delta", "1",
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("outside (0, 1)"));
}
