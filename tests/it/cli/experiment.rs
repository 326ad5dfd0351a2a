//! `rili experiment`: every experiment runs and reports at a tiny size, a run killed at any
//! moment continues to the same files, `--task` runs only its run, a report with an earlier one
//! is that of one directory holding every run, a command whose reader has gone ends by
//! SIGPIPE without a panic, the Slurm script names every task with the plan's
//! sizes, and bad input is refused without changing anything.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use super::helpers::{csv_rows, rili_err, rili_ok};

/// `rili experiment run NAME --out DIR` with the given sizes and extra arguments.
fn run_args<'a>(
    name: &'a str,
    dir: &'a Path,
    sizes: &[&'a str],
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec!["experiment", "run", name, "--out", dir.to_str().unwrap()];
    args.extend_from_slice(sizes);
    args.extend_from_slice(extra);
    args
}

const TINY: &[&str] = &[
    "--seeds",
    "1",
    "--interactions",
    "60",
    "--eval-interactions",
    "6",
];

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// summary.json without its timing, which differs between runs of the same plan.
fn summary_without_time(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    v.as_object_mut().unwrap().remove("elapsed_s");
    v
}

/// An experiment, its filters, the runs selected, the runs in its plan, and its figures.
type Case<'a> = (&'a str, &'a [&'a str], usize, usize, &'a [&'a str]);

#[test]
fn every_experiment_runs_and_reports_at_a_tiny_size() {
    let root = tempfile::tempdir().unwrap();
    let cases: [Case; 7] = [
        (
            "coordinate",
            &["--method", "rili,oracle"],
            8,
            20,
            &[
                "coordinate-circle",
                "coordinate-robot",
                "coordinate-circle-frozen",
            ],
        ),
        ("remember", &[], 3, 3, &["remember"]),
        ("ood", &["--method", "rili,sac"], 2, 5, &["ood"]),
        ("bound", &[], 4, 4, &["bound"]),
        (
            "rapid",
            &["--method", "lili"],
            4,
            20,
            &["rapid-p01", "rapid-p20"],
        ),
        // Thirty-step interactions through every learner that reads them whole.
        (
            "subtasks",
            &["--method", "rili,lili,oracle"],
            3,
            5,
            &["subtasks"],
        ),
        // One seed of 12 runs: RILI, LILI and SAC with the paper's settings, RILI's rep-scale
        // and LILI's fast.
        (
            "fast",
            &[
                "--variant",
                "paper,rep-scale,fast",
                "--method",
                "rili,lili,sac",
            ],
            5,
            12,
            &["fast-rili-ablation", "fast-presets"],
        ),
    ];
    for (name, filters, selected, planned, figures) in cases {
        let dir = root.path().join(name);
        rili_ok(&run_args(name, &dir, TINY, filters));
        let out = rili_ok(&["experiment", "report", dir.to_str().unwrap()]);
        assert!(
            out.contains(&format!("{selected} of {planned} runs finished")),
            "{out}"
        );

        let rows = csv_rows(&dir.join("summary.csv"));
        let header = &rows[0];
        assert_eq!(
            header[..10],
            [
                "experiment",
                "env",
                "method",
                "preset",
                "seed",
                "p_switch",
                "interactions",
                "mean_reward",
                "mean_reward_last_1000",
                "elapsed_s"
            ],
            "{name}"
        );
        assert_eq!(rows.len(), 1 + selected, "{name}: a row per finished run");
        for row in &rows[1..] {
            assert_eq!(row.len(), header.len(), "{name}: {row:?}");
            assert_eq!(row[0], name);
            assert_eq!(row[3], "paper");
            assert_eq!(row[6], "60");
            let reward: f64 = row[7].parse().unwrap();
            assert!((-5000.0..0.0).contains(&reward), "{name}: {reward}");
        }
        // 60 interactions make one window of 100 per run.
        let windows = csv_rows(&dir.join("windows.csv"));
        assert_eq!(
            windows[0],
            [
                "experiment",
                "env",
                "method",
                "preset",
                "seed",
                "window_start",
                "window_end",
                "mean_reward",
                "variant"
            ]
        );
        assert_eq!(windows.len(), 1 + selected, "{name}");
        assert!(windows[1..].iter().all(|w| w[5] == "1" && w[6] == "60"));

        let summary: serde_json::Value =
            serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
        assert_eq!(summary["runs"].as_array().unwrap().len(), selected);
        assert_eq!(
            summary["missing"].as_array().unwrap().len(),
            planned - selected
        );
        // The printed table: a line per group of summary.json, its seeds and its means.
        let lines: Vec<Vec<&str>> = out
            .lines()
            .map(|l| {
                l.split("  ")
                    .map(str::trim)
                    .filter(|c| !c.is_empty())
                    .collect()
            })
            .collect();
        let head = [
            "env",
            "method",
            "variant",
            "seeds",
            "last 1,000",
            "whole run",
        ];
        assert!(lines.iter().any(|l| l[..] == head), "{name}: {out}");
        for g in summary["groups"].as_array().unwrap() {
            let mean = |key: &str| {
                let (m, se) = (g[key][0].as_f64().unwrap(), g[key][1].as_f64().unwrap());
                if g["seeds"].as_u64().unwrap() > 1 {
                    format!("{m:.1} ± {se:.1}")
                } else {
                    format!("{m:.1}")
                }
            };
            let want = [
                g["env"].as_str().unwrap().to_string(),
                g["method"].as_str().unwrap().to_string(),
                g["variant"].as_str().unwrap_or("-").to_string(),
                g["seeds"].to_string(),
                mean("mean_reward_last_1000"),
                mean("mean_reward"),
            ];
            assert!(
                lines.iter().any(|l| l[..] == want),
                "{name}: no {want:?} in {out}"
            );
        }
        for f in figures {
            for ext in ["png", "svg"] {
                let path = dir.join(format!("{f}.{ext}"));
                let size = std::fs::metadata(&path)
                    .unwrap_or_else(|_| panic!("{name}: no {}", path.display()))
                    .len();
                assert!(size > 2000, "{}: {size} bytes", path.display());
            }
        }
    }

    // Each method's fast curve: RILI's is its rep-scale run, SAC reads no key of the preset.
    let presets = read(&root.path().join("fast/fast-presets.svg"));
    for label in [
        "RILI paper",
        "RILI fast",
        "LILI paper",
        "LILI fast",
        "SAC paper = fast",
    ] {
        assert!(presets.contains(label), "fast-presets has no {label:?}");
    }
    assert!(!presets.contains("SAC fast"));

    // The experiments' own columns: frozen dynamics for coordinate, the bound's numbers.
    let coordinate = csv_rows(&root.path().join("coordinate/summary.csv"));
    assert!(coordinate[0].contains(&"mean_reward_dynamics_4".to_string()));
    let circle = coordinate[1..].iter().find(|r| r[1] == "circle").unwrap();
    assert!(!circle[coordinate[0].len() - 1].is_empty());
    let bound = csv_rows(&root.path().join("bound/summary.csv"));
    for col in ["partners", "cost_train", "cost_new", "kl", "bound"] {
        let k = bound[0]
            .iter()
            .position(|h| h == col)
            .unwrap_or_else(|| panic!("{col}"));
        for row in &bound[1..] {
            let v: f64 = row[k].parse().unwrap();
            assert!(v.is_finite() && v >= 0.0, "{col} = {v}");
        }
        if col == "bound" {
            let cost = bound[0].iter().position(|h| h == "cost_train").unwrap();
            for row in &bound[1..] {
                assert!(row[k].parse::<f64>().unwrap() > row[cost].parse::<f64>().unwrap());
            }
        }
    }
}

