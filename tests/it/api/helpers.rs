//! `TestApp::spawn()`: a migrated temporary database, the real server, an HTTP client.

use std::path::PathBuf;
use std::time::Duration;

use rili::agents::AgentConfig;
use rili::web::server::{self, RunningServer, ServerOptions};
use serde_json::{Value, json};

use crate::poll::when_robots_ready;

/// A running server on a loopback port with its own data directory.
pub struct TestApp {
    pub server: Option<RunningServer>,
    pub base: String,
    pub client: reqwest::Client,
    pub data_dir: PathBuf,
    _dir: Option<tempfile::TempDir>,
}

/// A participant as the tests drive them.
pub struct Person {
    pub code: String,
    pub token: String,
}

/// Options for a small, fast study: 6 tag interactions per robot (RILI needs windows of 5),
/// small networks that start learning after 2 interactions.
pub fn options(data_dir: PathBuf) -> ServerOptions {
    ServerOptions {
        addr: "127.0.0.1:0".parse().unwrap(),
        data_dir,
        tag_interactions: 6,
        blocks_interactions: 3,
        practice_interactions: 1,
        pretrain_interactions: 60,
        max_step: std::f32::consts::FRAC_PI_2,
        seed: 1,
        save_every: Duration::from_secs(1),
        agent_config: AgentConfig::new()
            .with_sac_hidden(32)
            .with_rep_hidden(16)
            .with_batch_windows(8)
            .with_learn_after(2),
        preset: None,
        admin_token: None,
        learning: Default::default(),
    }
}

impl TestApp {
    /// A fresh server on a fresh data directory.
    pub async fn spawn() -> TestApp {
        let dir = tempfile::tempdir().unwrap();
        let data_dir = dir.path().to_path_buf();
        let mut app = TestApp::spawn_on(options(data_dir)).await;
        app._dir = Some(dir);
        app
    }

    /// A server with these options (a restart passes the same data directory).
    pub async fn spawn_on(opts: ServerOptions) -> TestApp {
        let data_dir = opts.data_dir.clone();
        let server = server::start(opts).await.expect("the server starts");
        let base = format!("http://{}", server.addr);
        TestApp {
            server: Some(server),
            base,
            client: reqwest::Client::new(),
            data_dir,
            _dir: None,
        }
    }

    /// Stops the server gracefully (agents saved); the data directory stays.
    pub async fn stop(&mut self) {
        if let Some(s) = self.server.take() {
            s.shutdown().await.expect("a clean shutdown");
        }
    }

    /// The admin token the server generated at its first start.
    pub fn new_admin_token(&self) -> String {
        let server = self.server.as_ref().expect("a running server");
        server.new_admin_token.clone().expect("a new admin token")
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// POST JSON; returns (status, body).
    pub async fn post(&self, path: &str, token: Option<&str>, body: Value) -> (u16, Value) {
        let mut req = self.client.post(self.url(path)).json(&body);
        if let Some(t) = token {
            req = req.bearer_auth(t);
        }
        let res = req.send().await.expect("the server answers");
        let status = res.status().as_u16();
        (status, res.json().await.unwrap_or(Value::Null))
    }

    /// GET; returns (status, body).
    pub async fn get(&self, path: &str, token: Option<&str>) -> (u16, Value) {
        let mut req = self.client.get(self.url(path));
        if let Some(t) = token {
            req = req.bearer_auth(t);
        }
        let res = req.send().await.expect("the server answers");
        let status = res.status().as_u16();
        (status, res.json().await.unwrap_or(Value::Null))
    }

    /// Enters a study with a body; panics unless 201.
    pub async fn enter(&self, study: &str, body: Value) -> (Person, Value) {
        let (status, v) = self
            .post(&format!("/api/studies/{study}/participants"), None, body)
            .await;
        assert_eq!(status, 201, "{v}");
        let person = Person {
            code: v["participant"].as_str().unwrap().to_string(),
            token: v["token"].as_str().unwrap().to_string(),
        };
        (person, v["state"].clone())
    }

    pub async fn state(&self, p: &Person) -> Value {
        let (status, v) = self
            .get(&format!("/api/participants/{}", p.code), Some(&p.token))
            .await;
        assert_eq!(status, 200, "{v}");
        v
    }

    pub async fn call(&self, p: &Person, what: &str, body: Value) -> (u16, Value) {
        self.post(
            &format!("/api/participants/{}/{what}", p.code),
            Some(&p.token),
            body,
        )
        .await
    }

    /// Consents and leaves the instructions and the practice (skipped).
    pub async fn start_playing(&self, p: &Person) -> Value {
        let (s, _) = self.call(p, "consent", json!({"agree": true})).await;
        assert_eq!(s, 200);
        let (s, v) = self.call(p, "practice/skip", json!({})).await;
        assert_eq!(s, 200, "{v}");
        self.wait_until_ready(p).await
    }

    /// Polls the state until the robots can plan (pretraining of the blocks agents).
    pub async fn wait_until_ready(&self, p: &Person) -> Value {
        when_robots_ready(async || self.state(p).await).await
    }

    /// A valid choice for the current interaction of a state.
    pub fn choice_for(state: &Value, pick: f64) -> Value {
        let mut body = json!({"block": state["block"], "interaction": state["interaction"]});
        if state["game"] == "tag" {
            let prev = state["previous_theta"].as_f64();
            body["theta"] = json!(prev.map_or(pick, |p| p + 0.3));
        } else {
            body["block_index"] = json!(pick as i64);
        }
        body
    }

    /// `continue` (from the instructions or the break); panics unless 200, returns the state.
    pub async fn proceed(&self, p: &Person) -> Value {
        let (s, v) = self.call(p, "continue", json!({})).await;
        assert_eq!(s, 200, "continue got {v}");
        v
    }

    /// Plays until the phase changes; returns the last state. Waits as a participant's page
    /// does while the state says the robot is not ready (a robot whose learner has not yet
    /// published its first snapshot, or is pretraining, answers a choice with 503).
    pub async fn play_block(&self, p: &Person, mut state: Value, pick: f64) -> Value {
        let phase = state["phase"].clone();
        while state["phase"] == phase {
            if !state["waiting"].is_null() {
                state = self.wait_until_ready(p).await;
            }
            let choice = TestApp::choice_for(&state, pick);
            let (s, v) = self.call(p, "choices", choice.clone()).await;
            assert_eq!(s, 200, "the choice {choice} in the state {state} got {v}");
            state = v["state"].clone();
        }
        state
    }

    /// A connection pool of its own on the server's SQLite file.
    async fn database(&self) -> sqlx::SqlitePool {
        rili::db::connect(&rili::db::DataDir::new(&self.data_dir).database())
            .await
            .unwrap()
    }

    /// Runs one statement on the SQLite file beside the server (to make what a test needs
    /// happen, such as time passing).
    pub async fn execute(&self, sql: &str) {
        let pool = self.database().await;
        sqlx::query(sqlx::AssertSqlSafe(sql.to_string()))
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }

    /// Rows of a table, straight from the SQLite file.
    pub async fn count(&self, sql: &str) -> i64 {
        let pool = self.database().await;
        let n: i64 = sqlx::query_scalar(sqlx::AssertSqlSafe(sql.to_string()))
            .fetch_one(&pool)
            .await
            .unwrap();
        pool.close().await;
        n
    }
}

impl Drop for TestApp {
    fn drop(&mut self) {
        // A test that panicked leaves its server running; the runtime ends it.
        let _ = self.server.take();
    }
}
