//! `rili export`: a study's data as files an analysis can read, from the server's data directory.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use sqlx::SqlitePool;

use crate::db::export::{self, Format};
use crate::db::study::{self, StudyRow};
use crate::web::server;

/// Options of `rili export`.
#[derive(Debug, clap::Args)]
pub struct Opts {
    /// The server's data directory (holding rili.db).
    #[arg(long)]
    pub data_dir: PathBuf,
    /// The study's slug (as in `/s/{study}`).
    #[arg(long)]
    pub study: String,
    /// csv (with a header row) or json (JSON Lines, one object a line).
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Directory to write the four files into (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Include simulated participants (left out by default).
    #[arg(long)]
    pub include_bots: bool,
}

/// Writes `interactions`, `participants`, `participants_external` and `paired`.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let (pool, study) = open_study(&opts.data_dir, &opts.study).await?;
        std::fs::create_dir_all(&opts.out).with_context(|| {
            format!("--out {}: cannot create the directory", opts.out.display())
        })?;
        // One read transaction: the four files are one snapshot even while the server writes.
        let mut tx = pool.begin().await?;
        let ext = opts.format.extension();
        let (fmt, bots) = (opts.format, opts.include_bots);
        for name in [
            "interactions",
            "participants",
            "participants_external",
            "paired",
        ] {
            let path = opts.out.join(format!("{name}.{ext}"));
            let file = File::create(&path)
                .with_context(|| format!("--out: cannot write {}", path.display()))?;
            let out = BufWriter::new(file);
            let db = &mut *tx;
            let rows = match name {
                "interactions" => export::interactions(db, &study, bots, fmt, out).await,
                "participants" => export::participants(db, &study, bots, fmt, out).await,
                "participants_external" => {
                    export::participants_external(db, &study, bots, fmt, out).await
                }
                _ => export::paired(db, &study, bots, fmt, out).await,
            }
            .with_context(|| format!("writing {}", path.display()))?;
            println!("{}: {rows} rows", path.display());
        }
        tx.rollback().await?;
        pool.close().await;
        Ok(())
    })
}

/// Opens the database of a data directory (never creating one) and finds a study in it.
pub async fn open_study(data_dir: &Path, slug: &str) -> anyhow::Result<(SqlitePool, StudyRow)> {
    let path = server::database_path(data_dir);
    if !path.is_file() {
        bail!(
            "--data-dir {}: no database there ({} does not exist; `rili serve --data-dir {}` \
             creates it)",
            data_dir.display(),
            path.display(),
            data_dir.display()
        );
    }
    let pool = crate::db::connect(&path).await?;
    match study::by_slug(&pool, slug).await? {
        Some(s) => Ok((pool, s)),
        None => {
            let slugs: Vec<String> = study::all(&pool)
                .await?
                .into_iter()
                .map(|s| s.slug)
                .collect();
            pool.close().await;
            bail!(
                "--study {slug:?}: no such study in {} (it has: {})",
                path.display(),
                slugs.join(", ")
            )
        }
    }
}
