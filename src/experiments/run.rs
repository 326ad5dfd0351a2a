//! One run of a plan: its learning phase, checkpointed as it goes, then its phases after
//! learning, each from the final model.
//!
//! A run's directory holds what `rili simulate` writes (`interactions.csv`, `summary.json`,
//! `agent.ckpt`, `memory.bin`), the final environment (`env.bin`), one `segment-<name>.csv` per
//! phase after learning, and `done.json` once everything is written. While it learns,
//! `checkpoint.bin` holds the agent, its replay memory, the environment, the generator and the
//! rows' length so far; a run stopped at any moment continues from there and writes the same
//! files, byte for byte, as a run never stopped. `end.bin` keeps the generator's position and
//! the running tallies at the end of learning, so that a longer run of the same learning can
//! carry on from there ([`carry_on`]).

use std::fs::{self, File, OpenOptions};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;

use anyhow::{Context, bail, ensure};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::plan::{Preset, RunSpec, Segment};
use crate::agents::checkpoint::{frame, read_frame, read_memory, write_atomic, write_memory};
use crate::agents::{Agent, AgentConfig};
use crate::envs::circle_n::{CircleN, Partners};
use crate::envs::{EnvConfig, EnvKind, Environment};
use crate::rng::{RngState, SeededRng};
use crate::sim::{AGENT_FILE, MEMORY_FILE};
use crate::sim::{Progress, Simulation, csv_header, write_row};

mod segments;

use segments::{play_segment, write_kl};

/// The learning phase's rows, as `rili simulate` writes them.
pub const INTERACTIONS_FILE: &str = "interactions.csv";
/// The learning phase's summary, as `rili simulate` writes it.
pub const SUMMARY_FILE: &str = "summary.json";
/// The checkpoint of a learning phase under way.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
/// The environment at the end of learning (the partners a Circle-N run met).
pub const ENV_FILE: &str = "env.bin";
/// The rest of the learning's state at its end: with `agent.ckpt` and `memory.bin`, what a
/// longer run of the same learning carries on from.
pub const END_FILE: &str = "end.bin";
/// The bound experiment's KL term, measured with the training partners.
pub const KL_FILE: &str = "kl.json";
/// Written last: the run is finished.
pub const DONE_FILE: &str = "done.json";

const MAGIC: &[u8] = b"rili-run-checkpoint v1\n";
const END_MAGIC: &[u8] = b"rili-run-end v1\n";

/// The file of a phase after learning.
pub fn segment_file(segment: &Segment) -> String {
    format!("segment-{}.csv", segment.name)
}

/// What a run reports while it goes.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Interactions played so far out of the run's total (learning and later phases).
    Progress {
        /// Interactions played.
        done: u64,
        /// Interactions in all.
        total: u64,
    },
    /// The run was finished before and was skipped.
    Skipped,
    /// The run is finished.
    Finished {
        /// Seconds spent on it in this call.
        elapsed_s: f64,
    },
}

/// What `done.json` says.
#[derive(Debug, Serialize, Deserialize)]
pub struct Done {
    /// The run's id.
    pub id: String,
    /// Seconds of learning (over every start of the run).
    pub learning_s: f64,
    /// Seconds of the phases after learning.
    pub segments_s: f64,
}

/// The state of a learning phase in `checkpoint.bin`, beside the agent and its memory.
#[derive(Serialize, Deserialize)]
struct Saved {
    id: String,
    csv_len: u64,
    rng: RngState,
    env: Vec<u8>,
    progress: Progress,
}

/// True once the run has written everything.
pub fn is_done(dir: &Path) -> bool {
    dir.join(DONE_FILE).exists()
}

