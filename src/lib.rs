//! rili: human-robot co-adaptation studies built on RILI (Parekh & Losey).
pub mod agents;
pub mod bots;
pub mod cli;
pub mod db;
pub mod envs;
pub mod experiments;
pub mod participation;
pub mod plot;
pub mod rng;
pub mod sim;
pub mod stats;
pub mod study;
pub mod web;

/// Keeps freed memory in the process instead of returning it to the kernel after each
/// learning step.
///
/// One update allocates and frees many tensors of about 0.5 MiB; with glibc's defaults these
/// go back to the kernel (`munmap`, or a trim of the heap) and return as fresh pages, and the
/// page faults took 7% of an update (docs/design.md). The binary calls
/// this once at start; memory use stays bounded by the largest working set.
pub fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters; it is called before any other thread
    // exists, and glibc ignores values it does not accept (returning 0).
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

#[cfg(test)]
mod layering {
    use std::collections::BTreeSet;
    use std::path::Path;

    /// The main line of modules (README, "The code"): each may use those before it.
    const LINE: [&str; 10] = [
        "rng",
        "envs",
        "agents",
        "sim",
        "study",
        "stats",
        "db",
        "participation",
        "web",
        "bots",
    ];

    /// Modules off the line and what each may use (`cli`, on top, may use any).
    const SIDE: [(&str, &[&str]); 2] = [
        ("plot", &[]),
        (
            "experiments",
            &["rng", "envs", "agents", "sim", "stats", "plot"],
        ),
    ];

    fn allowed(m: &str) -> Vec<&'static str> {
        if let Some(i) = LINE.iter().position(|n| *n == m) {
            return LINE[..i].to_vec();
        }
        SIDE.iter()
            .find(|(n, _)| *n == m)
            .map_or_else(Vec::new, |(_, a)| a.to_vec())
    }

    /// The crate's modules named as `crate::name` in the files of module `m`.
    fn used_by(m: &str) -> BTreeSet<String> {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut files = vec![src.join(format!("{m}.rs"))];
        let mut dirs = vec![src.join(m)];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let p = e.path();
                if p.is_dir() {
                    dirs.push(p);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    files.push(p);
                }
            }
        }
        let mut used = BTreeSet::new();
        for f in files.iter().filter(|f| f.exists()) {
            let text = std::fs::read_to_string(f).unwrap();
            for (i, _) in text.match_indices("crate::") {
                let name: String = text[i + 7..]
                    .chars()
                    .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                    .collect();
                if !name.is_empty() && name != m {
                    used.insert(name);
                }
            }
        }
        used
    }

    #[test]
    fn no_module_uses_one_above_it() {
        let modules = LINE.iter().chain(SIDE.iter().map(|(n, _)| n));
        let mut wrong = Vec::new();
        for m in modules {
            let allowed = allowed(m);
            for u in used_by(m) {
                // `plot` is a leaf any module may draw with.
                let known = LINE.contains(&u.as_str()) || u == "experiments" || u == "cli";
                if known && !allowed.contains(&u.as_str()) {
                    wrong.push(format!("{m} uses {u}"));
                }
            }
        }
        assert!(wrong.is_empty(), "back edges: {wrong:?}");
        assert!(
            used_by("web").contains("participation"),
            "the scan reads the sources"
        );
    }
}
