//! Headless participants that speak the public HTTP API: dry runs, load tests, fault tests.
//!
//! Each bot enters (flagged as a bot), consents, skips the practice, plays both blocks with a
//! partner rule of `spec/environments.md` and finishes; on demand it reloads, resubmits, stalls
//! or abandons. The run reports throughput and latency per endpoint, and checks against the
//! database that every acknowledged interaction is stored exactly once and nothing else is.

pub mod client;
pub mod policy;
pub mod verify;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use crate::rng::SeededRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use serde_json::{Value, json};

use crate::participation::{ChoiceRequest, EntryRequest, StateView};
use crate::study::{Game, Phase};
use crate::web::api::{Chosen, ConsentRequest, Entered};
use client::{Client, Timings};
use policy::{Memory, Policy};

/// Misbehaviour on purpose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, clap::ValueEnum)]
pub enum Fault {
    /// Re-reads the state every few interactions (`reload_every`) and carries on from it.
    Reload,
    /// Sends every choice twice.
    Resubmit,
    /// Goes silent for a while once per block, then resumes.
    Stall,
    /// Every fourth bot stops for good in the middle of block 1.
    Abandon,
}

/// What a bot run does.
#[derive(Clone, Debug)]
pub struct BotConfig {
    /// The server, e.g. `http://127.0.0.1:3000`.
    pub url: String,
    /// The study's slug.
    pub study: String,
    /// Bots to run.
    pub participants: u64,
    /// Bots playing at once.
    pub concurrency: u64,
    /// Their rule (`mixed`: one per bot).
    pub policy: Policy,
    /// Seed of every bot's choices.
    pub seed: u64,
    /// Thinking time before each choice, ms (uniform in the range).
    pub think_ms: (u64, u64),
    /// Faults to commit.
    pub faults: Vec<Fault>,
    /// How long to keep retrying while the server is unreachable.
    pub retry_for: Duration,
    /// With the `reload` fault: re-read the state after every this many interactions.
    pub reload_every: i64,
    /// Counts every acknowledged interaction, for a progress display (optional).
    pub progress: Option<std::sync::Arc<std::sync::atomic::AtomicU64>>,
}

/// What one bot did.
#[derive(Clone, Debug, Default)]
pub struct BotOutcome {
    /// Its public code.
    pub code: Option<String>,
    /// The rule it played by (`--policy` words, see [`policy::Policy`]'s `Display`).
    pub policy: Option<String>,
    /// It reached the completion code.
    pub finished: bool,
    /// It stopped on purpose.
    pub abandoned: bool,
    /// Interactions the server acknowledged: (block, index, choice).
    pub acknowledged: Vec<(i64, i64, f64)>,
    /// Why it stopped early, if it failed.
    pub error: Option<String>,
}

/// Latency percentiles, ms.
#[derive(Clone, Debug, Serialize)]
pub struct Percentiles {
    /// Calls timed.
    pub count: usize,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Slowest.
    pub max: f64,
}

/// Percentiles of a set of timings (all zero when empty).
pub fn percentiles(mut ms: Vec<f64>) -> Percentiles {
    if ms.is_empty() {
        return Percentiles {
            count: 0,
            p50: 0.0,
            p95: 0.0,
            p99: 0.0,
            max: 0.0,
        };
    }
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Percentiles {
        count: ms.len(),
        p50: at(0.5),
        p95: at(0.95),
        p99: at(0.99),
        max: at(1.0),
    }
}

