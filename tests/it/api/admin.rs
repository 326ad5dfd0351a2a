//! The admin API: only the admin token opens it.

use serde_json::json;

use super::helpers::{TestApp, options};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_admin_api_opens_only_with_the_admin_token() {
    let dir = tempfile::tempdir().unwrap();
    let app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let token = app
        .server
        .as_ref()
        .unwrap()
        .new_admin_token
        .clone()
        .expect("generated at first start");
    let (p, _) = app.enter("tag", json!({"bot": true})).await;
    for bad in [None, Some("not-the-token"), Some(p.token.as_str())] {
        let (s, v) = app.get("/api/admin/studies", bad).await;
        assert_eq!(s, 401, "{bad:?}: {v}");
        assert!(v["error"].as_str().unwrap().contains("Bearer"));
    }
    let (s, v) = app.get("/api/admin/studies", Some(&token)).await;
    assert_eq!(s, 200, "{v}");
    let tag = v
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["slug"] == "tag")
        .unwrap()
        .clone();
    assert_eq!(tag["participants"], 1);
    assert_eq!(tag["bots"], 1);
    assert_eq!(tag["phases"]["consent"], 1);
    assert_eq!(tag["agents"]["rili"]["ready"], true);
    // The admin token is not a participant's: it opens no participant's data.
    let (s, _) = app
        .get(&format!("/api/participants/{}", p.code), Some(&token))
        .await;
    assert_eq!(s, 401);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_generated_admin_token_is_kept_private_and_reused() {
    let dir = tempfile::tempdir().unwrap();
    let mut app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let token = app.new_admin_token();
    let file = rili::db::DataDir::new(dir.path()).admin_token();
    assert_eq!(std::fs::read_to_string(&file).unwrap().trim(), token);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(
            std::fs::metadata(&file).unwrap().permissions().mode() & 0o777,
            0o600
        );
    }
    app.stop().await;
    let app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    assert!(
        app.server.as_ref().unwrap().new_admin_token.is_none(),
        "printed once only"
    );
    let (s, _) = app.get("/api/admin/studies", Some(&token)).await;
    assert_eq!(s, 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_given_admin_token_replaces_the_generated_one() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path().to_path_buf());
    opts.admin_token = Some("an-experimenter-chose-this".to_string());
    let app = TestApp::spawn_on(opts).await;
    assert!(app.server.as_ref().unwrap().new_admin_token.is_none());
    let (s, _) = app
        .get("/api/admin/studies", Some("an-experimenter-chose-this"))
        .await;
    assert_eq!(s, 200);
    let mut short = options(tempfile::tempdir().unwrap().path().to_path_buf());
    short.admin_token = Some("short".to_string());
    let err = rili::web::server::start(short)
        .await
        .err()
        .expect("a short token is refused");
    assert!(err.to_string().contains("at least 16 characters"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_needs_a_login_with_the_admin_token() {
    let dir = tempfile::tempdir().unwrap();
    let app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let token = app.new_admin_token();
    let (p, _) = app.enter("tag", json!({"bot": true})).await;
    let no_redirects = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let page = |cookie: Option<String>| {
        let mut req = no_redirects.get(app.url("/admin"));
        if let Some(c) = cookie {
            req = req.header("cookie", c);
        }
        async move { req.send().await.unwrap().text().await.unwrap() }
    };
    assert!(page(None).await.contains("Admin token"), "the login form");
    assert!(
        page(Some(format!("rili_admin={}", p.token)))
            .await
            .contains("Admin token"),
        "a participant's token opens nothing"
    );
    let login = |t: &str| {
        no_redirects
            .post(app.url("/admin/login"))
            .header("content-type", "application/x-www-form-urlencoded")
            .body(format!("token={t}"))
            .send()
    };
    assert_eq!(login("wrong").await.unwrap().status(), 401);
    let res = login(&token).await.unwrap();
    assert_eq!(res.status(), 303);
    let cookie = res.headers()["set-cookie"].to_str().unwrap().to_string();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    let html = page(Some(cookie.split(';').next().unwrap().to_string())).await;
    assert!(
        html.contains("Dashboard") && html.contains(&p.code),
        "{html}"
    );
    // The figures are plotters' SVGs with axis labels and a legend, as data: URIs.
    let figures: Vec<String> = html
        .split("src=\"data:image/svg+xml;base64,")
        .skip(1)
        .map(|rest| {
            use base64::Engine;
            let b64 = &rest[..rest.find('"').unwrap()];
            let svg = base64::engine::general_purpose::STANDARD
                .decode(b64)
                .unwrap();
            String::from_utf8(svg).unwrap()
        })
        .collect();
    assert_eq!(figures.len(), 3 + 4, "tag's three figures and blocks' four");
    assert!(figures.iter().all(|svg| svg.starts_with("<svg")));
    assert!(figures[0].contains("interaction in the block") && figures[0].contains("RILI"));
    assert!(figures[1].contains("times caught"));
    for plot in [
        "Times Caught per participant",
        "Upper-half share",
        "Matching Blocks per participant",
        "Block Frequency",
    ] {
        assert!(html.contains(plot), "the dashboard plots {plot}");
    }
    // The dashboard's links work with the cookie alone.
    let session = cookie.split(';').next().unwrap().to_string();
    let get = |path: &str| {
        no_redirects
            .get(app.url(path))
            .header("cookie", session.clone())
            .send()
    };
    let res = get("/api/admin/studies/tag/export/participants?include_bots=true")
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    assert!(res.text().await.unwrap().contains(&p.code));
    let page = get("/admin/analysis/tag")
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        page.contains("Analysis of tag") && page.contains("no completed pairs"),
        "{page}"
    );
    let res = no_redirects
        .get(app.url("/admin/analysis/tag"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 303, "no cookie, back to the login");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_admin_export_and_analysis_serve_what_is_stored() {
    let dir = tempfile::tempdir().unwrap();
    let app = TestApp::spawn_on(options(dir.path().to_path_buf())).await;
    let token = app.new_admin_token();
    let cfg = rili::bots::BotConfig {
        url: app.base.clone(),
        study: "tag".into(),
        participants: 3,
        concurrency: 3,
        policy: rili::bots::policy::Policy::Mixed,
        seed: 1,
        think_ms: (0, 0),
        faults: Vec::new(),
        retry_for: std::time::Duration::from_secs(10),
        reload_every: 3,
        progress: None,
    };
    rili::bots::run(&cfg).await.unwrap();
    let get = |path: String, t: Option<String>| {
        let mut req = app.client.get(app.url(&path));
        if let Some(t) = t {
            req = req.bearer_auth(t);
        }
        async move {
            let res = req.send().await.unwrap();
            (res.status().as_u16(), res.text().await.unwrap())
        }
    };
    let base = "/api/admin/studies/tag".to_string();
    let (s, csv) = get(
        format!("{base}/export/interactions?include_bots=true"),
        Some(token.clone()),
    )
    .await;
    assert_eq!(s, 200, "{csv}");
    let stored = app.count("select count(*) from interaction").await;
    assert_eq!(
        csv.lines().count() as i64,
        stored + 1,
        "a header and every stored interaction"
    );
    let (s, body) = get(format!("{base}/export/interactions"), Some(token.clone())).await;
    assert_eq!(
        (s, body.lines().count()),
        (200, 1),
        "bots are left out by default"
    );
    let (s, jsonl) = get(
        format!("{base}/export/paired?format=json&include_bots=true"),
        Some(token.clone()),
    )
    .await;
    assert_eq!(s, 200);
    assert_eq!(jsonl.lines().count(), 3);
    for (path, status) in [
        (format!("{base}/export/secrets"), 404),
        (format!("{base}/export/paired?format=xml"), 422),
        ("/api/admin/studies/pong/analysis".to_string(), 404),
    ] {
        assert_eq!(
            get(path.clone(), Some(token.clone())).await.0,
            status,
            "{path}"
        );
    }
    let (_, body) = get(format!("{base}/export/secrets"), Some(token.clone())).await;
    assert!(
        body.contains(
            "no export \\\"secrets\\\": interactions, participants, participants_external or paired"
        ),
        "{body}"
    );
    assert_eq!(
        get(format!("{base}/export/interactions"), None).await.0,
        401
    );
    let (s, analysis) = get(
        format!("{base}/analysis?include_bots=true"),
        Some(token.clone()),
    )
    .await;
    assert_eq!(s, 200, "{analysis}");
    assert!(analysis.contains("convention"), "{analysis}");

    // The analysis page: a table of the tests, a row per measure and pairing.
    let no_redirects = reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .build()
        .unwrap();
    let res = no_redirects
        .post(app.url("/admin/login"))
        .header("content-type", "application/x-www-form-urlencoded")
        .body(format!("token={token}"))
        .send()
        .await
        .unwrap();
    let session = res.headers()["set-cookie"].to_str().unwrap();
    let session = session.split(';').next().unwrap().to_string();
    let page = response_text(
        no_redirects
            .get(app.url("/admin/analysis/tag?include_bots=true"))
            .header("cookie", session),
    )
    .await;
    assert!(
        page.contains("<table class=\"analysis\">") && !page.contains("<pre>"),
        "{page}"
    );
    assert!(
        page.contains("3 participants completed both robots"),
        "{page}"
    );
    for measure in ["Distance", "Times Caught", "Upper half"] {
        assert_eq!(
            page.matches(&format!("<tr><td>{measure}</td>")).count(),
            2,
            "{measure} paired per participant and per interaction: {page}"
        );
    }
    // With its figures: Times Caught per participant and Distance by interaction.
    assert_eq!(
        page.matches("src=\"data:image/svg+xml;base64,").count(),
        2,
        "{page}"
    );
    assert!(page.contains("Tag: Times Caught per participant (of 6 per robot)"));
}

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
    let (_, state) = app.call(&p, "continue", json!({})).await;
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

/// The server's base hyper-parameters, which the paper preset leaves as they are.
fn base_paper(dir: &tempfile::TempDir) -> rili::agents::AgentConfig {
    options(dir.path().to_path_buf()).agent_config
}

/// The body of the answer to `req`.
async fn response_text(req: reqwest::RequestBuilder) -> String {
    req.send().await.unwrap().text().await.unwrap()
}