#[test]
fn a_run_learns_exactly_what_simulate_learns() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan");
    let sizes = [
        "--seeds",
        "2",
        "--interactions",
        "120",
        "--eval-interactions",
        "5",
    ];
    rili_ok(&run_args(
        "rapid",
        &plan,
        &sizes,
        &["--method", "sili", "--seed", "2"],
    ));
    for (variant, p) in [("p01", "0.01"), ("p20", "0.2")] {
        let sim = dir.path().join(variant);
        rili_ok(&[
            "simulate",
            "--env",
            "circle",
            "--method",
            "sili",
            "--seed",
            "2",
            "--switch",
            p,
            "--interactions",
            "120",
            "--threads",
            "1",
            "--out",
            sim.to_str().unwrap(),
        ]);
        let run = plan.join(format!("runs/circle-sili-{variant}-s2"));
        assert_eq!(
            read(&sim.join("interactions.csv")),
            read(&run.join("interactions.csv")),
            "{variant}"
        );
        assert_eq!(summary_without_time(&sim), summary_without_time(&run));
    }
}

/// Starts a plan in a child process and kills it (SIGKILL) once its first checkpoint exists
/// and `after` more has passed.
fn start_and_kill(args: &[&str], checkpoint: &Path, after: Duration) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rili"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !checkpoint.exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "no checkpoint"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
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
    let other = [
        "--seeds",
        "1",
        "--interactions",
        "70",
        "--eval-interactions",
        "6",
    ];
    let err = rili_err(&run_args("coordinate", &plan, &other, &["--task", "3"]));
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

