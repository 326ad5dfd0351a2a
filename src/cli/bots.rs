//! `rili bots`: simulated participants against a running server, with a report.

use std::path::PathBuf;
use std::time::Duration;

use crate::bots::policy::Policy;
use crate::bots::{self, BotConfig, Fault};

/// Options of `rili bots`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// The server, e.g. http://127.0.0.1:3000.
    #[arg(long)]
    pub url: String,
    /// The study's slug.
    #[arg(long)]
    pub study: String,
    /// Bots to run (at least 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub participants: u64,
    /// Bots playing at once.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u64).range(1..=1024))]
    pub concurrency: u64,
    /// Their rule: circle1-4, circle-n, new1-4 (tag); competitive, collaborative, independent,
    /// ends-inward, random, noisy-NAME (blocks); mixed (one per bot).
    #[arg(long, default_value = "mixed", value_parser = Policy::parse)]
    pub policy: Policy,
    /// Seed of the bots' choices.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Thinking time before each choice, as A..B milliseconds.
    #[arg(long, default_value = "0..0", value_parser = parse_range)]
    pub think_ms: (u64, u64),
    /// Faults, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub faults: Vec<Fault>,
    /// Seconds to keep retrying while the server is unreachable.
    #[arg(long, default_value_t = 60)]
    pub retry_s: u64,
    /// The admin token, to verify what was stored through the server's export.
    #[arg(long, env = "RILI_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// The server's data directory, to verify what was stored (same machine; used when no
    /// admin token is given).
    #[arg(long)]
    pub data_dir: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub(crate) fn parse_range(s: &str) -> Result<(u64, u64), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("{s:?} is not A..B"))?;
    let a: u64 = a
        .trim()
        .parse()
        .map_err(|_| format!("{a:?} is not a number of ms"))?;
    let b: u64 = b
        .trim()
        .parse()
        .map_err(|_| format!("{b:?} is not a number of ms"))?;
    if a > b {
        return Err(format!("{a} is more than {b}"));
    }
    Ok((a, b))
}

/// Runs the bots, prints the report, and fails when verification fails.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let config = BotConfig {
        url: opts.url.clone(),
        study: opts.study.clone(),
        participants: opts.participants,
        concurrency: opts.concurrency,
        policy: opts.policy.clone(),
        seed: opts.seed,
        think_ms: opts.think_ms,
        faults: opts.faults.clone(),
        retry_for: Duration::from_secs(opts.retry_s),
        reload_every: 3,
        progress: None,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let report = runtime.block_on(async {
        let (outcomes, timings, wall) = bots::run(&config).await?;
        let mut report = bots::report(&config, &outcomes, timings, wall);
        let v = match (&opts.admin_token, &opts.data_dir) {
            (Some(token), _) => {
                Some(bots::verify::against_export(&opts.url, &opts.study, token, &outcomes).await?)
            }
            (None, Some(dir)) => Some(bots::verify::against_database(dir, &outcomes).await?),
            (None, None) => None,
        };
        if let Some(v) = v {
            report.verified = Some(v.ok());
            report.verification = Some(v);
        }
        anyhow::Ok(report)
    })?;
    if opts.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "bots: {} started, {} finished, {} abandoned, {} failed",
            report.participants,
            report.participants_finished,
            report.participants_abandoned,
            report.participants_failed
        );
        for f in &report.failures {
            println!("  failure: {f}");
        }
        println!(
            "interactions acknowledged: {} in {:.1} s ({:.1}/s)",
            report.interactions_acknowledged, report.wall_s, report.throughput_per_s
        );
        for (e, p) in &report.endpoints {
            println!(
                "  {e:<14} n={:<6} p50 {:.1} ms  p95 {:.1}  p99 {:.1}  max {:.1}",
                p.count, p.p50, p.p95, p.p99, p.max
            );
        }
        for (s, n) in &report.errors_by_status {
            println!("  errors {s}: {n}");
        }
        match (&report.verified, &report.verification) {
            (Some(ok), Some(v)) => println!(
                "verified: {ok} ({} of {} acknowledged found, {} missing, {} unacknowledged, {} duplicates)",
                v.found,
                v.acknowledged,
                v.missing.len(),
                v.unacknowledged.len(),
                v.duplicates
            ),
            _ => println!("verified: not checked (give --admin-token or --data-dir)"),
        }
    }
    anyhow::ensure!(
        report.verified != Some(false),
        "verification failed: the database does not hold exactly what was acknowledged"
    );
    anyhow::ensure!(
        report.participants_failed == 0,
        "{} bots failed",
        report.participants_failed
    );
    Ok(())
}
