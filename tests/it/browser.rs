//! A real browser plays the tag and blocks studies against the real server binary
//! (tests/browser/tag.mjs and blocks.mjs), then opens the experimenter's dashboard and analysis
//! pages (admin.mjs).
//!
//! Needs Debian's Chromium at /usr/bin/chromium, node, and `npm ci` in tests/browser. Without them
//! the test says so and passes, except under CI (the `CI` variable set), where it fails.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::cli::helpers::Killed;
use crate::poll::poll;

const CHROMIUM: &str = "/usr/bin/chromium";
/// The server prints its URL once it listens; blocks pretraining may come first.
const STARTUP: Duration = Duration::from_secs(300);
/// Each browser script has its own watchdog (7 minutes); this one is a last resort.
const PLAY: Duration = Duration::from_secs(480);

/// The server's admin token, for the experimenter's pages.
const ADMIN_TOKEN: &str = "browser-test-admin-token";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn node_works() -> bool {
    Command::new("node")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// What is missing to run the browser, if anything.
fn missing_tools() -> Vec<String> {
    let mut missing = Vec::new();
    if !Path::new(CHROMIUM).exists() {
        missing.push(format!("{CHROMIUM} (apt-get install -y chromium)"));
    }
    if !node_works() {
        missing.push("node".to_string());
    }
    if !root()
        .join("tests/browser/node_modules/playwright-core")
        .exists()
    {
        missing.push("tests/browser/node_modules (cd tests/browser && npm ci)".to_string());
    }
    missing
}

/// Starts `rili serve` on a free port and returns it with the study URL it printed.
fn start_server(data_dir: &Path) -> (Killed, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(["serve", "--addr", "127.0.0.1:0", "--data-dir"])
        .arg(data_dir)
        .args([
            "--tag-interactions",
            "3",
            "--blocks-interactions",
            "2",
            "--practice-interactions",
            "1",
            "--pretrain-interactions",
            "60",
        ])
        .env("RILI_ADMIN_TOKEN", ADMIN_TOKEN)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the server binary");
    let stdout = child.stdout.take().expect("server stdout");
    let server = Killed(child);

    // Read stdout on a thread (and keep draining it, so the server never blocks on a full pipe).
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            println!("[server] {line}");
            if let Some(url) = study_url(&line) {
                let _ = tx.send(url);
            }
        }
    });
    let url = rx.recv_timeout(STARTUP).unwrap_or_else(|_| {
        panic!("the server printed no http://127.0.0.1:PORT/s/tag line within {STARTUP:?}")
    });
    (server, url)
}

/// The tag study's URL in a line of the server's output.
fn study_url(line: &str) -> Option<String> {
    let start = line.find("http://127.0.0.1:")?;
    let url: String = line[start..]
        .chars()
        .take_while(|c| !c.is_whitespace())
        .collect();
    url.contains("/s/tag").then_some(url)
}

#[test]
fn a_participant_plays_both_studies_in_a_real_browser() {
    let missing = missing_tools();
    if !missing.is_empty() {
        let message = format!("browser test needs: {}", missing.join(", "));
        if std::env::var_os("CI").is_some() {
            panic!("{message}");
        }
        println!("SKIPPED {message}");
        return;
    }

    let data = tempfile::tempdir().expect("temporary data directory");
    let (_server, url) = start_server(data.path());
    let artifacts = root().join("target/browser-artifacts");

    // The two studies as a participant, then the experimenter's pages with what they stored.
    for (script, token) in [
        ("tests/browser/tag.mjs", None),
        ("tests/browser/blocks.mjs", None),
        ("tests/browser/admin.mjs", Some(ADMIN_TOKEN)),
    ] {
        let status = run_node(script, &url, &artifacts, token);
        assert!(
            status.success(),
            "{script} failed ({status}); screenshots and the console log are in {}",
            artifacts.display()
        );
    }
}

/// Runs one browser script against the server and waits for it.
fn run_node(
    script: &str,
    url: &str,
    artifacts: &Path,
    admin_token: Option<&str>,
) -> std::process::ExitStatus {
    let mut node = Killed(
        Command::new("node")
            .arg(script)
            .arg(url)
            .arg(artifacts)
            .args(admin_token)
            .current_dir(root())
            .spawn()
            .expect("start node"),
    );
    poll(PLAY, Duration::from_millis(200), || {
        node.0.try_wait().expect("wait for node")
    })
    .unwrap_or_else(|| panic!("{script} did not finish within {PLAY:?}"))
}

#[test]
fn the_study_url_is_found_in_the_server_output() {
    assert_eq!(
        study_url("listening: http://127.0.0.1:4321/s/tag (tag study)").as_deref(),
        Some("http://127.0.0.1:4321/s/tag")
    );
    assert_eq!(study_url("http://127.0.0.1:4321/s/blocks"), None);
    assert_eq!(study_url("pretraining blocks robots: 40%"), None);
}
