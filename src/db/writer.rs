//! The server's one writing connection, owned by a thread of its own that runs writes in the
//! order they arrive.
//!
//! SQLite lets one connection write at a time. Several writing connections wait for each
//! other in SQLite's busy handler, which sleeps 1, 2, 5, 10 ms and more between tries; one
//! connection shared through a pool is handed from request to request only when each request's
//! task next runs on a busy async worker. Here the connection never waits for a request: the
//! thread takes the next write as soon as the last one is done.

use std::future::Future;
use std::path::Path;
use std::pin::Pin;

use anyhow::Context;
use sqlx::{ConnectOptions, SqliteConnection};
use tokio::sync::{mpsc, oneshot};

/// A boxed future borrowing the connection.
pub type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

type Job = Box<dyn for<'c> FnOnce(&'c mut SqliteConnection) -> BoxFuture<'c, ()> + Send>;

/// Queued writes go here; cheap to clone.
#[derive(Clone, Debug)]
pub struct Writer {
    jobs: mpsc::UnboundedSender<Job>,
}

impl Writer {
    /// Opens the (already migrated) file at `path` for writing, on a thread of its own.
    ///
    /// The connection never checkpoints the write-ahead log itself (a checkpoint syncs the
    /// file, which every queued write would wait for): run [`super::checkpoints`] beside it.
    /// The thread ends, closing the connection, when every clone of the writer is dropped.
    pub async fn open(path: &Path) -> anyhow::Result<Writer> {
        let options = super::options(path).pragma("wal_autocheckpoint", "0");
        let (jobs, mut queue) = mpsc::unbounded_channel::<Job>();
        let (opened, is_open) = oneshot::channel();
        let what = format!("opening the database {} for writing", path.display());
        std::thread::Builder::new()
            .name("db-writer".to_string())
            .spawn(move || {
                let runtime = match tokio::runtime::Builder::new_current_thread()
                    .enable_all()
                    .build()
                {
                    Ok(r) => r,
                    Err(e) => {
                        let _ = opened.send(Err(anyhow::Error::from(e)));
                        return;
                    }
                };
                runtime.block_on(async move {
                    let mut conn = match options.connect().await {
                        Ok(c) => {
                            let _ = opened.send(Ok(()));
                            c
                        }
                        Err(e) => {
                            let _ = opened.send(Err(e.into()));
                            return;
                        }
                    };
                    while let Some(job) = queue.recv().await {
                        job(&mut conn).await;
                    }
                    let _ = sqlx::Connection::close(conn).await;
                });
            })
            .context("starting the database writer thread")?;
        is_open
            .await
            .context("the database writer thread stopped")?
            .context(what)?;
        Ok(Writer { jobs })
    }

    /// Runs `f` on the writing connection after the writes queued before it; returns its
    /// result. `f` commits what it writes (one statement commits on its own; several go in a
    /// transaction `f` begins with [`super::begin_write_on`]).
    pub async fn run<T, F>(&self, f: F) -> sqlx::Result<T>
    where
        T: Send + 'static,
        F: for<'c> FnOnce(&'c mut SqliteConnection) -> BoxFuture<'c, sqlx::Result<T>>
            + Send
            + 'static,
    {
        let (done, result) = oneshot::channel();
        let job: Job = Box::new(move |conn| {
            Box::pin(async move {
                let _ = done.send(f(conn).await);
            })
        });
        self.jobs.send(job).map_err(|_| sqlx::Error::PoolClosed)?;
        result.await.map_err(|_| sqlx::Error::PoolClosed)?
    }
}
