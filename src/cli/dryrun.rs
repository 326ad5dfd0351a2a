//! `rili dryrun tag|blocks`: one of the paper's user studies played by simulated people on a
//! real server, end to end: the server on a loopback port with a fresh data directory and
//! lockstep learning, the bots through the public API, the stored data verified, then the
//! exports, the analysis and the paper's figures.

mod figures;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::agents::{AgentConfig, Method, Preset};
use crate::bots::policy::Policy;
use crate::bots::{self, BotConfig};
use crate::db::export::{self, Format};
use crate::db::{interaction, study};
use crate::stats::summary;
use crate::study::Game;
use crate::study::learner::{LearnerStatus, LearningMode};
use crate::web::server::{self, ServerOptions};

/// Options of `rili dryrun`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// The study: `tag` (learned from scratch) or `blocks` (robots pretrained first).
    #[arg(value_enum)]
    pub game: Game,
    /// Directory for the run: `data/` (the server's fresh data directory), the exports,
    /// `analysis.json`, `dryrun.json` and the figures.
    #[arg(long)]
    pub out: PathBuf,
    /// Simulated participants, one after another (default: the paper's 22 for tag, 11 for
    /// blocks).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub participants: Option<u64>,
    /// Interactions per robot per participant (default: 340 for tag, about the paper's 15,000
    /// interactions in all over 22 people; 30 for blocks, the paper's).
    #[arg(long, value_parser = clap::value_parser!(i64).range(1..=5000))]
    pub interactions_per_robot: Option<i64>,
    /// The bots' rule: `people` (a paper-like population, drawn per bot) or any rule of
    /// `rili bots --policy`.
    #[arg(long, default_value = "people", value_parser = Policy::parse)]
    pub policy: Policy,
    /// Seed of the robots and of the bots.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Blocks: simulated-human interactions each robot is pretrained on (the paper's 10,000).
    #[arg(long, default_value_t = 10_000)]
    pub pretrain_interactions: u64,
    /// The robots' hyper-parameters.
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    pub preset: Preset,
    /// A JSON file of agent hyper-parameters (any subset of `AgentConfig`) over those of the
    /// preset, for both robots, as `rili simulate --agent-config` reads it.
    #[arg(long)]
    pub agent_config: Option<PathBuf>,
    /// How the robots learn (`lockstep`: every scheduled update before each plan, as the
    /// paper's robots did).
    #[arg(long, value_enum, default_value_t = LearningMode::Lockstep)]
    pub learning: LearningMode,
    /// Participants playing at once (1: one after another, as in the lab).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub concurrency: u64,
}

/// What `dryrun.json` records about the run.
#[derive(Debug, Serialize)]
struct Record {
    game: Game,
    participants: u64,
    interactions_per_robot: i64,
    policy: String,
    seed: u64,
    pretrain_interactions: u64,
    preset: Preset,
    /// The keys of `--agent-config` over the preset (empty without it).
    agent_config: serde_json::Map<String, serde_json::Value>,
    learning: LearningMode,
    concurrency: u64,
    started: String,
    wall_s: f64,
    pretraining_s: f64,
    bots: bots::Report,
    /// Each simulated participant's code and rule, in the order of the bots' numbers (the
    /// order they entered).
    people: Vec<Person>,
    robots: Vec<(Method, LearnerStatus)>,
    machine: String,
    command: String,
}

/// One simulated participant of `dryrun.json`.
#[derive(Debug, Serialize)]
struct Person {
    code: Option<String>,
    rule: Option<String>,
}

/// Runs the dry run and writes its files.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    // The hyper-parameters first: a refused --agent-config leaves --out as it was.
    let (base, overrides) = match &opts.agent_config {
        Some(path) => robots_base(opts.preset, path)
            .with_context(|| format!("--agent-config {}", path.display()))?,
        None => (AgentConfig::new(), serde_json::Map::new()),
    };
    let data = opts.out.join("data");
    if data.exists() {
        bail!(
            "{} exists: a dry run starts from a fresh data directory; choose another --out",
            data.display()
        );
    }
    std::fs::create_dir_all(&data)
        .with_context(|| format!("--out {}: cannot create it", opts.out.display()))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(dry_run(&opts, &data, base, overrides))
}

