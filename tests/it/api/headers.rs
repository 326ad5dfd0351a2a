//! Security headers on every response: pages, static files, the JSON API and its errors.

use super::helpers::TestApp;

/// Every kind of response the server gives, with its expected status.
const PATHS: [(&str, u16); 8] = [
    ("/", 200),
    ("/s/tag", 200),
    ("/admin", 200),
    ("/static/style.css", 200),
    ("/static/study.js", 200),
    ("/static/animate.js", 200),
    ("/api/admin/studies", 401),
    ("/no/such/page", 404),
];

async fn header_of(app: &TestApp, path: &str, expected: u16, name: &str) -> String {
    let res = app.client.get(app.url(path)).send().await.unwrap();
    assert_eq!(res.status().as_u16(), expected, "{path}");
    res.headers()
        .get(name)
        .unwrap_or_else(|| panic!("{path} has no {name}"))
        .to_str()
        .unwrap()
        .to_string()
}

#[tokio::test]
async fn every_response_has_a_content_security_policy_of_the_apps_own_files() {
    let app = TestApp::spawn().await;
    for (path, status) in PATHS {
        let csp = header_of(&app, path, status, "content-security-policy").await;
        for part in [
            "default-src 'self'",
            "script-src 'self'",
            "style-src 'self'",
            "frame-ancestors 'none'",
            "object-src 'none'",
        ] {
            assert!(csp.contains(part), "{path}: {csp}");
        }
        assert!(!csp.contains("unsafe-inline") && !csp.contains("unsafe-eval"));
    }
}

#[tokio::test]
async fn no_page_can_be_framed() {
    let app = TestApp::spawn().await;
    for (path, status) in PATHS {
        assert_eq!(
            header_of(&app, path, status, "x-frame-options").await,
            "DENY"
        );
    }
}

#[tokio::test]
async fn content_types_are_not_sniffed() {
    let app = TestApp::spawn().await;
    for (path, status) in PATHS {
        assert_eq!(
            header_of(&app, path, status, "x-content-type-options").await,
            "nosniff"
        );
    }
}

#[tokio::test]
async fn no_referrer_leaves_the_app() {
    let app = TestApp::spawn().await;
    for (path, status) in PATHS {
        assert_eq!(
            header_of(&app, path, status, "referrer-policy").await,
            "no-referrer"
        );
    }
}
