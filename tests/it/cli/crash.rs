//! A crash test: bots are playing, the server is killed with SIGKILL and started again on the
//! same data directory; the bots carry on, every acknowledged interaction is stored once, and
//! the robots resume from their checkpoints.

use std::process::{Command, Stdio};
use std::time::Duration;

use rili::agents::Agent;

use super::helpers::{TOKEN, free_port, serve};
use crate::poll::poll;

#[test]
fn bots_survive_a_server_killed_with_sigkill_and_every_acknowledged_interaction_is_stored_once() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let mut server = serve(port, dir.path());
    let mut bots = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args([
            "bots",
            "--url",
            &format!("http://127.0.0.1:{port}"),
            "--study",
            "tag",
            "--participants",
            "4",
        ])
        .args([
            "--concurrency",
            "4",
            "--think-ms",
            "10..30",
            "--retry-s",
            "90",
            "--json",
        ])
        .args(["--data-dir", dir.path().to_str().unwrap()])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let the bots play and the robots learn and checkpoint for a while.
    let ckpt = rili::db::DataDir::new(dir.path()).checkpoint("tag", rili::agents::Method::Rili);
    let saved = poll(Duration::from_secs(60), Duration::from_millis(200), || {
        Agent::read_header(&ckpt)
            .ok()
            .map(|h| h.updates)
            .filter(|&u| u > 0)
    })
    .expect("the RILI robot learned and saved a checkpoint before the crash");
    // The learners yield to requests (nice 10), so their first checkpoint can come late; the
    // crash only means something while the bots are still playing.
    assert!(
        bots.try_wait().unwrap().is_none(),
        "the bots had finished before the server was killed"
    );
    server.0.kill().unwrap(); // SIGKILL: no graceful shutdown, no final save
    server.0.wait().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let _server = serve(port, dir.path());

    // The robot resumes from its checkpoint, not from scratch.
    let status: serde_json::Value = tokio::runtime::Runtime::new().unwrap().block_on(async {
        reqwest::Client::new()
            .get(format!("http://127.0.0.1:{port}/api/admin/studies"))
            .bearer_auth(TOKEN)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap()
    });
    let tag = status
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["slug"] == "tag")
        .unwrap();
    assert!(
        tag["agents"]["rili"]["updates"].as_u64().unwrap() >= saved,
        "{tag}"
    );
    let out = bots.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "bots failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(report["participants_finished"], 4, "{report}");
    assert_eq!(report["interactions_acknowledged"], 4 * 200);
    assert_eq!(report["verified"], true, "{report}");
    assert!(
        report["errors_by_status"]["unreachable"]
            .as_u64()
            .unwrap_or(0)
            > 0,
        "the bots did meet the dead server: {report}"
    );
}
