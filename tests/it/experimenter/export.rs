//! `rili export`: every interaction once, files that parse back, bots and exclusions.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;

use super::helpers::{Csv, read_jsonl};
use super::{FORMULA_LABEL, LABEL, Studies, export};

const FILES: [&str; 4] = [
    "interactions",
    "participants",
    "participants_external",
    "paired",
];

pub fn every_stored_interaction_is_exported_exactly_once(s: &Studies) {
    for study in ["tag", "blocks"] {
        for bots in [true, false] {
            let stored = s.interaction_ids(study, bots);
            let out = tempfile::tempdir().unwrap();
            let stdout = export(s, study, "csv", out.path(), bots);
            let csv = Csv::read(&out.path().join("interactions.csv"));
            let ids: Vec<i64> = csv
                .column("id")
                .iter()
                .map(|c| c.parse().unwrap())
                .collect();
            assert_eq!(ids, stored, "{study} csv, bots {bots}");
            assert!(
                stdout.contains(&format!("interactions.csv: {} rows", stored.len())),
                "{stdout}"
            );
            export(s, study, "json", out.path(), bots);
            let json = read_jsonl(&out.path().join("interactions.jsonl"));
            let ids: Vec<i64> = json.iter().map(|o| o["id"].as_i64().unwrap()).collect();
            assert_eq!(ids, stored, "{study} json, bots {bots}");
        }
    }
    // 6 tag participants: 5 finish 2 × 6 interactions, one plays 2; one played the practice.
    assert_eq!(s.interaction_ids("tag", true).len(), 5 * 12 + 2 + 1);
    assert_eq!(s.interaction_ids("blocks", true).len(), 3 * 6 + 3);
}

