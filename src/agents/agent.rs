//! One agent interface for every caller: `latent`/`act`/`plan`, `observe`, `update`.

use crate::rng::SeededRng;
use burn::module::Module;
use burn::prelude::*;
use rand::SeedableRng;

use super::lili::{self, Lili, LiliNets};
use super::memory::{Interaction, Memory};
use super::nets::{cpu_device, flush_subnormals, matrix, values};
use super::planner::{Planner, PlannerRep};
use super::rili::{self, Rili, RiliNets};
use super::sac::{Sac, SacLosses, SacSettings};
use super::{AgentConfig, Method};
use crate::envs::EnvSpec;

mod batches;

use batches::pair_batch;
pub(super) use batches::{time_share, window_batch};

/// How `act` chooses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The training schedule: uniform random while exploring, then sampled from the policy.
    Explore,
    /// Always sampled from the policy.
    Sample,
    /// The policy's mean action, `bound · tanh(μ)`.
    Greedy,
}

/// The losses of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Losses {
    /// The representation loss before the step (absent for SAC and Oracle).
    pub representation: Option<f32>,
    /// SAC's losses.
    pub sac: SacLosses,
}

/// A whole interaction planned ahead: the latent, then every action and state.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The latent held for the interaction.
    pub latent: Vec<f32>,
    /// The ego's states: `(H + 1) × state_dim`, home first.
    pub states: Vec<f32>,
    /// The actions: `H × action_dim`.
    pub actions: Vec<f32>,
}

/// The representation beside SAC.
pub(super) enum Representation {
    None,
    Rili(Rili),
    Lili(Lili),
}

impl Representation {
    /// One representation step on `windows`; its loss before the step (`None` without one).
    fn step(
        &mut self,
        windows: &[Vec<&Interaction>],
        scale: f32,
        rng: &mut SeededRng,
        device: &Device,
    ) -> Option<f32> {
        match self {
            Self::Rili(r) => Some(r.update(&window_batch(windows, scale), rng, device)),
            Self::Lili(l) => Some(l.update(&pair_batch(windows, scale), device)),
            Self::None => None,
        }
    }

    /// Moves the slow copy of the representation, if any, towards it.
    fn follow(&mut self) {
        match self {
            Self::Rili(r) => r.slow.follow(&r.nets),
            Self::Lili(l) => l.slow.follow(&l.nets),
            Self::None => {}
        }
    }
}

/// A learning agent: SAC plus the representation of its method, and its replay memory.
pub struct Agent {
    pub(super) method: Method,
    pub(super) env: String,
    pub(super) spec: EnvSpec,
    pub(super) config: AgentConfig,
    pub(super) sac: Sac,
    pub(super) rep: Representation,
    pub(super) memory: Memory,
    pub(super) updates: u64,
    pub(super) interactions_seen: u64,
    pub(super) device: Device,
}

