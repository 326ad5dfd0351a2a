//! A report with an earlier one is that of one directory holding every run; an earlier report
//! that does not fit is refused.

use std::path::Path;

use super::{TINY, read, run_args};
use crate::cli::helpers::{rili_err, rili_ok};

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

    // A run the earlier version named otherwise (a variant renamed) but planned alike is
    // taken under its name in the plan: the report is again that of one directory.
    let renamed = root.path().join("renamed.json");
    std::fs::write(&renamed, text.replace("circle-sac-s1", "circle-sac-old-s1")).unwrap();
    assert!(!read(&renamed).contains("\"circle-sac-s1\""));
    let merged = with(&renamed);
    assert!(merged.contains("2 of 20 runs finished"), "{merged}");
    assert_eq!(
        read(&second.join("summary.json")),
        read(&both.join("summary.json"))
    );
}
