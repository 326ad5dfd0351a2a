//! An experimenter creates, closes and opens a study and excludes a participant.

use serde_json::json;

use super::{base_paper, response_text};
use crate::api::helpers::{TestApp, options};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_experimenter_creates_closes_and_opens_a_study_and_excludes_a_participant() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let token = app.new_admin_token();
    let t = Some(token.as_str());
    let good = json!({"slug": "tag-pilot", "game": "tag", "interactions_per_method": 6, "practice_interactions": 0,
                      "completion_url": "https://example.org/done?cc=", "preset": "fast"});
    let (s, _) = app.post("/api/admin/studies", None, good.clone()).await;
    assert_eq!(s, 401);
    for (bad, says) in [
        (
            json!({"slug": "Tag Pilot", "game": "tag", "interactions_per_method": 6}),
            "slug",
        ),
        (
            json!({"slug": "x", "game": "chess", "interactions_per_method": 6}),
            "game",
        ),
        (
            json!({"slug": "x", "game": "tag", "interactions_per_method": 0}),
            "interactions_per_method",
        ),
        (
            json!({"slug": "x", "game": "tag", "interactions_per_method": 6, "completion_url": "ftp://x"}),
            "completion_url",
        ),
        (
            json!({"slug": "x", "game": "tag", "interactions_per_method": 6, "preset": "turbo"}),
            "preset must be paper or fast, not \"turbo\"",
        ),
    ] {
        let (s, v) = app.post("/api/admin/studies", t, bad).await;
        assert_eq!(s, 422, "{v}");
        assert!(v["error"].as_str().unwrap().contains(says), "{v}");
    }
    assert_eq!(
        app.count("select count(*) from study").await,
        2,
        "nothing stored from a refused study"
    );
    let (s, v) = app.post("/api/admin/studies", t, good.clone()).await;
    assert_eq!((s, &v["preset"]), (201, &json!("fast")), "{v}");
    let (s, _) = app.post("/api/admin/studies", t, good).await;
    assert_eq!(s, 409, "the slug is taken");
    let (_, list) = app.get("/api/admin/studies", t).await;
    let presets: Vec<(&str, &str)> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["slug"].as_str().unwrap(), s["preset"].as_str().unwrap()))
        .collect();
    assert_eq!(
        presets,
        [("tag", "paper"), ("blocks", "paper"), ("tag-pilot", "fast")]
    );

    // People play the new study against its own robots, and finish at the completion URL.
    let (p, _) = app.enter("tag-pilot", json!({})).await;
    let state = app.start_playing(&p).await;
    let (s, _) = app
        .post("/api/admin/studies/tag-pilot/close", t, json!({}))
        .await;
    assert_eq!(s, 200);
    let (s, v) = app
        .post("/api/studies/tag-pilot/participants", None, json!({}))
        .await;
    assert_eq!(s, 403, "closed to newcomers: {v}");
    app.play_block(&p, state, 1.0).await;
    let state = app.proceed(&p).await;
    let state = app.play_block(&p, state, 1.0).await;
    assert_eq!(state["phase"], "done", "those already in carry on");
    let url = state["completion_url"].as_str().unwrap();
    assert_eq!(
        url,
        format!(
            "https://example.org/done?cc={}",
            state["completion_code"].as_str().unwrap()
        )
    );
    let (s, _) = app
        .post("/api/admin/studies/tag-pilot/open", t, json!({}))
        .await;
    assert_eq!(s, 200);
    app.enter("tag-pilot", json!({})).await;

    let (s, v) = app
        .post(
            &format!("/api/admin/participants/{}/exclude", p.code),
            t,
            json!({"excluded": true}),
        )
        .await;
    assert_eq!((s, v["excluded"].as_bool()), (200, Some(true)));
    let (s, _) = app
        .post(
            "/api/admin/participants/pnobody/exclude",
            t,
            json!({"excluded": true}),
        )
        .await;
    assert_eq!(s, 404);
    let paired = response_text(
        app.client
            .get(app.url("/api/admin/studies/tag-pilot/export/paired"))
            .bearer_auth(&token),
    )
    .await;
    assert_eq!(
        paired.lines().count(),
        1,
        "the excluded participant is left out of the pairs: {paired}"
    );
    assert_eq!(app.count("select count(*) from interaction where study_id = (select id from study where slug = 'tag-pilot')").await, 12, "and kept in the data");

    // The new study's robots learned with `fast` over the server's base (its small networks).
    app.stop().await;
    for m in ["rili", "lili"] {
        let ckpt = dir.path().join(format!("agents/tag-pilot-{m}.ckpt"));
        let config = rili::agents::Agent::read_header(&ckpt).unwrap().config;
        let fast = rili::agents::Preset::Fast
            .apply(base_paper(&dir))
            .with_seed(config.seed);
        assert_eq!(config, fast, "{m}");
        // The built-in tag study, created without a preset, keeps the paper's.
        let paper = dir.path().join(format!("agents/tag-{m}.ckpt"));
        let config = rili::agents::Agent::read_header(&paper).unwrap().config;
        assert_eq!(config, base_paper(&dir).with_seed(config.seed), "{m}");
    }
}