/// The robots' configuration before the preset (the paper's with the keys of an
/// `--agent-config` file over it) and those keys, checked: each a hyper-parameter of
/// `AgentConfig` with a value of its type, and none that the preset sets to another value
/// (the server applies the preset over the robots' configuration, so such a key would be
/// silently undone).
fn robots_base(
    preset: Preset,
    path: &Path,
) -> anyhow::Result<(AgentConfig, serde_json::Map<String, serde_json::Value>)> {
    let given = super::simulate::read_overrides(path)?;
    let base = AgentConfig::new()
        .with_overrides(&given)
        .map_err(anyhow::Error::msg)?;
    let robots = preset.apply(base.clone());
    let undone = base.differences(&robots);
    if let Some(key) = given.keys().find(|k| undone.contains_key(*k)) {
        let value = &serde_json::to_value(&robots)?[key];
        bail!(
            "{key:?} is set by --preset {preset} to {value}; choose --preset paper to set it yourself"
        );
    }
    Ok((base, given))
}

fn bar(len: u64, what: &str) -> ProgressBar {
    ProgressBar::new(len).with_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}}, ETA {{eta}}"
        ))
        .expect("valid template"),
    )
}

async fn dry_run(
    opts: &Opts,
    data: &Path,
    base: AgentConfig,
    overrides: serde_json::Map<String, serde_json::Value>,
) -> anyhow::Result<()> {
    let started = Instant::now();
    let started_at = export::iso8601(crate::db::now_ms());
    let (slug, defaults) = match opts.game {
        Game::Tag => ("tag", (22, 340)),
        Game::Blocks => ("blocks", (11, 30)),
    };
    let participants = opts.participants.unwrap_or(defaults.0);
    let per_robot = opts.interactions_per_robot.unwrap_or(defaults.1);
    let token = crate::participation::secret::new_secret(32);
    let server_opts = ServerOptions {
        addr: "127.0.0.1:0".parse().expect("a valid address"),
        data_dir: data.to_path_buf(),
        tag_interactions: per_robot,
        blocks_interactions: per_robot,
        practice_interactions: 0,
        // Tag leaves the blocks robots idle, untrained.
        pretrain_interactions: match opts.game {
            Game::Tag => 0,
            Game::Blocks => opts.pretrain_interactions,
        },
        max_step: crate::participation::DEFAULT_MAX_STEP,
        seed: opts.seed,
        save_every: Duration::from_secs(60),
        agent_config: base,
        preset: Some(opts.preset),
        admin_token: Some(token.clone()),
        learning: opts.learning,
    };
    let running = server::start(server_opts).await?;
    let base = format!("http://{}", running.addr);
    let s = study::by_slug(&running.state.flow.pool, slug)
        .await?
        .context("the server created its studies")?;
    let learners: Vec<_> = crate::study::ROBOTS
        .into_iter()
        .filter_map(|m| running.state.flow.learner(s.id, m).map(|l| (m, l)))
        .collect();
    let lines = !std::io::stderr().is_terminal();

    // Blocks: wait for the pretraining, showing its progress.
    let pretraining = Instant::now();
    if opts.game == Game::Blocks {
        let pb = bar(opts.pretrain_interactions, "pretraining");
        let mut tenth = 0;
        loop {
            let statuses: Vec<LearnerStatus> = learners.iter().map(|(_, l)| l.status()).collect();
            if let Some(e) = statuses.iter().find_map(|s| s.error.clone()) {
                bail!("a robot failed while pretraining: {e}");
            }
            if statuses.iter().all(|s| s.ready) {
                break;
            }
            let done = statuses
                .iter()
                .map(|s| s.pretraining.map_or(0, |p| p.0))
                .min()
                .unwrap_or(0);
            if lines {
                if done * 10 / opts.pretrain_interactions.max(1) > tenth {
                    tenth = done * 10 / opts.pretrain_interactions.max(1);
                    let line = super::progress_line(
                        "pretraining",
                        done,
                        opts.pretrain_interactions,
                        0,
                        pretraining.elapsed(),
                    );
                    eprintln!("rili: {line}");
                }
            } else {
                pb.set_position(done);
            }
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
        pb.finish_and_clear();
    }
    let pretraining_s = pretraining.elapsed().as_secs_f64();

    // The bots, with a progress display over every interaction of the study.
    let total = participants * 2 * per_robot as u64;
    let progress = Arc::new(AtomicU64::new(0));
    let config = BotConfig {
        url: base.clone(),
        study: slug.to_string(),
        participants,
        concurrency: opts.concurrency,
        policy: opts.policy.clone(),
        seed: opts.seed,
        think_ms: (0, 0),
        faults: Vec::new(),
        retry_for: Duration::from_secs(60),
        reload_every: 3,
        progress: Some(progress.clone()),
    };
    let watcher = {
        let progress = progress.clone();
        tokio::spawn(async move {
            let pb = bar(total, "interactions");
            let since = Instant::now();
            let mut tenth = 0;
            loop {
                let done = progress.load(Ordering::Relaxed);
                if lines {
                    if done * 10 / total.max(1) > tenth {
                        tenth = done * 10 / total.max(1);
                        let line = super::progress_line("study", done, total, 0, since.elapsed());
                        eprintln!("rili: {line}");
                    }
                } else {
                    pb.set_position(done);
                }
                if done >= total {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
            pb.finish_and_clear();
        })
    };
    let (outcomes, timings, wall) = bots::run(&config).await?;
    watcher.abort();
    let mut report = bots::report(&config, &outcomes, timings, wall);
    // The last interaction of each block plans nothing; let the robots learn from it too.
    for (_, l) in &learners {
        l.caught_up().await;
    }
    let robots: Vec<(Method, LearnerStatus)> =
        learners.iter().map(|(m, l)| (*m, l.status())).collect();
    running.shutdown().await.context("stopping the server")?;

    let verification = bots::verify::against_database(data, &outcomes).await?;
    report.verified = Some(verification.ok());
    report.verification = Some(verification.clone());
    if !verification.ok() {
        bail!("the stored data do not match what the server acknowledged: {verification:?}");
    }
    if report.participants_failed > 0 {
        bail!(
            "{} participants failed: {:?}",
            report.participants_failed,
            report.failures
        );
    }

    // Exports, the analysis and the figures, from the stored data.
    let pool = crate::db::connect(&crate::db::DataDir::new(data).database()).await?;
    let s = study::by_slug(&pool, slug).await?.context("the study")?;
    super::export::write_all(&pool, &s, data, &opts.out, Format::Csv, true).await?;
    let mut tx = pool.begin().await?;
    let data = export::analysis_data(&mut tx, &s, true).await?;
    tx.rollback().await?;
    let analysis = summary::analyze(&data);
    std::fs::write(
        opts.out.join("analysis.json"),
        serde_json::to_string_pretty(&analysis)? + "\n",
    )?;
    let played = interaction::played(&pool, s.id).await?;
    pool.close().await;
    let figures = figures::draw(&opts.out, &data, &played, per_robot)?;

    let record = Record {
        game: opts.game,
        participants,
        interactions_per_robot: per_robot,
        policy: format!("{:?}", opts.policy),
        seed: opts.seed,
        pretrain_interactions: if opts.game == Game::Blocks {
            opts.pretrain_interactions
        } else {
            0
        },
        preset: opts.preset,
        agent_config: overrides,
        learning: opts.learning,
        concurrency: opts.concurrency,
        started: started_at,
        wall_s: started.elapsed().as_secs_f64(),
        pretraining_s,
        bots: report,
        people: outcomes
            .iter()
            .map(|o| Person {
                code: o.code.clone(),
                rule: o.policy.clone(),
            })
            .collect(),
        robots,
        machine: machine(),
        command: std::env::args().collect::<Vec<_>>().join(" "),
    };
    std::fs::write(
        opts.out.join("dryrun.json"),
        serde_json::to_string_pretty(&record)? + "\n",
    )?;
    println!(
        "dryrun {}: {participants} participants × {per_robot} interactions per robot, {:.1} min; \
         wrote the exports, analysis.json, dryrun.json and {} in {}",
        slug,
        record.wall_s / 60.0,
        figures.join(", "),
        opts.out.display()
    );
    Ok(())
}

/// The CPU and its cores, for the record.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".to_string());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores")
}
