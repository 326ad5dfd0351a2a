//! Each report committed under `results/` is what this `rili` writes from that report's own
//! `summary.json`: the tables and the figures, byte for byte.

use std::path::Path;

use super::read;
use crate::cli::helpers::rili_ok;

#[test]
fn every_committed_report_is_what_report_writes_from_its_summary() {
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
    let root = tempfile::tempdir().unwrap();
    let mut compared = 0;
    for entry in std::fs::read_dir(&results).unwrap() {
        let committed = entry.unwrap().path();
        let summary = committed.join("summary.json");
        if !summary.exists() {
            continue; // results of `compare` or of dry runs, which need their runs to redraw
        }
        let v: serde_json::Value = serde_json::from_str(&read(&summary)).unwrap();
        let (plan, sizes) = (&v["plan"], &v["plan"]["sizes"]);
        let size = |key: &str| sizes[key].to_string();
        let dir = root.path().join(committed.file_name().unwrap());
        let dir_arg = dir.to_str().unwrap();
        let (seeds, interactions, eval) = (
            size("seeds"),
            size("interactions"),
            size("eval_interactions"),
        );
        rili_ok(&[
            "experiment",
            "slurm",
            plan["experiment"].as_str().unwrap(),
            "--out",
            dir_arg,
            "--seeds",
            &seeds,
            "--interactions",
            &interactions,
            "--eval-interactions",
            &eval,
            "--preset",
            sizes["preset"].as_str().unwrap(),
        ]);
        rili_ok(&[
            "experiment",
            "report",
            dir_arg,
            "--with",
            summary.to_str().unwrap(),
        ]);
        for file in std::fs::read_dir(&committed).unwrap() {
            let path = file.unwrap().path();
            let name = path.file_name().unwrap();
            if name == "README.md" {
                continue;
            }
            let written = std::fs::read(dir.join(name)).unwrap_or_else(|e| {
                panic!("report did not write {}: {e}", path.display());
            });
            assert!(
                written == std::fs::read(&path).unwrap(),
                "{} is not what `rili experiment report` writes from {}: draw it again \
                 (`rili experiment slurm` of its plan and sizes into DIR, then `rili experiment \
                 report DIR --with` that summary.json)",
                path.display(),
                summary.display()
            );
            compared += 1;
        }
    }
    assert!(compared >= 40, "only {compared} committed files compared");
}
