//! `rili pretrain --study blocks`: pretrains a study's two robots on simulated humans before
//! the first participant, with a progress bar, so that `serve` opens the study at once.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::agents::Method;
use crate::db::study;
use crate::study::Game;
use crate::web::server::{self, ServerOptions};

/// Options of `rili pretrain`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// The study whose robots to pretrain (the blocks study is the one the paper pretrains).
    #[arg(long, default_value = "blocks")]
    pub study: String,
    /// The data directory `serve` uses.
    #[arg(long, env = "RILI_DATA_DIR", default_value = "./rili-data")]
    pub data_dir: PathBuf,
    /// Simulated-human interactions per robot.
    #[arg(long, default_value_t = 10_000, value_parser = clap::value_parser!(u64).range(1..))]
    pub pretrain_interactions: u64,
    /// Seed of the agents.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The robots' hyper-parameters when this creates the data directory's studies (as for
    /// `serve`); a study created with another preset is refused.
    #[arg(long, value_enum)]
    pub preset: Option<crate::agents::Preset>,
}

/// Pretrains both robots at once (one core each) and saves their checkpoints.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let serve = crate::cli::serve::Opts {
        addr: "127.0.0.1:0".parse().expect("a valid address"),
        data_dir: opts.data_dir.clone(),
        tag_interactions: 100,
        blocks_interactions: 30,
        practice_interactions: 3,
        pretrain_interactions: opts.pretrain_interactions,
        seed: opts.seed,
        save_every_s: 60,
        admin_token: None,
        learning: Default::default(),
        preset: opts.preset,
    };
    let server_opts: ServerOptions = serve.server_options();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let pool = server::open(&server_opts).await?;
        let Some(s) = study::by_slug(&pool, &opts.study).await? else {
            bail!("--study {}: no such study in {}", opts.study, opts.data_dir.display());
        };
        if s.game != Game::Blocks {
            bail!("--study {}: only blocks studies are pretrained (tag robots learn from scratch)", s.slug);
        }
        for m in crate::study::ROBOTS {
            let ckpt = crate::db::DataDir::new(&opts.data_dir).checkpoint(&s.slug, m);
            if ckpt.exists() {
                bail!("{} exists: the {m} robot of {} is trained already (remove it to pretrain again)", ckpt.display(), s.slug);
            }
        }
        let started = std::time::Instant::now();
        let bars = MultiProgress::new();
        let style = ProgressStyle::with_template("{prefix:>12} [{elapsed_precise}] {wide_bar} {pos}/{len} ETA {eta}")
            .expect("valid template");
        // Without a terminal (a log file, nohup) the bars are hidden: a line each tenth instead.
        let lines = !std::io::stderr().is_terminal();
        let mut learners = Vec::new();
        for m in crate::study::ROBOTS {
            let bar = bars.add(ProgressBar::new(opts.pretrain_interactions).with_style(style.clone()));
            bar.set_prefix(format!("robot {}", if m == Method::Rili { 'A' } else { 'B' }));
            learners.push((server::start_learner(&pool, &server_opts, &s, m).await?, bar, m, None, 0));
        }
        loop {
            for (l, bar, m, finished, tenths) in &mut learners {
                let st = l.status();
                if let Some(e) = st.error {
                    bail!("pretraining the {m} robot failed: {e}");
                }
                if let Some((done, of)) = st.pretraining {
                    bar.set_position(done);
                    let tenth = done * 10 / of.max(1);
                    if lines && tenth > *tenths {
                        *tenths = tenth;
                        eprintln!("{}", super::progress_line(*m, done, of, 0, started.elapsed()));
                    }
                }
                // Done once ready and caught up with the updates scheduled for the last
                // interactions, so that the checkpoint holds the whole schedule.
                if st.ready && st.updates >= st.target_updates && finished.is_none() {
                    *finished = Some(started.elapsed());
                }
            }
            if learners.iter().all(|(_, _, _, finished, _)| finished.is_some()) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
        for (l, bar, m, finished, _) in learners {
            bar.finish_and_clear();
            let handle = l.clone();
            tokio::task::spawn_blocking(move || l.shutdown()).await?.context("saving the agent")?;
            println!(
                "{m}: pretrained on {} interactions, {} updates, {:.1} min",
                opts.pretrain_interactions,
                handle.status().updates,
                finished.unwrap_or_default().as_secs_f64() / 60.0
            );
        }
        Ok(())
    })
}
