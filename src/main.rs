//! The `rili` binary: parse the command line, set up logging, dispatch.

use clap::Parser;

fn main() -> anyhow::Result<()> {
    rili::tune_allocator();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    rili::cli::run(rili::cli::Cli::parse())
}