impl Agent {
    /// A fresh agent of `method` for the environment `spec`.
    pub fn new(method: Method, spec: &EnvSpec, config: AgentConfig) -> Self {
        let device = cpu_device();
        let mut rng = SeededRng::seed_from_u64(config.seed);
        let (s, z) = (spec.state_dim, config.z_dim);
        let rep = match method {
            Method::Rili => Representation::Rili(Rili::new(
                RiliNets::new(
                    s,
                    spec.horizon,
                    z,
                    config.p_dim,
                    config.rep_hidden,
                    &mut rng,
                    &device,
                ),
                config.rep_lr,
                config.rep_tau,
            )),
            Method::Lili | Method::Sili => Representation::Lili(Lili::new(
                LiliNets::new(s, spec.horizon, z, config.rep_hidden, &mut rng, &device),
                config.rep_lr,
                config.rep_tau,
            )),
            Method::Sac | Method::Oracle => Representation::None,
        };
        let latent_dim = latent_dim(method, &config);
        let oracle_dim = if method == Method::Oracle {
            spec.oracle_dim
        } else {
            0
        };
        let settings = SacSettings {
            hidden: config.sac_hidden,
            lr: config.sac_lr,
            gamma: config.gamma as f32,
            tau: config.tau,
            alpha: config.alpha as f32,
            critic_layer_norm: config.critic_layer_norm,
            reward_centering: config.reward_centering as f32,
            target_entropy: config.auto_alpha.then(|| {
                config
                    .target_entropy
                    .unwrap_or_else(|| default_target_entropy(spec.action_dim, spec.action_bound))
                    as f32
            }),
        };
        let sac = Sac::new(
            s + usize::from(config.time_input) + latent_dim + oracle_dim,
            spec.action_dim,
            spec.action_bound,
            settings,
            &mut rng,
            &device,
        );
        let window = match method {
            Method::Rili => rili::WINDOW,
            Method::Lili | Method::Sili => lili::WINDOW,
            Method::Sac | Method::Oracle => 1,
        };
        Self {
            method,
            env: spec.name.to_string(),
            spec: spec.clone(),
            config,
            sac,
            rep,
            memory: Memory::new(window),
            updates: 0,
            interactions_seen: 0,
            device,
        }
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The environment the agent was built for.
    pub fn env_name(&self) -> &str {
        &self.env
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// Learning updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Interactions observed so far (over every stream).
    pub fn interactions_seen(&self) -> u64 {
        self.interactions_seen
    }

    /// The replay memory.
    pub fn memory(&self) -> &Memory {
        &self.memory
    }

    /// Replaces the replay memory (after a restart, rebuilt from stored interactions).
    pub fn set_memory(&mut self, memory: Memory) {
        assert_eq!(
            memory.window(),
            self.memory.window(),
            "memory of another method"
        );
        self.memory = memory;
    }

    /// Lets each update use a second thread (off by default): SAC's two critics side by side and
    /// its actor's step in two halves of the batch (the representation step stays on one
    /// thread). The same update to float rounding, not bit for bit.
    ///
    /// Worth it when one agent learns alone on a machine with a spare core (`rili simulate`,
    /// `rili bench update`); the study server leaves it off, as its two robots already learn on
    /// one core each.
    pub fn set_two_threads(&mut self, on: bool) {
        self.sac.set_two_threads(on);
    }

    /// Whether updates use a second thread; see [`Agent::set_two_threads`].
    pub fn two_threads(&self) -> bool {
        self.sac.two_threads()
    }

    /// Size of the latent the policy sees (0 for SAC and Oracle).
    pub fn latent_dim(&self) -> usize {
        latent_dim(self.method, &self.config)
    }

    /// How many past interactions the latent is computed from.
    pub fn history_len(&self) -> usize {
        match self.method {
            Method::Rili => rili::HISTORY,
            Method::Lili | Method::Sili => 1,
            Method::Sac | Method::Oracle => 0,
        }
    }

    /// True while actions are uniformly random under [`Mode::Explore`].
    pub fn exploring(&self) -> bool {
        self.interactions_seen < self.config.random_interactions
    }

    /// A frozen copy of the policy and representation for inference (no graph, no
    /// optimisers, no memory): the study server plans with it while learning goes on.
    pub fn planner(&self) -> Planner {
        let rep = match &self.rep {
            Representation::Rili(r) => PlannerRep::Rili(r.slow.reader(&r.nets)),
            Representation::Lili(l) => PlannerRep::Lili(l.slow.reader(&l.nets)),
            Representation::None => PlannerRep::None,
        };
        Planner {
            method: self.method,
            spec: self.spec.clone(),
            latent_dim: self.latent_dim(),
            history_len: self.history_len(),
            exploring: self.exploring(),
            updates: self.updates,
            actor: self.sac.actor.valid(),
            plain: Default::default(),
            rep,
            rep_reward_scale: self.config.rep_reward_scale as f32,
            time_input: self.config.time_input,
            latent_means: self.config.latent_means,
            device: self.device.clone().inner(),
        }
    }

    /// The latent for the next interaction; see [`Planner::latent`].
    pub fn latent(&self, history: &[Interaction], rng: &mut SeededRng) -> Vec<f32> {
        self.planner().latent(history, rng)
    }

    /// One action; see [`Planner::act`].
    pub fn act(
        &self,
        step: usize,
        state: &[f32],
        latent: &[f32],
        oracle: &[f32],
        mode: Mode,
        rng: &mut SeededRng,
    ) -> Vec<f32> {
        self.planner().act(step, state, latent, oracle, mode, rng)
    }

    /// A whole interaction planned ahead; see [`Planner::plan`].
    pub fn plan(
        &self,
        history: &[Interaction],
        transition: impl Fn(&[f32], &[f32]) -> Vec<f32>,
        mode: Mode,
        rng: &mut SeededRng,
    ) -> Plan {
        self.planner().plan(history, transition, mode, rng)
    }

    /// Stores a finished interaction at the end of `stream` (one partner's sequence).
    pub fn observe(&mut self, stream: u64, interaction: Interaction) {
        assert_eq!(
            interaction.len(),
            self.spec.horizon,
            "interactions have {} steps",
            self.spec.horizon
        );
        self.memory.push(stream, interaction);
        self.interactions_seen += 1;
    }

    /// True once enough interactions are stored for the schedule's updates.
    pub fn ready(&self) -> bool {
        self.memory.len() > self.config.learn_after && self.memory.windows() > 0
    }

    /// `rep_updates` representation steps, the first on the windows SAC learns from and the
    /// others on fresh ones, and one SAC step (with `critic_updates` − 1 more critic steps) on
    /// freshly sampled windows.
    ///
    /// Returns `None`, doing nothing, while the agent is not [`Agent::ready`]. The calling
    /// thread flushes subnormal floats to zero from then on ([`flush_subnormals`]).
    pub fn update(&mut self, rng: &mut SeededRng) -> Option<Losses> {
        if !self.ready() {
            return None;
        }
        flush_subnormals();
        let windows = self.memory.sample(self.config.batch_windows, rng);
        let scale = self.config.rep_reward_scale as f32;
        let representation = self.rep.step(&windows, scale, rng, &self.device);
        for _ in 1..self.config.rep_updates {
            let windows = self.memory.sample(self.config.batch_windows, rng);
            self.rep.step(&windows, scale, rng, &self.device);
        }
        self.rep.follow();
        let latents = self.latents(&windows, rng);
        let transitions = self.transitions(&windows, &latents);
        let sac = self.sac.update(&transitions, rng);
        for _ in 1..self.config.critic_updates {
            let windows = self.memory.sample(self.config.batch_windows, rng);
            let latents = self.latents(&windows, rng);
            let transitions = self.transitions(&windows, &latents);
            self.sac.critic_update(&transitions, rng);
        }
        self.updates += 1;
        Some(Losses {
            representation,
            sac,
        })
    }

    /// The latents of SAC's batch from the current representation: each window's last
    /// interaction's (rows `0..b`), then the next interaction's (rows `b..2b`); empty for SAC
    /// and Oracle.
    fn latents(&self, windows: &[Vec<&Interaction>], rng: &mut SeededRng) -> Vec<f32> {
        let b = windows.len();
        let inner = self.device.clone().inner();
        let scale = self.config.rep_reward_scale as f32;
        match &self.rep {
            Representation::Rili(r) => {
                // Interaction 5's latent from τ1..τ4, the next interaction's from τ2..τ5.
                let taus = window_batch(windows, scale).taus;
                let nets = r.slow.reader(&r.nets);
                let tau_dim = taus.len() / (b * rili::WINDOW);
                let z = nets.strategies(matrix(taus, b * rili::WINDOW, tau_dim, &inner));
                let zd = z.dims()[1];
                let z = z.reshape([b, rili::WINDOW, zd]);
                let both = Tensor::cat(
                    vec![
                        z.clone().narrow(1, 0, rili::HISTORY),
                        z.narrow(1, 1, rili::HISTORY),
                    ],
                    0,
                );
                values(nets.latents(both, self.config.latent_means, rng))
            }
            Representation::Lili(l) => {
                let mut taus = pair_batch(windows, scale).taus;
                for w in windows {
                    w[1].tau_into(&mut taus, scale);
                }
                let tau_dim = taus.len() / (2 * b);
                values(
                    l.slow
                        .reader(&l.nets)
                        .encode(matrix(taus, 2 * b, tau_dim, &inner)),
                )
            }
            Representation::None => Vec::new(),
        }
    }

    /// RILI: the mean KL divergence of the dynamics posterior to its prior N(0, I) (summed over
    /// its dimensions) over `windows` windows drawn from the replay memory: the KL term of the
    /// PAC-Bayes bound, measured with the partners the agent learned with. `None` for the other
    /// methods or an empty memory.
    pub fn dynamics_kl(&self, windows: usize, rng: &mut SeededRng) -> Option<f64> {
        let Representation::Rili(r) = &self.rep else {
            return None;
        };
        let windows = self.memory.sample(windows, rng);
        if windows.is_empty() {
            return None;
        }
        let inner = self.device.clone().inner();
        let mut taus = Vec::new();
        for w in &windows {
            for i in &w[..rili::HISTORY] {
                i.tau_into(&mut taus, self.config.rep_reward_scale as f32);
            }
        }
        let m = windows.len();
        let tau_dim = taus.len() / (m * rili::HISTORY);
        let nets = r.nets.valid();
        let z = nets.strategies(matrix(taus, m * rili::HISTORY, tau_dim, &inner));
        let zd = z.dims()[1];
        let kl = values(nets.dynamics_kl(z.reshape([m, rili::HISTORY, zd])));
        Some(kl.iter().map(|x| *x as f64).sum::<f64>() / m as f64)
    }
}

/// The target entropy of automatic α when none is given: the usual −dim(A) for actions in
/// `[-1, 1]`, carried into the actions' own box `[-bound, bound]` (the policy's log-density
/// includes the scaling, `dim · ln bound`). For Circle's ±0.2 that is −5.22, where −2 would lie
/// next to the box's largest entropy, 2 ln 0.4 = −1.83, and hold the policy near uniform.
pub fn default_target_entropy(action_dim: usize, bound: f32) -> f64 {
    let dim = action_dim as f64;
    -dim + dim * f64::from(bound).ln()
}

fn latent_dim(method: Method, config: &AgentConfig) -> usize {
    match method {
        Method::Rili => 2 * config.z_dim + config.p_dim,
        Method::Lili | Method::Sili => config.z_dim,
        Method::Sac | Method::Oracle => 0,
    }
}
