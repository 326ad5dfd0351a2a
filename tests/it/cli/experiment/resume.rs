//! A plan's run killed at any moment continues to the same files; `--task` runs only its run,
//! and a task beyond the plan changes nothing.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use super::{LONGER, TINY, read, run_args, summary_without_time};
use crate::cli::helpers::{rili_err, rili_ok};
use crate::poll::poll;

/// Starts a plan in a child process and kills it (SIGKILL) once its first checkpoint exists
/// and `after` more has passed.
fn start_and_kill(args: &[&str], checkpoint: &Path, after: Duration) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    poll(Duration::from_secs(600), Duration::from_millis(20), || {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        checkpoint.exists().then_some(())
    })
    .expect("a checkpoint within ten minutes");
    std::thread::sleep(after);
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_run_killed_at_any_moment_continues_to_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    // Past the 300 interactions of random actions, so learned actions are continued too.
    let sizes = [
        "--seeds",
        "1",
        "--interactions",
        "330",
        "--eval-interactions",
        "8",
    ];
    let filters = [
        "--method",
        "rili",
        "--env",
        "circle",
        "--checkpoint-every",
        "40",
    ];
    let whole = dir.path().join("whole");
    rili_ok(&run_args("coordinate", &whole, &sizes, &filters));

    let stopped = dir.path().join("stopped");
    let args = run_args("coordinate", &stopped, &sizes, &filters);
    let run = stopped.join("runs/circle-rili-s1");
    // Killed twice at different moments after a checkpoint, then let finish.
    start_and_kill(
        &args,
        &run.join("checkpoint.bin"),
        Duration::from_millis(700),
    );
    let partial = std::fs::read_to_string(run.join("interactions.csv")).unwrap();
    assert!(!run.join("done.json").exists(), "killed before the end");
    start_and_kill(
        &args,
        &run.join("checkpoint.bin"),
        Duration::from_millis(2300),
    );
    rili_ok(&args);

    let whole_run = whole.join("runs/circle-rili-s1");
    for f in [
        "interactions.csv",
        "segment-dynamics-1.csv",
        "segment-dynamics-2.csv",
        "segment-dynamics-3.csv",
        "segment-dynamics-4.csv",
        "memory.bin",
        "env.bin",
    ] {
        assert_eq!(
            std::fs::read(whole_run.join(f)).unwrap(),
            std::fs::read(run.join(f)).unwrap(),
            "{f} differs from the run never stopped"
        );
    }
    assert_eq!(summary_without_time(&whole_run), summary_without_time(&run));
    assert!(
        !run.join("checkpoint.bin").exists(),
        "the checkpoint goes once finished"
    );
    let rows = read(&run.join("interactions.csv")).lines().count();
    assert_eq!(rows, 331);
    assert!(partial.lines().count() < rows);

    // A finished run is skipped.
    let before = read(&run.join("done.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(&args)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(read(&run.join("done.json")), before);
}

#[test]
fn task_runs_only_its_run_and_a_task_beyond_the_plan_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan");
    let listed = rili_ok(&["experiment", "list", "coordinate"]);
    let line = listed
        .lines()
        .find(|l| l.trim_start().starts_with("3 "))
        .unwrap();
    assert!(line.contains("circle-sac-s1"), "{line}");
    rili_ok(&run_args("coordinate", &plan, TINY, &["--task", "3"]));
    let runs: Vec<String> = std::fs::read_dir(plan.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(runs, ["circle-sac-s1"]);
    assert!(plan.join("runs/circle-sac-s1/done.json").exists());

    let before = read(&plan.join("plan.json"));
    let err = rili_err(&run_args("coordinate", &plan, TINY, &["--task", "20"]));
    assert!(
        err.contains("--task 20 is beyond the plan") && err.contains("tasks 0 to 19"),
        "{err}"
    );
    let fresh = dir.path().join("fresh");
    rili_err(&run_args("coordinate", &fresh, TINY, &["--task", "20"]));
    assert!(!fresh.exists(), "a refused task creates nothing");

    // Another plan or other sizes in the same directory: refused, nothing changed.
    let err = rili_err(&run_args("rapid", &plan, TINY, &[]));
    assert!(
        err.contains("holds the plan of the experiment coordinate, not rapid"),
        "{err}"
    );
    let err = rili_err(&run_args("coordinate", &plan, LONGER, &["--task", "3"]));
    assert!(err.contains("60 interactions there, 70 asked"), "{err}");
    assert_eq!(read(&plan.join("plan.json")), before);
    let runs = std::fs::read_dir(plan.join("runs")).unwrap().count();
    assert_eq!(runs, 1);

    let err = rili_err(&["experiment", "run", "nonsense", "--out", "x"]);
    assert!(err.contains("invalid value 'nonsense'"), "{err}");
    let err = rili_err(&run_args("coordinate", &plan, TINY, &["--method", "zero"]));
    assert!(err.contains("no run of coordinate matches"), "{err}");
    let err = rili_err(&[
        "experiment",
        "report",
        dir.path().join("nowhere").to_str().unwrap(),
    ]);
    assert!(err.contains("holds no plan"), "{err}");
}

/// Tasks started at the same moment on a fresh directory (by hand, or by a scheduler without
/// `experiment slurm` before them): the first plan written stands, every task with that plan
/// goes on, every task with other sizes is refused by name, and no temporary file stays.
#[test]
fn tasks_that_start_together_agree_on_one_plan() {
    use rili::experiments::plan::{Experiment, Plan, Sizes};
    use rili::experiments::{load_plan, prepare};
    use std::sync::Barrier;

    let short = Sizes {
        interactions: 60,
        ..Sizes::paper()
    };
    let plans = [
        Plan::new(Experiment::Rapid, Sizes::paper()),
        Plan::new(Experiment::Rapid, short),
    ];
    const TASKS: usize = 8;
    for _ in 0..20 {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("sweep");
        let barrier = Barrier::new(TASKS);
        let outcomes: Vec<(usize, anyhow::Result<()>)> = std::thread::scope(|s| {
            let tasks: Vec<_> = (0..TASKS)
                .map(|i| {
                    let (plans, barrier, dir) = (&plans, &barrier, &dir);
                    s.spawn(move || {
                        barrier.wait();
                        (i % 2, prepare(dir, &plans[i % 2]))
                    })
                })
                .collect();
            tasks.into_iter().map(|t| t.join().unwrap()).collect()
        });
        let stored = load_plan(&dir).unwrap();
        let first = plans
            .iter()
            .position(|p| *p == stored)
            .expect("the stored plan is one of the tasks' plans");
        for (k, outcome) in outcomes {
            if k == first {
                outcome.unwrap();
            } else {
                let err = format!("{:#}", outcome.unwrap_err());
                assert!(err.contains("at other sizes"), "{err}");
            }
        }
        let files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(files, ["plan.json"]);
    }
}
