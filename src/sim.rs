//! The simulation driver: one player plays one environment for N interactions (no I/O).
//!
//! `rili simulate`, `rili experiment`, the benches and the tests all run through [`Simulation`],
//! so the numbers in EXPERIMENTS.md and docs/ come from the same loop a user runs.

use std::collections::{BTreeSet, VecDeque};

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::agents::{Agent, Interaction, Losses, Method as AgentMethod, Mode};
use crate::envs::{EnvConfig, EnvKind, Environment, clip};
use crate::rng::SeededRng;

/// The agent file of a saved run (`rili simulate --save`, an experiment's run directory).
pub const AGENT_FILE: &str = "agent.ckpt";
/// The replay memory file of a saved run, beside [`AGENT_FILE`].
pub const MEMORY_FILE: &str = "memory.bin";

mod player;

pub use player::Player;

/// One interaction as written to `interactions.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// 1-based index of the interaction in the run.
    pub interaction: u64,
    /// The partner that played it.
    pub partner: u64,
    /// Total reward of its steps.
    pub reward: f64,
    /// The environment's measures, in the order of `EnvSpec::measures`.
    pub measures: Vec<f64>,
}

/// What a finished run reports (also `summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Environment name.
    pub env: String,
    /// Player name.
    pub method: String,
    /// The seed of the run.
    pub seed: u64,
    /// Interactions played.
    pub interactions: u64,
    /// Switching probability used.
    pub p_switch: f64,
    /// Distinct partners met during the run.
    pub partners_met: u64,
    /// Mean total reward per interaction over the whole run.
    pub mean_reward: f64,
    /// Mean total reward per interaction over the last 1,000 interactions (or all, if fewer).
    pub mean_reward_last_1000: f64,
    /// Learning updates done during the run.
    pub updates: u64,
    /// The agent's losses at its last update (learning methods only).
    pub last_losses: Option<Losses>,
    /// Wall time of the run, in seconds.
    pub elapsed_s: f64,
    /// Mean of each measure over the run, keyed by measure name.
    pub measures: serde_json::Map<String, serde_json::Value>,
}

/// How actions are chosen.
enum Policy {
    Zero,
    Random,
    Greedy,
    Agent(Box<Agent>),
}

/// What a run has accumulated so far: everything its [`Summary`] is computed from, and the
/// partner's recent history the latent is computed from. A run's checkpoint saves it.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Progress {
    /// Interactions played.
    pub done: u64,
    total: f64,
    /// Rewards of the last 1,000 interactions.
    last: VecDeque<f64>,
    partners: BTreeSet<u64>,
    measure_sums: Vec<f64>,
    /// The last interactions, oldest first, as many as the latent needs.
    history: VecDeque<Interaction>,
    updates: u64,
    last_losses: Option<Losses>,
    /// Seconds spent playing, over every call of [`Simulation::play`].
    elapsed_s: f64,
}

/// One run of a method in an environment.
pub struct Simulation {
    env_name: &'static str,
    env: Box<dyn Environment>,
    method: Player,
    policy: Policy,
    seed: u64,
    p_switch: f64,
    learning: bool,
    mean_actions: bool,
    stream: u64,
    progress: Progress,
}

impl Simulation {
    /// A run of `method` in the environment `kind` built with `config`.
    ///
    /// A learning method gets a fresh agent with the default configuration seeded by `seed`;
    /// use [`Simulation::with_agent`] to bring another.
    ///
    /// Panics when `method` cannot play the environment ([`Player::plays`] says why).
    pub fn new(kind: EnvKind, config: EnvConfig, method: Player, seed: u64) -> Self {
        let p_switch = config.p_switch;
        let env = kind.build(config);
        if let Err(why) = method.plays(env.spec()) {
            panic!("{why}");
        }
        let policy = match method.learner() {
            None if method == Player::Zero => Policy::Zero,
            None if method == Player::Greedy => Policy::Greedy,
            None => Policy::Random,
            Some(m) => {
                let agent_config = crate::agents::AgentConfig::new().with_seed(seed);
                Policy::Agent(Box::new(Agent::new(m, env.spec(), agent_config)))
            }
        };
        Self::from_parts(env, method, policy, seed, p_switch)
    }

    /// A run of `agent` (a new one or one loaded from a checkpoint) in the environment `kind`.
    pub fn with_agent(kind: EnvKind, config: EnvConfig, agent: Agent, seed: u64) -> Self {
        let p_switch = config.p_switch;
        Self::in_env(kind.build(config), p_switch, agent, seed)
    }

