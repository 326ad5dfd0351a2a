//! A run's phases after learning, each from the final model, and the bound's KL term.

use std::fs;
use std::io::Write;
use std::path::Path;

use anyhow::Context;

use super::{ENV_FILE, KL_FILE, learning_env, segment_file};
use crate::agents::Agent;
use crate::agents::checkpoint::write_atomic;
use crate::envs::circle::{Circle, CircleDynamics};
use crate::envs::circle_n::{CircleN, Partners};
use crate::envs::circle_ood::{CircleOod, OodRule};
use crate::envs::{EnvConfig, Environment};
use crate::experiments::plan::{RunSpec, Segment, SegmentPartner};
use crate::rng::stream;
use crate::sim::{AGENT_FILE, MEMORY_FILE, Simulation, csv_header, write_row};

/// Windows of the replay memory the bound's KL term is averaged over.
const KL_WINDOWS: usize = 1000;

/// Runs with a partner pool (the bound experiment) measure the KL term of the PAC-Bayes bound
/// with the partners they learned with, from the final model and memory.
pub(super) fn write_kl(spec: &RunSpec, dir: &Path) -> anyhow::Result<()> {
    let method = spec.method.learner().expect("experiment runs learn");
    let learned = learning_env(spec).spec().clone();
    let mut agent = Agent::load(&dir.join(AGENT_FILE), method, &learned)?;
    agent.set_memory(crate::agents::checkpoint::load_memory(
        &dir.join(MEMORY_FILE),
    )?);
    let mut rng = stream(spec.seed, u64::MAX);
    let kl = agent
        .dynamics_kl(KL_WINDOWS, &mut rng)
        .with_context(|| format!("{}: no KL term for {}", spec.id, spec.method.name()))?;
    let json = serde_json::json!({ "kl": kl, "windows": KL_WINDOWS });
    write_atomic(&dir.join(KL_FILE), |w| {
        serde_json::to_writer_pretty(&mut *w, &json)?;
        Ok(writeln!(w)?)
    })
}

/// The environment of a phase after learning, from the environment learning ended with; `None`
/// for a partner the run never met (a short run of Circle-N meets few partners).
fn segment_env(
    partner: &SegmentPartner,
    dir: &Path,
) -> anyhow::Result<Option<Box<dyn Environment>>> {
    let fixed = EnvConfig {
        p_switch: 0.0,
        ..EnvConfig::default()
    };
    let learned = || -> anyhow::Result<CircleN> {
        let path = dir.join(ENV_FILE);
        let bytes = fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let mut env = CircleN::new(EnvConfig::default());
        env.load_state(&bytes)
            .with_context(|| format!("{} is not a Circle-N state", path.display()))?;
        Ok(env)
    };
    Ok(Some(match partner {
        SegmentPartner::CircleDynamics(d) => {
            let dynamics = CircleDynamics::ALL[*d as usize - 1];
            Box::new(Circle::with_dynamics(fixed, dynamics))
        }
        SegmentPartner::OodRule(r) => {
            Box::new(CircleOod::with_rule(fixed, OodRule::ALL[*r as usize - 1]))
        }
        SegmentPartner::CircleNMet(k) => {
            let env = learned()?;
            let Some(step) = env.met.get(k - 1) else {
                return Ok(None);
            };
            Box::new(CircleN::with_partners(
                fixed,
                Partners::Sequence {
                    steps: vec![*step],
                    every: u64::MAX,
                },
            ))
        }
        SegmentPartner::CircleNPool => {
            let env = learned()?;
            Box::new(CircleN::with_partners(
                fixed,
                Partners::Sequence {
                    steps: env.pool,
                    every: crate::experiments::plan::BOUND_PER_PARTNER,
                },
            ))
        }
        SegmentPartner::CircleNNew => Box::new(CircleN::with_partners(
            fixed,
            Partners::Every(crate::experiments::plan::BOUND_PER_PARTNER),
        )),
    }))
}

/// Plays phase `k` after learning from the final model and writes its rows at once (only the
/// header for a partner the run never met).
pub(super) fn play_segment(
    spec: &RunSpec,
    k: usize,
    segment: &Segment,
    dir: &Path,
    on: &mut dyn FnMut(u64),
) -> anyhow::Result<()> {
    let method = spec.method.learner().expect("experiment runs learn");
    let Some(env) = segment_env(&segment.partner, dir)? else {
        let header = csv_header(learning_env(spec).spec().measures);
        return write_atomic(&dir.join(segment_file(segment)), |w| {
            Ok(writeln!(w, "{header}")?)
        });
    };
    // The agent was built for the environment it learned in (the same sizes as this one).
    let learned = learning_env(spec).spec().clone();
    let mut agent = Agent::load(&dir.join(AGENT_FILE), method, &learned)?;
    if segment.learn {
        agent.set_memory(crate::agents::checkpoint::load_memory(
            &dir.join(MEMORY_FILE),
        )?);
    }
    let mut sim = Simulation::in_env(env, 0.0, agent, spec.seed);
    sim.set_learning(segment.learn);
    // The new partner's interactions form a stream of their own in the replay memory.
    sim.set_stream(1);
    let mut rng = stream(spec.seed, k as u64 + 1);
    sim.start(&mut rng);
    let mut rows = Vec::new();
    writeln!(rows, "{}", csv_header(sim.measure_names()))?;
    sim.play(segment.interactions, &mut rng, |row| {
        write_row(&mut rows, row)?;
        if row.interaction % 10 == 0 {
            on(row.interaction);
        }
        Ok(())
    })?;
    write_atomic(
        &dir.join(segment_file(segment)),
        |w| Ok(w.write_all(&rows)?),
    )
}
