//! `rili experiment`: the paper's simulations as plans of runs, run here or on a Slurm cluster.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};

use crate::envs::EnvKind;
use crate::experiments::plan::{Experiment, Plan, Preset, Sizes};
use crate::experiments::{self, Selection, reuse, slurm};
use crate::sim::Player;

mod progress;

use progress::Display;

/// Options of `rili experiment`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands of `rili experiment`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Each experiment, its runs and its default sizes.
    List(ListOpts),
    /// Run every run of a plan that is not finished (continuing stopped ones).
    Run(RunOpts),
    /// Aggregate the finished runs of a plan: summary.csv, windows.csv, summary.json, figures.
    Report(ReportOpts),
    /// Write a Slurm job array with one task per run of a plan.
    Slurm(SlurmOpts),
    /// Compare groups of runs (of `rili simulate` or of plans): one figure, one table.
    Compare(CompareOpts),
}

/// The sizes of a plan.
#[derive(Clone, Debug, clap::Args)]
pub struct SizeOpts {
    /// Seeds: runs with seeds 1 to K.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: u64,
    /// Learning interactions of each run (default: the paper's 30,000; 4,000 for fast).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub interactions: Option<u64>,
    /// Interactions of each phase after learning: per dynamics, partner or rule (the bound
    /// experiment: new partners, 10 interactions each).
    #[arg(long, default_value_t = 1_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub eval_interactions: u64,
    /// The agents' hyper-parameters.
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    pub preset: Preset,
}

impl SizeOpts {
    fn sizes(&self, experiment: Experiment) -> Sizes {
        Sizes {
            seeds: self.seeds,
            interactions: self
                .interactions
                .unwrap_or_else(|| experiment.default_interactions()),
            eval_interactions: self.eval_interactions,
            preset: self.preset,
        }
    }
}

/// Options of `rili experiment list`.
#[derive(Debug, clap::Args)]
pub struct ListOpts {
    /// Show this experiment's runs, numbered as `--task` takes them.
    #[arg(value_enum)]
    pub name: Option<Experiment>,
    /// Sizes of the plan listed.
    #[command(flatten)]
    pub sizes: SizeOpts,
}

/// Options of `rili experiment run`.
#[derive(Debug, clap::Args)]
pub struct RunOpts {
    /// The experiment.
    #[arg(value_enum)]
    pub name: Experiment,
    /// The plan's directory (created if missing; it holds one plan at one set of sizes).
    #[arg(long)]
    pub out: PathBuf,
    /// Sizes of the plan.
    #[command(flatten)]
    pub sizes: SizeOpts,
    /// Runs at a time, each on one thread (default: the machine's cores).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub jobs: Option<u64>,
    /// Run only the run at this position of the plan (0-based, as `list` numbers them).
    #[arg(long)]
    pub task: Option<usize>,
    /// Interactions between two checkpoints of a learning run.
    #[arg(long, default_value_t = 1_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub checkpoint_every: u64,
    /// Only runs in these environments (repeat or separate with commas).
    #[arg(long = "env", value_enum, value_delimiter = ',')]
    pub envs: Vec<EnvKind>,
    /// Only runs of these methods (repeat or separate with commas).
    #[arg(long = "method", value_enum, value_delimiter = ',')]
    pub methods: Vec<Player>,
    /// Only runs with these seeds (repeat or separate with commas).
    #[arg(long = "seed", value_delimiter = ',')]
    pub only_seeds: Vec<u64>,
    /// Only runs of these variants, as `list` names them (`p05`, `n20`, `auto-alpha`, …).
    #[arg(long = "variant", value_delimiter = ',')]
    pub variants: Vec<String>,
    /// Another plan's directory: a run that some finished run there has already learned
    /// (the same environment, method, seed, switches, interactions and preset) takes its
    /// learning from there and plays only its own phases after learning; a run whose first
    /// interactions a finished run there learned (the same, over fewer interactions) carries
    /// on from its end.
    #[arg(long, value_name = "DIR")]
    pub learned_in: Option<PathBuf>,
}

