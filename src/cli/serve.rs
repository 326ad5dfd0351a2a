//! `rili serve`: the study server on an embedded SQLite file.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use crate::agents::{AgentConfig, Preset};
use crate::study::learner::LearningMode;
use crate::web::server::{self, ServerOptions};

/// Options of `rili serve`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// Address to listen on (port 0 picks a free port).
    #[arg(long, env = "RILI_ADDR", default_value = "127.0.0.1:3000")]
    pub addr: SocketAddr,
    /// Directory holding the SQLite file (rili.db) and the agents' checkpoints (agents/).
    #[arg(long, env = "RILI_DATA_DIR", default_value = "./rili-data")]
    pub data_dir: PathBuf,
    /// Interactions per robot in the tag study created at first start.
    ///
    /// The paper's people played about 680 per robot; 100 keeps one session near 15 minutes.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(i64).range(1..=5000))]
    pub tag_interactions: i64,
    /// Interactions per robot in the blocks study created at first start (the paper: 30).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(i64).range(1..=5000))]
    pub blocks_interactions: i64,
    /// Practice interactions against the scripted robot in the studies created at first start.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(i64).range(0..=50))]
    pub practice_interactions: i64,
    /// Simulated-human interactions each blocks robot is pretrained on before the study opens.
    #[arg(long, default_value_t = 10_000)]
    pub pretrain_interactions: u64,
    /// Seed of the agents and of the plans.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Seconds between checkpoints while the agents learn.
    #[arg(long, default_value_t = 60)]
    pub save_every_s: u64,
    /// The experimenter's token for /api/admin (at least 16 characters); without it one is
    /// generated at first start into DATA_DIR/admin-token (mode 0600) and printed once.
    #[arg(long, env = "RILI_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// How the robots learn: `background` (behind the requests; never waits) or `lockstep`
    /// (before each plan a robot has done every update its schedule asks for).
    #[arg(long, value_enum, default_value_t = LearningMode::Background)]
    pub learning: LearningMode,
    /// The robots' hyper-parameters in the studies created at first start: `paper` (the
    /// default) or `fast` (docs/fast.md). A later start with another preset is refused.
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
}

impl Opts {
    /// The server options these flags describe.
    pub fn server_options(&self) -> ServerOptions {
        ServerOptions {
            addr: self.addr,
            data_dir: self.data_dir.clone(),
            tag_interactions: self.tag_interactions,
            blocks_interactions: self.blocks_interactions,
            practice_interactions: self.practice_interactions,
            pretrain_interactions: self.pretrain_interactions,
            max_step: crate::participation::DEFAULT_MAX_STEP,
            seed: self.seed,
            save_every: Duration::from_secs(self.save_every_s.max(1)),
            agent_config: AgentConfig::new(),
            preset: self.preset,
            admin_token: self.admin_token.clone(),
            learning: self.learning,
        }
    }
}

/// Serves until Ctrl-C or SIGTERM, then finishes in-flight requests and saves the agents.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let running = server::start(opts.server_options()).await?;
        let base = format!("http://{}", running.addr);
        println!("rili is serving {base}");
        println!("  tag study:    {base}/s/tag");
        println!("  blocks study: {base}/s/blocks");
        println!(
            "  data:         {}",
            crate::db::DataDir::new(&opts.data_dir).database().display()
        );
        if let Some(token) = &running.new_admin_token {
            println!(
                "  admin token:  {token}  (shown once; kept in {})",
                crate::db::DataDir::new(&opts.data_dir)
                    .admin_token()
                    .display()
            );
        }
        shutdown_signal().await;
        tracing::info!("shutting down: finishing requests and saving the agents");
        running.shutdown().await
    })
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
}
