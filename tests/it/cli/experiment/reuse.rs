//! `--learned-in`: a run takes the learning another plan's run has finished and writes what it
//! would have written learning by itself; a source that cannot serve is refused by name.

use std::path::{Path, PathBuf};

use super::{LONGER, TINY, read, run_args, summary_without_time};
use crate::cli::helpers::{rili, rili_err, rili_ok};

/// A coordinate plan of `methods` in Circle-N at [`TINY`] sizes, finished, in `root`.
fn circle_n_source(root: &Path, methods: &str) -> PathBuf {
    let coordinate = root.join("coordinate");
    rili_ok(&run_args(
        "coordinate",
        &coordinate,
        TINY,
        &["--env", "circle-n", "--method", methods],
    ));
    coordinate
}

#[test]
fn a_run_learned_in_another_plan_writes_what_it_writes_alone() {
    let dir = tempfile::tempdir().unwrap();
    let coordinate = circle_n_source(dir.path(), "rili,lili");
    let alone = dir.path().join("alone");
    rili_ok(&run_args("remember", &alone, TINY, &["--method", "rili"]));

    let reused = dir.path().join("reused");
    let source = coordinate.to_str().unwrap();
    let out = rili(&run_args(
        "remember",
        &reused,
        TINY,
        &["--method", "rili,sac", "--learned-in", source],
    ));
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let taken = coordinate.join("runs/circle-n-rili-s1");
    assert!(
        err.contains(&format!(
            "circle-n-rili-s1: learning taken from {}",
            taken.display()
        )),
        "{err}"
    );
    // SAC has no run in that plan: it learns here, and says nothing of it.
    assert!(!err.contains("circle-n-sac-s1: learning taken"), "{err}");
    assert!(reused.join("runs/circle-n-sac-s1/done.json").exists());

    let (a, b) = (
        alone.join("runs/circle-n-rili-s1"),
        reused.join("runs/circle-n-rili-s1"),
    );
    assert_same_learning(&a, &b, &["partner-1", "partner-5"]);
    // Taken, not learned again: its learning time is the source's to the last digit.
    assert_eq!(
        read(&taken.join("summary.json")),
        read(&b.join("summary.json"))
    );
    assert!(!b.join("checkpoint.bin").exists());

    // Again: the run is finished, nothing is copied over it.
    let before = read(&b.join("done.json"));
    let again = rili(&run_args(
        "remember",
        &reused,
        TINY,
        &["--method", "rili", "--learned-in", source],
    ));
    assert!(again.status.success());
    assert!(!String::from_utf8_lossy(&again.stderr).contains("learning taken"));
    assert_eq!(read(&b.join("done.json")), before);
}

#[test]
fn a_run_carries_on_from_a_shorter_one_and_writes_what_it_writes_alone() {
    let dir = tempfile::tempdir().unwrap();
    let circle = ["--env", "circle", "--method", "rili"];
    let short = dir.path().join("short");
    rili_ok(&run_args("coordinate", &short, TINY, &circle));
    let alone = dir.path().join("alone");
    rili_ok(&run_args("coordinate", &alone, LONGER, &circle));

    let carried = dir.path().join("carried");
    let source = short.to_str().unwrap();
    let mut args = circle.to_vec();
    args.extend(["--learned-in", source]);
    let out = rili(&run_args("coordinate", &carried, LONGER, &args));
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let from = short.join("runs/circle-rili-s1");
    assert!(
        err.contains(&format!(
            "circle-rili-s1: learning carries on from the 60 interactions of {}",
            from.display()
        )),
        "{err}"
    );
    let (a, b) = (
        alone.join("runs/circle-rili-s1"),
        carried.join("runs/circle-rili-s1"),
    );
    // The 70 rows begin with the 60 of the shorter run, and the frozen phases play the
    // final model: the same as the run that learned all 70 itself. (`end.bin` holds the
    // learning's wall time, as `summary.json` does.)
    assert_same_learning(&a, &b, &["dynamics-1", "dynamics-4"]);
    assert!(!b.join("checkpoint.bin").exists());

    // A shorter run finished before runs kept their end cannot serve: the run learns here
    // from the start, and says why.
    std::fs::remove_file(from.join("end.bin")).unwrap();
    let again = dir.path().join("again");
    let out = rili(&run_args("coordinate", &again, LONGER, &args));
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("circle-rili-s1: ") && err.contains("has no end.bin to carry on from"),
        "{err}"
    );
    assert_eq!(
        read(&a.join("interactions.csv")),
        read(&again.join("runs/circle-rili-s1/interactions.csv"))
    );
}

#[test]
fn a_source_that_cannot_serve_is_refused_and_nothing_is_made() {
    let dir = tempfile::tempdir().unwrap();
    let coordinate = circle_n_source(dir.path(), "sac");
    let target = dir.path().join("remember");
    // No plan there.
    let err = refused(&target, TINY, &dir.path().join("nowhere"));
    assert!(
        err.contains("--learned-in") && err.contains("holds no plan"),
        "{err}"
    );
    // A plan of longer runs: none of its runs learns what these runs learn, or their first
    // part (it keeps the model at its own end only).
    let shorter = [
        "--seeds",
        "1",
        "--interactions",
        "50",
        "--eval-interactions",
        "6",
    ];
    let err = refused(&target, &shorter, &coordinate);
    assert!(
        err.contains("no run of its plan (coordinate with 60 interactions per run, preset paper)")
            && err.contains("(remember with 50 interactions, preset paper)"),
        "{err}"
    );
    assert!(!target.exists(), "a refused source creates nothing");
    // A job array's tasks would meet the same refusal: `slurm` refuses it before writing.
    let err = rili_err(&[
        "experiment",
        "slurm",
        "remember",
        "--out",
        target.to_str().unwrap(),
        "--learned-in",
        dir.path().join("nowhere").to_str().unwrap(),
    ]);
    assert!(err.contains("holds no plan"), "{err}");
    assert!(!target.exists());

    // The --out directory itself.
    rili_ok(&run_args("remember", &target, TINY, &["--method", "sac"]));
    let before = read(&target.join("runs/circle-n-sac-s1/done.json"));
    let err = refused(&target, TINY, &target);
    assert!(err.contains("is the --out directory itself"), "{err}");
    assert_eq!(read(&target.join("runs/circle-n-sac-s1/done.json")), before);
}

/// Asserts that the run in `b` learned what the run in `a` learned alone: the same rows,
/// memory, environment, summary (less its time) and phases after learning named `segments`.
/// The weights' file names its parameters by ids drawn afresh in each process, so the frozen
/// phases stand for it: they play the same model or differ.
fn assert_same_learning(a: &Path, b: &Path, segments: &[&str]) {
    let files = ["interactions.csv", "memory.bin", "env.bin"]
        .map(String::from)
        .into_iter()
        .chain(segments.iter().map(|s| format!("segment-{s}.csv")));
    for f in files {
        assert!(
            std::fs::read(a.join(&f)).unwrap() == std::fs::read(b.join(&f)).unwrap(),
            "{f} differs from the run that learned alone"
        );
    }
    assert_eq!(summary_without_time(a), summary_without_time(b));
}

/// `rili experiment run remember` of SAC into `target` at `sizes`, learned in `source`: its
/// error.
fn refused(target: &Path, sizes: &[&str], source: &Path) -> String {
    let source = source.to_str().unwrap();
    rili_err(&run_args(
        "remember",
        target,
        sizes,
        &["--method", "sac", "--learned-in", source],
    ))
}
