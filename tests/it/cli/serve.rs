//! `rili serve`, `rili pretrain` and `rili bots`: bad arguments are refused by name, quickly; a small
//! pretraining saves both robots with their whole schedule and reports its progress.

use super::helpers::{rili, rili_err};

#[test]
fn serve_refuses_an_address_it_cannot_read() {
    let err = rili_err(&["serve", "--addr", "localhost-ish"]);
    assert!(err.contains("--addr"), "{err}");
}

#[test]
fn serve_refuses_a_data_directory_it_cannot_create() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain-file");
    std::fs::write(&file, "keep me").unwrap();
    let bad = file.join("data");
    let err = rili_err(&[
        "serve",
        "--addr",
        "127.0.0.1:0",
        "--data-dir",
        bad.to_str().unwrap(),
    ]);
    assert!(err.contains("--data-dir"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

#[test]
fn pretrain_refuses_an_unknown_study_and_a_tag_study() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().to_str().unwrap();
    let err = rili_err(&["pretrain", "--study", "nope", "--data-dir", data]);
    assert!(err.contains("--study nope: no such study"), "{err}");
    let err = rili_err(&["pretrain", "--study", "tag", "--data-dir", data]);
    assert!(err.contains("only blocks studies are pretrained"), "{err}");
    let err = rili_err(&[
        "pretrain",
        "--pretrain-interactions",
        "0",
        "--data-dir",
        data,
    ]);
    assert!(err.contains("--pretrain-interactions"), "{err}");
}

/// Starts `rili serve` on `dir` and returns what it printed up to its last start-up line.
fn startup_lines(dir: &std::path::Path) -> Vec<String> {
    use std::io::{BufRead, BufReader};
    use std::time::Duration;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_rili"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--pretrain-interactions",
            "60",
            "--data-dir",
        ])
        .arg(dir)
        .env("RUST_LOG", "warn")
        .env_remove("RILI_ADMIN_TOKEN")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let out = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut lines = Vec::new();
    // The first line may wait for start-up; the rest follow at once.
    let mut wait = Duration::from_secs(120);
    while let Ok(line) = rx.recv_timeout(wait) {
        lines.push(line);
        wait = Duration::from_secs(2);
    }
    let _ = child.kill();
    let _ = child.wait();
    lines
}

#[test]
fn serve_prints_its_urls_and_a_new_admin_token_once() {
    let dir = tempfile::tempdir().unwrap();
    let first = startup_lines(dir.path());
    assert!(
        first[0].starts_with("rili is serving http://127.0.0.1:"),
        "{first:?}"
    );
    assert!(
        first.iter().any(|l| l.contains("/s/tag")) && first.iter().any(|l| l.contains("/s/blocks"))
    );
    let token_line = first
        .iter()
        .find(|l| l.contains("admin token:"))
        .expect("a new token is printed");
    let token = std::fs::read_to_string(rili::db::DataDir::new(dir.path()).admin_token()).unwrap();
    assert!(token_line.contains(token.trim()), "{token_line}");
    let again = startup_lines(dir.path());
    assert!(again[0].starts_with("rili is serving"), "{again:?}");
    assert!(
        !again.iter().any(|l| l.contains("admin token")),
        "printed once only: {again:?}"
    );
}

#[test]
fn pretrain_saves_both_robots_with_every_scheduled_update() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().to_str().unwrap();
    // 60 interactions: 10 updates for each stored beyond the 50th, spec-size networks, the
    // fast preset's hyper-parameters.
    let run = rili(&[
        "pretrain",
        "--data-dir",
        data,
        "--pretrain-interactions",
        "60",
        "--preset",
        "fast",
    ]);
    let (out, err) = (
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr),
    );
    assert!(run.status.success(), "{err}");
    for m in ["rili", "lili"] {
        // Without a terminal, progress comes as lines instead of bars, the last one at the end.
        let last = format!("{m}: 60/60 interactions (100%), ");
        assert!(
            err.lines().any(|l| l
                .strip_prefix(&last)
                .and_then(|end| end.strip_suffix(" min, done"))
                .is_some_and(|minutes| minutes.parse::<f64>().is_ok())),
            "no final progress line for {m} in {err:?}"
        );
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("{m}:")))
            .unwrap_or_else(|| panic!("no line for {m} in {out:?}"));
        assert!(line.contains("60 interactions, 100 updates"), "{line}");
        assert!(line.ends_with(" min"), "{line}");
        let header =
            rili::agents::Agent::read_header(&dir.path().join(format!("agents/blocks-{m}.ckpt")))
                .unwrap();
        let fast = rili::agents::Preset::Fast.config();
        assert_eq!(header.config, fast.with_seed(header.config.seed), "{m}");
    }
    // The studies keep the preset they were made with: another is refused, naming both.
    for cmd in [&["serve", "--addr", "127.0.0.1:0"][..], &["pretrain"]] {
        let err = rili_err(&[cmd, &["--data-dir", data, "--preset", "paper"]].concat());
        assert!(
            err.contains("--preset paper: the tag study")
                && err.contains("was created with the fast preset"),
            "{cmd:?}: {err}"
        );
    }
    // Pretraining again would throw the trained robots away: refused, naming the file.
    let err = rili_err(&[
        "pretrain",
        "--data-dir",
        data,
        "--pretrain-interactions",
        "60",
    ]);
    assert!(
        err.contains("blocks-rili.ckpt") && err.contains("trained already"),
        "{err}"
    );
}

#[test]
fn bots_refuse_a_fault_they_do_not_know() {
    // An unknown fault in the list: clap names it and the faults there are; nothing runs.
    let err = rili_err(&[
        "bots",
        "--url",
        "http://127.0.0.1:9",
        "--faults",
        "reload,sulk",
    ]);
    assert!(err.contains("sulk"), "{err}");
    assert!(
        err.contains("reload") && err.contains("resubmit") && err.contains("abandon"),
        "{err}"
    );
}
