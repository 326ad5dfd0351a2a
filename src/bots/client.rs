//! The bots' HTTP client: JSON calls with timing, and retries with backoff while the server
//! is unreachable (a restart) or busy training.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use reqwest::Method;
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

/// Timings and errors gathered over a run.
#[derive(Clone, Debug, Default)]
pub struct Timings {
    /// Milliseconds of every successful call, per endpoint.
    pub by_endpoint: BTreeMap<String, Vec<f64>>,
    /// When each of those calls was sent, seconds after the client was made (same order).
    pub sent_s: BTreeMap<String, Vec<f64>>,
    /// Non-2xx answers by status (`"unreachable"` for no answer).
    pub errors: BTreeMap<String, u64>,
}

/// A shared client for every bot of a run.
#[derive(Clone)]
pub struct Client {
    http: reqwest::Client,
    base: String,
    retry_for: Duration,
    made: Instant,
    timings: Arc<Mutex<Timings>>,
}

impl Client {
    /// A client for the server at `base`, retrying for up to `retry_for`.
    pub fn new(base: &str, retry_for: Duration) -> Client {
        Client {
            http: reqwest::Client::builder()
                .timeout(Duration::from_secs(30))
                .build()
                .expect("a plain HTTP client builds"),
            base: base.trim_end_matches('/').to_string(),
            retry_for,
            made: Instant::now(),
            timings: Arc::default(),
        }
    }

    /// What was measured so far.
    pub fn timings(&self) -> Timings {
        self.timings.lock().expect("timings lock").clone()
    }

    fn count_error(&self, status: &str) {
        *self
            .timings
            .lock()
            .expect("timings lock")
            .errors
            .entry(status.to_string())
            .or_insert(0) += 1;
    }

    /// `GET path`, read as the API's type `T` (timed as `endpoint`).
    pub async fn get<T: DeserializeOwned>(
        &self,
        endpoint: &str,
        path: &str,
        token: Option<&str>,
    ) -> anyhow::Result<T> {
        self.call(endpoint, Method::GET, path, token, None).await
    }

    /// `POST path` with the JSON of `body`, the answer read as the API's type `T`.
    pub async fn post<T: DeserializeOwned>(
        &self,
        endpoint: &str,
        path: &str,
        token: Option<&str>,
        body: &impl Serialize,
    ) -> anyhow::Result<T> {
        let body = serde_json::to_value(body).context("a request body encodes")?;
        self.call(endpoint, Method::POST, path, token, Some(body))
            .await
    }

    /// One JSON call; retries unreachable servers, 503 and other 5xx answers with backoff (a
    /// choice is safe to resend: the server stores it once); fails on any 4xx.
    async fn call<T: DeserializeOwned>(
        &self,
        endpoint: &str,
        method: Method,
        path: &str,
        token: Option<&str>,
        body: Option<Value>,
    ) -> anyhow::Result<T> {
        let deadline = Instant::now() + self.retry_for;
        let mut backoff = Duration::from_millis(100);
        loop {
            let mut req = self
                .http
                .request(method.clone(), format!("{}{path}", self.base));
            if let Some(t) = token {
                req = req.bearer_auth(t);
            }
            if let Some(b) = &body {
                req = req.json(b);
            }
            let started = Instant::now();
            let retry = match req.send().await {
                Ok(res) => {
                    let status = res.status();
                    let text = res.text().await.unwrap_or_default();
                    if status.is_success() {
                        let ms = started.elapsed().as_secs_f64() * 1e3;
                        let sent = started.duration_since(self.made).as_secs_f64();
                        let mut timings = self.timings.lock().expect("timings lock");
                        let key = endpoint.to_string();
                        timings.by_endpoint.entry(key.clone()).or_default().push(ms);
                        timings.sent_s.entry(key).or_default().push(sent);
                        drop(timings);
                        return serde_json::from_str(&text).with_context(|| {
                            format!(
                                "{endpoint}: the answer is not what the API documents: {}",
                                super::short(&Value::String(text))
                            )
                        });
                    }
                    self.count_error(status.as_str());
                    if !status.is_server_error() {
                        anyhow::bail!(
                            "{endpoint} {path}: {status}: {}",
                            super::short(&Value::String(text))
                        );
                    }
                    format!("{status}")
                }
                Err(e) => {
                    self.count_error("unreachable");
                    format!("{e}")
                }
            };
            if Instant::now() + backoff > deadline {
                anyhow::bail!(
                    "{endpoint} {path}: gave up after {:?}: {retry}",
                    self.retry_for
                );
            }
            tokio::time::sleep(backoff).await;
            backoff = (backoff * 2).min(Duration::from_secs(2));
        }
    }
}
