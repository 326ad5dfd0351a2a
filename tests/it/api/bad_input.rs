//! Each bad input, what it gets, and that nothing stored changes.

use serde_json::{Value, json};

use super::helpers::{Person, TestApp};

/// A tag participant in block 1 with one interaction stored.
async fn one_stored(app: &TestApp) -> (Person, Value) {
    let (p, _) = app.enter("tag", json!({})).await;
    let state = app.start_playing(&p).await;
    let (_, v) = app
        .call(&p, "choices", TestApp::choice_for(&state, 1.0))
        .await;
    (p, v["state"].clone())
}

async fn snapshot(app: &TestApp) -> (i64, i64, i64) {
    (
        app.count("select count(*) from interaction").await,
        app.count("select count(*) from participant").await,
        app.count("select coalesce(sum(length(phase)), 0) from participant")
            .await,
    )
}

fn message(v: &Value) -> String {
    v["error"]
        .as_str()
        .unwrap_or_else(|| panic!("a JSON error message: {v}"))
        .to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_studies_and_participants_get_404() {
    let app = TestApp::spawn().await;
    let (s, v) = app
        .post("/api/studies/pong/participants", None, json!({}))
        .await;
    assert_eq!(s, 404);
    assert!(message(&v).contains("pong"));
    let (s, v) = app.get("/api/participants/pnobody", Some("x")).await;
    assert_eq!(s, 404);
    assert!(message(&v).contains("pnobody"));
    let (s, _) = app.get("/no/such/route", None).await;
    assert_eq!(s, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_missing_or_wrong_token_gets_401_and_changes_nothing() {
    let app = TestApp::spawn().await;
    let (p, state) = one_stored(&app).await;
    let (q, _) = app.enter("tag", json!({})).await;
    let before = snapshot(&app).await;
    let path = format!("/api/participants/{}/choices", p.code);
    let body = TestApp::choice_for(&state, 1.0);
    for token in [None, Some("wrong"), Some(q.token.as_str())] {
        let (s, v) = app.post(&path, token, body.clone()).await;
        assert_eq!(s, 401, "{token:?}: {v}");
        assert!(message(&v).contains("Bearer"));
        let (s, _) = app
            .get(&format!("/api/participants/{}", p.code), token)
            .await;
        assert_eq!(s, 401);
    }
    assert_eq!(snapshot(&app).await, before);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_choices_get_a_4xx_that_names_the_problem_and_change_nothing() {
    let app = TestApp::spawn().await;
    let (p, state) = one_stored(&app).await;
    let before = snapshot(&app).await;
    let path = format!("/api/participants/{}/choices", p.code);
    let send_raw = |body: &'static str| {
        let req = app
            .client
            .post(app.url(&path))
            .bearer_auth(&p.token)
            .header("content-type", "application/json")
            .body(body);
        async move {
            let res = req.send().await.unwrap();
            (res.status().as_u16(), res.json::<Value>().await.unwrap())
        }
    };
    // Not JSON at all, NaN (not JSON either), and an infinite number.
    for raw in [
        "{not json",
        r#"{"block": 1, "interaction": 2, "theta": NaN}"#,
        r#"{"block": 1, "interaction": 2, "theta": 1e999}"#,
    ] {
        let (s, v) = send_raw(raw).await;
        assert!(s == 400 || s == 422, "{raw}: {s} {v}");
        assert!(!message(&v).is_empty());
    }
    let k = state["interaction"].clone();
    let prev = state["previous_theta"].as_f64().unwrap();
    let cases = [
        (
            json!({"block": 1, "interaction": k, "block_index": 2}),
            422,
            "theta",
        ),
        (
            json!({"block": 1, "interaction": k, "theta": prev + 2.5}),
            422,
            "at most",
        ),
        (
            json!({"block": 1, "interaction": 9, "theta": prev}),
            409,
            "not interaction 9",
        ),
        (
            json!({"block": 2, "interaction": 1, "theta": prev}),
            409,
            "of block 1",
        ),
        (
            json!({"block": 1, "interaction": k, "theta": "west"}),
            422,
            "theta",
        ),
        (
            json!({"block": 1, "interaction": k, "theta": prev, "cheat": true}),
            422,
            "cheat",
        ),
    ];
    for (body, status, says) in cases {
        let (s, v) = app.post(&path, Some(&p.token), body.clone()).await;
        assert_eq!(s, status, "{body}: {v}");
        assert!(message(&v).contains(says), "{body}: {v}");
    }
    assert_eq!(snapshot(&app).await, before);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_block_index_outside_zero_to_four_is_refused() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("blocks", json!({})).await;
    let state = app.start_playing(&p).await;
    let before = snapshot(&app).await;
    for bad in [5, -1, 40] {
        let (s, v) = app
            .call(
                &p,
                "choices",
                json!({"block": 1, "interaction": state["interaction"], "block_index": bad}),
            )
            .await;
        assert_eq!(s, 422, "{v}");
        assert!(
            message(&v).contains("block_index must be 0, 1, 2, 3 or 4"),
            "{v}"
        );
    }
    assert_eq!(snapshot(&app).await, before);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_over_the_limit_gets_413() {
    let app = TestApp::spawn().await;
    let (p, _) = one_stored(&app).await;
    let before = snapshot(&app).await;
    let huge = json!({"block": 1, "interaction": 2, "theta": 1.0, "pad": "x".repeat(40_000)});
    let (s, v) = app.call(&p, "choices", huge).await;
    assert_eq!(s, 413, "{v}");
    assert_eq!(snapshot(&app).await, before);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn steps_out_of_order_get_409() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let (s, v) = app.call(&p, "continue", json!({})).await;
    assert_eq!(s, 409, "continue before consent: {v}");
    let (s, _) = app.call(&p, "practice/skip", json!({})).await;
    assert_eq!(s, 409);
    let (s, v) = app
        .call(
            &p,
            "choices",
            json!({"block": 1, "interaction": 1, "theta": 1.0}),
        )
        .await;
    assert_eq!(s, 409, "{v}");
    assert!(message(&v).contains("phase consent"));
    app.call(&p, "consent", json!({"agree": true})).await;
    let (s, _) = app.call(&p, "consent", json!({"agree": false})).await;
    assert_eq!(s, 409, "consent twice");
    let (s, v) = app.call(&p, "consent", json!({"agree": "yes"})).await;
    assert!(s == 409 || s == 422, "{v}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_move_sent_again_before_the_next_choice_answers_the_same_state_and_409_after_it() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let moves = [
        ("consent", json!({"agree": true}), "instructions"),
        ("continue", json!({}), "practice"),
        ("practice/skip", json!({}), "block1"),
    ];
    let mut last = serde_json::Value::Null;
    for (call, body, phase) in moves {
        let (s, first) = app.call(&p, call, body.clone()).await;
        assert_eq!((s, first["phase"].as_str()), (200, Some(phase)), "{first}");
        let (s, again) = app.call(&p, call, body).await;
        assert_eq!(s, 200, "{call} sent again: {again}");
        assert_eq!(again, first, "{call} sent again answers the same state");
        last = again;
    }
    // Once a choice is made in block 1, the skip that led there is out of turn again.
    let choice = TestApp::choice_for(&last, 1.0);
    let (s, v) = app.call(&p, "choices", choice).await;
    assert_eq!(s, 200, "{v}");
    let before = snapshot(&app).await;
    let (s, v) = app.call(&p, "practice/skip", json!({})).await;
    assert_eq!(s, 409, "{v}");
    assert!(message(&v).contains("phase block1"), "{v}");
    let (s, _) = app.call(&p, "consent", json!({"agree": true})).await;
    assert_eq!(s, 409, "consent long after it was given");
    assert_eq!(snapshot(&app).await, before);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn declining_consent_ends_with_its_own_code() {
    let app = TestApp::spawn().await;
    let (p, _) = app.enter("tag", json!({})).await;
    let (s, state) = app.call(&p, "consent", json!({"agree": false})).await;
    assert_eq!(s, 200);
    assert_eq!(state["phase"], "declined");
    assert_eq!(state["completion_code"].as_str().unwrap().len(), 8);
    let (s, _) = app.call(&p, "continue", json!({})).await;
    assert_eq!(s, 409);
}
