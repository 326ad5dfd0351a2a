//! Simulated participants against the real server: a small run verifies, and so does one with
//! reloads, resubmissions and dropouts.

use std::time::Duration;

use rili::bots::{self, BotConfig, Fault, policy::Policy};

use super::helpers::TestApp;

fn config(app: &TestApp, study: &str, faults: Vec<Fault>) -> BotConfig {
    BotConfig {
        url: app.base.clone(),
        study: study.to_string(),
        participants: 6,
        concurrency: 3,
        policy: Policy::Mixed,
        seed: 3,
        think_ms: (0, 2),
        faults,
        retry_for: Duration::from_secs(30),
        reload_every: 3,
        progress: None,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_small_bot_run_finishes_and_verifies() {
    let app = TestApp::spawn().await;
    for study in ["tag", "blocks"] {
        let cfg = config(&app, study, Vec::new());
        let (outcomes, timings, wall) = bots::run(&cfg).await.unwrap();
        let report = bots::report(&cfg, &outcomes, timings, wall);
        assert_eq!(
            report.participants_finished, 6,
            "{study}: {:?}",
            report.failures
        );
        let per_bot = if study == "tag" { 12 } else { 6 };
        assert_eq!(report.interactions_acknowledged, 6 * per_bot);
        let v = bots::verify::against_database(&app.data_dir, &outcomes)
            .await
            .unwrap();
        assert!(v.ok(), "{v:?}");
        assert_eq!(v.found, 6 * per_bot);
    }
    let bots = app
        .count("select count(*) from participant where is_bot = 1")
        .await;
    assert_eq!(bots, 12);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bots_that_reload_resubmit_and_abandon_still_verify() {
    let app = TestApp::spawn().await;
    let cfg = config(
        &app,
        "tag",
        vec![Fault::Reload, Fault::Resubmit, Fault::Abandon],
    );
    let (outcomes, timings, wall) = bots::run(&cfg).await.unwrap();
    let report = bots::report(&cfg, &outcomes, timings, wall);
    assert_eq!(report.participants_failed, 0, "{:?}", report.failures);
    assert_eq!(
        report.participants_abandoned, 1,
        "every fourth bot abandons"
    );
    assert_eq!(report.participants_finished, 5);
    // Every choice went twice, yet each is stored once.
    assert_eq!(
        report.endpoints["choices"].count as u64,
        2 * report.interactions_acknowledged
    );
    let v = bots::verify::against_database(&app.data_dir, &outcomes)
        .await
        .unwrap();
    assert!(v.ok(), "{v:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn verification_notices_an_interaction_that_was_never_acknowledged() {
    let app = TestApp::spawn().await;
    let cfg = config(&app, "tag", Vec::new());
    let (mut outcomes, _, _) = bots::run(&cfg).await.unwrap();
    // Forget one acknowledgement: the stored row is now one the bots never saw confirmed.
    outcomes[0].acknowledged.pop();
    let v = bots::verify::against_database(&app.data_dir, &outcomes)
        .await
        .unwrap();
    assert!(!v.ok());
    assert_eq!(v.unacknowledged.len(), 1);
}