    /// A run of `agent` in an environment built by the caller (a partner held fixed, say);
    /// `p_switch` is what the summary reports.
    pub fn in_env(env: Box<dyn Environment>, p_switch: f64, agent: Agent, seed: u64) -> Self {
        let method = match agent.method() {
            AgentMethod::Rili => Player::Rili,
            AgentMethod::Lili => Player::Lili,
            AgentMethod::Sili => Player::Sili,
            AgentMethod::Sac => Player::Sac,
            AgentMethod::Oracle => Player::Oracle,
        };
        Self::from_parts(env, method, Policy::Agent(Box::new(agent)), seed, p_switch)
    }

    fn from_parts(
        env: Box<dyn Environment>,
        method: Player,
        policy: Policy,
        seed: u64,
        p_switch: f64,
    ) -> Self {
        Self {
            env_name: env.spec().name,
            env,
            method,
            policy,
            seed,
            p_switch,
            learning: true,
            mean_actions: false,
            stream: 0,
            progress: Progress::default(),
        }
    }

    /// Stops (or resumes) learning: a frozen agent neither stores interactions nor updates,
    /// and samples its actions from the policy from the first interaction on.
    pub fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }

    /// While frozen, acts with the policy's mean action `bound · tanh(μ)` rather than a sample
    /// (no effect while learning).
    pub fn set_mean_actions(&mut self, on: bool) {
        self.mean_actions = on;
    }

    /// Stores this run's interactions as the replay memory's stream `stream` (0 by default), so
    /// that an agent continuing with a new partner never samples a window across the change.
    pub fn set_stream(&mut self, stream: u64) {
        self.stream = stream;
    }

    /// The learning agent, for methods that learn.
    pub fn agent(&self) -> Option<&Agent> {
        match &self.policy {
            Policy::Agent(a) => Some(a),
            Policy::Zero | Policy::Random | Policy::Greedy => None,
        }
    }

    /// The learning agent, to swap in one restored from a checkpoint.
    pub fn agent_mut(&mut self) -> Option<&mut Agent> {
        match &mut self.policy {
            Policy::Agent(a) => Some(a),
            Policy::Zero | Policy::Random | Policy::Greedy => None,
        }
    }

    /// Gives back the learning agent at the end of a run.
    pub fn into_agent(self) -> Option<Agent> {
        match self.policy {
            Policy::Agent(a) => Some(*a),
            Policy::Zero | Policy::Random | Policy::Greedy => None,
        }
    }

    /// The environment, for saving its state.
    pub fn env(&self) -> &dyn Environment {
        self.env.as_ref()
    }

    /// The environment, for restoring its state.
    pub fn env_mut(&mut self) -> &mut dyn Environment {
        self.env.as_mut()
    }

    /// What the run has accumulated so far.
    pub fn progress(&self) -> &Progress {
        &self.progress
    }

    /// Continues from `progress` saved by an earlier run of the same simulation (with the
    /// environment's state and the generator restored beside it).
    pub fn set_progress(&mut self, progress: Progress) {
        self.progress = progress;
    }

    /// The environment's measure names, for the CSV header.
    pub fn measure_names(&self) -> &'static [&'static str] {
        self.env.spec().measures
    }

    /// Plays `n` interactions from the start, handing each finished one to `on_row`.
    pub fn run(
        &mut self,
        n: u64,
        rng: &mut SeededRng,
        on_row: impl FnMut(&Row) -> anyhow::Result<()>,
    ) -> anyhow::Result<Summary> {
        self.start(rng);
        self.play(n, rng, on_row)?;
        Ok(self.summary())
    }

    /// Starts a run: the environment's first partner and strategy, nothing played yet.
    pub fn start(&mut self, rng: &mut SeededRng) {
        self.env.reset(rng);
        self.progress = Progress {
            measure_sums: vec![0.0; self.env.spec().measures.len()],
            ..Progress::default()
        };
    }

    /// Plays `n` more interactions, handing each finished one to `on_row`.
    ///
    /// A run played in several calls (with a checkpoint between them) draws the same numbers
    /// and writes the same rows as one played in a single call.
    pub fn play(
        &mut self,
        n: u64,
        rng: &mut SeededRng,
        mut on_row: impl FnMut(&Row) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let spec = self.env.spec().clone();
        let mode = match (self.learning, self.mean_actions) {
            (true, _) => Mode::Explore,
            (false, false) => Mode::Sample,
            (false, true) => Mode::Greedy,
        };
        let mut action = vec![0.0f32; spec.action_dim];
        let started = std::time::Instant::now();
        let p = &mut self.progress;
        for _ in 0..n {
            let mut reward = 0.0f64;
            let mut record = Interaction {
                states: Vec::with_capacity(spec.horizon * spec.state_dim),
                actions: Vec::with_capacity(spec.horizon * spec.action_dim),
                rewards: Vec::with_capacity(spec.horizon),
                oracle: Vec::new(),
                next_oracle: Vec::new(),
            };
            let latent = match &self.policy {
                Policy::Agent(agent) => agent.latent(p.history.make_contiguous(), rng),
                Policy::Zero | Policy::Random | Policy::Greedy => Vec::new(),
            };
            for t in 0..spec.horizon {
                let oracle = self.env.oracle();
                record.states.extend_from_slice(self.env.state());
                match &mut self.policy {
                    Policy::Zero => action.fill(0.0),
                    Policy::Random => action.iter_mut().for_each(|a| {
                        *a = rng.random_range(-spec.action_bound..=spec.action_bound)
                    }),
                    Policy::Greedy => {
                        let state = self.env.state();
                        for ((a, target), s) in action.iter_mut().zip(&oracle).zip(state) {
                            *a = clip(target - s, spec.action_bound);
                        }
                    }
                    Policy::Agent(agent) => {
                        action = agent.act(t, self.env.state(), &latent, &oracle, mode, rng);
                    }
                }
                let step = self.env.step(&action);
                record
                    .actions
                    .extend(action.iter().map(|a| clip(*a, spec.action_bound)));
                record.rewards.push(step.reward);
                record.oracle.extend_from_slice(&oracle);
                reward += step.reward as f64;
                if let Policy::Agent(agent) = &mut self.policy
                    && self.learning
                    && let Some(losses) = agent.update(rng)
                {
                    p.updates += 1;
                    p.last_losses = Some(losses);
                }
            }
            let outcome = self.env.end_interaction(rng);
            if let Policy::Agent(agent) = &mut self.policy {
                record.next_oracle = self.env.oracle();
                if p.history.len() == agent.history_len().max(1) {
                    p.history.pop_front();
                }
                p.history.push_back(record.clone());
                if self.learning {
                    agent.observe(self.stream, record);
                }
            }
            p.done += 1;
            p.partners.insert(outcome.partner);
            for (s, m) in p.measure_sums.iter_mut().zip(&outcome.measures) {
                *s += m;
            }
            p.total += reward;
            if p.last.len() == 1000 {
                p.last.pop_front();
            }
            p.last.push_back(reward);
            let row = Row {
                interaction: p.done,
                partner: outcome.partner,
                reward,
                measures: outcome.measures,
            };
            if let Err(e) = on_row(&row) {
                p.elapsed_s += started.elapsed().as_secs_f64();
                return Err(e);
            }
        }
        p.elapsed_s += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// The summary of what has been played so far.
    pub fn summary(&self) -> Summary {
        let p = &self.progress;
        let n = p.done.max(1) as f64;
        let measures = self
            .env
            .spec()
            .measures
            .iter()
            .zip(&p.measure_sums)
            .map(|(name, s)| (name.to_string(), serde_json::json!(s / n)))
            .collect();
        Summary {
            env: self.env_name.to_string(),
            method: self.method.name().to_string(),
            seed: self.seed,
            interactions: p.done,
            p_switch: self.p_switch,
            partners_met: p.partners.len() as u64,
            mean_reward: p.total / n,
            mean_reward_last_1000: p.last.iter().sum::<f64>() / p.last.len().max(1) as f64,
            updates: p.updates,
            last_losses: p.last_losses,
            elapsed_s: p.elapsed_s,
            measures,
        }
    }
}

/// The header of `interactions.csv` for an environment with these measures.
pub fn csv_header(measures: &[&str]) -> String {
    let mut header = String::from("interaction,partner,reward");
    for m in measures {
        header.push(',');
        header.push_str(m);
    }
    header
}

/// Writes one row of `interactions.csv`.
pub fn write_row(w: &mut impl std::io::Write, row: &Row) -> std::io::Result<()> {
    write!(w, "{},{},{}", row.interaction, row.partner, row.reward)?;
    for m in &row.measures {
        write!(w, ",{m}")?;
    }
    writeln!(w)
}
