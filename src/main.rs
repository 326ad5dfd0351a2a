//! The `rili` binary: parse the command line, set up logging, dispatch.

use clap::Parser;
use rili::cli::{Cli, Command};

fn main() -> anyhow::Result<()> {
    rili::tune_allocator();
    let cli = Cli::parse();
    if !matches!(cli.command, Command::Serve(_)) {
        // A command whose reader has gone (`rili experiment report DIR | head -1`) ends as
        // `cat` does, by SIGPIPE, instead of panicking in `println!`. The server keeps Rust's
        // default: it writes nothing to pipes that matters, and a closed log pipe must not stop
        // a study (sockets are written with MSG_NOSIGNAL either way).
        // SAFETY: called before any thread is started; SIG_DFL is a valid disposition.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    rili::cli::run(cli)
}
