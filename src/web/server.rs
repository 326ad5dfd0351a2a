//! Starting and stopping the study server: database, default studies, learners, listener.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};
use std::time::Duration;

use anyhow::Context;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

use super::{AppState, StudyAgents, WebConfig, app};
use crate::agents::{AgentConfig, Method};
use crate::db::{self, interaction, study};
use crate::study::Game;
use crate::study::learner::{Learner, LearnerOptions};

/// The consent text of the default studies (an experimenter replaces it per study).
pub const DEFAULT_CONSENT: &str = "This is a research study about robots that learn while people \
play with them. You will play a short game against two robots. We record your choices and the \
robots' moves, and nothing that identifies you beyond the id you arrived with. Taking part is \
voluntary and you may stop at any time.";

/// How the server starts.
#[derive(Clone, Debug)]
pub struct ServerOptions {
    /// Where to listen (port 0: any free port).
    pub addr: SocketAddr,
    /// The data directory: `rili.db` and `agents/`.
    pub data_dir: PathBuf,
    /// Interactions per method of the default tag study.
    pub tag_interactions: i64,
    /// Interactions per method of the default blocks study.
    pub blocks_interactions: i64,
    /// Practice interactions of the default studies.
    pub practice_interactions: i64,
    /// Simulated-human interactions each blocks agent is pretrained on.
    pub pretrain_interactions: u64,
    /// Tag: the longest move, radians.
    pub max_step: f32,
    /// Seed of the agents and the plans.
    pub seed: u64,
    /// How often the learners save a checkpoint while learning.
    pub save_every: Duration,
    /// Hyper-parameters of new agents.
    pub agent_config: AgentConfig,
}

/// A running server.
pub struct RunningServer {
    /// The address it listens on.
    pub addr: SocketAddr,
    /// The handlers' state (for tests and the CLI).
    pub state: AppState,
    stop: oneshot::Sender<()>,
    serving: JoinHandle<std::io::Result<()>>,
}

/// The SQLite file inside a data directory.
pub fn database_path(data_dir: &Path) -> PathBuf {
    data_dir.join("rili.db")
}

/// Opens the database and creates the default studies on first start.
pub async fn open(opts: &ServerOptions) -> anyhow::Result<sqlx::SqlitePool> {
    std::fs::create_dir_all(opts.data_dir.join("agents")).with_context(|| {
        format!(
            "--data-dir {}: cannot create the directory",
            opts.data_dir.display()
        )
    })?;
    let pool = db::connect(&database_path(&opts.data_dir)).await?;
    for (slug, game, n) in [
        ("tag", "tag", opts.tag_interactions),
        ("blocks", "blocks", opts.blocks_interactions),
    ] {
        let new = study::NewStudy {
            slug,
            game,
            interactions_per_method: n,
            practice_interactions: opts.practice_interactions,
            consent_text: DEFAULT_CONSENT,
            completion_url: None,
        };
        if study::insert_if_absent(&pool, &new, db::now_ms()).await? {
            tracing::info!("created the {slug} study ({n} interactions per method)");
        }
    }
    Ok(pool)
}

/// Starts one learner of a study from its checkpoint (or pretraining) and the stored
/// interactions of its method.
pub async fn start_learner(
    pool: &sqlx::SqlitePool,
    opts: &ServerOptions,
    s: &study::StudyRow,
    method: Method,
) -> anyhow::Result<Learner> {
    let game: Game = s.game.parse().map_err(anyhow::Error::msg)?;
    let rows = interaction::for_replay(pool, s.id, method.name()).await?;
    let mut history = Vec::with_capacity(rows.len());
    for (participant, states, actions, rewards) in rows {
        let parse = |x: &str| serde_json::from_str::<Vec<f32>>(x);
        let i = Game::interaction(&parse(&states)?, &parse(&actions)?, &parse(&rewards)?);
        history.push((participant as u64, i));
    }
    let stem = agent_stem(&opts.data_dir, &s.slug, method);
    Ok(Learner::start(LearnerOptions {
        method,
        game,
        checkpoint: stem.with_extension("ckpt"),
        pretraining_memory: stem.with_extension("pretraining.mem"),
        pretrain_interactions: if game == Game::Blocks {
            opts.pretrain_interactions
        } else {
            0
        },
        seed: opts.seed.wrapping_add(s.id as u64),
        history,
        save_every: opts.save_every,
        config: opts.agent_config.clone(),
    }))
}

/// `DATA_DIR/agents/{study}-{method}`: the stem of an agent's files.
pub fn agent_stem(data_dir: &Path, study: &str, method: Method) -> PathBuf {
    data_dir
        .join("agents")
        .join(format!("{study}-{}", method.name()))
}

/// Starts the two learners of every study.
pub async fn start_learners(
    pool: &sqlx::SqlitePool,
    opts: &ServerOptions,
) -> anyhow::Result<HashMap<i64, StudyAgents>> {
    let mut out = HashMap::new();
    for s in study::all(pool).await? {
        let rili = start_learner(pool, opts, &s, Method::Rili).await?;
        let lili = start_learner(pool, opts, &s, Method::Lili).await?;
        out.insert(s.id, StudyAgents { rili, lili });
    }
    Ok(out)
}

/// Opens everything and starts serving.
pub async fn start(opts: ServerOptions) -> anyhow::Result<RunningServer> {
    let pool = open(&opts).await?;
    let agents = start_learners(&pool, &opts).await?;
    // Robots without pretraining load in moments: serve once they can plan, so the first
    // participants do not meet a "still training" message. Pretraining goes on meanwhile.
    for a in agents.values() {
        for l in [&a.rili, &a.lili] {
            while !l.status().ready
                && l.status().pretraining.is_none()
                && l.status().error.is_none()
            {
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
    }
    let state = AppState {
        pool,
        agents: Arc::new(RwLock::new(agents)),
        config: Arc::new(WebConfig {
            max_step: opts.max_step,
            seed: opts.seed,
        }),
    };
    let listener = TcpListener::bind(opts.addr)
        .await
        .with_context(|| format!("--addr {}: cannot listen there", opts.addr))?;
    let addr = listener.local_addr()?;
    let (stop, stopped) = oneshot::channel::<()>();
    let router = app(state.clone());
    let serving = tokio::spawn(async move {
        axum::serve(listener, router)
            .with_graceful_shutdown(async {
                let _ = stopped.await;
            })
            .await
    });
    Ok(RunningServer {
        addr,
        state,
        stop,
        serving,
    })
}

impl RunningServer {
    /// Stops taking requests, finishes those in flight, then saves every agent.
    pub async fn shutdown(self) -> anyhow::Result<()> {
        let _ = self.stop.send(());
        self.serving.await??;
        let learners: Vec<Learner> = {
            let agents = self.state.agents.read().expect("agents lock");
            agents
                .values()
                .flat_map(|a| [a.rili.clone(), a.lili.clone()])
                .collect()
        };
        tokio::task::spawn_blocking(move || -> anyhow::Result<()> {
            for l in learners {
                l.shutdown()?;
            }
            Ok(())
        })
        .await??;
        self.state.pool.close().await;
        Ok(())
    }
}
