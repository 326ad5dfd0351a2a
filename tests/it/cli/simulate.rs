//! `rili simulate` with the fixed policies: files, summary, seeding and bad arguments.

use super::helpers::{csv_rows, last_json, rili_err, rili_ok, simulate};

/// `rili simulate` with a seed; returns stdout.
fn seeded(env: &str, method: &str, n: &str, seed: &str, out: &std::path::Path) -> String {
    rili_ok(&simulate(env, method, n, out, &["--seed", seed]))
}

#[test]
fn simulate_writes_one_row_per_interaction_and_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let stdout = seeded("circle", "random", "250", "3", &out);
    let rows = csv_rows(&out.join("interactions.csv"));
    assert_eq!(rows[0], ["interaction", "partner", "reward", "distance"]);
    assert_eq!(rows.len(), 251);
    assert_eq!(rows[1][0], "1");
    assert_eq!(rows[250][0], "250");

    let printed = last_json(&stdout);
    let stored: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "env",
        "method",
        "seed",
        "interactions",
        "partners_met",
        "mean_reward",
        "mean_reward_last_1000",
        "updates",
    ] {
        assert_eq!(printed[key], stored[key], "{key}");
    }
    assert_eq!(printed["env"], "circle");
    assert_eq!(printed["method"], "random");
    assert_eq!(printed["interactions"], 250);
    assert_eq!(printed["updates"], 0);
    let mean: f64 = rows[1..]
        .iter()
        .map(|r| r[2].parse::<f64>().unwrap())
        .sum::<f64>()
        / 250.0;
    let reported = printed["mean_reward"].as_f64().unwrap();
    assert!(
        (mean - reported).abs() < 1e-6 * mean.abs(),
        "{mean} vs {reported}"
    );
    // Fewer than 1,000 interactions: the last-1,000 mean is the mean of all.
    assert_eq!(printed["mean_reward_last_1000"], printed["mean_reward"]);
}

#[test]
fn each_environment_writes_its_own_measures() {
    let dir = tempfile::tempdir().unwrap();
    for (env, measures) in [
        ("tag", vec!["distance", "caught", "upper_half"]),
        ("blocks", vec!["robot_block", "human_block", "match"]),
        ("driving", vec!["collision", "other_x"]),
        ("robot", vec!["goal", "final_distance"]),
        ("circle-n", vec!["distance"]),
        ("circle-ood", vec!["distance"]),
    ] {
        let out = dir.path().join(env);
        seeded(env, "zero", "20", "1", &out);
        let rows = csv_rows(&out.join("interactions.csv"));
        assert_eq!(&rows[0][3..], measures.as_slice(), "{env}");
        assert_eq!(rows.len(), 21, "{env}");
    }
}

#[test]
fn the_same_seed_gives_the_same_run_and_another_seed_another() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: &str| {
        let out = dir.path().join(name);
        seeded("driving", "random", "300", seed, &out);
        std::fs::read_to_string(out.join("interactions.csv")).unwrap()
    };
    assert_eq!(run("a", "5"), run("b", "5"));
    assert_ne!(run("a", "5"), run("c", "6"));
}

#[test]
fn circle_n_meets_a_new_partner_at_each_switch() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("n");
    // With certain switching every interaction brings a brand-new partner.
    let stdout = rili_ok(&simulate(
        "circle-n",
        "zero",
        "400",
        &out,
        &["--switch", "1"],
    ));
    assert_eq!(last_json(&stdout)["partners_met"], 400);
    let out0 = dir.path().join("n0");
    let stdout = rili_ok(&simulate(
        "circle-n",
        "zero",
        "400",
        &out0,
        &["--switch", "0"],
    ));
    assert_eq!(last_json(&stdout)["partners_met"], 1);
}

#[test]
fn an_unknown_environment_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let err = rili_err(&simulate("pong", "zero", "5", dir.path(), &[]));
    assert!(err.contains("--env") && err.contains("pong"), "{err}");
}

#[test]
fn zero_interactions_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let err = rili_err(&simulate("circle", "zero", "0", dir.path(), &[]));
    assert!(err.contains("--interactions"), "{err}");
}

#[test]
fn a_switch_probability_outside_zero_to_one_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["1.5", "-0.1", "often"] {
        let err = rili_err(&simulate(
            "circle",
            "zero",
            "5",
            dir.path(),
            &["--switch", bad],
        ));
        assert!(err.contains("--switch"), "{bad}: {err}");
    }
}

#[test]
fn a_thread_count_other_than_one_or_two_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["0", "3", "many"] {
        let err = rili_err(&simulate(
            "circle",
            "sac",
            "5",
            dir.path(),
            &["--threads", bad],
        ));
        assert!(err.contains("--threads"), "{bad}: {err}");
        assert!(!dir.path().join("interactions.csv").exists());
    }
}

#[test]
fn an_unwritable_output_directory_is_refused_by_name_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    // A directory cannot be made below a plain file.
    let file = dir.path().join("plain-file");
    std::fs::write(&file, "keep me").unwrap();
    let out = file.join("run");
    let err = rili_err(&simulate("circle", "zero", "5", &out, &[]));
    assert!(err.contains("--out"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

#[test]
fn learning_flags_need_a_learning_method() {
    let dir = tempfile::tempdir().unwrap();
    let err = rili_err(&simulate(
        "circle",
        "random",
        "5",
        dir.path(),
        &["--save", dir.path().to_str().unwrap()],
    ));
    assert!(
        err.contains("--save") && err.contains("learning method"),
        "{err}"
    );
}

#[test]
fn greedy_ends_every_interaction_on_the_partners_true_target() {
    let dir = tempfile::tempdir().unwrap();
    // (environment, the measure column of the final distance or match, what it must be)
    for (env, column, on_target) in [("circle", 3, 0.0), ("robot", 4, 0.0), ("blocks", 5, 1.0)] {
        let out = dir.path().join(env);
        let printed = last_json(&seeded(env, "greedy", "300", "4", &out));
        assert_eq!(printed["method"], "greedy");
        assert_eq!(printed["updates"], 0);
        let rows = csv_rows(&out.join("interactions.csv"));
        assert_eq!(rows.len(), 301, "{env}");
        for row in &rows[1..] {
            let v: f64 = row[column].parse().unwrap();
            assert!((v - on_target).abs() < 1e-5, "{env}: {row:?}");
        }
    }
    // Moving straight at the partner costs far less than random actions in Circle.
    let random = last_json(&seeded(
        "circle",
        "random",
        "300",
        "4",
        &dir.path().join("r"),
    ));
    let stored = std::fs::read_to_string(dir.path().join("circle/summary.json")).unwrap();
    let greedy: serde_json::Value = serde_json::from_str(&stored).unwrap();
    let (g, r) = (
        greedy["mean_reward"].as_f64().unwrap(),
        random["mean_reward"].as_f64().unwrap(),
    );
    assert!(g > 0.5 * r, "greedy {g}, random {r}");
}

#[test]
fn greedy_is_refused_by_name_where_the_oracle_view_is_not_a_point_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for env in ["driving", "robot-subtasks"] {
        let out = dir.path().join(env);
        let err = rili_err(&simulate(env, "greedy", "5", &out, &[]));
        assert!(
            err.contains("--method greedy") && err.contains(env) && err.contains("it plays circle"),
            "{err}"
        );
        assert!(!out.exists(), "{env}: --out was created");
    }
}