/// Options of `rili experiment report`.
#[derive(Debug, clap::Args)]
pub struct ReportOpts {
    /// The plan's directory.
    pub dir: PathBuf,
    /// An earlier report of the same experiment and sizes (its summary.json), for the runs this
    /// directory has not finished: runs made in other directories or on other machines, or
    /// under an earlier version of the plan where they were planned as now (repeatable).
    #[arg(long = "with", value_name = "SUMMARY_JSON")]
    pub earlier: Vec<PathBuf>,
}

/// Options of `rili experiment slurm`.
#[derive(Debug, clap::Args)]
pub struct SlurmOpts {
    /// The experiment.
    #[arg(value_enum)]
    pub name: Experiment,
    /// The plan's directory, on a file system the compute nodes share.
    #[arg(long)]
    pub out: PathBuf,
    /// Sizes of the plan.
    #[command(flatten)]
    pub sizes: SizeOpts,
    /// Interactions between two checkpoints of a learning run.
    #[arg(long, default_value_t = 1_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub checkpoint_every: u64,
    /// Wall-time limit of each task, in Slurm's format (e.g. 04:00:00).
    #[arg(long)]
    pub time: Option<String>,
    /// The Slurm partition to submit to.
    #[arg(long)]
    pub partition: Option<String>,
    /// The rili binary the tasks run (default: this one).
    #[arg(long)]
    pub binary: Option<PathBuf>,
    /// Another plan's directory whose finished learning the tasks take (as for `run`).
    #[arg(long, value_name = "DIR")]
    pub learned_in: Option<PathBuf>,
}

/// Options of `rili experiment compare`.
#[derive(Debug, clap::Args)]
pub struct CompareOpts {
    /// Each group as LABEL=DIR[,DIR...]: its runs' directories (`rili simulate --out`, or a
    /// plan's `runs/<id>`), one per seed, all of one length.
    #[arg(required = true, value_name = "LABEL=DIR[,DIR...]")]
    pub groups: Vec<experiments::compare::Group>,
    /// Directory for NAME.csv, NAME-windows.csv and the figure NAME.png and NAME.svg
    /// (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Stem of the files written.
    #[arg(long, default_value = "compare")]
    pub name: String,
    /// The figure's title.
    #[arg(long, default_value = "Mean reward per interaction")]
    pub title: String,
    /// Interactions per point of the figure.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    pub window: u64,
    /// Interactions per column of the table (a last column holds the whole run).
    #[arg(long, default_value_t = 1_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
}

/// Runs the subcommand.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    match opts.command {
        Command::List(o) => list(o),
        Command::Run(o) => run_plan(o),
        Command::Report(o) => {
            let report = experiments::report::write(&o.dir, &o.earlier)?;
            println!("{}", report.describe(&o.dir));
            Ok(())
        }
        Command::Slurm(o) => write_slurm(o),
        Command::Compare(o) => compare(o),
    }
}

