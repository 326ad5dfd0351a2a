//! A command whose reader has gone ends by SIGPIPE without a panic; the Slurm script names
//! every task with the plan's sizes, and a real Slurm runs the job array to the end.

use std::process::{Command, Stdio};

use super::read;
use crate::cli::helpers::{csv_rows, rili_ok};

#[test]
fn a_reader_that_has_gone_ends_the_command_as_cat_ends() {
    use std::os::unix::process::ExitStatusExt;
    // The pipe's reading end is closed before rili starts, so its first line meets EPIPE.
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(["experiment", "list"])
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .expect("the rili binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?}", out.status);
}

#[test]
fn the_slurm_script_names_every_task_with_the_plans_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan");
    let out = rili_ok(&[
        "experiment",
        "slurm",
        "remember",
        "--out",
        plan.to_str().unwrap(),
        "--seeds",
        "2",
        "--interactions",
        "80",
        "--eval-interactions",
        "7",
        "--time",
        "01:00:00",
    ]);
    let script = plan.join("job.sbatch");
    assert_eq!(out.trim(), format!("sbatch {}", script.display()));
    let text = read(&script);
    assert!(text.starts_with("#!/bin/bash\n"));
    assert!(text.contains("#SBATCH --array=0-5\n"), "{text}");
    assert!(text.contains("#SBATCH --time=01:00:00\n"));
    for (i, id) in [
        "circle-n-rili-s1",
        "circle-n-sac-s1",
        "circle-n-oracle-s1",
        "circle-n-rili-s2",
        "circle-n-sac-s2",
        "circle-n-oracle-s2",
    ]
    .iter()
    .enumerate()
    {
        assert!(text.contains(&format!("task {i:>3}: {id}\n")), "{id}");
    }
    assert!(text.contains(&format!(
        "experiment run remember --out {} --task \"$SLURM_ARRAY_TASK_ID\" --seeds 2 --interactions 80 --eval-interactions 7 --preset paper --checkpoint-every 1000 --jobs 1",
        plan.display()
    )));
    // The plan is stored, so a task with other sizes would be refused.
    assert!(plan.join("plan.json").exists());
}

/// True when a Slurm cluster answers here (`.ci/slurm-up` starts a one-node one).
fn slurm_is_up() -> bool {
    Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && !o.stdout.is_empty())
}

#[test]
fn a_real_slurm_runs_the_job_array_and_report_aggregates_it() {
    if !slurm_is_up() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must run this test: .ci/run starts a one-node Slurm with .ci/slurm-up"
        );
        eprintln!("skipped: no Slurm cluster answers here (start one with .ci/slurm-up)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan");
    let out = rili_ok(&[
        "experiment",
        "slurm",
        "remember",
        "--out",
        plan.to_str().unwrap(),
        "--seeds",
        "1",
        "--interactions",
        "55",
        "--eval-interactions",
        "4",
        "--checkpoint-every",
        "20",
        "--binary",
        env!("CARGO_BIN_EXE_rili"),
    ]);
    let script = out.trim().strip_prefix("sbatch ").unwrap().to_string();
    // --wait returns once every task of the array has ended, with the array's exit code.
    let submitted = Command::new("sbatch")
        .args(["--wait", &script])
        .output()
        .unwrap();
    assert!(
        submitted.status.success(),
        "sbatch: {} {}",
        String::from_utf8_lossy(&submitted.stdout),
        String::from_utf8_lossy(&submitted.stderr)
    );
    let logs = std::fs::read_dir(plan.join("slurm")).unwrap().count();
    assert_eq!(logs, 3, "one log per task");
    let report = rili_ok(&["experiment", "report", plan.to_str().unwrap()]);
    assert!(report.contains("3 of 3 runs finished"), "{report}");
    let rows = csv_rows(&plan.join("summary.csv"));
    let methods: Vec<&str> = rows[1..].iter().map(|r| r[2].as_str()).collect();
    assert_eq!(methods, ["rili", "sac", "oracle"]);
}
