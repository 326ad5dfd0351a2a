//! Stopping the server while the machine is busy: SIGTERM while the robots are behind their
//! schedule and every core is taken by other work; the server exits promptly, every
//! acknowledged interaction is stored, the checkpoints load, and the server starts again.

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use rili::agents::{Agent, Method};
use rili::envs::{EnvConfig, EnvKind};

use super::helpers::{free_port, serve};
use crate::poll::poll;

/// Busy loops at the normal priority on every core (and one more) until dropped.
struct Load(Arc<AtomicBool>, Vec<std::thread::JoinHandle<()>>);

impl Load {
    fn start() -> Load {
        let stop = Arc::new(AtomicBool::new(false));
        let n = std::thread::available_parallelism().map_or(2, |n| n.get()) + 1;
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 1u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                        std::hint::black_box(x);
                    }
                })
            })
            .collect();
        Load(stop, threads)
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
        for t in self.1.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn sigterm_on_a_busy_machine_stops_the_server_promptly_and_keeps_everything() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let mut server = serve(port, dir.path());
    let bots = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(["bots", "--url", &format!("http://127.0.0.1:{port}")])
        .args([
            "--study",
            "tag",
            "--participants",
            "3",
            "--concurrency",
            "3",
        ])
        .args([
            "--retry-s",
            "3",
            "--json",
            "--data-dir",
            dir.path().to_str().unwrap(),
        ])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Play until the RILI robot has learned and saved: past 50 interactions it is behind.
    let ckpt = rili::db::DataDir::new(dir.path()).checkpoint("tag", Method::Rili);
    poll(Duration::from_secs(300), Duration::from_millis(200), || {
        Agent::read_header(&ckpt).ok().filter(|h| h.updates > 0)
    })
    .expect("the RILI robot learned and saved within five minutes");

    let load = Load::start();
    std::thread::sleep(Duration::from_secs(1));
    let asked = Instant::now();
    // SAFETY: sends SIGTERM to our own child process.
    unsafe { libc::kill(server.0.id() as libc::pid_t, libc::SIGTERM) };
    let status = poll(Duration::from_secs(60), Duration::from_millis(50), || {
        server.0.try_wait().unwrap()
    })
    .expect("the server stops within a minute on a busy machine");
    let took = asked.elapsed();
    drop(load);
    eprintln!(
        "stopped in {:.1} s with every core busy",
        took.as_secs_f64()
    );
    assert!(status.success(), "{status:?}");

    // The bots find the server gone; what it acknowledged is all stored, once.
    let out = bots.wait_with_output().unwrap();
    let report: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().last().unwrap()).unwrap();
    assert!(
        report["interactions_acknowledged"].as_u64().unwrap() > 150,
        "{report}"
    );
    assert_eq!(report["verified"], true, "{report}");

    // Every checkpoint loads, and the server starts again on them.
    let spec = EnvKind::Tag.build(EnvConfig::default()).spec().clone();
    for m in [Method::Rili, Method::Lili] {
        let path = rili::db::DataDir::new(dir.path()).checkpoint("tag", m);
        let agent = Agent::load(&path, m, &spec).unwrap();
        assert!(agent.updates() > 0 || m == Method::Lili, "{m}");
    }
    let _again = serve(port, dir.path());
}
