//! `rili export`: a study's data as files an analysis can read, from the server's data directory.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use sqlx::SqlitePool;

use crate::db::export::{self, Format};
use crate::db::study::{self, StudyRow};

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
    /// Directory to write the files into (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Include simulated participants (left out by default).
    #[arg(long)]
    pub include_bots: bool,
}

/// Writes `interactions`, `participants`, `participants_external`, `paired` and `study.json`.
pub fn run(opts: Opts) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let (pool, study) = open_study(&opts.data_dir, &opts.study).await?;
        let written = write_all(
            &pool,
            &study,
            &opts.data_dir,
            &opts.out,
            opts.format,
            opts.include_bots,
        )
        .await;
        pool.close().await;
        for (path, rows) in written? {
            match rows {
                Some(rows) => println!("{}: {rows} rows", path.display()),
                None => println!("{}: the study and its robots", path.display()),
            }
        }
        Ok(())
    })
}

/// The four exports of `study` into the directory `out` (created if needed), from one read
/// transaction so that they are one snapshot even while the server writes, and `study.json`
/// (the study and what its robots' checkpoints in `data_dir` say of them); returns each file
/// with its rows (`None` for `study.json`).
pub async fn write_all(
    pool: &SqlitePool,
    study: &StudyRow,
    data_dir: &Path,
    out: &Path,
    format: Format,
    include_bots: bool,
) -> anyhow::Result<Vec<(PathBuf, Option<u64>)>> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the directory", out.display()))?;
    let mut tx = pool.begin().await?;
    let ext = format.extension();
    let mut written = Vec::new();
    for table in export::Export::ALL {
        let path = out.join(format!("{}.{ext}", table.name()));
        let file = File::create(&path)
            .with_context(|| format!("--out: cannot write {}", path.display()))?;
        let rows = table
            .write(&mut *tx, study, include_bots, format, BufWriter::new(file))
            .await
            .with_context(|| format!("writing {}", path.display()))?;
        written.push((path, Some(rows)));
    }
    tx.rollback().await?;
    let path = out.join("study.json");
    let record = serde_json::to_string_pretty(&study_record(study, data_dir)?)? + "\n";
    std::fs::write(&path, record)
        .with_context(|| format!("--out: cannot write {}", path.display()))?;
    written.push((path, None));
    Ok(written)
}

/// `study.json`: the study's row (its preset among it) and, per robot, its checkpoint's header
/// (method, updates, interactions seen, every hyper-parameter), `null` before its first save.
fn study_record(study: &StudyRow, data_dir: &Path) -> anyhow::Result<serde_json::Value> {
    let mut robots = serde_json::Map::new();
    for m in crate::study::ROBOTS {
        let path = crate::db::DataDir::new(data_dir).checkpoint(&study.slug, m);
        let header = if path.exists() {
            let h = crate::agents::Agent::read_header(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            serde_json::to_value(h)?
        } else {
            serde_json::Value::Null
        };
        robots.insert(m.name().to_string(), header);
    }
    Ok(serde_json::json!({ "study": study, "robots": robots }))
}

/// Opens the database of a data directory (never creating one) and finds a study in it.
pub async fn open_study(data_dir: &Path, slug: &str) -> anyhow::Result<(SqlitePool, StudyRow)> {
    let path = crate::db::DataDir::new(data_dir).database();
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