/// Copies a finished run's directory (its files, no subdirectories) into another plan's.
fn copy_run(from: &Path, to: &Path, id: &str) {
    let (src, dst) = (from.join("runs").join(id), to.join("runs").join(id));
    std::fs::create_dir_all(&dst).unwrap();
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, dst.join(path.file_name().unwrap())).unwrap();
    }
}

/// `rili experiment report DIR --with FILE`.
fn with_args<'a>(dir: &'a Path, file: &'a Path) -> [&'a str; 5] {
    let (dir, file) = (dir.to_str().unwrap(), file.to_str().unwrap());
    ["experiment", "report", dir, "--with", file]
}

#[test]
fn a_report_with_an_earlier_report_is_that_of_one_directory_holding_every_run() {
    let root = tempfile::tempdir().unwrap();
    let [first, second, both] = ["first", "second", "both"].map(|d| root.path().join(d));
    rili_ok(&run_args("coordinate", &first, TINY, &["--task", "3"]));
    rili_ok(&run_args("coordinate", &second, TINY, &["--task", "4"]));
    rili_ok(&["experiment", "report", first.to_str().unwrap()]);
    // The same two runs, byte for byte, in one directory.
    std::fs::create_dir_all(&both).unwrap();
    std::fs::copy(first.join("plan.json"), both.join("plan.json")).unwrap();
    copy_run(&first, &both, "circle-sac-s1");
    copy_run(&second, &both, "circle-oracle-s1");

    // Bad earlier reports are refused by name, and nothing is written.
    let earlier = first.join("summary.json");
    let text = read(&earlier);
    let mut other: serde_json::Value = serde_json::from_str(&text).unwrap();
    other["plan"]["experiment"] = "rapid".into();
    let other_experiment = root.path().join("other-experiment.json");
    std::fs::write(&other_experiment, other.to_string()).unwrap();
    let mut other: serde_json::Value = serde_json::from_str(&text).unwrap();
    other["plan"]["sizes"]["interactions"] = 70.into();
    let other_sizes = root.path().join("other-sizes.json");
    std::fs::write(&other_sizes, other.to_string()).unwrap();
    let not_json = root.path().join("not.json");
    std::fs::write(&not_json, "interaction,reward\n").unwrap();
    let report_with = |file: &Path| rili_err(&with_args(&second, file));
    let err = report_with(&other_experiment);
    assert!(err.contains("reports the experiment rapid"), "{err}");
    let err = report_with(&other_sizes);
    assert!(err.contains("at other sizes than the plan"), "{err}");
    let err = report_with(&not_json);
    assert!(err.contains("is not a report's summary.json"), "{err}");
    let err = report_with(&root.path().join("nowhere.json"));
    assert!(err.contains("nowhere.json"), "{err}");
    assert!(
        !second.join("summary.csv").exists(),
        "a refused report writes nothing"
    );
    assert_eq!(read(&earlier), text, "the earlier report is not touched");

    let merged = rili_ok(&with_args(&second, &earlier));
    assert!(merged.contains("2 of 20 runs finished"), "{merged}");
    rili_ok(&["experiment", "report", both.to_str().unwrap()]);
    for file in [
        "summary.csv",
        "windows.csv",
        "segments.csv",
        "summary.json",
        "coordinate-circle.svg",
        "coordinate-circle-frozen.svg",
    ] {
        assert_eq!(
            read(&second.join(file)),
            read(&both.join(file)),
            "{file}: the merged report differs from the one-directory report"
        );
    }

    // An earlier report of another version of the plan: its runs planned as now are taken (a
    // run it planned otherwise, and not finished, changes nothing); a finished run it planned
    // otherwise learned something else, and is reported missing.
    let grown = |changed: &str, name: &str| {
        let mut plan: serde_json::Value = serde_json::from_str(&text).unwrap();
        let runs = plan["plan"]["runs"].as_array_mut().unwrap();
        let run = runs.iter_mut().find(|r| r["id"] == changed).unwrap();
        run["config"] = serde_json::json!({"gamma": 0.9});
        let path = root.path().join(name);
        std::fs::write(&path, plan.to_string()).unwrap();
        path
    };
    let other_unfinished = grown("circle-rili-s1", "other-unfinished.json");
    let other_finished = grown("circle-sac-s1", "other-finished.json");
    let with = |file: &Path| rili_ok(&with_args(&second, file));
    let merged = with(&other_unfinished);
    assert!(merged.contains("2 of 20 runs finished"), "{merged}");
    assert_eq!(
        read(&second.join("summary.json")),
        read(&both.join("summary.json"))
    );
    let merged = with(&other_finished);
    assert!(merged.contains("1 of 20 runs finished"), "{merged}");
    let summary = read(&second.join("summary.csv"));
    assert!(!summary.contains(",sac,"), "{summary}");
}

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