/// Runs `spec` in `dir`, continuing whatever an earlier call left, checkpointing the learning
/// every `checkpoint_every` interactions; `on` hears of its progress.
pub fn run(
    spec: &RunSpec,
    preset: Preset,
    dir: &Path,
    checkpoint_every: u64,
    on: &mut dyn FnMut(Event),
) -> anyhow::Result<()> {
    ensure!(checkpoint_every > 0, "checkpoints need a positive interval");
    if is_done(dir) {
        on(Event::Skipped);
        return Ok(());
    }
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let started = std::time::Instant::now();
    let total = spec.total_interactions();
    if !dir.join(SUMMARY_FILE).exists() {
        learn(spec, preset, dir, checkpoint_every, &mut |done| {
            on(Event::Progress { done, total })
        })?;
    }
    let _ = fs::remove_file(dir.join(CHECKPOINT_FILE));
    if spec.pool.is_some() && !dir.join(KL_FILE).exists() {
        write_kl(spec, dir)?;
    }
    let learning_s = read_summary_elapsed(dir)?;
    let segments_started = std::time::Instant::now();
    let mut before = spec.interactions;
    for (k, segment) in spec.segments.iter().enumerate() {
        if !dir.join(segment_file(segment)).exists() {
            // What was done before this phase, so that a run whose learning was taken or
            // finished earlier first reports where it stands.
            on(Event::Progress {
                done: before,
                total,
            });
            play_segment(spec, k, segment, dir, &mut |done| {
                on(Event::Progress {
                    done: before + done,
                    total,
                })
            })
            .with_context(|| format!("{}: phase {}", spec.id, segment.name))?;
        }
        before += segment.interactions;
    }
    let done = Done {
        id: spec.id.clone(),
        learning_s,
        segments_s: segments_started.elapsed().as_secs_f64(),
    };
    write_atomic(&dir.join(DONE_FILE), |w| {
        serde_json::to_writer_pretty(&mut *w, &done)?;
        Ok(writeln!(w)?)
    })?;
    on(Event::Finished {
        elapsed_s: started.elapsed().as_secs_f64(),
    });
    Ok(())
}

fn read_summary_elapsed(dir: &Path) -> anyhow::Result<f64> {
    let path = dir.join(SUMMARY_FILE);
    let text = fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let summary: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    Ok(summary["elapsed_s"].as_f64().unwrap_or(0.0))
}

/// The agent's hyper-parameters of a run: the preset's, with the run's own overrides, and its
/// seed.
pub fn agent_config(preset: Preset, spec: &RunSpec) -> anyhow::Result<AgentConfig> {
    let base = preset.config();
    let config = match &spec.config {
        None => base,
        Some(overrides) => base
            .with_overrides(overrides)
            .map_err(|e| anyhow::anyhow!("{}: {e}", spec.id))?,
    };
    Ok(config.with_seed(spec.seed))
}

/// The environment a run learns in.
fn learning_env(spec: &RunSpec) -> Box<dyn Environment> {
    let config = EnvConfig {
        p_switch: spec.p_switch,
        ..EnvConfig::default()
    };
    match (spec.env, spec.pool) {
        (EnvKind::CircleN, Some(n)) => Box::new(CircleN::with_partners(config, Partners::Pool(n))),
        (kind, _) => kind.build(config),
    }
}

