//! Running the binary and reading what it wrote.

use std::path::Path;
use std::process::{Command, Output};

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

/// The JSON object on the last line of a command's stdout.
pub fn last_json(stdout: &str) -> serde_json::Value {
    let line = stdout.lines().last().expect("some output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line {line:?} is not JSON: {e}"))
}

/// The rows of a CSV file, header first.
pub fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}
