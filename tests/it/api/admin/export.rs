//! The admin export and analysis serve what is stored.

use super::response_text;
use crate::api::helpers::{TestApp, options};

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
