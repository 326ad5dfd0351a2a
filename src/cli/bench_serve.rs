//! `rili bench serve`: latency and throughput of the study server with learning running.

use std::time::{Duration, Instant};

use anyhow::{Context, ensure};
use serde::Serialize;
use serde_json::{Value, json};

use crate::agents::{AgentConfig, Interaction, Method, Mode};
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
    /// Interactions stored during the run.
    pub interactions_stored: u64,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
    /// Interactions stored per second.
    pub interactions_per_s: f64,
    /// In-process planning of one RILI interaction (latent + 10 actions), ms.
    pub plan_ms: Latency,
    /// `GET` of the state, which makes and stores the next plan, ms.
    pub state_ms: Latency,
    /// `POST` of a choice, which scores and stores the interaction, ms.
    pub choice_ms: Latency,
    /// RILI's updates done by the end, and what the schedule asked for.
    pub rili_updates: (u64, u64),
}

async fn call(client: &reqwest::Client, req: reqwest::RequestBuilder) -> anyhow::Result<Value> {
    let _ = client;
    let res = req.send().await?;
    let status = res.status();
    let body: Value = res.json().await?;
    ensure!(status.is_success(), "{status}: {body}");
    Ok(body)
}

async fn participant(base: String, interactions: i64) -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
    let client = reqwest::Client::new();
    let v = call(
        &client,
        client
            .post(format!("{base}/api/studies/tag/participants"))
            .json(&json!({"bot": true})),
    )
    .await?;
    let code = v["participant"].as_str().context("a code")?.to_string();
    let token = v["token"].as_str().context("a token")?.to_string();
    let post = |what: &str, body: Value| {
        client
            .post(format!("{base}/api/participants/{code}/{what}"))
            .bearer_auth(&token)
            .json(&body)
    };
    call(&client, post("consent", json!({"agree": true}))).await?;
    call(&client, post("practice/skip", json!({}))).await?;
    let (mut state_ms, mut choice_ms) = (Vec::new(), Vec::new());
    let mut theta = 1.0f64;
    for block in 1..=2 {
        for k in 1..=interactions {
            let t = Instant::now();
            call(
                &client,
                client
                    .get(format!("{base}/api/participants/{code}"))
                    .bearer_auth(&token),
            )
            .await?;
            state_ms.push(t.elapsed().as_secs_f64() * 1e3);
            theta += 0.4;
            let t = Instant::now();
            call(
                &client,
                post(
                    "choices",
                    json!({"block": block, "interaction": k, "theta": theta}),
                ),
            )
            .await?;
            choice_ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        if block == 1 {
            call(&client, post("continue", json!({}))).await?;
        }
    }
    Ok((state_ms, choice_ms))
}

/// Times planning in-process, then runs `participants` bots through a fresh tag study.
pub async fn run(participants: u64, interactions: i64) -> anyhow::Result<ServeReport> {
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
        max_step: crate::web::service::DEFAULT_MAX_STEP,
        seed: 0,
        save_every: Duration::from_secs(60),
        agent_config: AgentConfig::new(),
        admin_token: Some("bench-admin-token-0000".to_string()),
    };
    let running = server::start(opts).await?;
    let base = format!("http://{}", running.addr);
    let started = Instant::now();
    let tasks: Vec<_> = (0..participants)
        .map(|_| tokio::spawn(participant(base.clone(), interactions)))
        .collect();
    let (mut state_ms, mut choice_ms) = (Vec::new(), Vec::new());
    for t in tasks {
        let (s, c) = t.await??;
        state_ms.extend(s);
        choice_ms.extend(c);
    }
    let wall_s = started.elapsed().as_secs_f64();
    let stored = choice_ms.len() as u64;
    let tag = crate::db::study::by_slug(&running.state.pool, "tag")
        .await?
        .context("the tag study")?;
    let status = running
        .state
        .learner(tag.id, Method::Rili)
        .context("a RILI learner")?
        .status();
    running.shutdown().await?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(ServeReport {
        participants,
        interactions_stored: stored,
        wall_s,
        interactions_per_s: stored as f64 / wall_s,
        plan_ms,
        state_ms: latency(state_ms),
        choice_ms: latency(choice_ms),
        rili_updates: (status.updates, status.target_updates),
    })
}
