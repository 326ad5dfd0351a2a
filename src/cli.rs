//! The command line: one module per subcommand, each with `Opts` and `run(opts)`.

pub mod analyze;
pub mod bench;
pub mod bench_serve;
pub mod bots;
pub mod dryrun;
pub mod experiment;
pub mod export;
pub mod pretrain;
pub mod serve;
pub mod simulate;
pub mod stats;

use clap::{Parser, Subcommand};

/// rili: human-robot co-adaptation studies built on RILI (Parekh & Losey).
#[derive(Debug, Parser)]
#[command(name = "rili", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the study server (tag and blocks studies in the browser).
    Serve(serve::Opts),
    /// Run one method in one environment and write its interactions and summary.
    Simulate(simulate::Opts),
    /// The paper's simulations as plans of runs: list, run, report, or a Slurm job array.
    Experiment(experiment::Opts),
    /// Pretrain a study's robots on simulated humans before the first participant.
    Pretrain(pretrain::Opts),
    /// Run simulated participants against a server, with a report.
    Bots(bots::Opts),
    /// One of the paper's user studies played by simulated people, end to end, with figures.
    Dryrun(dryrun::Opts),
    /// Time the learning update.
    Bench(bench::Opts),
    /// Statistics for experimenters who bring their own data.
    Stats(stats::Opts),
    /// Export a study's interactions, participants and paired measures as CSV or JSON Lines.
    Export(export::Opts),
    /// The Wilcoxon analysis of a study, RILI against LILI, for each of its measures.
    Analyze(analyze::Opts),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Serve(opts) => serve::run(opts),
        Command::Simulate(opts) => simulate::run(opts),
        Command::Experiment(opts) => experiment::run(opts),
        Command::Bench(opts) => bench::run(opts),
        Command::Bots(opts) => bots::run(opts),
        Command::Dryrun(opts) => dryrun::run(opts),
        Command::Pretrain(opts) => pretrain::run(opts),
        Command::Stats(opts) => stats::run(opts),
        Command::Export(opts) => export::run(opts),
        Command::Analyze(opts) => analyze::run(opts),
    }
}

/// Parses a probability in [0, 1] (for `--switch` and similar flags).
pub fn probability(s: &str) -> Result<f64, String> {
    let p: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if (0.0..=1.0).contains(&p) {
        Ok(p)
    } else {
        Err(format!("{p} is outside [0, 1]"))
    }
}

/// Progress of long work as a line of text for logs: `rili: 2500/10000 interactions (25%), 9.5
/// min, about 28.5 min to go`. `resumed_at` is what was done before this start (0 for new
/// work): the minutes and the estimate count only what this start has done.
pub fn progress_line(
    label: impl std::fmt::Display,
    done: u64,
    of: u64,
    resumed_at: u64,
    elapsed: std::time::Duration,
) -> String {
    let minutes = elapsed.as_secs_f64() / 60.0;
    let here = done.saturating_sub(resumed_at);
    let left = if done >= of {
        ", done".to_string()
    } else if here == 0 {
        String::new()
    } else {
        let to_go = minutes * (of - done) as f64 / here as f64;
        format!(", about {to_go:.1} min to go")
    };
    format!(
        "{label}: {done}/{of} interactions ({}%), {minutes:.1} min{left}",
        done * 100 / of.max(1)
    )
}

/// Threads one learning agent may use (1 or 2): the default is 2 when the machine has a
/// spare core. See [`crate::agents::Agent::set_two_threads`].
pub fn default_threads() -> u8 {
    if std::thread::available_parallelism().map_or(1, |n| n.get()) >= 2 {
        2
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_progress_line_says_how_far_and_how_long_to_go() {
        let line = progress_line("rili", 2500, 10_000, 0, Duration::from_secs(570));
        assert_eq!(
            line,
            "rili: 2500/10000 interactions (25%), 9.5 min, about 28.5 min to go"
        );
        let line = progress_line("lili", 60, 60, 0, Duration::from_secs(6));
        assert_eq!(line, "lili: 60/60 interactions (100%), 0.1 min, done");
        // Resumed at 2000: 500 done in 9.5 minutes, 7500 to go.
        let line = progress_line("rili", 2500, 10_000, 2000, Duration::from_secs(570));
        assert_eq!(
            line,
            "rili: 2500/10000 interactions (25%), 9.5 min, about 142.5 min to go"
        );
    }
}
