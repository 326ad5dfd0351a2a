//! A learner's pretraining on the study's simulated partners, before anyone plays.

use anyhow::Context;
use std::sync::mpsc::Receiver;

use super::{LearnerOptions, Msg, Shared};
use crate::agents::Agent;
use crate::agents::checkpoint::save_memory;
use crate::envs::EnvConfig;
use crate::rng::SeededRng;
use crate::sim::Simulation;

/// Pretrains on the study's simulated partners with the simulation's schedule; `None` when a
/// shutdown arrived first (it is acknowledged at once).
pub(super) fn pretrain(
    agent: Agent,
    opts: &LearnerOptions,
    rx: &Receiver<Msg>,
    shared: &Shared,
    rng: &mut SeededRng,
) -> anyhow::Result<Option<Agent>> {
    let n = opts.pretrain_interactions;
    tracing::info!(
        "pretraining {} for {} on {n} interactions",
        opts.method,
        opts.game
    );
    shared.status.lock().expect("status lock").pretraining = Some((0, n));
    let mut sim = Simulation::with_agent(opts.game.env(), EnvConfig::default(), agent, opts.seed);
    let mut stopped = None;
    let run = sim.run(n, rng, |row| {
        if row.interaction % 10 == 0 || row.interaction == n {
            shared.status.lock().expect("status lock").pretraining = Some((row.interaction, n));
        }
        // Nobody can play before pretraining ends, so the only message is a shutdown.
        if let Ok(Msg::Shutdown(ack)) = rx.try_recv() {
            stopped = Some(ack);
            anyhow::bail!("stopped");
        }
        Ok(())
    });
    if let Some(ack) = stopped {
        tracing::info!(
            "pretraining of {} stopped after a shutdown request",
            opts.method
        );
        let _ = ack.send(Ok(()));
        return Ok(None);
    }
    run?;
    let agent = sim
        .into_agent()
        .expect("a learning simulation has an agent");
    save_memory(agent.memory(), &opts.pretraining_memory)
        .context("saving the pretraining memory")?;
    Ok(Some(agent))
}
