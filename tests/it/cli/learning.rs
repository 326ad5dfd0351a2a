//! `rili simulate` with the learning methods: the schedule, checkpoints and determinism.
//!
//! Small networks (through `--agent-config`) keep these fast; the schedule does not depend on
//! the network sizes.

use std::path::Path;

use super::helpers::{csv_rows, last_json, rili_err, rili_ok, simulate};

fn small_config(dir: &Path) -> String {
    let path = dir.join("small.json");
    std::fs::write(
        &path,
        r#"{"sac_hidden": 16, "rep_hidden": 8, "batch_windows": 4}"#,
    )
    .unwrap();
    path.to_str().unwrap().to_string()
}

fn learn(dir: &Path, method: &str, env: &str, n: &str, extra: &[&str]) -> serde_json::Value {
    let config = small_config(dir);
    let out = dir.join(format!("{method}-{env}-{n}"));
    let more = [&["--seed", "1", "--agent-config", &config][..], extra].concat();
    last_json(&rili_ok(&simulate(env, method, n, &out, &more)))
}

#[test]
fn updates_start_at_interaction_52_and_come_ten_per_interaction() {
    let dir = tempfile::tempdir().unwrap();
    for method in ["rili", "lili", "sili", "sac", "oracle"] {
        let summary = learn(dir.path(), method, "circle", "150", &[]);
        assert_eq!(summary["updates"], 990, "{method}");
        assert!(
            summary["last_losses"]["sac"]["critic"].is_number(),
            "{method}"
        );
    }
    let summary = learn(dir.path(), "rili", "robot", "51", &[]);
    assert_eq!(summary["updates"], 0);
    let summary = learn(dir.path(), "rili", "robot", "52", &[]);
    assert_eq!(summary["updates"], 10);
}

#[test]
fn a_learning_run_is_the_same_run_after_run() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    learn(&a, "rili", "driving", "80", &[]);
    learn(&b, "rili", "driving", "80", &[]);
    let rows = |d: &Path| csv_rows(&d.join("rili-driving-80/interactions.csv"));
    assert_eq!(rows(&a), rows(&b));
}

#[test]
fn a_saved_agent_resumes_with_its_updates_and_memory() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let first = learn(
        dir.path(),
        "lili",
        "blocks",
        "60",
        &["--save", ckpt.to_str().unwrap()],
    );
    assert_eq!(first["updates"], 90);
    assert!(ckpt.join("agent.ckpt").exists() && ckpt.join("memory.bin").exists());
    // Resuming: 60 stored already, so every one of the next 5 interactions updates 10 times.
    let out = dir.path().join("resumed");
    let stdout = rili_ok(&simulate(
        "blocks",
        "lili",
        "5",
        &out,
        &["--resume", ckpt.to_str().unwrap()],
    ));
    assert_eq!(last_json(&stdout)["updates"], 50);
}

/// The reward of each interaction of a frozen Robot Oracle run, grouped by the partner's goal.
fn frozen_robot_rewards(dir: &Path, name: &str, extra: &[&str]) -> Vec<Vec<String>> {
    let ckpt = dir.join("ckpt");
    let saved = ckpt.to_str().unwrap();
    if !ckpt.join("agent.ckpt").exists() {
        learn(dir, "oracle", "robot", "60", &["--save", saved]);
    }
    let out = dir.join(name);
    let frozen = ["--resume", saved, "--frozen", "--switch", "0"];
    let more = [&frozen[..], extra].concat();
    let summary = last_json(&rili_ok(&simulate("robot", "oracle", "30", &out, &more)));
    assert_eq!(summary["updates"], 0, "a frozen agent never updates");
    let rows = csv_rows(&out.join("interactions.csv"));
    let (reward, goal) = (2, 3);
    assert_eq!((&*rows[0][reward], &*rows[0][goal]), ("reward", "goal"));
    let mut by_goal = vec![Vec::new(); 3];
    for row in &rows[1..] {
        by_goal[row[goal].parse::<usize>().unwrap()].push(row[reward].clone());
    }
    by_goal
}

#[test]
fn a_frozen_agent_with_mean_actions_repeats_itself_for_the_same_goal() {
    let dir = tempfile::tempdir().unwrap();
    // The Oracle sees the state and the goal only, so its mean action makes every interaction
    // with one goal the same; sampled actions do not.
    let mean = frozen_robot_rewards(dir.path(), "mean", &["--mean-actions"]);
    assert!(mean.iter().any(|r| r.len() > 1), "{mean:?}");
    for rewards in &mean {
        assert!(rewards.iter().all(|r| *r == rewards[0]), "{mean:?}");
    }
    let sampled = frozen_robot_rewards(dir.path(), "sampled", &[]);
    assert!(
        sampled
            .iter()
            .any(|r| r.len() > 1 && r.iter().any(|x| *x != r[0])),
        "{sampled:?}"
    );
}

