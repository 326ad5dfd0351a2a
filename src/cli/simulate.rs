//! `rili simulate`: one method in one environment, written to `interactions.csv` and `summary.json`.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::rng::SeededRng;
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;

use crate::agents::checkpoint::{load_memory, save_memory};
use crate::agents::{Agent, AgentConfig, Preset};
use crate::envs::{EnvConfig, EnvKind};
use crate::sim::{Player, Simulation, csv_header, write_row};

/// Options of `rili simulate`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// Environment to run.
    #[arg(long, value_enum)]
    pub env: EnvKind,
    /// Player that controls the ego.
    #[arg(long, value_enum)]
    pub method: Player,
    /// Number of interactions (10 steps each); at least 1.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub interactions: u64,
    /// Seed of every random draw in the run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Probability that the partner switches dynamics at each boundary, in [0, 1].
    #[arg(long = "switch", allow_hyphen_values = true, value_parser = super::probability, default_value_t = crate::envs::DEFAULT_P_SWITCH)]
    pub p_switch: f64,
    /// Directory for interactions.csv and summary.json (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Learning methods: save the agent (agent.ckpt) and its replay memory (memory.bin) here.
    #[arg(long)]
    pub save: Option<PathBuf>,
    /// Learning methods: continue the agent saved in this directory by `--save`.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// With --resume: play the saved agent without learning (it stores nothing and never
    /// updates), its actions sampled from the policy. How a trained model is evaluated.
    #[arg(long, requires = "resume", conflicts_with = "save")]
    pub frozen: bool,
    /// With --frozen: act with the policy's mean action, bound · tanh(μ), instead of a sample.
    #[arg(long, requires = "frozen")]
    pub mean_actions: bool,
    /// Learning methods: the preset of hyper-parameters (`paper` is the spec's).
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    pub preset: Preset,
    /// Learning methods: a JSON file of agent hyper-parameters (any subset of `AgentConfig`),
    /// over those of the preset.
    #[arg(long)]
    pub agent_config: Option<PathBuf>,
    /// Threads the learning update may use: 1, or 2 (each SAC step's batch in two halves side
    /// by side; the same results to float rounding, not bit for bit). Default: 2 when the
    /// machine has two cores or more.
    #[arg(long, default_value_t = super::default_threads(), value_parser = clap::value_parser!(u8).range(1..=2))]
    pub threads: u8,
}

use crate::sim::{AGENT_FILE, MEMORY_FILE};

/// Runs the simulation and prints the summary JSON as the last line.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let config = EnvConfig {
        p_switch: opts.p_switch,
        ..EnvConfig::default()
    };
    // The agent first: a refused --agent-config or --resume leaves --out as it was.
    let mut sim = build(&opts, config)?;
    let csv_path = opts.out.join("interactions.csv");
    let mut csv = create(&opts.out, &csv_path)?;
    writeln!(csv, "{}", csv_header(sim.measure_names()))
        .with_context(|| format!("writing {}", csv_path.display()))?;

    // indicatif hides the bar by itself when stderr is not a terminal.
    let bar = ProgressBar::new(opts.interactions).with_style(
        ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} interactions, ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_prefix(format!("{} {}", opts.env, opts.method.name()));
    let mut rng = SeededRng::seed_from_u64(opts.seed);
    let summary = sim.run(opts.interactions, &mut rng, |row| {
        write_row(&mut csv, row).with_context(|| format!("writing {}", csv_path.display()))?;
        if row.interaction % 100 == 0 {
            bar.set_position(row.interaction);
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    if let (Some(dir), Some(agent)) = (&opts.save, sim.agent()) {
        fs::create_dir_all(dir)
            .with_context(|| format!("--save {}: cannot create the directory", dir.display()))?;
        agent.save(&dir.join(AGENT_FILE))?;
        save_memory(agent.memory(), &dir.join(MEMORY_FILE))?;
    }
    csv.flush()
        .with_context(|| format!("writing {}", csv_path.display()))?;

    let json = serde_json::to_string(&summary)?;
    let summary_path = opts.out.join("summary.json");
    fs::write(
        &summary_path,
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("writing {}", summary_path.display()))?;
    println!("{json}");
    Ok(())
}

/// The simulation the options ask for: a fresh agent, one from `--resume`, or a fixed policy.
fn build(opts: &Opts, config: EnvConfig) -> anyhow::Result<Simulation> {
    let learner = opts.method.learner();
    if learner.is_none()
        && (opts.save.is_some() || opts.resume.is_some() || opts.agent_config.is_some())
    {
        bail!(
            "--save, --resume and --agent-config need a learning method, not --method {}",
            opts.method.name()
        );
    }
    let spec = opts.env.build(config.clone()).spec().clone();
    opts.method.plays(&spec).map_err(anyhow::Error::msg)?;
    let Some(method) = learner else {
        return Ok(Simulation::new(opts.env, config, opts.method, opts.seed));
    };
    let mut agent = if let Some(dir) = &opts.resume {
        let mut agent = Agent::load(&dir.join(AGENT_FILE), method, &spec)
            .with_context(|| format!("--resume {}", dir.display()))?;
        let memory = dir.join(MEMORY_FILE);
        if memory.exists() {
            agent.set_memory(
                load_memory(&memory).with_context(|| format!("--resume {}", dir.display()))?,
            );
        }
        agent
    } else {
        let config = agent_config(opts.preset, opts.agent_config.as_deref())?;
        Agent::new(method, &spec, config.with_seed(opts.seed))
    };
    agent.set_two_threads(opts.threads == 2);
    let mut sim = Simulation::with_agent(opts.env, config, agent, opts.seed);
    sim.set_learning(!opts.frozen);
    sim.set_mean_actions(opts.mean_actions);
    Ok(sim)
}

/// The hyper-parameters of `--preset` with those of the `--agent-config` file over them, an
/// error naming the flag and the file when the file cannot be used.
pub fn agent_config(preset: Preset, file: Option<&Path>) -> anyhow::Result<AgentConfig> {
    match file {
        Some(path) => load_agent_config(path, &preset.config())
            .with_context(|| format!("--agent-config {}", path.display())),
        None => Ok(preset.config()),
    }
}

/// Reads agent hyper-parameters from JSON: the keys given override those of `base`, and a key
/// that `AgentConfig` does not have is an error rather than a silent typo.
fn load_agent_config(path: &Path, base: &AgentConfig) -> anyhow::Result<AgentConfig> {
    base.with_overrides(&read_overrides(path)?)
        .map_err(anyhow::Error::msg)
}

/// The keys and values of an `--agent-config` file, not yet checked against `AgentConfig`.
pub fn read_overrides(path: &Path) -> anyhow::Result<serde_json::Map<String, serde_json::Value>> {
    let text = fs::read_to_string(path).context("cannot read the file")?;
    let given: serde_json::Value = serde_json::from_str(&text).context("not valid JSON")?;
    let serde_json::Value::Object(given) = given else {
        bail!("expected a JSON object of hyper-parameters");
    };
    Ok(given)
}

/// Creates `--out` and the CSV file in it, naming the argument when that fails.
fn create(dir: &Path, file: &Path) -> anyhow::Result<BufWriter<File>> {
    fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))?;
    let f = File::create(file)
        .with_context(|| format!("--out {}: cannot write {}", dir.display(), file.display()))?;
    Ok(BufWriter::new(f))
}
