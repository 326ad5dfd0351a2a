//! The shared learning agents of a study: one thread per agent, never in a request's way.
//!
//! A request plans with the latest published [`Planner`] snapshot and hands finished
//! interactions over a channel; the thread stores them, runs the spec's schedule (ten updates
//! per interaction once more than 50 are stored, catching up when idle), publishes a fresh
//! snapshot after each interaction's worth of updates, and saves a checkpoint now and then and
//! on shutdown.

use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex, RwLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::rng::SeededRng;
use anyhow::Context;
use rand::SeedableRng;
use serde::Serialize;

use crate::agents::checkpoint::load_memory;
use crate::agents::{Agent, AgentConfig, Interaction, Losses, Method, Planner};
use crate::envs::{EnvConfig, HORIZON};
use crate::study::Game;

mod pretrain;
mod priority;

use pretrain::pretrain;
use priority::{lift_priority, yield_to_requests};

/// How a learner starts.
#[derive(Clone, Debug)]
pub struct LearnerOptions {
    /// The method of the agent.
    pub method: Method,
    /// The study's game.
    pub game: Game,
    /// The checkpoint file, loaded when it exists and saved to.
    pub checkpoint: PathBuf,
    /// The pretraining replay memory, written after pretraining and loaded at each start.
    pub pretraining_memory: PathBuf,
    /// Interactions with simulated partners before the first participant (0: none).
    pub pretrain_interactions: u64,
    /// Seed of the agent's weights and of its learning draws.
    pub seed: u64,
    /// The stored interactions of this method, oldest first, with their stream (participant).
    pub history: Vec<(u64, Interaction)>,
    /// How often a checkpoint is saved while learning goes on.
    pub save_every: Duration,
    /// Hyper-parameters for a fresh agent.
    pub config: AgentConfig,
    /// Lockstep learning: requests wait for [`Learner::caught_up`], so the thread runs at the
    /// normal priority instead of yielding to requests.
    pub lockstep: bool,
}

/// How a study's robots learn.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum LearningMode {
    /// On their own threads, behind the requests: a plan uses the latest snapshot and never
    /// waits; a robot may fall behind its schedule under load.
    #[default]
    Background,
    /// Before a robot plans an interaction it has done every update its schedule asks for,
    /// as the paper's robot did between interactions; the choice answers after that.
    Lockstep,
}

/// What the dashboard and the pages show about a learner.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LearnerStatus {
    /// True once the agent can plan (after loading or pretraining).
    pub ready: bool,
    /// Updates done.
    pub updates: u64,
    /// Updates the schedule asks for so far.
    pub target_updates: u64,
    /// Updates the robot still owes its schedule (0 in lockstep at each plan, or while it has
    /// no window to learn from yet).
    pub behind: u64,
    /// Interactions in the replay memory.
    pub replay: usize,
    /// Pretraining interactions done, of how many (when pretraining runs or ran).
    pub pretraining: Option<(u64, u64)>,
    /// The pretraining size this agent was made with (read back from the agent's files after
    /// a restart, whatever the flags say now).
    pub pretrain_interactions: u64,
    /// The losses of the last update.
    pub last_losses: Option<Losses>,
    /// Milliseconds since the epoch of the last checkpoint.
    pub checkpoint_ms: Option<u64>,
    /// Why the learner stopped, if it failed.
    pub error: Option<String>,
}

/// What a request waiting for [`Learner::caught_up`] watches.
#[derive(Clone, Copy, Debug, Default)]
struct Sync {
    /// Interactions the thread has stored.
    observed: u64,
    /// True when the thread has done every update the schedule asks for and published the
    /// snapshot (or cannot learn any more).
    caught_up: bool,
}

enum Msg {
    Observe(u64, Interaction),
    Shutdown(Sender<anyhow::Result<()>>),
}

struct Shared {
    planner: RwLock<Option<Arc<Planner>>>,
    status: Mutex<LearnerStatus>,
    sync: tokio::sync::watch::Sender<Sync>,
    /// The thread's id for the scheduler (0 until it runs), to lift its priority on shutdown.
    tid: std::sync::atomic::AtomicI64,
}

/// A handle on one learning agent (cheap to clone).
#[derive(Clone)]
pub struct Learner {
    method: Method,
    tx: Sender<Msg>,
    /// Interactions handed to the thread so far.
    sent: Arc<std::sync::atomic::AtomicU64>,
    shared: Arc<Shared>,
    thread: Arc<Mutex<Option<JoinHandle<()>>>>,
}

