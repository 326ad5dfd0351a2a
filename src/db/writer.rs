//! The server's one writing connection, owned by a thread of its own that runs the queued
//! writes and stores the interactions and plans waiting at once in one statement each.
//!
//! SQLite lets one connection write at a time. Several writing connections wait for each
//! other in SQLite's busy handler, which sleeps 1, 2, 5, 10 ms and more between tries; one
//! connection shared through a pool is handed from request to request only when each request's
//! task next runs on a busy async worker. Here the connection never waits for a request: the
//! thread takes what is queued as soon as the last write is done. Writes queued together were
//! asked for concurrently (each request waits for its own), so any order among them is one
//! the requests could have met anyway.

use std::collections::{HashMap, HashSet};
use std::future::Future;
use std::path::Path;
use std::pin::Pin;

use anyhow::Context;
use sqlx::{ConnectOptions, SqliteConnection};
use tokio::sync::{mpsc, oneshot};

use super::interaction::{self, InteractionRow};
use super::plan::{self, PlanRow};

/// A boxed future borrowing the connection.
pub type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

type Run = Box<dyn for<'c> FnOnce(&'c mut SqliteConnection) -> BoxFuture<'c, ()> + Send>;

/// The most interactions (or plans) stored in one statement.
const MAX_BATCH: usize = 64;

/// The most writes waiting at once. Past it a write is refused at once with
/// `sqlx::Error::PoolTimedOut` (the server answers 503 with `Retry-After`) instead of waiting
/// in a queue that grows with the load: sixteen full batches, some hundreds of milliseconds.
pub const QUEUE_CAPACITY: usize = 16 * MAX_BATCH;

enum Job {
    Interaction(InteractionRow, oneshot::Sender<sqlx::Result<bool>>),
    Plan(PlanRow, oneshot::Sender<sqlx::Result<PlanRow>>),
    Run(Run),
    Close(oneshot::Sender<()>),
}

/// Queued writes go here; cheap to clone.
#[derive(Clone, Debug)]
pub struct Writer {
    jobs: mpsc::Sender<Job>,
}

impl Writer {
    /// Opens the (already migrated) file at `path` for writing, on a thread of its own.
    ///
    /// The connection never checkpoints the write-ahead log itself (a checkpoint syncs the
    /// file, which every queued write would wait for): run [`super::checkpoints`] beside it.
    /// The thread ends, closing the connection, when every clone of the writer is dropped.
    pub async fn open(path: &Path) -> anyhow::Result<Writer> {
        let options = super::options(path).pragma("wal_autocheckpoint", "0");
        let (jobs, mut queue) = mpsc::channel::<Job>(QUEUE_CAPACITY);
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
                    let mut jobs = Vec::with_capacity(MAX_BATCH);
                    let mut closed = Vec::new();
                    while closed.is_empty() && queue.recv_many(&mut jobs, MAX_BATCH).await > 0 {
                        closed = run_batch(&mut conn, std::mem::take(&mut jobs)).await;
                    }
                    // Later writes find the queue gone and fail with `PoolClosed`.
                    drop(queue);
                    let _ = sqlx::Connection::close(conn).await;
                    for done in closed {
                        let _ = done.send(());
                    }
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
    /// transaction `f` begins with [`super::begin_write`]).
    pub async fn run<T, F>(&self, f: F) -> sqlx::Result<T>
    where
        T: Send + 'static,
        F: for<'c> FnOnce(&'c mut SqliteConnection) -> BoxFuture<'c, sqlx::Result<T>>
            + Send
            + 'static,
    {
        let (done, result) = oneshot::channel();
        let run: Run = Box::new(move |conn| {
            Box::pin(async move {
                let _ = done.send(f(conn).await);
            })
        });
        self.send(Job::Run(run), result).await
    }

    /// Stores an interaction unless one is stored for the same (participant, block, idx):
    /// [`interaction::insert`], batched with the others queued at the same time.
    pub async fn insert_interaction(&self, row: InteractionRow) -> sqlx::Result<bool> {
        let (done, result) = oneshot::channel();
        self.send(Job::Interaction(row, done), result).await
    }

