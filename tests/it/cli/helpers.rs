//! Running the binary and reading what it wrote.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

/// Runs `rili` with `args`.
pub fn rili(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("the rili binary runs")
}

/// Runs `rili` and insists that it succeeded; returns stdout.
pub fn rili_ok(args: &[&str]) -> String {
    let out = rili(args);
    assert!(
        out.status.success(),
        "rili {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("stdout is UTF-8")
}

/// Runs `rili`, insists that it failed, and returns stderr.
pub fn rili_err(args: &[&str]) -> String {
    let out = rili(args);
    assert!(!out.status.success(), "rili {args:?} should have failed");
    String::from_utf8(out.stderr).expect("stderr is UTF-8")
}

/// The arguments of `rili simulate --env ENV --method METHOD --interactions N --out OUT`, then
/// `extra`.
pub fn simulate<'a>(
    env: &'a str,
    method: &'a str,
    n: &'a str,
    out: &'a Path,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let out = out.to_str().expect("a UTF-8 path");
    let mut args = vec![
        "simulate",
        "--env",
        env,
        "--method",
        method,
        "--interactions",
        n,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

/// The JSON object on the last line of a command's stdout.
pub fn last_json(stdout: &str) -> serde_json::Value {
    let line = stdout.lines().last().expect("some output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line {line:?} is not JSON: {e}"))
}

/// The rows of a CSV file (RFC 4180, read by the `csv` crate), header first; every row as wide
/// as the header.
pub fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .from_path(path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
        .records()
        .map(|r| {
            let r = r.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            r.iter().map(str::to_string).collect()
        })
        .collect()
}

/// The admin token of the servers the tests start.
pub const TOKEN: &str = "crash-test-admin-token";

/// A child process killed when dropped.
pub struct Killed(pub Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A free port on loopback.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts `rili serve` and waits until it says it serves.
pub fn serve(port: u16, data: &std::path::Path) -> Killed {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args([
            "serve",
            "--addr",
            &format!("127.0.0.1:{port}"),
            "--data-dir",
            data.to_str().unwrap(),
        ])
        .args([
            "--tag-interactions",
            "100",
            "--practice-interactions",
            "0",
            "--pretrain-interactions",
            "60",
        ])
        .args(["--save-every-s", "1"])
        .env("RILI_ADMIN_TOKEN", TOKEN)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().expect("the server prints its URL").unwrap();
    assert!(first.contains("rili is serving"), "{first}");
    // Keep draining stdout so the server never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    Killed(child)
}
