//! Lockstep learning: before each plan a robot has done every update its schedule asks for,
//! 10 per stored interaction beyond the `learn_after`-th (once it has a window to learn from).

use std::collections::BTreeMap;
use std::time::Duration;

use rili::bots::{self, BotConfig, policy::Policy};
use rili::study::learner::LearningMode;

use super::helpers::{TestApp, options};

/// The updates the schedule asks for after `n` stored interactions of one robot, whose
/// windows hold `window` interactions of one participant, when the longest stream has
/// `longest` of them (the tests' agents learn after 2).
fn schedule(n: i64, longest: i64, window: i64) -> i64 {
    if n > 2 && longest >= window {
        10 * (n - 2)
    } else {
        0
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn in_lockstep_every_plan_comes_after_every_update_the_schedule_asks_for() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path().to_path_buf());
    opts.learning = LearningMode::Lockstep;
    opts.tag_interactions = 7;
    let mut app = TestApp::spawn_on(opts).await;
    let cfg = BotConfig {
        url: app.base.clone(),
        study: "tag".to_string(),
        participants: 3,
        // One after another, as in the lab, so that what each plan saw is known.
        concurrency: 1,
        policy: Policy::parse("stubborn").unwrap(),
        seed: 1,
        think_ms: (0, 0),
        faults: Vec::new(),
        retry_for: Duration::from_secs(30),
        reload_every: 3,
        progress: None,
    };
    let (outcomes, _, _) = bots::run(&cfg).await.unwrap();
    assert!(outcomes.iter().all(|o| o.finished), "{outcomes:?}");
    app.stop().await;

    let pool = rili::db::connect(&rili::db::DataDir::new(&app.data_dir).database())
        .await
        .unwrap();
    // Plans in the order they were made: participants one after another, block by block.
    let plans: Vec<(i64, i64, i64, String, i64)> = sqlx::query_as(
        "select participant_id, block, idx, method, updates from plan where block > 0 \
         order by participant_id, block, idx",
    )
    .fetch_all(&pool)
    .await
    .unwrap();
    assert_eq!(plans.len(), 3 * 2 * 7);
    // Stored interactions per robot before each plan, and the longest stream of each robot.
    let mut stored: BTreeMap<String, i64> = BTreeMap::new();
    let mut longest: BTreeMap<String, i64> = BTreeMap::new();
    let mut checked = 0;
    for (_, _, idx, method, updates) in &plans {
        let window = if method == "rili" { 5 } else { 2 };
        let before = stored.get(method).copied().unwrap_or(0);
        let long = longest.get(method).copied().unwrap_or(0).max(idx - 1);
        let expected = schedule(before, long, window);
        assert_eq!(
            *updates, expected,
            "{method}, interaction {idx}: {before} stored before the plan"
        );
        checked += i64::from(expected > 0);
        // The plan's interaction is then stored.
        *stored.entry(method.clone()).or_default() += 1;
        longest.insert(method.clone(), long.max(*idx));
    }
    assert!(checked >= 20, "only {checked} plans came after updates");
    pool.close().await;
}