pub fn csv_and_json_lines_parse_back_with_the_same_columns(s: &Studies) {
    for study in ["tag", "blocks"] {
        let (csv_dir, json_dir) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let stdout = export(s, study, "csv", csv_dir.path(), true);
        assert_eq!(stdout.lines().count(), 5, "{stdout}");
        // study.json: the study's row, its preset among it, and each robot's checkpoint header.
        let record: Value = serde_json::from_str(
            &std::fs::read_to_string(csv_dir.path().join("study.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(
            (&record["study"]["slug"], &record["study"]["preset"]),
            (&Value::from(study), &Value::from("paper"))
        );
        for m in ["rili", "lili"] {
            let robot = &record["robots"][m];
            assert!(
                robot.is_null() || (robot["method"] == m && robot["config"].is_object()),
                "{m}: {robot}"
            );
        }
        export(s, study, "json", json_dir.path(), true);
        for name in FILES {
            let csv = Csv::read(&csv_dir.path().join(format!("{name}.csv")));
            let json = read_jsonl(&json_dir.path().join(format!("{name}.jsonl")));
            let header: BTreeSet<&str> = csv.header.iter().map(String::as_str).collect();
            assert_eq!(header.len(), csv.header.len(), "{name}: repeated columns");
            assert_eq!(json.len(), csv.rows.len(), "{study} {name}");
            for (row, object) in csv.rows.iter().zip(&json) {
                let keys: BTreeSet<&str> = object.keys().map(String::as_str).collect();
                assert_eq!(keys, header, "{study} {name}");
                for (cell, column) in row.iter().zip(&csv.header) {
                    assert_same(cell, &object[column], &format!("{study} {name}.{column}"));
                }
            }
        }
        let csv = Csv::read(&csv_dir.path().join("interactions.csv"));
        let (ms, at) = (csv.column("received_ms"), csv.column("received_at"));
        for (ms, at) in ms.iter().zip(at) {
            assert_eq!(rili::db::export::iso8601(ms.parse().unwrap()), at);
            assert!(
                at.starts_with("20") && at.ends_with('Z') && at.len() == 24,
                "{at}"
            );
        }
        let practice: Vec<(&str, &str)> = csv
            .column("practice")
            .into_iter()
            .zip(csv.column("method"))
            .filter(|(p, _)| *p == "true")
            .collect();
        let expected = if study == "tag" { 1 } else { 0 };
        assert_eq!(practice, vec![("true", "scripted"); expected]);
        for states in csv.column("plan_states") {
            let states: Vec<f64> = serde_json::from_str(states).unwrap();
            assert_eq!(states.len(), 22, "11 positions");
        }
    }
}

/// A CSV cell and a JSON value say the same (numbers as numbers, to the last digit or so; text that a spreadsheet would
/// run carries a `'` in CSV only).
fn assert_same(cell: &str, value: &Value, at: &str) {
    let same = match value {
        Value::Null => cell.is_empty(),
        Value::Bool(b) => cell == b.to_string(),
        // serde_json parses floats to within an ulp or so (without its float_roundtrip feature).
        Value::Number(n) => match (cell.parse::<f64>(), n.as_f64()) {
            (Ok(a), Some(b)) => (a - b).abs() <= 1e-15 * a.abs(),
            _ => false,
        },
        Value::String(t) => cell == t || cell.strip_prefix('\'') == Some(t),
        Value::Array(_) => serde_json::from_str::<Value>(cell).ok().as_ref() == Some(value),
        Value::Object(_) => false,
    };
    assert!(same, "{at}: CSV {cell:?} and JSON {value}");
}

pub fn bots_are_left_out_unless_asked_for(s: &Studies) {
    let out = tempfile::tempdir().unwrap();
    export(s, "tag", "csv", out.path(), false);
    let people = Csv::read(&out.path().join("participants.csv"));
    assert_eq!(people.column("code"), s.humans);
    assert!(people.column("is_bot").iter().all(|b| *b == "false"));
    let interactions = Csv::read(&out.path().join("interactions.csv"));
    assert!(interactions.column("is_bot").iter().all(|b| *b == "false"));
    let external = Csv::read(&out.path().join("participants_external.csv"));
    assert_eq!(external.column("code"), s.humans);

    export(s, "tag", "csv", out.path(), true);
    assert_eq!(
        Csv::read(&out.path().join("participants.csv")).rows.len(),
        6
    );
    // The blocks study has bots only: without them, header rows and nothing else.
    let stdout = export(s, "blocks", "csv", out.path(), false);
    assert_eq!(stdout.matches(": 0 rows").count(), 4, "{stdout}");
    for name in FILES {
        let csv = Csv::read(&out.path().join(format!("{name}.csv")));
        assert!(csv.rows.is_empty() && !csv.header.is_empty(), "{name}");
    }
}

pub fn participants_hold_flags_progress_and_measures_but_not_external_ids(s: &Studies) {
    let out = tempfile::tempdir().unwrap();
    export(s, "tag", "csv", out.path(), true);
    let csv = Csv::read(&out.path().join("participants.csv"));
    for hidden in ["label", "prolific_pid", "completion_code", "token_hash"] {
        assert!(!csv.header.iter().any(|h| h == hidden), "{hidden}");
    }
    let row = |code: &str| -> BTreeMap<&str, &str> {
        let r = csv
            .rows
            .iter()
            .find(|r| r[0] == code)
            .expect("the participant");
        csv.header
            .iter()
            .map(String::as_str)
            .zip(r.iter().map(String::as_str))
            .collect()
    };
    let dropout = row(&s.dropout);
    assert_eq!(
        (
            dropout["phase"],
            dropout["block1_done"],
            dropout["block2_done"],
            dropout["finished_ms"]
        ),
        ("block1", "2", "0", "")
    );
    assert_eq!(row(&s.excluded)["excluded"], "true");
    assert_eq!(row(&s.labelled)["practice_done"], "1");
    for code in s.humans.iter().chain(&s.bot_finishers) {
        let r = row(code);
        assert_eq!(
            (r["phase"], r["excluded"], r["rili_done"], r["lili_done"]),
            ("done", "false", "6", "6")
        );
        assert!(r["finished_at"].ends_with('Z'));
        let distance: f64 = r["rili_distance"].parse().unwrap();
        let caught: i64 = r["lili_times_caught"].parse().unwrap();
        let upper: f64 = r["rili_upper_half"].parse().unwrap();
        assert!(distance.is_finite() && (0..=6).contains(&caught) && (0.0..=1.0).contains(&upper));
    }

    let external = Csv::read(&out.path().join("participants_external.csv"));
    let label = external.index("label");
    let of = |code: &str| external.rows.iter().find(|r| r[0] == code).unwrap().clone();
    assert_eq!(of(&s.labelled)[label], LABEL);
    let second = of(&s.humans[1]);
    assert_eq!(second[label], format!("'{FORMULA_LABEL}"));
    assert_eq!(second[external.index("prolific_pid")], "PID2");
    assert_eq!(second[external.index("completion_code")].len(), 8);

    export(s, "blocks", "csv", out.path(), true);
    let csv = Csv::read(&out.path().join("participants.csv"));
    for r in &csv.rows {
        let get = |name: &str| -> i64 { r[csv.index(name)].parse().unwrap_or(0) };
        for m in ["rili", "lili"] {
            for who in ["human", "robot"] {
                let picks: i64 = (0..5).map(|k| get(&format!("{m}_{who}_block_{k}"))).sum();
                assert_eq!(picks, get(&format!("{m}_done")), "{m} {who}: {r:?}");
            }
            assert!(get(&format!("{m}_matching_blocks")) <= get(&format!("{m}_done")));
        }
    }
}

pub fn paired_has_one_row_per_finisher_with_the_differences(s: &Studies) {
    let out = tempfile::tempdir().unwrap();
    export(s, "tag", "csv", out.path(), true);
    let paired = Csv::read(&out.path().join("paired.csv"));
    let finishers: Vec<&String> = s.humans.iter().chain(&s.bot_finishers).collect();
    assert_eq!(paired.column("code"), finishers, "no dropout, no excluded");
    for key in ["distance", "times_caught", "upper_half"] {
        let col = |m: &str| -> Vec<f64> {
            let c = paired.column(&format!("{key}_{m}"));
            c.iter().map(|v| v.parse().unwrap()).collect()
        };
        for ((r, l), d) in col("rili").iter().zip(col("lili")).zip(col("diff")) {
            assert!((r - l - d).abs() < 1e-12, "{key}: {r} - {l} != {d}");
        }
    }
    // The measures agree with the interactions exported next to them.
    let interactions = Csv::read(&out.path().join("interactions.csv"));
    let mut by: BTreeMap<(&str, &str), Vec<usize>> = BTreeMap::new();
    for (i, r) in interactions.rows.iter().enumerate() {
        by.entry((
            &r[interactions.index("participant")],
            &r[interactions.index("method")],
        ))
        .or_default()
        .push(i);
    }
    let cell = |i: usize, name: &str| interactions.rows[i][interactions.index(name)].as_str();
    for (k, code) in paired.column("code").iter().enumerate() {
        for m in ["rili", "lili"] {
            let rows = &by[&(*code, m)];
            assert_eq!(rows.len(), 6);
            let distance = rows
                .iter()
                .map(|&i| cell(i, "distance").parse::<f64>().unwrap())
                .sum::<f64>()
                / 6.0;
            let caught = rows
                .iter()
                .filter(|&&i| cell(i, "caught") == "true")
                .count();
            let late: Vec<usize> = rows
                .iter()
                .copied()
                .filter(|&i| cell(i, "idx").parse::<i64>().unwrap() >= 4)
                .collect();
            let upper = late
                .iter()
                .filter(|&&i| cell(i, "upper_half") == "true")
                .count() as f64
                / late.len() as f64;
            let got = |name: &str| {
                paired.rows[k][paired.index(&format!("{name}_{m}"))]
                    .parse::<f64>()
                    .unwrap()
            };
            assert!((got("distance") - distance).abs() < 1e-9, "{code} {m}");
            assert_eq!(got("times_caught"), caught as f64, "{code} {m}");
            assert!((got("upper_half") - upper).abs() < 1e-12, "{code} {m}");
        }
    }

    export(s, "tag", "json", out.path(), false);
    let people: Vec<String> = read_jsonl(&out.path().join("paired.jsonl"))
        .iter()
        .map(|o| o["code"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(people, s.humans);
    export(s, "blocks", "csv", out.path(), true);
    let paired = Csv::read(&out.path().join("paired.csv"));
    assert_eq!(paired.rows.len(), 3, "the blocks dropout is left out");
    assert_eq!(
        &paired.header[3..],
        [
            "matching_blocks_rili",
            "matching_blocks_lili",
            "matching_blocks_diff"
        ]
    );
}