/// The report of a run.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Bots started.
    pub participants: u64,
    /// Bots that reached the completion code.
    pub participants_finished: u64,
    /// Bots that stopped on purpose.
    pub participants_abandoned: u64,
    /// Bots that failed, with the first reasons.
    pub participants_failed: u64,
    /// Up to five failure messages.
    pub failures: Vec<String>,
    /// Interactions the server acknowledged.
    pub interactions_acknowledged: u64,
    /// Wall time, seconds.
    pub wall_s: f64,
    /// Acknowledged interactions per second.
    pub throughput_per_s: f64,
    /// Latency of every call, ms.
    pub latency_ms: Percentiles,
    /// Latency per endpoint, ms.
    pub endpoints: BTreeMap<String, Percentiles>,
    /// Non-2xx answers by status (including retried ones).
    pub errors_by_status: BTreeMap<String, u64>,
    /// The check against the database: `None` when it was not asked for.
    pub verified: Option<bool>,
    /// What the check found.
    pub verification: Option<verify::Verification>,
}

/// Runs the bots and gathers their outcomes and timings.
pub async fn run(config: &BotConfig) -> anyhow::Result<(Vec<BotOutcome>, Timings, f64)> {
    let client = Client::new(&config.url, config.retry_for);
    let started = Instant::now();
    let limit = std::sync::Arc::new(tokio::sync::Semaphore::new(
        config.concurrency.max(1) as usize
    ));
    let mut tasks = Vec::new();
    for i in 0..config.participants {
        // Taken here, not in the task: the bots enter in the order of their numbers (spawned
        // tasks may start in any order), so that one bot at a time repeats with its seed.
        let permit = limit
            .clone()
            .acquire_owned()
            .await
            .expect("the semaphore is never closed");
        let (client, config) = (client.clone(), config.clone());
        tasks.push(tokio::spawn(async move {
            let _permit = permit;
            let mut outcome = BotOutcome::default();
            if let Err(e) = play(&client, &config, i, &mut outcome).await {
                outcome.error = Some(format!("{e:#}"));
            }
            outcome
        }));
    }
    let mut outcomes = Vec::new();
    for t in tasks {
        outcomes.push(t.await?);
    }
    Ok((outcomes, client.timings(), started.elapsed().as_secs_f64()))
}

async fn think(config: &BotConfig, rng: &mut SeededRng) {
    let (a, b) = config.think_ms;
    if b > 0 {
        tokio::time::sleep(Duration::from_millis(rng.random_range(a..=b.max(a)))).await;
    }
}

