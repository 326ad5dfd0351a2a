//! The paper's simulations as plans of runs: `rili experiment list|run|report|slurm|compare`.
//!
//! A plan ([`plan::Plan`]) is an experiment's runs at given sizes; its directory holds
//! `plan.json` and one directory per run under `runs/` ([`run`]). Runs are independent, so a
//! plan can be run `J` at a time on one machine or one task per run on a cluster ([`slurm`]);
//! [`report`] aggregates whatever has finished, and [`compare`] sets any groups of runs side by
//! side.

pub mod compare;
pub mod figures;
pub mod plan;
pub mod report;
pub mod reuse;
pub mod run;
pub mod slurm;

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, bail};

use crate::agents::checkpoint::write_temporary;
use crate::envs::EnvKind;
use crate::sim::Player;
use plan::{Plan, RunSpec};

/// The plan's file in its directory.
pub const PLAN_FILE: &str = "plan.json";

/// The directory of one run of the plan in `dir`.
pub fn run_dir(dir: &Path, run: &RunSpec) -> PathBuf {
    dir.join("runs").join(&run.id)
}

/// Reads the plan stored in `dir`.
pub fn load_plan(dir: &Path) -> anyhow::Result<Plan> {
    let path = dir.join(PLAN_FILE);
    let text = fs::read_to_string(&path).with_context(|| {
        format!(
            "{} holds no plan ({PLAN_FILE} is missing): run `rili experiment run` there first",
            dir.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a plan", path.display()))
}

/// Makes `dir` the home of `plan`: writes `plan.json` if it has none, and refuses a directory
/// that holds another experiment or other sizes (changing nothing in it).
pub fn prepare(dir: &Path, plan: &Plan) -> anyhow::Result<()> {
    if dir.join(PLAN_FILE).exists() {
        return check_stored(dir, plan);
    }
    fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create it", dir.display()))?;
    // Tasks started together may race here: each writes a whole file of its own and links it
    // in only where there is no plan yet, so the first one's plan stands and every other task
    // is checked against it as if it had come later.
    let path = dir.join(PLAN_FILE);
    let tmp = write_temporary(&path, |w| {
        serde_json::to_writer_pretty(&mut *w, plan)?;
        Ok(())
    })?;
    let result = match fs::hard_link(&tmp, &path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => check_stored(dir, plan),
        // A filesystem without hard links: the rename still leaves the file whole.
        Err(_) => fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display())),
    };
    let _ = fs::remove_file(&tmp);
    result
}

/// Refuses `dir`'s stored plan unless it is `plan`, naming the difference.
fn check_stored(dir: &Path, plan: &Plan) -> anyhow::Result<()> {
    let stored = load_plan(dir)?;
    if stored.experiment != plan.experiment {
        bail!(
            "{} holds the plan of the experiment {}, not {}: choose another --out",
            dir.display(),
            stored.experiment,
            plan.experiment
        );
    }
    if stored.sizes != plan.sizes {
        bail!(
            "{} holds {} at other sizes ({}): choose another --out, or give the same sizes",
            dir.display(),
            stored.experiment,
            describe_sizes_difference(&stored, plan)
        );
    }
    if stored != *plan {
        bail!(
            "{} holds a plan of {} with other runs (made by another version of rili): choose another --out; `rili experiment report {}`, then the new directory's report `--with {}`, keeps the runs planned alike",
            dir.display(),
            stored.experiment,
            dir.display(),
            dir.join("summary.json").display()
        );
    }
    Ok(())
}

fn describe_sizes_difference(stored: &Plan, asked: &Plan) -> String {
    let (a, b) = (&stored.sizes, &asked.sizes);
    let mut parts = Vec::new();
    if a.seeds != b.seeds {
        parts.push(format!("{} seeds there, {} asked", a.seeds, b.seeds));
    }
    if a.interactions != b.interactions {
        parts.push(format!(
            "{} interactions there, {} asked",
            a.interactions, b.interactions
        ));
    }
    if a.eval_interactions != b.eval_interactions {
        parts.push(format!(
            "{} evaluation interactions there, {} asked",
            a.eval_interactions, b.eval_interactions
        ));
    }
    if a.preset != b.preset {
        parts.push(format!(
            "preset {} there, {} asked",
            a.preset.name(),
            b.preset.name()
        ));
    }
    parts.join("; ")
}

/// Which runs of a plan to run.
#[derive(Clone, Debug, Default)]
pub struct Selection {
    /// Only the run at this position of the plan (a job array's task).
    pub task: Option<usize>,
    /// Only these environments (all when empty).
    pub envs: Vec<EnvKind>,
    /// Only these methods (all when empty).
    pub methods: Vec<Player>,
    /// Only these seeds (all when empty).
    pub seeds: Vec<u64>,
    /// Only these variants (all when empty).
    pub variants: Vec<String>,
}

impl Selection {
    /// The runs of `plan` selected, in plan order; an error names a task beyond the plan or a
    /// filter that selects nothing.
    pub fn of<'p>(&self, plan: &'p Plan) -> anyhow::Result<Vec<&'p RunSpec>> {
        if let Some(task) = self.task {
            let Some(run) = plan.runs.get(task) else {
                bail!(
                    "--task {task} is beyond the plan: {} has {} runs, tasks 0 to {}",
                    plan.experiment,
                    plan.runs.len(),
                    plan.runs.len() - 1
                );
            };
            return Ok(vec![run]);
        }
        let runs: Vec<&RunSpec> = plan
            .runs
            .iter()
            .filter(|r| self.envs.is_empty() || self.envs.contains(&r.env))
            .filter(|r| self.methods.is_empty() || self.methods.contains(&r.method))
            .filter(|r| self.seeds.is_empty() || self.seeds.contains(&r.seed))
            .filter(|r| {
                self.variants.is_empty()
                    || r.variant
                        .as_ref()
                        .is_some_and(|v| self.variants.contains(v))
            })
            .collect();
        if runs.is_empty() {
            bail!(
                "no run of {} matches the filters given (see `rili experiment list`)",
                plan.experiment
            );
        }
        Ok(runs)
    }
}

/// Runs `runs` of the plan in `dir`, `jobs` at a time (each on one thread), checkpointing
/// every `checkpoint_every` interactions. `on` hears each run's events with its position in
/// `runs`. Returns the runs that failed with their errors; the others go on regardless.
pub fn execute(
    plan: &Plan,
    dir: &Path,
    runs: &[&RunSpec],
    jobs: usize,
    checkpoint_every: u64,
    on: &(dyn Fn(usize, run::Event) + Sync),
) -> Vec<(String, anyhow::Error)> {
    let next = AtomicUsize::new(0);
    let failed = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, runs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(spec) = runs.get(i) else { break };
                    let result = run::run(
                        spec,
                        plan.sizes.preset,
                        &run_dir(dir, spec),
                        checkpoint_every,
                        &mut |e| on(i, e),
                    );
                    if let Err(e) = result {
                        failed
                            .lock()
                            .expect("no panics hold it")
                            .push((spec.id.clone(), e));
                    }
                }
            });
        }
    });
    failed.into_inner().expect("no panics hold it")
}
