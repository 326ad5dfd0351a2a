//! A restart on the same data directory keeps every interaction and resumes the agents.

use std::time::Duration;

use serde_json::json;

use super::helpers::{TestApp, options};
use crate::poll::poll_async;
use rili::agents::Method;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restart_keeps_every_interaction_and_resumes_the_agents() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let (p, _) = app.enter("tag", json!({"label": "restart"})).await;
    let state = app.start_playing(&p).await;
    let state = app.play_block(&p, state, 1.0).await;
    assert_eq!(state["phase"], "break");
    let study = app.count("select id from study where slug = 'tag'").await;
    let rili_arm = app
        .count("select count(*) from participant where arm = 'AB'")
        .await
        == 1;
    let method = if rili_arm { Method::Rili } else { Method::Lili };
    let learner = app
        .server
        .as_ref()
        .unwrap()
        .state
        .flow
        .learner(study, method)
        .unwrap();
    poll_async(
        Duration::from_secs(30),
        Duration::from_millis(100),
        async || (learner.status().updates >= 40).then_some(()),
    )
    .await;
    let updates = learner.status().updates;
    assert_eq!(updates, 40);
    // Let the blocks robots finish pretraining (a shutdown would stop it and save nothing).
    let blocks = app
        .count("select id from study where slug = 'blocks'")
        .await;
    let b = app
        .server
        .as_ref()
        .unwrap()
        .state
        .flow
        .learner(blocks, Method::Rili)
        .unwrap();
    // Up to five minutes, as `wait_until_ready`: pretraining shares the cores with whatever
    // else runs.
    poll_async(
        Duration::from_secs(300),
        Duration::from_millis(100),
        async || b.status().ready.then_some(()),
    )
    .await;
    assert!(
        b.status().ready,
        "the blocks RILI never became ready: {:?}",
        b.status()
    );
    app.stop().await;

    let mut again = options(dir.path().to_path_buf());
    again.pretrain_interactions = 99;
    let app = TestApp::spawn_on(again).await;
    assert_eq!(
        app.count("select count(*) from interaction where practice = 0")
            .await,
        6
    );
    let learner = app
        .server
        .as_ref()
        .unwrap()
        .state
        .flow
        .learner(study, method)
        .unwrap();
    poll_async(
        Duration::from_secs(5),
        Duration::from_millis(50),
        async || learner.status().ready.then_some(()),
    )
    .await;
    let status = learner.status();
    assert_eq!(status.updates, updates, "the checkpoint's update count");
    assert_eq!(
        status.replay, 6,
        "the replay memory rebuilt from the database"
    );
    // The blocks robots keep the pretraining size they were made with, whatever the flags say.
    let blocks = app
        .count("select id from study where slug = 'blocks'")
        .await;
    let b = app
        .server
        .as_ref()
        .unwrap()
        .state
        .flow
        .learner(blocks, Method::Rili)
        .unwrap();
    assert_eq!(b.status().pretrain_interactions, 60);
    // The participant carries on where they were.
    let (q, state) = app.enter("tag", json!({"label": "restart"})).await;
    assert_eq!(q.code, p.code);
    assert_eq!(state["phase"], "break");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_shutdown_during_pretraining_stops_it_and_saves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path().to_path_buf());
    opts.pretrain_interactions = 1_000_000;
    let mut app = TestApp::spawn_on(opts).await;
    // The tag study plays while the blocks robots train.
    let (p, _) = app.enter("tag", json!({})).await;
    assert_eq!(app.start_playing(&p).await["phase"], "block1");
    let (b, _) = app.enter("blocks", json!({})).await;
    app.call(&b, "consent", json!({"agree": true})).await;
    let (_, state) = app.call(&b, "practice/skip", json!({})).await;
    assert_eq!(state["waiting"]["reason"], "the robots are still training");
    let (s, v) = app
        .call(
            &b,
            "choices",
            json!({"block": 1, "interaction": 1, "block_index": 2}),
        )
        .await;
    assert_eq!(s, 503, "{v}");
    // A bound, not a speed test: a shutdown that waited for a million interactions would hang.
    tokio::time::timeout(std::time::Duration::from_secs(120), app.stop())
        .await
        .expect("the shutdown does not wait for pretraining to finish");
    let ckpt = rili::db::DataDir::new(dir.path()).checkpoint("blocks", Method::Rili);
    assert!(!ckpt.exists());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_server_on_the_same_data_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let (p, _) = app.enter("tag", json!({})).await;
    let state = app.start_playing(&p).await;
    let (s, _) = app
        .call(&p, "choices", TestApp::choice_for(&state, 1.0))
        .await;
    assert_eq!(s, 200);
    let err = rili::web::server::start(options(dir.path().to_path_buf()))
        .await
        .err()
        .expect("a second server does not start");
    assert!(
        format!("{err:#}").contains("another rili server is using this data directory"),
        "{err:#}"
    );
    // The first one serves on, with what it stored.
    assert_eq!(app.state(&p).await["interaction"], 2);
    app.stop().await;
    // Once it has stopped, the directory is free again.
    let mut again = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    assert_eq!(again.state(&p).await["interaction"], 2);
    again.stop().await;
}
