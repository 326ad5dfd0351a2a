//! A small server driver and a CSV reader; the study options and the `rili` runner are those of
//! `api` and `cli`.

use std::path::Path;
use std::time::Duration;

use rili::web::server::{self, RunningServer, ServerOptions};
use serde_json::{Value, json};

use crate::poll::when_robots_ready;

pub use crate::api::helpers::options;
pub use crate::cli::helpers::{csv_rows, rili_err, rili_ok};

/// The real server on a loopback port.
pub struct TestApp {
    pub server: RunningServer,
    base: String,
    client: reqwest::Client,
}

/// A participant as the tests drive them.
pub struct Person {
    pub code: String,
    token: String,
}

impl TestApp {
    pub async fn spawn_on(opts: ServerOptions) -> TestApp {
        let server = server::start(opts).await.expect("the server starts");
        let base = format!("http://{}", server.addr);
        let client = reqwest::Client::new();
        TestApp {
            server,
            base,
            client,
        }
    }

    /// Stops the server gracefully (agents saved).
    pub async fn stop(self) {
        self.server.shutdown().await.expect("a clean shutdown");
    }

    async fn send(&self, req: reqwest::RequestBuilder, token: Option<&str>) -> (u16, Value) {
        let req = match token {
            Some(t) => req.bearer_auth(t),
            None => req,
        };
        let res = req.send().await.expect("the server answers");
        let status = res.status().as_u16();
        (status, res.json().await.unwrap_or(Value::Null))
    }

    /// Enters a study; panics unless 201.
    pub async fn enter(&self, study: &str, body: Value) -> Person {
        let url = format!("{}/api/studies/{study}/participants", self.base);
        let (status, v) = self.send(self.client.post(url).json(&body), None).await;
        assert_eq!(status, 201, "{v}");
        Person {
            code: v["participant"].as_str().unwrap().to_string(),
            token: v["token"].as_str().unwrap().to_string(),
        }
    }

    pub async fn state(&self, p: &Person) -> Value {
        let url = format!("{}/api/participants/{}", self.base, p.code);
        let (status, v) = self.send(self.client.get(url), Some(&p.token)).await;
        assert_eq!(status, 200, "{v}");
        v
    }

    /// POSTs to one of the participant's actions; panics unless 200; returns the state.
    pub async fn call(&self, p: &Person, what: &str, body: Value) -> Value {
        let url = format!("{}/api/participants/{}/{what}", self.base, p.code);
        let (status, v) = self
            .send(self.client.post(url).json(&body), Some(&p.token))
            .await;
        assert_eq!(status, 200, "{what}: {v}");
        v.get("state").cloned().unwrap_or(v)
    }

    /// Consents, plays the practice or skips it, and waits until the robots can plan.
    pub async fn start_playing(&self, p: &Person, practice: bool) -> Value {
        self.call(p, "consent", json!({"agree": true})).await;
        if practice {
            let state = self.call(p, "continue", json!({})).await;
            self.play(p, state, 1, 1.0).await;
        } else {
            self.call(p, "practice/skip", json!({})).await;
        }
        when_robots_ready(async || self.state(p).await).await
    }

    /// Plays `n` interactions (or until the phase changes); returns the last state.
    pub async fn play(&self, p: &Person, mut state: Value, n: usize, pick: f64) -> Value {
        let phase = state["phase"].clone();
        for _ in 0..n {
            if state["phase"] != phase {
                break;
            }
            // The blocks robots may still be pretraining: wait as a participant would (up to
            // five minutes: pretraining shares the cores with whatever else runs).
            for _ in 0..3000 {
                if state["waiting"].is_null() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(100)).await;
                state = self.state(p).await;
            }
            let mut body = json!({"block": state["block"], "interaction": state["interaction"]});
            if state["game"] == "tag" {
                let prev = state["previous_theta"].as_f64();
                body["theta"] = json!(prev.map_or(pick, |p| p + 0.3));
            } else {
                body["block_index"] = json!(pick as i64);
            }
            state = self.call(p, "choices", body).await;
        }
        state
    }
}

/// A CSV file read back: the header and the rows, each checked to have the header's width.
pub struct Csv {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    pub fn read(path: &Path) -> Csv {
        let mut records = csv_rows(path).into_iter();
        let header = records.next().expect("a header row");
        let rows: Vec<Vec<String>> = records.collect();
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(
                r.len(),
                header.len(),
                "{} row {}: {r:?}",
                path.display(),
                i + 1
            );
        }
        Csv { header, rows }
    }

    /// The cells of a column.
    pub fn column(&self, name: &str) -> Vec<&str> {
        let i = self.index(name);
        self.rows.iter().map(|r| r[i].as_str()).collect()
    }

    pub fn index(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }
}

/// The JSON Lines of a file.
pub fn read_jsonl(path: &Path) -> Vec<serde_json::Map<String, Value>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| match serde_json::from_str(l) {
            Ok(Value::Object(o)) => o,
            other => panic!("{}: {l:?} is not an object: {other:?}", path.display()),
        })
        .collect()
}

/// Rows of one integer column from the SQLite file, straight.
pub fn query_ids(data_dir: &Path, sql: &str) -> Vec<i64> {
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let pool = rili::db::connect(&rili::db::DataDir::new(data_dir).database())
            .await
            .unwrap();
        let ids = sqlx::query_scalar(sqlx::AssertSqlSafe(sql.to_string()))
            .fetch_all(&pool)
            .await
            .unwrap();
        pool.close().await;
        ids
    })
}