/// The learning phase: exactly `rili simulate --env E --method M --seed S --switch P
/// --interactions N --threads 1`, in pieces of `every` interactions with a checkpoint after each.
fn learn(
    spec: &RunSpec,
    preset: Preset,
    dir: &Path,
    every: u64,
    on: &mut dyn FnMut(u64),
) -> anyhow::Result<()> {
    let method = spec
        .method
        .learner()
        .with_context(|| format!("{} does not learn", spec.method.name()))?;
    let env = learning_env(spec);
    let agent = Agent::new(method, env.spec(), agent_config(preset, spec)?);
    let mut sim = Simulation::in_env(env, spec.p_switch, agent, spec.seed);
    let csv_path = dir.join(INTERACTIONS_FILE);
    let checkpoint = dir.join(CHECKPOINT_FILE);
    let (mut rng, mut csv) = if checkpoint.exists() {
        let (rng, csv_len) = restore(&checkpoint, spec, &mut sim)
            .with_context(|| format!("resuming from {}", checkpoint.display()))?;
        let file = OpenOptions::new()
            .write(true)
            .open(&csv_path)
            .with_context(|| format!("opening {}", csv_path.display()))?;
        let len = file.metadata()?.len();
        ensure!(
            len >= csv_len,
            "{} is shorter than its checkpoint says ({len} < {csv_len} bytes)",
            csv_path.display()
        );
        file.set_len(csv_len)?;
        let mut w = BufWriter::new(file);
        std::io::Seek::seek(&mut w, std::io::SeekFrom::End(0))?;
        (rng, w)
    } else {
        let mut rng = SeededRng::seed_from_u64(spec.seed);
        sim.start(&mut rng);
        let file =
            File::create(&csv_path).with_context(|| format!("creating {}", csv_path.display()))?;
        let mut w = BufWriter::new(file);
        writeln!(w, "{}", csv_header(sim.measure_names()))?;
        (rng, w)
    };
    on(sim.progress().done);
    while sim.progress().done < spec.interactions {
        let done = sim.progress().done;
        let n = (every - done % every).min(spec.interactions - done);
        sim.play(n, &mut rng, |row| {
            write_row(&mut csv, row)?;
            if row.interaction % 10 == 0 {
                on(row.interaction);
            }
            Ok(())
        })?;
        csv.flush()?;
        csv.get_ref().sync_data()?;
        let csv_len = csv.get_ref().metadata()?.len();
        save(&checkpoint, spec, &sim, &rng, csv_len)?;
    }
    csv.flush()?;
    let csv_len = csv.get_ref().metadata()?.len();
    drop(csv);
    let agent = sim.agent().expect("experiment runs learn");
    agent.save(&dir.join(AGENT_FILE))?;
    crate::agents::checkpoint::save_memory(agent.memory(), &dir.join(MEMORY_FILE))?;
    let env_state = sim.env().save_state();
    write_atomic(&dir.join(ENV_FILE), |w| Ok(w.write_all(&env_state)?))?;
    let end = postcard::to_allocvec(&state(spec, &sim, &rng, csv_len))?;
    write_atomic(&dir.join(END_FILE), |w| {
        w.write_all(END_MAGIC)?;
        Ok(frame(w, &end)?)
    })?;
    let summary = sim.summary();
    write_atomic(&dir.join(SUMMARY_FILE), |w| {
        w.write_all(serde_json::to_string_pretty(&summary)?.as_bytes())?;
        Ok(writeln!(w)?)
    })
}

fn save(
    path: &Path,
    spec: &RunSpec,
    sim: &Simulation,
    rng: &SeededRng,
    csv_len: u64,
) -> anyhow::Result<()> {
    let agent = sim.agent().expect("experiment runs learn");
    let mut agent_bytes = Vec::new();
    agent
        .write_to(&mut agent_bytes)
        .with_context(|| format!("serialising the agent for {}", path.display()))?;
    let mut memory = Vec::new();
    write_memory(agent.memory(), &mut memory)
        .with_context(|| format!("serialising the replay memory for {}", path.display()))?;
    write_checkpoint(path, &state(spec, sim, rng, csv_len), &agent_bytes, &memory)
}

/// The checkpoint's layout: [`MAGIC`], then the state, the agent and its memory, a frame each.
fn write_checkpoint(path: &Path, saved: &Saved, agent: &[u8], memory: &[u8]) -> anyhow::Result<()> {
    write_atomic(path, |w| {
        w.write_all(MAGIC)?;
        frame(w, &postcard::to_allocvec(saved)?)?;
        frame(w, agent)?;
        frame(w, memory)?;
        Ok(())
    })
    .with_context(|| format!("writing the checkpoint {}", path.display()))
}

fn state(spec: &RunSpec, sim: &Simulation, rng: &SeededRng, csv_len: u64) -> Saved {
    Saved {
        id: spec.id.clone(),
        csv_len,
        rng: RngState::of(rng),
        env: sim.env().save_state(),
        progress: sim.progress().clone(),
    }
}