fn compare(opts: CompareOpts) -> anyhow::Result<()> {
    if opts.name.is_empty() || opts.name.contains(['/', '\\']) {
        bail!("--name {:?} is not a file stem", opts.name);
    }
    let compared = experiments::compare::compare(&opts.groups, opts.window, opts.every)?;
    let paths =
        experiments::compare::write(&opts.out, &opts.name, &opts.title, opts.window, &compared)?;
    print!("{}", experiments::compare::table(&compared));
    for p in paths {
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn list(opts: ListOpts) -> anyhow::Result<()> {
    match opts.name {
        None => {
            let sizes = opts.sizes.sizes(Experiment::Coordinate);
            println!(
                "Sizes: {} seeds, {} interactions per run (subtasks: {}, fast: {}), {} per phase after learning.\n",
                sizes.seeds,
                sizes.interactions,
                opts.sizes.sizes(Experiment::Subtasks).interactions,
                opts.sizes.sizes(Experiment::Fast).interactions,
                sizes.eval_interactions
            );
            for e in Experiment::ALL {
                let plan = Plan::new(e, opts.sizes.sizes(e));
                println!(
                    "{:<11} {:>3} runs  {}",
                    e.name(),
                    plan.runs.len(),
                    e.about()
                );
            }
            println!("\n`rili experiment list NAME` numbers a plan's runs as --task takes them.");
        }
        Some(e) => {
            let plan = Plan::new(e, opts.sizes.sizes(e));
            println!("{}: {}", e, e.about());
            for r in &plan.runs {
                let after: Vec<&str> = r.segments.iter().map(|s| s.name.as_str()).collect();
                let after = if after.is_empty() {
                    String::new()
                } else {
                    format!(", then {}", after.join(", "))
                };
                println!(
                    "{:>4}  {:<24} {} interactions, switch {}{after}",
                    r.index, r.id, r.interactions, r.p_switch
                );
            }
        }
    }
    Ok(())
}

fn run_plan(opts: RunOpts) -> anyhow::Result<()> {
    let plan = Plan::new(opts.name, opts.sizes.sizes(opts.name));
    let selection = Selection {
        task: opts.task,
        envs: opts.envs,
        methods: opts.methods,
        seeds: opts.only_seeds,
        variants: opts.variants,
    };
    let runs = selection.of(&plan)?;
    let sources = match &opts.learned_in {
        Some(source) => Some(reuse::find(source, &plan, &opts.out, &runs)?),
        None => None,
    };
    experiments::prepare(&opts.out, &plan)?;
    if let (Some(sources), Some(source)) = (&sources, &opts.learned_in) {
        reuse::copy(sources, &opts.out)?;
        for (id, from) in &sources.found {
            eprintln!("rili: {id}: learning taken from {}", from.display());
        }
        for (id, from, n) in &sources.carried {
            eprintln!(
                "rili: {id}: learning carries on from the {n} interactions of {}",
                from.display()
            );
        }
        for (id, from) in &sources.no_end {
            eprintln!(
                "rili: {id}: {} has no end.bin to carry on from (it finished before runs kept one), so it learns here from the start",
                from.display()
            );
        }
        for id in &sources.unfinished {
            eprintln!(
                "rili: {id}: its run in {} has not finished learning, so it learns here",
                source.display()
            );
        }
    }
    let jobs = opts.jobs.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        |j| j as usize,
    );
    let display = Display::new(
        &runs
            .iter()
            .map(|r| (r.id.clone(), r.total_interactions()))
            .collect::<Vec<_>>(),
    );
    let started = Instant::now();
    let failed = experiments::execute(
        &plan,
        &opts.out,
        &runs,
        jobs,
        opts.checkpoint_every,
        &|i, e| display.event(i, e),
    );
    display.finish();
    let finished = runs
        .iter()
        .filter(|r| experiments::run::is_done(&experiments::run_dir(&opts.out, r)))
        .count();
    eprintln!(
        "rili: {finished} of {} runs finished, {:.1} min",
        runs.len(),
        started.elapsed().as_secs_f64() / 60.0
    );
    if !failed.is_empty() {
        for (id, e) in &failed {
            eprintln!("rili: {id} failed: {e:#}");
        }
        bail!("{} of {} runs failed", failed.len(), runs.len());
    }
    Ok(())
}

fn write_slurm(opts: SlurmOpts) -> anyhow::Result<()> {
    let plan = Plan::new(opts.name, opts.sizes.sizes(opts.name));
    let learned_in = match &opts.learned_in {
        Some(source) => {
            reuse::find(
                source,
                &plan,
                &opts.out,
                &plan.runs.iter().collect::<Vec<_>>(),
            )?;
            Some(absolute(source)?.display().to_string())
        }
        None => None,
    };
    experiments::prepare(&opts.out, &plan)?;
    let dir = absolute(&opts.out)?;
    std::fs::create_dir_all(dir.join("slurm"))
        .with_context(|| format!("creating {}", dir.join("slurm").display()))?;
    let binary = match opts.binary {
        Some(b) => absolute(&b)?,
        None => std::env::current_exe().context("finding this binary")?,
    };
    let job = slurm::Job {
        binary: binary.display().to_string(),
        dir: dir.display().to_string(),
        checkpoint_every: opts.checkpoint_every,
        time: opts.time,
        partition: opts.partition,
        learned_in,
    };
    let path = dir.join("job.sbatch");
    std::fs::write(&path, slurm::script(&plan, &job))
        .with_context(|| format!("writing {}", path.display()))?;
    println!("{}", slurm::submit_line(&path));
    Ok(())
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("{}: no absolute path", p.display()))
}
