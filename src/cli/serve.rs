//! `rili serve`: the study server (not built yet; see the README).

use std::net::SocketAddr;
use std::path::PathBuf;

/// Options of `rili serve`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// Address to listen on.
    #[arg(long, env = "RILI_ADDR", default_value = "127.0.0.1:3000")]
    pub addr: SocketAddr,
    /// Directory holding the SQLite file and the agents' checkpoints.
    #[arg(long, env = "RILI_DATA_DIR", default_value = "./rili-data")]
    pub data_dir: PathBuf,
}

/// Refuses to run until the server exists, rather than pretending to serve.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    anyhow::bail!(
        "the study server is not built yet: `rili serve --addr {} --data-dir {}` arrives with the \
         study-server issue; `rili simulate` works today",
        opts.addr,
        opts.data_dir.display()
    )
}