    /// [`plan::insert_or_get`], batched with the others queued at the same time.
    pub async fn insert_plan(&self, row: PlanRow) -> sqlx::Result<PlanRow> {
        let (done, result) = oneshot::channel();
        self.send(Job::Plan(row, done), result).await
    }

    /// Runs the writes queued so far, then closes the connection (checkpointing the log if no
    /// other connection is open) and ends the thread.
    pub async fn close(&self) {
        let (done, closed) = oneshot::channel();
        // Closing waits for room in the queue: it comes after every write already queued.
        if self.jobs.send(Job::Close(done)).await.is_ok() {
            let _ = closed.await;
        }
    }

    async fn send<T>(
        &self,
        job: Job,
        result: oneshot::Receiver<sqlx::Result<T>>,
    ) -> sqlx::Result<T> {
        self.jobs.try_send(job).map_err(|e| match e {
            mpsc::error::TrySendError::Full(_) => sqlx::Error::PoolTimedOut,
            mpsc::error::TrySendError::Closed(_) => sqlx::Error::PoolClosed,
        })?;
        result.await.map_err(|_| sqlx::Error::PoolClosed)?
    }
}

/// Runs a batch; returns the acknowledgements of the closes asked for in it.
async fn run_batch(conn: &mut SqliteConnection, jobs: Vec<Job>) -> Vec<oneshot::Sender<()>> {
    let (mut interactions, mut plans, mut closed) = (Vec::new(), Vec::new(), Vec::new());
    for job in jobs {
        match job {
            Job::Run(run) => run(conn).await,
            Job::Interaction(row, done) => interactions.push((row, done)),
            Job::Plan(row, done) => plans.push((row, done)),
            Job::Close(done) => closed.push(done),
        }
    }
    if !interactions.is_empty() {
        store_interactions(conn, interactions).await;
    }
    if !plans.is_empty() {
        store_plans(conn, plans).await;
    }
    closed
}

fn interaction_key(r: &InteractionRow) -> (i64, i64, i64) {
    (r.participant_id, r.block, r.idx)
}

async fn store_interactions(
    conn: &mut SqliteConnection,
    jobs: Vec<(InteractionRow, oneshot::Sender<sqlx::Result<bool>>)>,
) {
    let rows: Vec<InteractionRow> = jobs.iter().map(|(r, _)| r.clone()).collect();
    match interaction::insert_many(&mut *conn, &rows).await {
        Ok(stored) => {
            // The same interaction twice in a batch (a choice sent twice at once): the first
            // stored it, the second finds it stored, as it would one after the other.
            let mut stored: HashSet<_> = stored.into_iter().collect();
            for (row, done) in jobs {
                let _ = done.send(Ok(stored.remove(&interaction_key(&row))));
            }
        }
        // One bad row fails the statement: try each alone so that only its request fails.
        Err(e) if jobs.len() == 1 => {
            if let Some((_, done)) = jobs.into_iter().next() {
                let _ = done.send(Err(e));
            }
        }
        Err(_) => {
            for (row, done) in jobs {
                let _ = done.send(interaction::insert(&mut *conn, &row).await);
            }
        }
    }
}

