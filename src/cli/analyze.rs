//! `rili analyze`: the Wilcoxon tests of a study's measures, RILI against LILI.

use std::path::PathBuf;

use anyhow::Context;

use crate::db::export;
use crate::stats::summary::{self, Analysis, Comparison, Descriptive};
use crate::stats::wilcoxon::{EXACT_MAX_N, format_p};

/// Options of `rili analyze`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// The server's data directory (holding rili.db).
    #[arg(long)]
    pub data_dir: PathBuf,
    /// The study's slug (as in `/s/{study}`).
    #[arg(long)]
    pub study: String,
    /// Print one JSON object instead of a report.
    #[arg(long)]
    pub json: bool,
    /// Include simulated participants (left out by default).
    #[arg(long)]
    pub include_bots: bool,
    /// Also draw the analysis's figures (the paper's measure per participant, the measure by
    /// interaction, blocks' Block Frequency) into this directory, as PNG and SVG.
    #[arg(long)]
    pub figures: Option<PathBuf>,
}

/// Prints the analysis.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let data = runtime.block_on(async {
        let (pool, study) = super::export::open_study(&opts.data_dir, &opts.study).await?;
        let mut tx = pool.begin().await?;
        let data = export::analysis_data(&mut tx, &study, opts.include_bots).await?;
        tx.rollback().await?;
        pool.close().await;
        anyhow::Ok(data)
    })?;
    let analysis = summary::analyze(&data);
    if opts.json {
        println!("{}", serde_json::to_string(&analysis)?);
    } else {
        print!("{}", report(&analysis));
    }
    if let Some(dir) = &opts.figures {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--figures {}: cannot create the directory", dir.display()))?;
        for f in summary::figures::of(&data) {
            for path in f.write(dir)? {
                eprintln!("wrote {}", path.display());
            }
        }
    }
    Ok(())
}

/// The analysis as text for people.
pub fn report(a: &Analysis) -> String {
    let bots = if a.include_bots {
        "bots included"
    } else {
        "bots left out"
    };
    let mut out = format!(
        "Study {} ({}, {} interactions per robot; {bots}): {} participants completed both robots\n",
        a.study,
        a.game.name(),
        a.interactions_per_method,
        a.completed_pairs
    );
    if let Some(note) = &a.note {
        out += &format!("{note}\n");
        return out;
    }
    if let Some(w) = &a.upper_half_window {
        out += &format!("Upper half is taken over {w}.\n");
    }
    for m in &a.measures {
        out += &format!("\n{}\n", m.name);
        for (how, c) in [
            ("per participant", &m.per_participant),
            ("per interaction", &m.per_interaction),
        ] {
            out += &format!("  paired {how}: {}\n", c.value);
            out += &comparison(c);
        }
    }
    if let Some(f) = &a.block_frequency {
        out += "\nBlock Frequency (picks of blocks 1-5 as the page numbers them, complete participants)\n";
        for (method, c) in [("RILI", &f.rili), ("LILI", &f.lili)] {
            out += &format!(
                "  {method}: participants {:?}, robot {:?}\n",
                c.participant, c.robot
            );
        }
    }
    out += &format!(
        "\nDescriptives: {}.\nTest: {}\n",
        a.descriptives, a.convention
    );
    out
}

fn comparison(c: &Comparison) -> String {
    let mut out = format!(
        "    {} pairs; RILI {}; LILI {}\n",
        c.pairs,
        descriptive(&c.rili),
        descriptive(&c.lili)
    );
    match (&c.wilcoxon, &c.note) {
        (Some(w), _) => {
            let exact = w.p_exact.map_or_else(
                || format!("n/a (ties/zeros or n > {EXACT_MAX_N})"),
                format_p,
            );
            out += &format!(
                "    n {}, W+ {}, W- {}, statistic {}, Z {:.4}, p approx {}, p exact {exact}, r {:.4}\n",
                w.n,
                w.w_plus,
                w.w_minus,
                w.statistic,
                w.z,
                format_p(w.p_approx),
                w.effect_size_r
            );
        }
        (None, note) => out += &format!("    no test: {}\n", note.as_deref().unwrap_or("n/a")),
    }
    out
}

fn descriptive(d: &Descriptive) -> String {
    match (d.mean, d.sd) {
        (Some(m), Some(sd)) => format!("{m:.4} ± {sd:.4}"),
        (Some(m), None) => format!("{m:.4}"),
        _ => "n/a".into(),
    }
}
