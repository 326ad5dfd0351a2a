//! A participant from entry to completion code, reloads, resubmissions, counterbalancing,
//! and the agents learning from what arrives.

use std::time::Duration;

use serde_json::json;

use super::helpers::TestApp;
use crate::poll::poll_async;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tag_participant_goes_from_entry_to_completion_code() {
    let app = TestApp::spawn().await;
    let (p, state) = app.enter("tag", json!({"label": "alice"})).await;
    assert_eq!(state["phase"], "consent");
    assert!(
        state["consent_text"]
            .as_str()
            .unwrap()
            .contains("research study")
    );
    let (s, state) = app.call(&p, "consent", json!({"agree": true})).await;
    assert_eq!((s, state["phase"].as_str()), (200, Some("instructions")));
    let state = app.proceed(&p).await;
    assert_eq!(state["phase"], "practice");
    assert_eq!(state["robot"]["label"], "Practice robot");
    // Practice: one interaction against the scripted robot, which walks straight up.
    let (s, v) = app
        .call(
            &p,
            "choices",
            json!({"block": 0, "interaction": 1, "theta": 1.5707964}),
        )
        .await;
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["result"]["caught"], true);
    assert_eq!(v["result"]["path"].as_array().unwrap().len(), 11);
    let state = v["state"].clone();
    assert_eq!(
        (state["phase"].as_str(), state["block"].as_i64()),
        (Some("block1"), Some(1))
    );
    assert_eq!(state["robot"]["label"], "Robot A");
    assert_eq!(state["of"], 6);
    assert!(state["plan_digest"].as_str().unwrap().len() == 64);
    let state = app.play_block(&p, state, 0.5).await;
    assert_eq!(state["phase"], "break");
    let state = app.proceed(&p).await;
    assert_eq!(state["robot"]["label"], "Robot B");
    let state = app.play_block(&p, state, 2.0).await;
    assert_eq!(state["phase"], "done");
    let code = state["completion_code"].as_str().unwrap();
    assert_eq!(code.len(), 8);
    // Every interaction is stored once, practice flagged, with its plan and measures.
    assert_eq!(app.count("select count(*) from interaction").await, 13);
    assert_eq!(
        app.count("select count(*) from interaction where practice = 1")
            .await,
        1
    );
    assert_eq!(
        app.count("select count(*) from interaction where distance is null or caught is null")
            .await,
        0
    );
    assert_eq!(
        app.count("select count(distinct method) from interaction where practice = 0")
            .await,
        2
    );
    // Nothing a participant sees names the method.
    let text = serde_json::to_string(&app.state(&p).await)
        .unwrap()
        .to_lowercase();
    assert!(!text.contains("rili") && !text.contains("lili"), "{text}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_blocks_participant_goes_from_entry_to_completion_code() {
    let app = TestApp::spawn().await;
    let (p, _) = app
        .enter(
            "blocks",
            json!({"prolific_pid": "P1", "study_id": "S", "session_id": "X"}),
        )
        .await;
    let state = app.start_playing(&p).await;
    assert_eq!(state["phase"], "block1");
    app.play_block(&p, state, 4.0).await;
    let state = app.proceed(&p).await;
    let state = app.play_block(&p, state, 1.0).await;
    assert_eq!(state["phase"], "done");
    assert_eq!(
        app.count("select count(*) from interaction where matched is not null")
            .await,
        6
    );
    assert_eq!(
        app.count("select count(*) from interaction where human_block = 4 and block = 1")
            .await,
        3
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_same_external_id_returns_the_same_participant() {
    let app = TestApp::spawn().await;
    let (a, _) = app.enter("tag", json!({"prolific_pid": "P7"})).await;
    app.call(&a, "consent", json!({"agree": true})).await;
    let (b, state) = app.enter("tag", json!({"prolific_pid": "P7"})).await;
    assert_eq!(a.code, b.code);
    assert_eq!(state["phase"], "instructions");
    // The new token replaces the old one.
    let (s, _) = app
        .get(&format!("/api/participants/{}", a.code), Some(&a.token))
        .await;
    assert_eq!(s, 401);
    let (c, _) = app.enter("tag", json!({})).await;
    assert_ne!(c.code, a.code, "no id, a new participant");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reloading_mid_block_returns_the_same_state_and_plan() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let state = app.start_playing(&p).await;
    let (_, v) = app
        .call(&p, "choices", TestApp::choice_for(&state, 1.0))
        .await;
    let before = v["state"].clone();
    let again = app.state(&p).await;
    let third = app.state(&p).await;
    assert_eq!(before, again);
    assert_eq!(again, third);
    assert_eq!(again["interaction"], 2);
    assert_eq!(
        app.count("select count(*) from plan where block = 1").await,
        2,
        "one plan per interaction"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn resubmitting_a_choice_stores_it_once() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let state = app.start_playing(&p).await;
    let body = TestApp::choice_for(&state, 1.0);
    let (s1, v1) = app.call(&p, "choices", body.clone()).await;
    let (s2, v2) = app.call(&p, "choices", body.clone()).await;
    assert_eq!((s1, s2), (200, 200));
    assert_eq!(v1["result"], v2["result"]);
    assert_eq!(
        app.count("select count(*) from interaction where block = 1")
            .await,
        1
    );
    let mut other = body.clone();
    other["theta"] = json!(2.0);
    let (s, v) = app.call(&p, "choices", other).await;
    assert_eq!(s, 409, "{v}");
    assert!(
        v["error"]
            .as_str()
            .unwrap()
            .contains("already stored with another choice")
    );
    assert_eq!(
        app.count("select count(*) from interaction where block = 1")
            .await,
        1
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn counterbalancing_stays_balanced_over_20_finishers_with_dropouts() {
    let app = TestApp::spawn().await;
    for i in 0..27 {
        let (p, _) = app.enter("tag", json!({"bot": true})).await;
        let state = app.start_playing(&p).await;
        if i % 4 == 1 {
            // A dropout: plays one interaction of block 1 and never returns; the next
            // participant arrives after more than the idle limit.
            app.call(&p, "choices", TestApp::choice_for(&state, 1.0))
                .await;
            let ago = rili::db::participant::PLAYING_WITHIN_MS + 60_000;
            let id = format!("(select id from participant where code = '{}')", p.code);
            app.execute(&format!(
                "update participant set last_seen_ms = last_seen_ms - {ago} where id = {id}"
            ))
            .await;
            app.execute(&format!(
                "update plan set created_ms = created_ms - {ago} where participant_id = {id}"
            ))
            .await;
            continue;
        }
        app.play_block(&p, state, 1.0).await;
        let state = app.proceed(&p).await;
        assert_eq!(app.play_block(&p, state, 1.0).await["phase"], "done");
    }
    let ab = app
        .count("select count(*) from participant where phase = 'done' and arm = 'AB'")
        .await;
    let ba = app
        .count("select count(*) from participant where phase = 'done' and arm = 'BA'")
        .await;
    assert_eq!(ab + ba, 20);
    assert_eq!((ab, ba), (10, 10));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn newcomers_are_balanced_by_those_finished_or_still_playing() {
    let app = TestApp::spawn().await;
    let (first, _) = app.enter("tag", json!({"bot": true})).await;
    let state = app.start_playing(&first).await;
    app.play_block(&first, state, 1.0).await;
    let state = app.proceed(&first).await;
    assert_eq!(app.play_block(&first, state, 1.0).await["phase"], "done");
    // One AB finished; three arrive while the others still play: BA, then BA (AB and BA tie
    // at one each, BA has fewer finished), then AB (two BA playing against one AB finished).
    // Counting only the finished would have given all three BA.
    for _ in 0..3 {
        let (p, _) = app.enter("tag", json!({"bot": true})).await;
        app.start_playing(&p).await;
    }
    let arm = |a: &str| format!("select count(*) from participant where arm = '{a}'");
    assert_eq!(
        (app.count(&arm("AB")).await, app.count(&arm("BA")).await),
        (2, 2)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_agents_update_counts_grow_after_interactions_arrive() {
    let app = TestApp::spawn().await;
    let study = app.count("select id from study where slug = 'tag'").await;
    let learner = |m| {
        app.server
            .as_ref()
            .unwrap()
            .state
            .flow
            .learner(study, m)
            .unwrap()
    };
    let (rili, lili) = (
        learner(rili::agents::Method::Rili),
        learner(rili::agents::Method::Lili),
    );
    assert_eq!(rili.status().updates, 0);
    let (p, _) = app.enter("tag", json!({})).await;
    let state = app.start_playing(&p).await;
    app.play_block(&p, state, 1.0).await;
    let state = app.proceed(&p).await;
    app.play_block(&p, state, 1.0).await;
    // 6 interactions each, learning after 2: 40 updates each, done in the background.
    poll_async(
        Duration::from_secs(30),
        Duration::from_millis(100),
        async || (rili.status().updates >= 40 && lili.status().updates >= 40).then_some(()),
    )
    .await;
    assert_eq!(rili.status().updates, 40);
    assert_eq!(lili.status().updates, 40);
    assert_eq!(rili.status().replay, 6);
    assert!(rili.status().last_losses.unwrap().representation.is_some());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_entry_page_embeds_the_entry_ids_safely() {
    let app = TestApp::spawn().await;
    let res = app
        .client
        .get(app.url("/s/tag?label=%3C/script%3E%3C!--x&PROLIFIC_PID=P9"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    let html = res.text().await.unwrap();
    assert!(
        html.contains(r#""label":"\u003c/script\u003e\u003c!--x""#),
        "{html}"
    );
    assert!(html.contains(r#""PROLIFIC_PID":"P9""#));
    assert!(
        !html.to_lowercase().contains("rili"),
        "the page names no method"
    );
    let res = app.client.get(app.url("/s/pong")).send().await.unwrap();
    assert_eq!(res.status(), 404);
    let res = app
        .client
        .get(app.url("/static/study.js"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.headers()["content-type"], "text/javascript");
}

/// What the server keeps of a participant's block: progress and the interactions it plans
/// from, against the same read from the database.
async fn kept_and_stored(
    app: &TestApp,
    code: &str,
) -> (Option<(i64, Option<f64>)>, Option<usize>, bool) {
    use rili::participation::plays::RECENT;
    let server = app.server.as_ref().unwrap();
    let pool = &server.state.flow.pool;
    let p = rili::db::participant::by_code(pool, code)
        .await
        .unwrap()
        .unwrap();
    let slot = server.state.flow.plays.lock(p.id).await;
    let Some(play) = slot.as_ref() else {
        return (None, None, false);
    };
    let (stored, _) = rili::db::interaction::progress_and_plan(pool, p.id, play.block, None)
        .await
        .unwrap();
    assert_eq!(play.progress, stored, "progress");
    let Some(kept) = play.last(RECENT) else {
        return (Some((stored.done, stored.last_choice)), None, false);
    };
    let rows = rili::db::interaction::recent_with_plans(pool, p.id, play.block, RECENT as i64)
        .await
        .unwrap();
    let parse = |s: &str| serde_json::from_str::<Vec<f32>>(s).unwrap();
    let from_db: Vec<_> = rows
        .iter()
        .map(|(s, a, r)| rili::study::Game::interaction(&parse(s), &parse(a), &parse(r)))
        .collect();
    let kept_len = kept.len();
    (
        Some((stored.done, stored.last_choice)),
        Some(kept_len),
        kept == from_db,
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_block_kept_in_memory_is_the_block_stored() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let mut state = app.start_playing(&p).await;
    let mut seen = Vec::new();
    for i in 1..=5 {
        let body = TestApp::choice_for(&state, 1.0);
        let (s, v) = app.call(&p, "choices", body.clone()).await;
        assert_eq!(s, 200, "{v}");
        state = v["state"].clone();
        match i {
            // A resubmission, a reload and refused choices change nothing kept.
            2 => {
                let (s, _) = app.call(&p, "choices", body.clone()).await;
                assert_eq!(s, 200);
                assert_eq!(app.state(&p).await, state);
                let mut ahead = body.clone();
                ahead["interaction"] = json!(i + 2);
                let mut too_far = TestApp::choice_for(&state, 1.0);
                too_far["theta"] = json!(state["previous_theta"].as_f64().unwrap() + 3.0);
                for bad in [ahead, too_far] {
                    let (s, v) = app.call(&p, "choices", bad).await;
                    assert!(s == 409 || s == 422, "{s} {v}");
                }
                assert_eq!(app.state(&p).await, state);
            }
            // As after a restart: the block is read again from the database mid-way.
            3 => {
                let server = app.server.as_ref().unwrap();
                let id = rili::db::participant::by_code(&server.state.flow.pool, &p.code)
                    .await
                    .unwrap()
                    .unwrap()
                    .id;
                *server.state.flow.plays.lock(id).await = None;
                assert_eq!(app.state(&p).await, state);
            }
            _ => {}
        }
        let (progress, kept, same) = kept_and_stored(&app, &p.code).await;
        assert_eq!(progress.map(|p| p.0), Some(i), "after choice {i}");
        seen.push((kept, same));
    }
    // Kept from the start; after the re-read not known until the next choice reads it.
    assert_eq!(
        &seen[..3].iter().map(|s| s.0).collect::<Vec<_>>(),
        &[Some(1), Some(2), None]
    );
    assert_eq!(seen[3..], [(Some(4), true), (Some(5), true)], "{seen:?}");
    assert!(
        seen.iter().all(|(kept, same)| kept.is_none() || *same),
        "{seen:?}"
    );
}