async fn store_plans(
    conn: &mut SqliteConnection,
    jobs: Vec<(PlanRow, oneshot::Sender<sqlx::Result<PlanRow>>)>,
) {
    let rows: Vec<PlanRow> = jobs.iter().map(|(r, _)| r.clone()).collect();
    match plan::insert_many(&mut *conn, &rows).await {
        Ok(stored) => {
            let stored: HashMap<_, _> = stored
                .into_iter()
                .map(|p| ((p.participant_id, p.block, p.idx), p))
                .collect();
            for (row, done) in jobs {
                let key = (row.participant_id, row.block, row.idx);
                // Either way every caller gets the plan that is stored.
                let _ = done.send(match stored.get(&key) {
                    Some(p) => Ok(p.clone()),
                    None => plan::insert_or_get(conn, &row).await,
                });
            }
        }
        Err(e) if jobs.len() == 1 => {
            if let Some((_, done)) = jobs.into_iter().next() {
                let _ = done.send(Err(e));
            }
        }
        Err(_) => {
            for (row, done) in jobs {
                let _ = done.send(plan::insert_or_get(conn, &row).await);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::db::participant::{self, NewParticipant};
    use crate::db::study::{self, NewStudy};

    async fn one_participant(dir: &Path) -> (sqlx::SqlitePool, Writer, i64, i64) {
        let path = dir.join("rili.db");
        let pool = crate::db::connect(&path).await.unwrap();
        let new = NewStudy {
            slug: "tag",
            game: crate::study::Game::Tag,
            interactions_per_method: 10,
            practice_interactions: 0,
            consent_text: "ok",
            completion_url: None,
            preset: crate::agents::Preset::Paper,
        };
        study::insert_if_absent(&pool, &new, 0).await.unwrap();
        let s = study::by_slug(&pool, "tag").await.unwrap().unwrap();
        let p = NewParticipant {
            study_id: s.id,
            code: "p1".to_string(),
            token_hash: "h".to_string(),
            ..Default::default()
        };
        participant::insert(&pool, &p, 0).await.unwrap();
        let p = participant::by_code(&pool, "p1").await.unwrap().unwrap();
        (pool, Writer::open(&path).await.unwrap(), s.id, p.id)
    }

    fn interaction(study_id: i64, participant_id: i64, idx: i64, choice: f64) -> InteractionRow {
        InteractionRow {
            id: 0,
            participant_id,
            study_id,
            block: 1,
            idx,
            method: "rili".to_string(),
            practice: false,
            is_bot: true,
            choice,
            rewards: "[]".to_string(),
            reward: 0.0,
            distance: None,
            caught: None,
            upper_half: None,
            robot_block: None,
            human_block: None,
            matched: None,
            updates_at_plan: 0,
            received_ms: 0,
            client_ms: None,
        }
    }

    fn plan_row(participant_id: i64, idx: i64, digest: &str) -> PlanRow {
        PlanRow {
            participant_id,
            block: 1,
            idx,
            method: "rili".to_string(),
            states: "[]".to_string(),
            actions: "[]".to_string(),
            latent: "[]".to_string(),
            updates: 0,
            digest: digest.to_string(),
            created_ms: 0,
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn concurrent_writes_store_each_interaction_once_and_agree_on_each_plan() {
        let dir = tempfile::tempdir().unwrap();
        let (pool, writer, study_id, pid) = one_participant(dir.path()).await;
        // 8 plans, each sent 4 times at once with different digests; then their interactions
        // likewise (an interaction needs its plan).
        let mut plans = Vec::new();
        for copy in 0..4 {
            for idx in 1..=8 {
                let w = writer.clone();
                let plan = plan_row(pid, idx, &format!("copy {copy}"));
                plans.push(tokio::spawn(async move { w.insert_plan(plan).await }));
            }
        }
        let mut digests = HashMap::new();
        for p in plans {
            let p = p.await.unwrap().unwrap();
            let first = digests.entry(p.idx).or_insert_with(|| p.digest.clone());
            assert_eq!(*first, p.digest, "every caller gets the stored plan");
        }
        for (idx, digest) in digests {
            let stored = plan::get(&pool, pid, 1, idx).await.unwrap().unwrap();
            assert_eq!(stored.digest, digest);
        }
        let mut stores = Vec::new();
        for copy in 0..4 {
            for idx in 1..=8 {
                let w = writer.clone();
                let row = interaction(study_id, pid, idx, copy as f64);
                stores.push(tokio::spawn(async move {
                    (idx, w.insert_interaction(row).await)
                }));
            }
        }
        let mut stored_per_idx = [0; 9];
        for s in stores {
            let (idx, stored) = s.await.unwrap();
            stored_per_idx[idx as usize] += stored.unwrap() as usize;
        }
        assert_eq!(&stored_per_idx[1..], &[1; 8], "one of each four stored");
        let n: i64 = sqlx::query_scalar("select count(*) from interaction")
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(n, 8);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_bad_row_fails_only_its_own_write() {
        let dir = tempfile::tempdir().unwrap();
        let (pool, writer, study_id, pid) = one_participant(dir.path()).await;
        // Queued together: the unknown participant breaks the foreign key of its row only.
        writer.insert_plan(plan_row(pid, 1, "d")).await.unwrap();
        let good = interaction(study_id, pid, 1, 0.0);
        let bad = interaction(study_id, pid + 100, 1, 0.0);
        let (w1, w2) = (writer.clone(), writer.clone());
        let (a, b) = tokio::join!(
            tokio::spawn(async move { w1.insert_interaction(good).await }),
            tokio::spawn(async move { w2.insert_interaction(bad).await }),
        );
        assert!(a.unwrap().unwrap(), "the good row is stored");
        let err = b.unwrap().unwrap_err();
        assert!(err.to_string().contains("FOREIGN KEY"), "{err}");
        let n: i64 = sqlx::query_scalar("select count(*) from interaction")
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(n, 1);
    }

    /// Stores `rows` as one batch; their answers, in order.
    async fn store_batch(
        conn: &mut SqliteConnection,
        rows: &[InteractionRow],
    ) -> Vec<oneshot::Receiver<sqlx::Result<bool>>> {
        let (jobs, answers) = rows
            .iter()
            .map(|r| {
                let (done, answer) = oneshot::channel();
                ((r.clone(), done), answer)
            })
            .unzip();
        store_interactions(conn, jobs).await;
        answers
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn one_batch_stores_duplicates_once_and_isolates_a_bad_row() {
        let dir = tempfile::tempdir().unwrap();
        let (pool, writer, study_id, pid) = one_participant(dir.path()).await;
        for idx in 1..=3 {
            writer.insert_plan(plan_row(pid, idx, "d")).await.unwrap();
        }
        let mut conn = super::super::options(&dir.path().join("rili.db"))
            .connect()
            .await
            .unwrap();
        let rows = [
            interaction(study_id, pid, 1, 0.0),
            interaction(study_id, pid, 1, 1.0),
            interaction(study_id, pid, 2, 0.0),
        ];
        let answers = store_batch(&mut conn, &rows).await;
        let mut got = Vec::new();
        for a in answers {
            got.push(a.await.unwrap().unwrap());
        }
        assert_eq!(
            got,
            [true, false, true],
            "the first of the two copies is stored"
        );
        // A batch with a bad row: the others are stored one by one, the bad one fails alone.
        let rows = [
            interaction(study_id, pid + 100, 1, 0.0),
            interaction(study_id, pid, 3, 0.0),
        ];
        let answers = store_batch(&mut conn, &rows).await;
        let mut answers = answers.into_iter();
        assert!(answers.next().unwrap().await.unwrap().is_err());
        assert!(answers.next().unwrap().await.unwrap().unwrap());
        let n: i64 = sqlx::query_scalar("select count(*) from interaction")
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(n, 3);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn closing_stores_what_was_queued_and_refuses_what_comes_after() {
        let dir = tempfile::tempdir().unwrap();
        let (pool, writer, _, pid) = one_participant(dir.path()).await;
        let w = writer.clone();
        let queued = tokio::spawn(async move { w.insert_plan(plan_row(pid, 1, "d")).await });
        tokio::task::yield_now().await;
        writer.close().await;
        // Either stored before the close or refused; never lost after an answer.
        let stored = plan::get(&pool, pid, 1, 1).await.unwrap();
        match queued.await.unwrap() {
            Ok(p) => assert_eq!(Some(p), stored),
            Err(e) => assert!(matches!(e, sqlx::Error::PoolClosed), "{e}"),
        }
        let err = writer.insert_plan(plan_row(pid, 2, "d")).await.unwrap_err();
        assert!(matches!(err, sqlx::Error::PoolClosed), "{err}");
        assert!(plan::get(&pool, pid, 1, 2).await.unwrap().is_none());
    }
}
