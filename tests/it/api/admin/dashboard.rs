//! The experimenter's dashboard: a login with the admin token, then the studies.

use serde_json::json;

use crate::api::helpers::{TestApp, options};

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
