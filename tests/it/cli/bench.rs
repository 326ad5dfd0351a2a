//! `rili bench`: the update benchmark reports what it timed; bad arguments are refused.

use super::helpers::{last_json, rili_err, rili_ok};

#[test]
fn bench_update_reports_its_timing_backend_and_threads() {
    for (threads, warmup) in [(1, 0), (2, 4)] {
        let (t, w) = (threads.to_string(), warmup.to_string());
        let mut args = vec!["bench", "update", "--method", "sac", "--iters", "3"];
        args.extend(["--threads", &t, "--warmup", &w]);
        check_report(&last_json(&rili_ok(&args)), threads, warmup);
    }
}

#[test]
fn bench_update_times_the_hyper_parameters_of_a_preset_and_an_agent_config() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("two.json");
    std::fs::write(&file, r#"{"critic_updates": 2}"#).unwrap();
    let path = file.to_str().unwrap();
    let base = [
        "bench",
        "update",
        "--iters",
        "2",
        "--warmup",
        "0",
        "--threads",
        "1",
    ];
    // The preset's keys, the file's over the preset's, and both together.
    for (extra, preset, config) in [
        (
            &["--method", "rili", "--preset", "fast"][..],
            "fast",
            serde_json::json!({"rep_lr": 0.003, "rep_reward_scale": 0.01}),
        ),
        (
            &["--method", "sac", "--agent-config", path][..],
            "paper",
            serde_json::json!({"critic_updates": 2}),
        ),
        (
            &[
                "--method",
                "lili",
                "--preset",
                "fast",
                "--agent-config",
                path,
            ][..],
            "fast",
            serde_json::json!({"critic_updates": 2, "rep_lr": 0.003, "rep_reward_scale": 0.01}),
        ),
    ] {
        let report = last_json(&rili_ok(&[&base[..], extra].concat()));
        assert_eq!(report["preset"], preset, "{report}");
        assert_eq!(report["config"], config, "{report}");
        assert!(report["ms_per_update"].as_f64().unwrap() > 0.0, "{report}");
    }
}

fn check_report(report: &serde_json::Value, threads: u64, warmup: u64) {
    assert_eq!(report["method"], "sac");
    assert_eq!(report["env"], "circle");
    assert_eq!(report["iters"], 3);
    assert_eq!(report["warmup"], warmup);
    // The paper's settings unless told otherwise.
    assert_eq!(report["preset"], "paper");
    assert_eq!(report["config"], serde_json::json!({}));
    let (p10, p50, p90) = (
        report["p10_ms"].as_f64().expect("p10"),
        report["ms_per_update"].as_f64().expect("median"),
        report["p90_ms"].as_f64().expect("p90"),
    );
    assert!(0.0 < p10 && p10 <= p50 && p50 <= p90, "{report}");
    let gflops = report["matmul_gflops"]
        .as_f64()
        .expect("the matrix product's rate");
    assert!(gflops.is_finite() && gflops > 0.0, "{report}");
    if cfg!(feature = "flex") {
        assert!(report["products_gflop"].is_null(), "{report}");
        assert!(report["products_floor_ms"].is_null(), "{report}");
    } else {
        // SAC at the spec's sizes on Circle: about 1.0 GFLOP of products an update (the
        // count itself is checked exactly in the agents' tests).
        let work = report["products_gflop"]
            .as_f64()
            .expect("the products' GFLOP");
        assert!((0.9..1.1).contains(&work), "{report}");
        let floor = report["products_floor_ms"].as_f64().expect("their floor");
        let expected = work / (gflops * threads as f64) * 1e3;
        assert!((floor - expected).abs() <= 1e-9 * expected, "{report}");
    }
    #[cfg(target_arch = "x86_64")]
    let avx512 = cfg!(feature = "avx512") && std::arch::is_x86_feature_detected!("avx512f");
    #[cfg(not(target_arch = "x86_64"))]
    let avx512 = false;
    let backend = if cfg!(feature = "flex") {
        "flex"
    } else if avx512 {
        "ndarray+gemm-avx512"
    } else {
        "ndarray+gemm"
    };
    assert_eq!(report["backend"], backend);
    assert_eq!(report["threads"], threads);
}

#[test]
fn bench_serve_stores_every_interaction_and_times_the_state_only_with_reload() {
    for reload in [false, true] {
        let mut args = vec![
            "bench",
            "serve",
            "--participants",
            "3",
            "--interactions",
            "2",
        ];
        if reload {
            args.push("--reload");
        }
        let report = last_json(&rili_ok(&args));
        // 3 bots, 2 interactions with each of the 2 robots.
        assert_eq!(report["interactions_stored"], 12, "{report}");
        assert_eq!(report["reload"], reload);
        assert_eq!(report["state_ms"].is_object(), reload, "{report}");
        let (all_playing, n) = (
            &report["choice_ms_all_playing"][0],
            report["choice_ms_all_playing"][1].as_u64().unwrap(),
        );
        assert!((1..=12).contains(&n), "{report}");
        let choice_max = report["choice_ms"]["max"].as_f64().unwrap();
        assert!(
            all_playing["max"].as_f64().unwrap() <= choice_max,
            "{report}"
        );
    }
}

#[test]
fn bench_refuses_bad_sizes_and_names_the_flag() {
    // No timed update, an unknown method, three threads, an unreadable warm-up, no bots, more bots than the bench allows, an unreadable thinking time, an unknown preset, a missing hyper-parameter file.
    for (args, flag) in [
        (&["bench", "update", "--iters", "0"][..], "--iters"),
        (&["bench", "update", "--method", "dqn"][..], "--method"),
        (&["bench", "update", "--threads", "3"][..], "--threads"),
        (&["bench", "update", "--warmup", "lots"][..], "--warmup"),
        (
            &["bench", "serve", "--participants", "0"][..],
            "--participants",
        ),
        (
            &["bench", "serve", "--participants", "1001"][..],
            "--participants",
        ),
        (&["bench", "serve", "--think-ms", "slow"][..], "--think-ms"),
        (&["bench", "update", "--preset", "slow"][..], "--preset"),
        (
            &[
                "bench",
                "update",
                "--agent-config",
                "/nonexistent/rili.json",
            ][..],
            "--agent-config",
        ),
    ] {
        let err = rili_err(args);
        assert!(err.contains(flag), "rili {args:?}: {err}");
    }
}

#[test]
fn bench_update_refuses_an_agent_config_with_an_unknown_or_zero_key() {
    let dir = tempfile::tempdir().unwrap();
    for (text, named) in [
        (r#"{"critic_update": 2}"#, "critic_update"),
        (r#"{"n_step": 0}"#, "n_step must be at least 1"),
        (r#"{"tau": 0}"#, "tau must lie above 0 and at most 1"),
    ] {
        let file = dir.path().join("bad.json");
        std::fs::write(&file, text).unwrap();
        let args = ["bench", "update", "--agent-config", file.to_str().unwrap()];
        let err = rili_err(&args);
        assert!(
            err.contains("--agent-config") && err.contains(named),
            "{text}: {err}"
        );
    }
}