/// One bot from entry to the completion code.
async fn play(
    client: &Client,
    config: &BotConfig,
    i: u64,
    out: &mut BotOutcome,
) -> anyhow::Result<()> {
    let mut rng = SeededRng::seed_from_u64(config.seed.wrapping_mul(1_000_003).wrapping_add(i));
    let has = |f| config.faults.contains(&f);
    let bot = EntryRequest {
        bot: true,
        ..EntryRequest::default()
    };
    let entry = format!("/api/studies/{}/participants", config.study);
    let entered: Entered = client.post("enter", &entry, None, &bot).await?;
    let (code, token) = (entered.participant, entered.token);
    out.code = Some(code.clone());
    let game = entered.state.game;
    let policy = config.policy.for_bot(game, &mut rng);
    out.policy = Some(policy.to_string());
    let path = |what: &str| format!("/api/participants/{code}/{what}");
    let me = format!("/api/participants/{code}");
    let token = Some(token.as_str());
    let agree = ConsentRequest { agree: true };
    let _: StateView = client
        .post("consent", &path("consent"), token, &agree)
        .await?;
    let _: StateView = client
        .post("practice/skip", &path("practice/skip"), token, &json!({}))
        .await?;
    let abandons = has(Fault::Abandon) && i % 4 == 3;
    let mut state: StateView = client.get("state", &me, token).await?;
    let mut mem = Memory::default();
    let (mut robot_final, mut robot_pick, mut caught) = (None, None, false);
    let mut stalled_in = None;
    loop {
        match state.phase {
            Phase::Done => {
                out.finished = state.completion_code.is_some();
                return Ok(());
            }
            Phase::Break => {
                state = client
                    .post("continue", &path("continue"), token, &json!({}))
                    .await?;
                mem = Memory::default();
                caught = false;
                continue;
            }
            Phase::Block1 | Phase::Block2 => {}
            other => anyhow::bail!("unexpected phase {}", other.name()),
        }
        if state.waiting.is_some() {
            tokio::time::sleep(Duration::from_millis(500)).await;
            state = client.get("state", &me, token).await?;
            continue;
        }
        let (block, k, of) = (
            state.block.unwrap_or(0),
            state.interaction.unwrap_or(1),
            state.of.unwrap_or(1),
        );
        if abandons && block == 1 && k > of / 2 {
            out.abandoned = true;
            return Ok(());
        }
        if has(Fault::Stall) && stalled_in != Some(block) && k > of / 2 {
            stalled_in = Some(block);
            tokio::time::sleep(Duration::from_millis(rng.random_range(1000..3000))).await;
        }
        think(config, &mut rng).await;
        let mut choice = ChoiceRequest {
            block,
            interaction: k,
            theta: None,
            block_index: None,
            client_ms: None,
        };
        let chosen = match game {
            Game::Tag => {
                // A reload loses the bot's memory: it carries on from the server's last place.
                if mem.theta.is_none() {
                    mem.theta = state.previous_theta.map(|t| t as f32);
                }
                let t = policy::next_theta(
                    &policy,
                    &mut mem,
                    robot_final,
                    caught,
                    state.max_step,
                    &mut rng,
                );
                choice.theta = Some(f64::from(t));
                f64::from(t)
            }
            Game::Blocks => {
                let b = policy::next_block(&policy, &mut mem, robot_pick, &mut rng);
                choice.block_index = Some(b as i64);
                b as f64
            }
        };
        let answer: Chosen = client
            .post("choices", &path("choices"), token, &choice)
            .await?;
        if has(Fault::Resubmit) {
            let again: Chosen = client
                .post("choices", &path("choices"), token, &choice)
                .await?;
            anyhow::ensure!(
                again.result == answer.result,
                "a resubmission got another answer"
            );
        }
        let result = answer.result;
        out.acknowledged
            .push((i64::from(block), k, result.theta.unwrap_or(chosen)));
        if let Some(p) = &config.progress {
            p.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        robot_final = result.path.last().copied();
        robot_pick = result.robot_block.map(|b| b as usize);
        caught = result.caught.unwrap_or(false);
        state = answer.state;
        if has(Fault::Reload) && k % config.reload_every.max(1) == 0 {
            state = client.get("state", &me, token).await?;
            mem = Memory {
                step: mem.step,
                ..Memory::default()
            };
        }
    }
}

/// Turns outcomes and timings into the report.
pub fn report(
    config: &BotConfig,
    outcomes: &[BotOutcome],
    timings: Timings,
    wall_s: f64,
) -> Report {
    let acknowledged: u64 = outcomes.iter().map(|o| o.acknowledged.len() as u64).sum();
    let failures: Vec<String> = outcomes.iter().filter_map(|o| o.error.clone()).collect();
    let all: Vec<f64> = timings.by_endpoint.values().flatten().copied().collect();
    Report {
        participants: config.participants,
        participants_finished: outcomes.iter().filter(|o| o.finished).count() as u64,
        participants_abandoned: outcomes.iter().filter(|o| o.abandoned).count() as u64,
        participants_failed: failures.len() as u64,
        failures: failures.into_iter().take(5).collect(),
        interactions_acknowledged: acknowledged,
        wall_s,
        throughput_per_s: acknowledged as f64 / wall_s.max(1e-9),
        latency_ms: percentiles(all),
        endpoints: timings
            .by_endpoint
            .into_iter()
            .map(|(k, v)| (k, percentiles(v)))
            .collect(),
        errors_by_status: timings.errors,
        verified: None,
        verification: None,
    }
}

/// A value as text for error messages.
pub(crate) fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 200 {
        format!("{}…", &s[..200])
    } else {
        s
    }
}
