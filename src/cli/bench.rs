//! `rili bench update`: times one learning update (a representation and a SAC step).

use std::path::PathBuf;
use std::time::Instant;

use crate::rng::SeededRng;
use anyhow::ensure;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::agents::fill_memory;
use crate::agents::nets::multiply_adds;
use crate::agents::{Agent, AgentConfig, Method, Preset};
use crate::envs::{EnvConfig, EnvKind};

/// Options of `rili bench`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// What to time.
    #[command(subcommand)]
    pub what: What,
}

/// The benchmarks.
#[derive(Debug, clap::Subcommand)]
pub enum What {
    /// The learning update of one agent, on a replay memory of random interactions.
    Update {
        /// Method whose update is timed.
        #[arg(long, value_enum, default_value_t = Method::Rili)]
        method: Method,
        /// Environment whose shapes are used.
        #[arg(long, value_enum, default_value_t = EnvKind::Circle)]
        env: EnvKind,
        /// Timed updates; at least 1.
        #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
        iters: u64,
        /// Untimed updates before the timed ones, to time trained networks rather than fresh
        /// ones (long runs met slow subnormal floats after some hundreds of updates before
        /// they were flushed; docs/design.md).
        #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
        warmup: u64,
        /// Threads the update may use: 1, or 2 (each SAC step's batch in two halves side by
        /// side). Default: 2 when the machine has two cores or more.
        #[arg(long, default_value_t = super::default_threads(), value_parser = clap::value_parser!(u8).range(1..=2))]
        threads: u8,
        /// The preset of hyper-parameters of the agent timed (`paper` is the spec's).
        #[arg(long, value_enum, default_value_t = Preset::Paper)]
        preset: Preset,
        /// A JSON file of agent hyper-parameters (any subset of `AgentConfig`) over those of
        /// the preset, as `rili simulate --agent-config` reads it: the cost of an update with
        /// `critic_updates`, `critic_layer_norm` and the like.
        #[arg(long)]
        agent_config: Option<PathBuf>,
    },
    /// The study server under load: bots play tag over HTTP while the robots learn.
    Serve {
        /// Simulated participants playing at once.
        #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u64).range(1..=1000))]
        participants: u64,
        /// Interactions per robot each participant plays.
        #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(i64).range(1..=5000))]
        interactions: i64,
        /// Each bot's thinking time before a choice, as A..B milliseconds (0..0: none).
        #[arg(long, default_value = "0..0", value_parser = super::bots::parse_range)]
        think_ms: (u64, u64),
        /// Also re-read the state with a `GET` after every choice (a page does not: the
        /// choice's answer holds the next state), doubling the requests.
        #[arg(long)]
        reload: bool,
    },
}

/// What `rili bench update` prints.
#[derive(Debug, Serialize)]
pub struct UpdateReport {
    /// Method timed.
    pub method: String,
    /// Environment whose shapes were used.
    pub env: String,
    /// Timed updates.
    pub iters: u64,
    /// Untimed updates before them.
    pub warmup: u64,
    /// The preset the agent's hyper-parameters start from.
    pub preset: String,
    /// The agent's hyper-parameters where they differ from the paper's (`{}` for the paper's).
    pub config: serde_json::Map<String, serde_json::Value>,
    /// Median milliseconds per update.
    pub ms_per_update: f64,
    /// 10th and 90th percentiles, milliseconds.
    pub p10_ms: f64,
    /// 90th percentile, milliseconds.
    pub p90_ms: f64,
    /// Threads the backend computes on.
    pub threads: usize,
    /// burn's CPU backend: `ndarray+gemm` (the default: ndarray, with the dense layers'
    /// products on gemm's AVX2 kernels), `ndarray+gemm-avx512` (feature `avx512` on a CPU with
    /// AVX-512) or `flex` (feature `flex`).
    pub backend: &'static str,
    /// Whether this binary was built with optimisations.
    pub release: bool,
    /// The rate of the dense layers' matrix product (burn's with flex) on one thread, measured
    /// in the same run, in GFLOP/s: `[500, 256] × [256, 256]`, the update's largest product (the
    /// fastest of 100, after 10 warm-up). With the count of an update's products it gives
    /// `products_floor_ms`.
    pub matmul_gflops: f64,
    /// The matrix products of one timed update, in GFLOP (2 per multiply-add, counted as they
    /// run: forward and backward, both threads). `null` with the flex backend, whose layers
    /// are burn's own and not counted.
    pub products_gflop: Option<f64>,
    /// The least time an update's products could take at `matmul_gflops` on each of its
    /// threads, in milliseconds: a floor for `ms_per_update` that leaves out everything else.
    pub products_floor_ms: Option<f64>,
}

/// Runs the benchmark and prints its JSON report.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let json = match opts.what {
        What::Update {
            method,
            env,
            iters,
            warmup,
            threads,
            preset,
            agent_config,
        } => {
            let config = super::simulate::agent_config(preset, agent_config.as_deref())?;
            let report = time_update(method, env, preset, config, warmup, iters, threads == 2)?;
            serde_json::to_string(&report)?
        }
        What::Serve {
            participants,
            interactions,
            think_ms,
            reload,
        } => {
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()?;
            serde_json::to_string(&runtime.block_on(super::bench_serve::run(
                participants,
                interactions,
                think_ms,
                reload,
            ))?)?
        }
    };
    println!("{json}");
    Ok(())
}

