//! The simulation driver: one method plays one environment for N interactions (no I/O).
//!
//! `rili simulate`, the benches and the tests all run experiments through [`Simulation`], so
//! the numbers in the README come from the same loop a user runs.

use rand::Rng;
use rand::rngs::StdRng;
use serde::Serialize;

use crate::agents::{Agent, Interaction, Losses, Method as AgentMethod, Mode};
use crate::envs::{EnvConfig, EnvKind, Environment, HORIZON, clip};

/// The methods `rili simulate --method` accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Always the zero action: the ego stays home.
    Zero,
    /// Uniformly random actions in the action box.
    Random,
    /// RILI, learning online.
    Rili,
    /// LILI, learning online.
    Lili,
    /// SILI, learning online.
    Sili,
    /// SAC without a partner model, learning online.
    Sac,
    /// SAC that sees the partner's true strategy, learning online.
    Oracle,
}

impl Method {
    /// The name used on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Method::Zero => "zero",
            Method::Random => "random",
            Method::Rili => "rili",
            Method::Lili => "lili",
            Method::Sili => "sili",
            Method::Sac => "sac",
            Method::Oracle => "oracle",
        }
    }

    /// The learning method behind this one, if it learns.
    pub fn learner(self) -> Option<AgentMethod> {
        match self {
            Method::Zero | Method::Random => None,
            Method::Rili => Some(AgentMethod::Rili),
            Method::Lili => Some(AgentMethod::Lili),
            Method::Sili => Some(AgentMethod::Sili),
            Method::Sac => Some(AgentMethod::Sac),
            Method::Oracle => Some(AgentMethod::Oracle),
        }
    }
}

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
    /// Method name.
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
    Agent(Box<Agent>),
}

/// One run of a method in an environment.
pub struct Simulation {
    kind: EnvKind,
    env: Box<dyn Environment>,
    method: Method,
    policy: Policy,
    seed: u64,
    p_switch: f64,
}

impl Simulation {
    /// A run of `method` in the environment `kind` built with `config`.
    ///
    /// A learning method gets a fresh agent with the default configuration seeded by `seed`;
    /// use [`Simulation::with_agent`] to bring another.
    pub fn new(kind: EnvKind, config: EnvConfig, method: Method, seed: u64) -> Self {
        let p_switch = config.p_switch;
        let env = kind.build(config);
        let policy = match method.learner() {
            None if method == Method::Zero => Policy::Zero,
            None => Policy::Random,
            Some(m) => {
                let agent_config = crate::agents::AgentConfig::new().with_seed(seed);
                Policy::Agent(Box::new(Agent::new(m, env.spec(), agent_config)))
            }
        };
        Self {
            kind,
            env,
            method,
            policy,
            seed,
            p_switch,
        }
    }

    /// A run of `agent` (a new one or one loaded from a checkpoint) in the environment `kind`.
    pub fn with_agent(kind: EnvKind, config: EnvConfig, agent: Agent, seed: u64) -> Self {
        let method = match agent.method() {
            AgentMethod::Rili => Method::Rili,
            AgentMethod::Lili => Method::Lili,
            AgentMethod::Sili => Method::Sili,
            AgentMethod::Sac => Method::Sac,
            AgentMethod::Oracle => Method::Oracle,
        };
        Self {
            kind,
            p_switch: config.p_switch,
            env: kind.build(config),
            method,
            policy: Policy::Agent(Box::new(agent)),
            seed,
        }
    }

    /// The learning agent, for methods that learn.
    pub fn agent(&self) -> Option<&Agent> {
        match &self.policy {
            Policy::Agent(a) => Some(a),
            Policy::Zero | Policy::Random => None,
        }
    }

    /// Gives back the learning agent at the end of a run.
    pub fn into_agent(self) -> Option<Agent> {
        match self.policy {
            Policy::Agent(a) => Some(*a),
            Policy::Zero | Policy::Random => None,
        }
    }

