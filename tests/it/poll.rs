//! Waiting for something in a test: asking again and again until it comes or time is up.

use std::time::{Duration, Instant};

/// Asks `ready` every `every` until it gives a value, for at most `limit`; `None` if no value
/// came by then.
pub fn poll<T>(
    limit: Duration,
    every: Duration,
    mut ready: impl FnMut() -> Option<T>,
) -> Option<T> {
    let started = Instant::now();
    loop {
        if let Some(value) = ready() {
            return Some(value);
        }
        if started.elapsed() >= limit {
            return None;
        }
        std::thread::sleep(every);
    }
}

/// [`poll`] for a test on the tokio runtime: `ready` may await, and the waits yield.
pub async fn poll_async<T>(
    limit: Duration,
    every: Duration,
    mut ready: impl AsyncFnMut() -> Option<T>,
) -> Option<T> {
    let started = Instant::now();
    loop {
        if let Some(value) = ready().await {
            return Some(value);
        }
        if started.elapsed() >= limit {
            return None;
        }
        tokio::time::sleep(every).await;
    }
}

/// The participant's state once the robots can plan (`waiting` is null), asking `state` every
/// 100 ms for up to five minutes: pretraining shares the cores with whatever else runs.
pub async fn when_robots_ready(
    mut state: impl AsyncFnMut() -> serde_json::Value,
) -> serde_json::Value {
    poll_async(
        Duration::from_secs(300),
        Duration::from_millis(100),
        async || {
            let v = state().await;
            v["waiting"].is_null().then_some(v)
        },
    )
    .await
    .expect("the robots became ready within five minutes")
}