/// Times `iters` updates of a `method` agent with the hyper-parameters `config` (`preset`'s,
/// with any overrides), whose memory holds 300 random interactions, after `warmup` untimed
/// ones, on one thread or two ([`Agent::set_two_threads`]). Long warm-ups print their progress
/// to stderr.
pub fn time_update(
    method: Method,
    env: EnvKind,
    preset: Preset,
    config: AgentConfig,
    warmup: u64,
    iters: u64,
    two_threads: bool,
) -> anyhow::Result<UpdateReport> {
    let spec = env.build(EnvConfig::default()).spec().clone();
    let differences = config.differences(&Preset::Paper.config());
    let mut agent = Agent::new(method, &spec, config);
    agent.set_two_threads(two_threads);
    let mut rng = SeededRng::seed_from_u64(0);
    fill_memory(&mut agent, env, 300, &mut rng);
    ensure!(
        agent.ready(),
        "the agent is not ready to learn after 300 interactions"
    );
    let started = Instant::now();
    for done in 1..=warmup {
        agent.update(&mut rng);
        if warmup >= 1000 && done % (warmup / 10) == 0 {
            eprintln!(
                "rili: warm-up {done}/{warmup} updates, {:.1} s",
                started.elapsed().as_secs_f64()
            );
        }
    }
    let counted = multiply_adds();
    let mut ms: Vec<f64> = (0..iters)
        .map(|_| {
            let t = Instant::now();
            agent.update(&mut rng);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let products_gflop = (!cfg!(feature = "flex"))
        .then(|| 2.0 * (multiply_adds() - counted) as f64 / iters as f64 / 1e9);
    ms.sort_by(f64::total_cmp);
    let matmul_gflops = matmul_gflops();
    let threads = threads(two_threads);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Ok(UpdateReport {
        method: method.name().to_string(),
        env: env.name().to_string(),
        iters,
        warmup,
        preset: preset.name().to_string(),
        config: differences,
        ms_per_update: at(0.5),
        p10_ms: at(0.1),
        p90_ms: at(0.9),
        threads,
        backend: backend(),
        release: !cfg!(debug_assertions),
        matmul_gflops,
        products_gflop,
        products_floor_ms: products_gflop.map(|g| g / (matmul_gflops * threads as f64) * 1e3),
    })
}

/// See [`UpdateReport::matmul_gflops`]: the dense layers' own product
/// ([`crate::agents::dense::mat_mul`]), or burn's with the flex backend.
fn matmul_gflops() -> f64 {
    let (m, k, n) = (500, 256, 256);
    let mut rng = SeededRng::seed_from_u64(0);
    let mut values =
        |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-1.0f32..1.0)).collect() };
    let (a, b) = (values(m * k), values(k * n));
    let time = |mut product: Box<dyn FnMut() + '_>| {
        (0..110)
            .map(|_| {
                let t = Instant::now();
                product();
                t.elapsed().as_secs_f64()
            })
            .skip(10)
            .fold(f64::INFINITY, f64::min)
    };
    #[cfg(not(feature = "flex"))]
    let fastest = {
        let a = ndarray::Array2::from_shape_vec((m, k), a).expect("m × k values");
        let b = ndarray::Array2::from_shape_vec((k, n), b).expect("k × n values");
        let mut c = ndarray::Array2::zeros((m, n));
        time(Box::new(|| {
            crate::agents::dense::mat_mul(1.0, &a.view(), &b.view(), 0.0, &mut c);
            std::hint::black_box(&c);
        }))
    };
    #[cfg(feature = "flex")]
    let fastest = {
        use burn::prelude::{Tensor, TensorData};
        let device = crate::agents::nets::cpu_device().inner();
        let a = Tensor::<2>::from_data(TensorData::new(a, [m, k]), &device);
        let b = Tensor::<2>::from_data(TensorData::new(b, [k, n]), &device);
        // Reading the product back waits for it, whatever the backend.
        time(Box::new(|| {
            let _ = a.clone().matmul(b.clone()).into_data();
        }))
    };
    2.0 * (m * k * n) as f64 / fastest / 1e9
}

/// Threads an update uses: two with its batches' halves side by side, else one (the backend's
/// products run on the calling thread).
fn threads(two_threads: bool) -> usize {
    if two_threads { 2 } else { 1 }
}

/// The backend's name in the report.
#[cfg(feature = "flex")]
fn backend() -> &'static str {
    "flex"
}

/// The backend's name in the report, with the dense layer's kernels.
#[cfg(not(feature = "flex"))]
fn backend() -> &'static str {
    if crate::agents::dense::avx512_kernels() {
        "ndarray+gemm-avx512"
    } else {
        "ndarray+gemm"
    }
}