impl Learner {
    /// Starts the agent's thread: load or create (and pretrain), rebuild memory, then learn.
    pub fn start(opts: LearnerOptions) -> Learner {
        let (tx, rx) = mpsc::channel();
        let shared = Arc::new(Shared {
            planner: RwLock::new(None),
            status: Mutex::new(LearnerStatus {
                pretrain_interactions: opts.pretrain_interactions,
                ..LearnerStatus::default()
            }),
            sync: tokio::sync::watch::Sender::new(Sync::default()),
            tid: std::sync::atomic::AtomicI64::new(0),
        });
        let method = opts.method;
        let worker = shared.clone();
        let thread = std::thread::Builder::new()
            .name(format!("learner-{}-{}", opts.game, method))
            .spawn(move || {
                #[cfg(target_os = "linux")]
                // SAFETY: gettid only reads the calling thread's id.
                worker.tid.store(
                    unsafe { libc::gettid() } as i64,
                    std::sync::atomic::Ordering::SeqCst,
                );
                if !opts.lockstep {
                    yield_to_requests();
                }
                if let Err(e) = run(opts, &rx, &worker) {
                    tracing::error!("learner stopped: {e:#}");
                    worker.status.lock().expect("status lock").error = Some(format!("{e:#}"));
                    // Nobody waits for a learner that cannot learn.
                    worker.sync.send_replace(Sync {
                        observed: u64::MAX,
                        caught_up: true,
                    });
                    // Keep answering shutdown requests so the server can stop cleanly.
                    while let Ok(msg) = rx.recv() {
                        if let Msg::Shutdown(ack) = msg {
                            let _ = ack.send(Ok(()));
                        }
                    }
                }
            })
            .expect("spawning a learner thread");
        Learner {
            method,
            tx,
            sent: Arc::default(),
            shared,
            thread: Arc::new(Mutex::new(Some(thread))),
        }
    }

    /// The method of the agent.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The latest snapshot to plan with; `None` until the agent is ready.
    pub fn planner(&self) -> Option<Arc<Planner>> {
        self.shared.planner.read().expect("planner lock").clone()
    }

    /// Hands a finished interaction of `stream` (a participant) to the agent.
    pub fn observe(&self, stream: u64, interaction: Interaction) {
        self.sent.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        // A stopped learner has already logged why; the interaction is safe in the database.
        let _ = self.tx.send(Msg::Observe(stream, interaction));
    }

    /// Waits until the agent has stored every interaction handed to it so far and done every
    /// update its schedule asks for (lockstep learning); at once when the learner has stopped.
    pub async fn caught_up(&self) {
        let sent = self.sent.load(std::sync::atomic::Ordering::SeqCst);
        let mut rx = self.shared.sync.subscribe();
        // An error means the thread is gone (shutting down): nothing more to wait for.
        let _ = rx.wait_for(|s| s.observed >= sent && s.caught_up).await;
    }

    /// The learner's current state.
    pub fn status(&self) -> LearnerStatus {
        self.shared.status.lock().expect("status lock").clone()
    }

    /// Stops the thread after saving a checkpoint; waits for both.
    pub fn shutdown(&self) -> anyhow::Result<()> {
        let acked = self.ask_to_stop();
        self.wait_stopped(acked, None).map(|_| ())
    }

    /// Asks the thread to save and stop, and lifts it from the idle priority it learns at
    /// (where a busy machine would leave it no time to finish); returns where its
    /// acknowledgement comes. Lifting needs the privilege to raise a priority (root); without
    /// it the thread finishes at its own pace.
    pub fn ask_to_stop(&self) -> Receiver<anyhow::Result<()>> {
        let (ack, done) = mpsc::channel();
        let _ = self.tx.send(Msg::Shutdown(ack));
        lift_priority(self.shared.tid.load(std::sync::atomic::Ordering::SeqCst));
        done
    }

