//! `rili bench`: the update benchmark reports what it timed; bad arguments are refused.

use super::helpers::{last_json, rili_err, rili_ok};

#[test]
fn bench_update_reports_its_timing_backend_and_threads() {
    let out = rili_ok(&["bench", "update", "--method", "sac", "--iters", "3"]);
    let report = last_json(&out);
    assert_eq!(report["method"], "sac");
    assert_eq!(report["env"], "circle");
    assert_eq!(report["iters"], 3);
    let (p10, p50, p90) = (
        report["p10_ms"].as_f64().expect("p10"),
        report["ms_per_update"].as_f64().expect("median"),
        report["p90_ms"].as_f64().expect("p90"),
    );
    assert!(0.0 < p10 && p10 <= p50 && p50 <= p90, "{report}");
    let backend = if cfg!(feature = "flex") {
        "flex"
    } else {
        "ndarray"
    };
    assert_eq!(report["backend"], backend);
    if !cfg!(feature = "threads") {
        assert_eq!(report["threads"], 1);
    }
}

#[test]
fn bench_refuses_bad_sizes_and_names_the_flag() {
    // No timed update, no bots, more bots than the bench allows, an unreadable thinking time.
    for (args, flag) in [
        (&["bench", "update", "--iters", "0"][..], "--iters"),
        (&["bench", "update", "--method", "dqn"][..], "--method"),
        (
            &["bench", "serve", "--participants", "0"][..],
            "--participants",
        ),
        (
            &["bench", "serve", "--participants", "1001"][..],
            "--participants",
        ),
        (&["bench", "serve", "--think-ms", "slow"][..], "--think-ms"),
    ] {
        let err = rili_err(args);
        assert!(err.contains(flag), "rili {args:?}: {err}");
    }
}