    /// The environment's measure names, for the CSV header.
    pub fn measure_names(&self) -> &'static [&'static str] {
        self.env.spec().measures
    }

    /// Plays `n` interactions, handing each finished one to `on_row`.
    pub fn run(
        &mut self,
        n: u64,
        rng: &mut StdRng,
        mut on_row: impl FnMut(&Row) -> anyhow::Result<()>,
    ) -> anyhow::Result<Summary> {
        let spec = self.env.spec().clone();
        self.env.reset(rng);
        let mut total = 0.0;
        let mut last = std::collections::VecDeque::with_capacity(1000);
        let mut partners = std::collections::HashSet::new();
        let mut measure_sums = vec![0.0; spec.measures.len()];
        let mut action = vec![0.0f32; spec.action_dim];
        let mut history: std::collections::VecDeque<Interaction> = Default::default();
        let mut updates = 0;
        let mut last_losses = None;
        let started = std::time::Instant::now();
        for i in 1..=n {
            let mut reward = 0.0f64;
            let mut record = Interaction {
                states: Vec::with_capacity(HORIZON * spec.state_dim),
                actions: Vec::with_capacity(HORIZON * spec.action_dim),
                rewards: Vec::with_capacity(HORIZON),
                oracle: Vec::new(),
                next_oracle: Vec::new(),
            };
            let latent = match &self.policy {
                Policy::Agent(agent) => agent.latent(history.make_contiguous(), rng),
                Policy::Zero | Policy::Random => Vec::new(),
            };
            for _ in 0..HORIZON {
                let oracle = self.env.oracle();
                record.states.extend_from_slice(self.env.state());
                match &mut self.policy {
                    Policy::Zero => action.fill(0.0),
                    Policy::Random => action.iter_mut().for_each(|a| {
                        *a = rng.random_range(-spec.action_bound..=spec.action_bound)
                    }),
                    Policy::Agent(agent) => {
                        action = agent.act(self.env.state(), &latent, &oracle, Mode::Explore, rng);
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
                    && let Some(losses) = agent.update(rng)
                {
                    updates += 1;
                    last_losses = Some(losses);
                }
            }
            let outcome = self.env.end_interaction(rng);
            if let Policy::Agent(agent) = &mut self.policy {
                record.next_oracle = self.env.oracle();
                if history.len() == agent.history_len().max(1) {
                    history.pop_front();
                }
                history.push_back(record.clone());
                agent.observe(0, record);
            }
            partners.insert(outcome.partner);
            for (s, m) in measure_sums.iter_mut().zip(&outcome.measures) {
                *s += m;
            }
            total += reward;
            if last.len() == 1000 {
                last.pop_front();
            }
            last.push_back(reward);
            on_row(&Row {
                interaction: i,
                partner: outcome.partner,
                reward,
                measures: outcome.measures,
            })?;
        }
        let measures = spec
            .measures
            .iter()
            .zip(&measure_sums)
            .map(|(name, s)| (name.to_string(), serde_json::json!(s / n.max(1) as f64)))
            .collect();
        Ok(Summary {
            env: self.kind.name().to_string(),
            method: self.method.name().to_string(),
            seed: self.seed,
            interactions: n,
            p_switch: self.p_switch,
            partners_met: partners.len() as u64,
            mean_reward: total / n.max(1) as f64,
            mean_reward_last_1000: last.iter().sum::<f64>() / last.len().max(1) as f64,
            updates,
            last_losses,
            elapsed_s: started.elapsed().as_secs_f64(),
            measures,
        })
    }
}

/// Feeds `agent` `n` interactions of uniformly random actions in a fresh `kind` environment,
/// as one stream (for benchmarks and tests that need a filled replay memory).
pub fn fill_memory(agent: &mut Agent, kind: EnvKind, n: usize, rng: &mut StdRng) {
    let mut env = kind.build(EnvConfig::default());
    let spec = env.spec().clone();
    env.reset(rng);
    for _ in 0..n {
        let mut record = Interaction {
            states: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            oracle: Vec::new(),
            next_oracle: Vec::new(),
        };
        for _ in 0..HORIZON {
            let action: Vec<f32> = (0..spec.action_dim)
                .map(|_| rng.random_range(-spec.action_bound..=spec.action_bound))
                .collect();
            record.states.extend_from_slice(env.state());
            record.oracle.extend(env.oracle());
            record.rewards.push(env.step(&action).reward);
            record.actions.extend(action);
        }
        env.end_interaction(rng);
        record.next_oracle = env.oracle();
        agent.observe(0, record);
    }
}