/// The interactions a finished learning phase in `dir` played, if it kept its end
/// (`end.bin`); `None` for one finished before runs kept it.
pub fn learned_to(dir: &Path) -> anyhow::Result<Option<u64>> {
    let path = dir.join(END_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let saved = read_end(&path)?;
    Ok(Some(saved.progress.done))
}

/// The interactions a checkpoint in `dir` had played when it was taken, if there is one.
pub fn checkpointed_to(dir: &Path) -> anyhow::Result<Option<u64>> {
    let path = dir.join(CHECKPOINT_FILE);
    if !path.exists() {
        return Ok(None);
    }
    Ok(Some(
        open_saved(&path, MAGIC, CHECKPOINT_KIND)?.1.progress.done,
    ))
}

fn read_end(path: &Path) -> anyhow::Result<Saved> {
    Ok(open_saved(path, END_MAGIC, "the end of a rili learning phase")?.1)
}

const CHECKPOINT_KIND: &str = "a rili run checkpoint";

/// Opens a file that begins with `magic` and a [`Saved`] state: the state, and the reader at
/// what follows it.
fn open_saved(path: &Path, magic: &[u8], kind: &str) -> anyhow::Result<(BufReader<File>, Saved)> {
    let mut r =
        BufReader::new(File::open(path).with_context(|| format!("opening {}", path.display()))?);
    let mut found = vec![0u8; magic.len()];
    r.read_exact(&mut found)?;
    ensure!(found == magic, "{} is not {kind}", path.display());
    let saved = postcard::from_bytes(&read_frame(&mut r)?)?;
    Ok((r, saved))
}

/// Makes the finished learning phase in `from` the start of the run `id` in `to`: its rows,
/// and a checkpoint at its end that [`run`] goes on from, as from any checkpoint. The run then
/// writes what it writes learning from the start (the learning of a shorter run is the first
/// part of a longer one's, row for row).
pub fn carry_on(from: &Path, to: &Path, id: &str) -> anyhow::Result<()> {
    let mut saved = read_end(&from.join(END_FILE))?;
    saved.id = id.to_string();
    let read = |name: &str| {
        let path = from.join(name);
        fs::read(&path).with_context(|| format!("reading {}", path.display()))
    };
    let (agent, memory) = (read(AGENT_FILE)?, read(MEMORY_FILE)?);
    let rows = read(INTERACTIONS_FILE)?;
    ensure!(
        rows.len() as u64 == saved.csv_len,
        "{} is not the length its end.bin says ({} bytes, not {})",
        from.join(INTERACTIONS_FILE).display(),
        rows.len(),
        saved.csv_len
    );
    // The rows before the checkpoint that names them, so that a copy cut short is never taken.
    write_atomic(&to.join(INTERACTIONS_FILE), |w| Ok(w.write_all(&rows)?))?;
    write_checkpoint(&to.join(CHECKPOINT_FILE), &saved, &agent, &memory)
}

/// Puts the checkpoint's agent, memory, environment and progress into `sim`; returns the
/// generator and the length of the rows written when it was taken.
fn restore(path: &Path, spec: &RunSpec, sim: &mut Simulation) -> anyhow::Result<(SeededRng, u64)> {
    let (mut r, saved) = open_saved(path, MAGIC, CHECKPOINT_KIND)?;
    if saved.id != spec.id {
        bail!("it belongs to the run {}, not {}", saved.id, spec.id);
    }
    let method = spec.method.learner().expect("experiment runs learn");
    let spec_env = sim.env().spec().clone();
    let mut agent = Agent::read_from(&mut read_frame(&mut r)?.as_slice(), method, &spec_env)?;
    agent.set_memory(read_memory(&mut read_frame(&mut r)?.as_slice())?);
    *sim.agent_mut().expect("experiment runs learn") = agent;
    sim.env_mut()
        .load_state(&saved.env)
        .context("the environment's state does not fit")?;
    sim.set_progress(saved.progress);
    Ok((saved.rng.restore(), saved.csv_len))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::plan::{Experiment, Plan, Sizes};

    #[test]
    fn a_run_resumed_between_phases_first_reports_what_was_done_before() {
        let sizes = Sizes {
            seeds: 1,
            interactions: 20,
            eval_interactions: 10,
            preset: Preset::Paper,
        };
        let plan = Plan::new(Experiment::Ood, sizes);
        let spec = plan.runs.iter().find(|r| r.method.name() == "sac").unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let mut first = Vec::new();
        run(spec, Preset::Paper, dir, 10, &mut |e| first.push(e)).unwrap();
        assert_eq!(first[0], Event::Progress { done: 0, total: 60 });

        // Learning and the first three phases are done; the fourth is played again.
        let last = spec.segments.last().unwrap();
        fs::remove_file(dir.join(DONE_FILE)).unwrap();
        fs::remove_file(dir.join(segment_file(last))).unwrap();
        let mut again = Vec::new();
        run(spec, Preset::Paper, dir, 10, &mut |e| again.push(e)).unwrap();
        assert_eq!(
            again[0],
            Event::Progress {
                done: 50,
                total: 60
            }
        );
        assert_eq!(
            again[1],
            Event::Progress {
                done: 60,
                total: 60
            }
        );
        assert!(matches!(again[2], Event::Finished { .. }));
    }
}