    /// Waits for the acknowledgement of [`Learner::ask_to_stop`] until `deadline` (forever
    /// with `None`); true when the thread saved and stopped. A thread that misses the deadline
    /// is left to the end of the process: its last checkpoint stands (every checkpoint is
    /// written whole, to a temporary file renamed over the old one), and after a restart the
    /// robot rebuilds its memory from the database and catches up on its schedule.
    pub fn wait_stopped(
        &self,
        done: Receiver<anyhow::Result<()>>,
        deadline: Option<Instant>,
    ) -> anyhow::Result<bool> {
        let answer = match deadline {
            None => done.recv().ok(),
            Some(d) => match done.recv_timeout(d.saturating_duration_since(Instant::now())) {
                Ok(a) => Some(a),
                Err(RecvTimeoutError::Timeout) => return Ok(false),
                Err(RecvTimeoutError::Disconnected) => None,
            },
        };
        answer.unwrap_or(Ok(()))?;
        if let Some(t) = self.thread.lock().expect("thread lock").take() {
            let _ = t.join();
        }
        Ok(true)
    }
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn target(agent: &Agent) -> u64 {
    let stored = agent.memory().len();
    let after = agent.config().learn_after;
    (stored.saturating_sub(after) * HORIZON) as u64
}

fn run(opts: LearnerOptions, rx: &Receiver<Msg>, shared: &Shared) -> anyhow::Result<()> {
    let spec = opts.game.env().build(EnvConfig::default()).spec().clone();
    let mut rng = SeededRng::seed_from_u64(
        opts.seed ^ (opts.method as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15),
    );
    // Beside the checkpoint: how many pretraining interactions made this agent.
    let pretrained = opts.checkpoint.with_extension("pretrained");
    let mut agent = if opts.checkpoint.exists() {
        let n = std::fs::read_to_string(&pretrained)
            .ok()
            .and_then(|s| s.trim().parse().ok())
            .unwrap_or(0);
        shared
            .status
            .lock()
            .expect("status lock")
            .pretrain_interactions = n;
        Agent::load(&opts.checkpoint, opts.method, &spec)?
    } else {
        let mut agent = Agent::new(opts.method, &spec, opts.config.clone().with_seed(opts.seed));
        if opts.pretrain_interactions > 0 {
            match pretrain(agent, &opts, rx, shared, &mut rng)? {
                Some(a) => agent = a,
                // Asked to stop: nothing is saved, the next start pretrains again.
                None => return Ok(()),
            }
        }
        std::fs::write(&pretrained, format!("{}\n", opts.pretrain_interactions))
            .with_context(|| format!("writing {}", pretrained.display()))?;
        agent.save(&opts.checkpoint)?;
        agent
    };
    // The replay memory: the pretraining interactions, then every stored one of this method.
    let mut memory = if opts.pretraining_memory.exists() {
        load_memory(&opts.pretraining_memory)?
    } else {
        crate::agents::Memory::new(agent.memory().window())
    };
    for (stream, i) in opts.history {
        memory.push(stream, i);
    }
    agent.set_memory(memory);
    publish(&agent, shared);

    let mut last_save = Instant::now();
    let mut saved_updates = agent.updates();
    let mut observed = 0u64;
    let save = |agent: &Agent, saved: &mut u64| -> anyhow::Result<()> {
        agent.save(&opts.checkpoint)?;
        *saved = agent.updates();
        shared.status.lock().expect("status lock").checkpoint_ms = Some(now_ms());
        Ok(())
    };
    loop {
        let behind = agent.updates() < target(&agent) && agent.ready();
        if !behind {
            shared.sync.send_if_modified(|s| {
                let now = Sync {
                    observed,
                    caught_up: true,
                };
                let changed = s.observed != now.observed || !s.caught_up;
                *s = now;
                changed
            });
        }
        let msg = if behind {
            match rx.try_recv() {
                Ok(m) => Some(m),
                Err(mpsc::TryRecvError::Empty) => None,
                Err(mpsc::TryRecvError::Disconnected) => break,
            }
        } else {
            match rx.recv_timeout(Duration::from_secs(1)) {
                Ok(m) => Some(m),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => break,
            }
        };
        match msg {
            Some(Msg::Observe(stream, i)) => {
                agent.observe(stream, i);
                observed += 1;
                publish(&agent, shared);
                continue;
            }
            Some(Msg::Shutdown(ack)) => {
                let _ = ack.send(save(&agent, &mut saved_updates));
                shared.sync.send_replace(Sync {
                    observed: u64::MAX,
                    caught_up: true,
                });
                return Ok(());
            }
            None => {}
        }
        if behind {
            let losses = agent.update(&mut rng);
            let mut s = shared.status.lock().expect("status lock");
            s.updates = agent.updates();
            s.behind = behind_of(&agent);
            s.last_losses = losses.or(s.last_losses);
            drop(s);
            if agent.updates() % HORIZON as u64 == 0 || agent.updates() >= target(&agent) {
                publish(&agent, shared);
            }
        }
        if agent.updates() != saved_updates && last_save.elapsed() >= opts.save_every {
            save(&agent, &mut saved_updates)?;
            last_save = Instant::now();
        }
    }
    save(&agent, &mut saved_updates)
}

/// Publishes a fresh snapshot and the counters.
fn publish(agent: &Agent, shared: &Shared) {
    *shared.planner.write().expect("planner lock") = Some(Arc::new(agent.planner()));
    let mut s = shared.status.lock().expect("status lock");
    s.ready = true;
    s.updates = agent.updates();
    s.target_updates = target(agent);
    s.behind = behind_of(agent);
    s.replay = agent.memory().len();
}

/// The updates the agent owes its schedule (none while it cannot learn yet).
fn behind_of(agent: &Agent) -> u64 {
    if agent.ready() {
        target(agent).saturating_sub(agent.updates())
    } else {
        0
    }
}
