//! The admin API: only the admin token opens it; the dashboard, the exports and the studies'
//! administration in the modules below.

use serde_json::json;

use super::helpers::{TestApp, options};

mod dashboard;
mod export;
mod studies;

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

/// The server's base hyper-parameters, which the paper preset leaves as they are.
pub(super) fn base_paper(dir: &tempfile::TempDir) -> rili::agents::AgentConfig {
    options(dir.path().to_path_buf()).agent_config
}

/// The body of the answer to `req`.
pub(super) async fn response_text(req: reqwest::RequestBuilder) -> String {
    req.send().await.unwrap().text().await.unwrap()
}
