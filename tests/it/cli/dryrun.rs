//! `rili dryrun` at tiny sizes: it plays the study through a real server, verifies the stored
//! data and writes the exports, the analysis, its record and the paper's figures.

use std::path::Path;

use super::helpers::{csv_rows, rili_err, rili_ok};

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

#[test]
fn a_tiny_dry_run_of_each_study_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("agent.json");
    // `rep_lr` at the fast preset's own value is taken: the preset undoes nothing.
    std::fs::write(&config, r#"{"latent_means": true, "rep_lr": 0.003}"#).unwrap();
    let config = config.to_str().unwrap();
    for (game, extra, figures, preset) in [
        (
            "tag",
            vec![],
            [
                "tag-times-caught",
                "tag-distance-by-interaction",
                "tag-distance",
            ],
            "paper",
        ),
        (
            "blocks",
            vec![
                "--pretrain-interactions",
                "60",
                "--preset",
                "fast",
                "--agent-config",
                config,
            ],
            [
                "blocks-matching-blocks",
                "blocks-matching-blocks-by-interaction",
                "blocks-frequency",
            ],
            "fast",
        ),
    ] {
        let out = dir.path().join(game);
        let out_s = out.to_str().unwrap();
        let mut args = vec![
            "dryrun",
            game,
            "--out",
            out_s,
            "--participants",
            "2",
            "--interactions-per-robot",
            "3",
            "--seed",
            "4",
        ];
        args.extend(extra);
        rili_ok(&args);
        let record = json(&out.join("dryrun.json"));
        assert_eq!(record["participants"], 2, "{record}");
        assert_eq!(record["bots"]["verified"], true, "{record}");
        assert_eq!(record["bots"]["interactions_acknowledged"], 2 * 2 * 3);
        for (_, status) in record["robots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (&r[0], &r[1]))
        {
            assert_eq!(status["behind"], 0, "lockstep keeps the schedule: {status}");
        }
        // Each simulated participant is listed with the rule it played by, in the order they
        // entered (the participants export's order).
        let people = record["people"].as_array().expect("people");
        let codes: Vec<String> = csv_rows(&out.join("participants.csv"))[1..]
            .iter()
            .map(|r| r[0].clone())
            .collect();
        assert_eq!(
            people
                .iter()
                .map(|p| p["code"].as_str().unwrap())
                .collect::<Vec<_>>(),
            codes,
            "{record}"
        );
        for p in people {
            let rule = p["rule"].as_str().unwrap();
            let people_rule = if game == "tag" {
                ["away", "stubborn", "noisy-away", "noisy-stubborn"].contains(&rule)
            } else {
                rule.ends_with("% slips")
            };
            assert!(people_rule, "not one of the people's rules: {rule}");
        }
        // The study and its robots carry the preset the dry run was given, and the blocks
        // robots the keys of its --agent-config over the preset.
        let study = json(&out.join("study.json"));
        assert_eq!(study["study"]["preset"], preset, "{study}");
        for m in ["rili", "lili"] {
            let config = &study["robots"][m]["config"];
            let (scale, rep_lr) = if preset == "fast" {
                (0.01, 0.003)
            } else {
                (1.0, 0.001)
            };
            assert_eq!(config["rep_reward_scale"], scale, "{m}: {config}");
            assert_eq!(config["rep_lr"], rep_lr, "{m}: {config}");
            assert_eq!(config["latent_means"], game == "blocks", "{m}: {config}");
        }
        let overrides = &record["agent_config"];
        match game {
            "blocks" => assert_eq!(
                overrides,
                &serde_json::json!({"latent_means": true, "rep_lr": 0.003})
            ),
            _ => assert_eq!(overrides, &serde_json::json!({})),
        }
        let analysis = json(&out.join("analysis.json"));
        assert_eq!(analysis["completed_pairs"], 2, "{analysis}");
        let rows = csv_rows(&out.join("interactions.csv"));
        assert_eq!(
            rows.len() - 1,
            2 * 2 * 3,
            "the study's interactions, practice left out"
        );
        for f in figures {
            for ext in ["png", "svg"] {
                let path = out.join(format!("{f}.{ext}"));
                let size = std::fs::metadata(&path).map_or(0, |m| m.len());
                assert!(size > 1000, "{} is missing or nearly empty", path.display());
            }
        }
    }
    // A directory that is already a dry run's is refused, and left as it was.
    let again = rili_err(&[
        "dryrun",
        "tag",
        "--out",
        dir.path().join("tag").to_str().unwrap(),
    ]);
    assert!(again.contains("--out"), "{again}");
}

#[test]
fn a_bad_agent_config_is_refused_by_name_before_anything_is_made() {
    let dir = tempfile::tempdir().unwrap();
    for (i, (text, preset, named)) in [
        (r#"{"rep_lrr": 0.003}"#, "paper", "rep_lrr"),
        (r#"{"rep_lr": "fast"}"#, "paper", "wrong type"),
        (r#"[0.003]"#, "paper", "JSON object"),
        (r#"{"rep_lr": 0.003"#, "paper", "not valid JSON"),
        // `fast` sets these keys itself, over whatever the file says.
        (
            r#"{"rep_reward_scale": 0.1}"#,
            "fast",
            "set by --preset fast",
        ),
        (
            r#"{"rep_lr": 0.002}"#,
            "fast",
            "set by --preset fast to 0.003",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = dir.path().join(format!("agent-{i}.json"));
        std::fs::write(&file, text).unwrap();
        let out = dir.path().join(format!("out-{i}"));
        let err = rili_err(&one_tag_interaction(&out, preset, &file));
        assert!(
            err.contains("--agent-config") && err.contains(named),
            "{text}: {err}"
        );
        assert!(!out.exists(), "{text}: --out was made");
    }
    // The same key is the file's to set under `paper`.
    let file = dir.path().join("agent-4.json");
    assert!(
        std::fs::read_to_string(&file)
            .unwrap()
            .contains("rep_reward_scale")
    );
    let out = dir.path().join("paper");
    rili_ok(&one_tag_interaction(&out, "paper", &file));
    let study = json(&out.join("study.json"));
    assert_eq!(study["robots"]["rili"]["config"]["rep_reward_scale"], 0.1);
}

/// The arguments of a tag dry run of one participant and one interaction per robot.
fn one_tag_interaction<'a>(out: &'a Path, preset: &'a str, config: &'a Path) -> Vec<&'a str> {
    let (out, config) = (out.to_str().unwrap(), config.to_str().unwrap());
    vec![
        "dryrun",
        "tag",
        "--out",
        out,
        "--participants",
        "1",
        "--interactions-per-robot",
        "1",
        "--preset",
        preset,
        "--agent-config",
        config,
    ]
}

#[test]
fn a_dry_run_in_lockstep_repeats_exactly_with_its_seed() {
    // 2 bots × 30 per robot: 60 interactions per robot, so each robot learns (100 updates)
    // and plans from what it learned before the study ends.
    let dir = tempfile::tempdir().unwrap();
    let played: Vec<Vec<Vec<String>>> = ["a", "b"]
        .iter()
        .map(|name| {
            let out = dir.path().join(name);
            rili_ok(&[
                "dryrun",
                "tag",
                "--out",
                out.to_str().unwrap(),
                "--participants",
                "2",
                "--interactions-per-robot",
                "30",
                "--seed",
                "6",
            ]);
            let rows = csv_rows(&out.join("interactions.csv"));
            // Everything but the clock and the participants' random codes.
            let keep: Vec<usize> = (0..rows[0].len())
                .filter(|&i| {
                    let name = rows[0][i].as_str();
                    !["participant", "received_ms", "received_at", "client_ms"].contains(&name)
                })
                .collect();
            rows.iter()
                .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
                .collect()
        })
        .collect();
    let (a, b) = (&played[0], &played[1]);
    let updates = a[0].iter().position(|c| c == "updates_at_plan").unwrap();
    assert!(
        a.iter().skip(1).any(|r| r[updates] != "0"),
        "the robots planned after learning"
    );
    assert_eq!(a.len(), 1 + 2 * 2 * 30);
    let first = a.iter().zip(b).position(|(x, y)| x != y);
    assert_eq!(
        first,
        None,
        "the same seed plays the same study; first different row: {:?}",
        first.map(|i| (&a[0], &a[i], &b[i]))
    );
}
