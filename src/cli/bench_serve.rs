//! `rili bench serve`: latency and throughput of the study server with learning running.

use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use serde::Serialize;

use crate::agents::{AgentConfig, Interaction, Method, Mode};
use crate::bots::policy::Policy;
use crate::bots::{BotConfig, Fault};
use crate::study::Game;
use crate::web::server::{self, ServerOptions};

/// Percentiles of a set of timings, milliseconds.
#[derive(Debug, Serialize)]
pub struct Latency {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Slowest.
    pub max: f64,
}

fn latency(mut ms: Vec<f64>) -> Latency {
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Latency {
        p50: at(0.5),
        p99: at(0.99),
        max: at(1.0),
    }
}

/// What `rili bench serve` prints.
#[derive(Debug, Serialize)]
pub struct ServeReport {
    /// Participants playing at once.
    pub participants: u64,
    /// Each bot's thinking time before a choice, milliseconds (from, to).
    pub think_ms: (u64, u64),
    /// Whether each bot re-read its state after every choice.
    pub reload: bool,
    /// Interactions stored during the run.
    pub interactions_stored: u64,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
    /// Interactions stored per second.
    pub interactions_per_s: f64,
    /// In-process planning of one RILI interaction (latent + 10 actions), ms.
    pub plan_ms: Latency,
    /// `GET` of the state after each choice (with `--reload`; the plan it shows was made with
    /// the choice's answer), ms; `None` without.
    pub state_ms: Option<Latency>,
    /// `POST` of a choice, which scores and stores the interaction and makes the next plan, ms.
    pub choice_ms: Latency,
    /// The same, of the choices sent once every bot had entered (without the start, when all
    /// bots arrive in the same instant), and how many those were.
    pub choice_ms_all_playing: (Latency, usize),
    /// RILI's updates done by the end, and what the schedule asked for.
    pub rili_updates: (u64, u64),
}

/// Times planning in-process, then runs `participants` bots through a fresh tag study.
pub async fn run(
    participants: u64,
    interactions: i64,
    think_ms: (u64, u64),
    reload: bool,
) -> anyhow::Result<ServeReport> {
    let plan_ms = {
        let spec = Game::Tag.env().build(Default::default()).spec().clone();
        let planner = crate::agents::Agent::new(
            Method::Rili,
            &spec,
            AgentConfig::new().with_random_interactions(0),
        )
        .planner();
        let history: Vec<Interaction> = (0..4)
            .map(|_| Interaction {
                states: vec![0.1; 20],
                actions: vec![0.0; 20],
                rewards: vec![-100.0; 10],
                oracle: Vec::new(),
                next_oracle: Vec::new(),
            })
            .collect();
        let mut rng = rand::SeedableRng::seed_from_u64(0);
        let ms: Vec<f64> = (0..300)
            .map(|_| {
                let t = Instant::now();
                planner.plan(
                    &history,
                    |s, a| Game::Tag.transition(s, a),
                    Mode::Sample,
                    &mut rng,
                );
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        latency(ms)
    };

    let dir = std::env::temp_dir().join(format!("rili-bench-serve-{}", std::process::id()));
    let opts = ServerOptions {
        addr: "127.0.0.1:0".parse()?,
        data_dir: dir.clone(),
        tag_interactions: interactions,
        blocks_interactions: 1,
        practice_interactions: 0,
        pretrain_interactions: 1,
        max_step: crate::participation::DEFAULT_MAX_STEP,
        seed: 0,
        save_every: Duration::from_secs(60),
        agent_config: AgentConfig::new(),
        preset: None,
        admin_token: Some("bench-admin-token-0000".to_string()),
        learning: Default::default(),
    };
    let running = server::start(opts).await?;
    let base = format!("http://{}", running.addr);
    // The bots of `rili bots`, all at once, re-reading the state after every choice if asked.
    let bots = BotConfig {
        url: base,
        study: "tag".to_string(),
        participants,
        concurrency: participants,
        policy: Policy::Mixed,
        seed: 0,
        think_ms,
        faults: if reload {
            vec![Fault::Reload]
        } else {
            Vec::new()
        },
        retry_for: Duration::from_secs(30),
        reload_every: 1,
        progress: None,
    };
    let (outcomes, mut timings, wall_s) = crate::bots::run(&bots).await?;
    let failed: Vec<_> = outcomes.iter().filter_map(|o| o.error.clone()).collect();
    ensure!(failed.is_empty(), "bots failed: {failed:?}");
    let stored = outcomes
        .iter()
        .map(|o| o.acknowledged.len() as u64)
        .sum::<u64>();
    // The last bot is in once its entry has been answered.
    let all_in = timings.by_endpoint["enter"]
        .iter()
        .zip(&timings.sent_s["enter"])
        .map(|(ms, sent)| sent + ms / 1e3)
        .fold(0.0, f64::max);
    let playing: Vec<f64> = timings.by_endpoint["choices"]
        .iter()
        .zip(&timings.sent_s["choices"])
        .filter(|&(_, &sent)| sent >= all_in)
        .map(|(ms, _)| *ms)
        .collect();
    let n_playing = playing.len();
    let mut take = |e: &str| timings.by_endpoint.remove(e).unwrap_or_default();
    let (state_ms, choice_ms) = (take("state"), take("choices"));
    let tag = crate::db::study::by_slug(&running.state.flow.pool, "tag")
        .await?
        .context("the tag study")?;
    let status = running
        .state
        .flow
        .learner(tag.id, Method::Rili)
        .context("a RILI learner")?
        .status();
    running.shutdown().await?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(ServeReport {
        participants,
        think_ms,
        reload,
        interactions_stored: stored,
        wall_s,
        interactions_per_s: stored as f64 / wall_s,
        plan_ms,
        state_ms: reload.then(|| latency(state_ms)),
        choice_ms: latency(choice_ms),
        choice_ms_all_playing: (latency(playing), n_playing),
        rili_updates: (status.updates, status.target_updates),
    })
}