#[test]
fn frozen_and_mean_actions_are_refused_without_what_they_need_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let ckpt = dir.path().to_str().unwrap();
    // (extra flags, the flag the error must name)
    for (extra, named) in [
        (&["--frozen"][..], "--resume"),
        (&["--mean-actions"][..], "--frozen"),
        (
            &["--resume", ckpt, "--frozen", "--save", ckpt][..],
            "--save",
        ),
    ] {
        let err = rili_err(&simulate("robot", "oracle", "5", &out, extra));
        assert!(err.contains(named), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} writes nothing");
    }
}

#[test]
fn resuming_from_another_method_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    learn(
        dir.path(),
        "sac",
        "circle",
        "5",
        &["--save", ckpt.to_str().unwrap()],
    );
    let err = rili_err(&simulate(
        "circle",
        "rili",
        "5",
        &dir.path().join("x"),
        &["--resume", ckpt.to_str().unwrap()],
    ));
    assert!(
        err.contains("--resume") && err.contains("not a rili agent"),
        "{err}"
    );
    assert!(
        !dir.path().join("x").exists(),
        "a refused --resume writes nothing"
    );
}

#[test]
fn a_bad_agent_config_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (path, out) = (dir.path().join("bad.json"), dir.path().join("x"));
    let refused = |text: &str| {
        std::fs::write(&path, text).unwrap();
        let config = ["--agent-config", path.to_str().unwrap()];
        rili_err(&simulate("circle", "rili", "5", &out, &config))
    };
    let err = refused("{ not json");
    assert!(err.contains("--agent-config"), "{err}");
    let err = refused(r#"{"sac_hiden": 16}"#);
    assert!(
        err.contains("unknown hyper-parameter \"sac_hiden\""),
        "{err}"
    );
    assert!(
        !out.exists(),
        "nothing is written for a refused configuration"
    );
}

/// sha256 of `interactions.csv` of `rili simulate --env circle --method rili --interactions 600
/// --seed 3 --threads 1` (the paper preset, the spec's full-size networks), as written before
/// the presets existed: on every x86-64 CPU with AVX2 and FMA, AMD's and Intel's alike, unless
/// the build has the `avx512` feature and the CPU AVX-512 (whose kernels round some products'
/// last bits otherwise).
const PAPER_600_AVX2: &str = "f418590bdfad2732e26a50430929d0da1830dd0954d469adfe2276500f5ed70b";

fn paper_run(dir: &Path, name: &str, extra: &[&str]) -> Vec<u8> {
    let out = dir.join(name);
    let more = [&["--seed", "3", "--threads", "1"][..], extra].concat();
    rili_ok(&simulate("circle", "rili", "600", &out, &more));
    std::fs::read(out.join("interactions.csv")).unwrap()
}

#[test]
fn the_paper_presets_600_interactions_are_what_they_were_before_the_presets() {
    use sha2::Digest;
    let dir = tempfile::tempdir().unwrap();
    let csv = paper_run(dir.path(), "default", &[]);
    assert_eq!(csv.iter().filter(|b| **b == b'\n').count(), 601);
    #[cfg(target_arch = "x86_64")]
    let known = std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma")
        && !(cfg!(feature = "avx512") && std::arch::is_x86_feature_detected!("avx512f"));
    #[cfg(not(target_arch = "x86_64"))]
    let known = false;
    if known {
        let digest = format!("{:x}", sha2::Sha256::digest(&csv));
        assert_eq!(digest, PAPER_600_AVX2, "the paper preset's run changed");
    } else {
        // No digest recorded for this CPU's kernels: the preset must at least be the spec's
        // numbers, every one written out.
        let spec = dir.path().join("spec.json");
        std::fs::write(
            &spec,
            r#"{"z_dim": 10, "p_dim": 10, "rep_hidden": 64, "sac_hidden": 256, "batch_windows": 50,
                "rep_lr": 0.001, "sac_lr": 0.0003, "gamma": 0.99, "tau": 0.005, "alpha": 0.2,
                "random_interactions": 300, "learn_after": 50, "rep_reward_scale": 1.0,
                "sac_reward_scale": 1.0, "critic_layer_norm": false, "auto_alpha": false,
                "critic_updates": 1}"#,
        )
        .unwrap();
        let explicit = paper_run(
            dir.path(),
            "explicit",
            &["--agent-config", spec.to_str().unwrap()],
        );
        assert_eq!(csv, explicit, "the paper preset is not the spec's numbers");
        eprintln!("no recorded digest for this CPU's kernels: checked against the spec's numbers");
    }
}
