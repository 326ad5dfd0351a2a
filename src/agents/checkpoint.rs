//! Checkpoints: every network, both optimiser states, the update count and the configuration
//! in one file, written atomically (a temporary file, then a rename).
//!
//! Layout: the magic line, then frames of `u64` little-endian length + bytes: a JSON header,
//! then burnpack records (actor, critics, target critics, their two Adam states, for RILI,
//! LILI and SILI the representation networks, their Adam state and with `rep_tau` their slow
//! copy, and with a learned α its logarithm and Adam state).

use std::fs::{self, File};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, bail, ensure};
use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use super::adam::adam;
use super::agent::{Agent, Representation};
use super::memory::{Interaction, Memory};
use super::{AgentConfig, Method};
use crate::envs::EnvSpec;

const MAGIC: &[u8] = b"rili-checkpoint v1\n";
const MEMORY_MAGIC: &[u8] = b"rili-memory v1\n";

/// What a checkpoint says about itself.
#[derive(Debug, Serialize, Deserialize)]
pub struct Header {
    /// The agent's method.
    pub method: Method,
    /// The environment it was built for.
    pub env: String,
    /// Updates done.
    pub updates: u64,
    /// Interactions observed.
    pub interactions_seen: u64,
    /// The hyper-parameters.
    pub config: AgentConfig,
    /// Reward centering's average reward (absent without reward centering).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward_center: Option<f32>,
}

/// A header as [`Agent::write_to`] writes it; hyper-parameters added since the checkpoint was
/// written take their defaults (the paper's values), as they were then.
pub fn parse_header(bytes: &[u8]) -> anyhow::Result<Header> {
    #[derive(Deserialize)]
    struct Stored {
        method: Method,
        env: String,
        updates: u64,
        interactions_seen: u64,
        config: serde_json::Map<String, serde_json::Value>,
        #[serde(default)]
        reward_center: Option<f32>,
    }
    let s: Stored = serde_json::from_slice(bytes).context("the checkpoint header is not valid")?;
    let config = AgentConfig::new()
        .with_overrides(&s.config)
        .map_err(|e| anyhow::anyhow!("the checkpoint header is not valid: {e}"))?;
    Ok(Header {
        method: s.method,
        env: s.env,
        updates: s.updates,
        interactions_seen: s.interactions_seen,
        config,
        reward_center: s.reward_center,
    })
}

fn bytes_of(r: Result<Bytes, burn::store::RecordError>) -> anyhow::Result<Vec<u8>> {
    Ok(
        r.map_err(|e| anyhow::anyhow!("serialising a record: {e:?}"))?
            .to_vec(),
    )
}

fn record<M: Module>(m: &M) -> anyhow::Result<Vec<u8>> {
    bytes_of(m.clone().into_record().into_bytes())
}

fn load_module<M: Module>(m: M, bytes: Vec<u8>) -> anyhow::Result<M> {
    let rec = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| anyhow::anyhow!("reading a record: {e:?}"))?;
    m.try_load_record(rec)
        .map_err(|e| anyhow::anyhow!("the checkpoint does not fit this network: {e:?}"))
}

/// Writes to `path` atomically: a sibling temporary file of this writer's own
/// ([`write_temporary`]), then renamed, so that writers racing for one path leave it whole.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let tmp = write_temporary(path, write)?;
    let renamed = fs::rename(&tmp, path);
    if renamed.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    renamed.with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// Writes a whole, flushed sibling of `path` under a name no other writer uses
/// (`<name>.<pid>.<n>.tmp`) and returns it; on an error nothing is left behind.
pub fn write_temporary(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> anyhow::Result<()>,
) -> anyhow::Result<PathBuf> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut name = path
        .file_name()
        .with_context(|| format!("{} names no file", path.display()))?
        .to_os_string();
    name.push(format!(
        ".{}.{}.tmp",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = path.with_file_name(name);
    let written = (|| {
        let file = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        anyhow::Ok(())
    })();
    match written {
        Ok(()) => Ok(tmp),
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// Writes one frame: its length as a little-endian `u64`, then the bytes.
pub fn frame(w: &mut impl Write, bytes: &[u8]) -> std::io::Result<()> {
    w.write_all(&(bytes.len() as u64).to_le_bytes())?;
    w.write_all(bytes)
}

/// Reads one frame written by [`frame`].
pub fn read_frame(r: &mut impl Read) -> anyhow::Result<Vec<u8>> {
    let mut len = [0u8; 8];
    r.read_exact(&mut len)
        .context("the checkpoint is truncated")?;
    let len = u64::from_le_bytes(len);
    ensure!(
        len < 1 << 32,
        "the checkpoint is corrupt (a frame of {len} bytes)"
    );
    let mut out = vec![0u8; len as usize];
    r.read_exact(&mut out)
        .context("the checkpoint is truncated")?;
    Ok(out)
}

impl Agent {
    /// Saves the agent (not its replay memory) to `path`.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        write_atomic(path, |w| self.write_to(w))
            .with_context(|| format!("saving the agent to {}", path.display()))
    }

    /// Writes the agent (not its replay memory) in the checkpoint format of [`Agent::save`].
    pub fn write_to(&self, w: &mut impl Write) -> anyhow::Result<()> {
        let header = Header {
            method: self.method,
            env: self.env.clone(),
            updates: self.updates,
            interactions_seen: self.interactions_seen,
            config: self.config.clone(),
            reward_center: self.sac.centres().then(|| self.sac.reward_center()),
        };
        let mut frames = vec![
            serde_json::to_vec(&header)?,
            record(&self.sac.actor)?,
            record(&self.sac.critics)?,
            record(&self.sac.target)?,
            bytes_of(self.sac.actor_opt.into_bytes())?,
            bytes_of(self.sac.critic_opt.into_bytes())?,
        ];
        match &self.rep {
            Representation::Rili(r) => {
                frames.push(record(&r.nets)?);
                frames.push(bytes_of(r.opt.into_bytes())?);
                if let Some(slow) = r.slow.copy() {
                    frames.push(record(slow)?);
                }
            }
            Representation::Lili(l) => {
                frames.push(record(&l.nets)?);
                frames.push(bytes_of(l.opt.into_bytes())?);
                if let Some(slow) = l.slow.copy() {
                    frames.push(record(slow)?);
                }
            }
            Representation::None => {}
        }
        if let Some((log_alpha, opt)) = &self.sac.log_alpha {
            frames.push(record(log_alpha)?);
            frames.push(bytes_of(opt.into_bytes())?);
        }
        w.write_all(MAGIC)?;
        for f in &frames {
            frame(w, f)?;
        }
        Ok(())
    }

    /// Reads only the header of a checkpoint.
    pub fn read_header(path: &Path) -> anyhow::Result<Header> {
        let mut r = open(path)?;
        parse_header(&read_frame(&mut r)?)
    }

    /// Loads an agent saved by [`Agent::save`], refusing one of another method or environment.
    pub fn load(path: &Path, method: Method, spec: &EnvSpec) -> anyhow::Result<Self> {
        let file = File::open(path)
            .with_context(|| format!("opening the checkpoint {}", path.display()))?;
        Self::read_from(&mut BufReader::new(file), method, spec)
            .map_err(|e| anyhow::anyhow!("{}: {e:#}", path.display()))
    }

    /// Reads an agent written by [`Agent::write_to`], refusing one of another method or
    /// environment.
    pub fn read_from(r: &mut impl Read, method: Method, spec: &EnvSpec) -> anyhow::Result<Self> {
        let mut magic = vec![0u8; MAGIC.len()];
        r.read_exact(&mut magic)
            .ok()
            .filter(|_| magic == MAGIC)
            .context("not a rili checkpoint")?;
        let header = parse_header(&read_frame(r)?)?;
        if header.method != method || header.env != spec.name {
            bail!(
                "it holds a {} agent for {}, not a {} agent for {}",
                header.method,
                header.env,
                method,
                spec.name
            );
        }
        let mut agent = Agent::new(method, spec, header.config.clone());
        agent.updates = header.updates;
        agent.interactions_seen = header.interactions_seen;
        let sac = &mut agent.sac;
        sac.reward_center = header.reward_center.unwrap_or(0.0);
        sac.actor = load_module(sac.actor.clone(), read_frame(r)?)?;
        sac.critics = load_module(sac.critics.clone(), read_frame(r)?)?;
        sac.target = load_module(sac.target.clone(), read_frame(r)?)?;
        sac.actor_opt = optimizer(read_frame(r)?)?;
        sac.critic_opt = optimizer(read_frame(r)?)?;
        match &mut agent.rep {
            Representation::Rili(x) => {
                x.nets = load_module(x.nets.clone(), read_frame(r)?)?;
                x.opt = optimizer(read_frame(r)?)?;
                x.slow.load(|slow| load_module(slow, read_frame(r)?))?;
            }
            Representation::Lili(x) => {
                x.nets = load_module(x.nets.clone(), read_frame(r)?)?;
                x.opt = optimizer(read_frame(r)?)?;
                x.slow.load(|slow| load_module(slow, read_frame(r)?))?;
            }
            Representation::None => {}
        }
        if let Some((log_alpha, opt)) = &mut agent.sac.log_alpha {
            *log_alpha = load_module(log_alpha.clone(), read_frame(r)?)?;
            *opt = optimizer(read_frame(r)?)?;
        }
        Ok(agent)
    }
}

fn optimizer(bytes: Vec<u8>) -> anyhow::Result<burn::optim::ModuleOptimizer> {
    adam()
        .from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| anyhow::anyhow!("reading an optimiser state: {e:?}"))
}

fn open(path: &Path) -> anyhow::Result<BufReader<File>> {
    let file =
        File::open(path).with_context(|| format!("opening the checkpoint {}", path.display()))?;
    let mut r = BufReader::new(file);
    let mut magic = vec![0u8; MAGIC.len()];
    r.read_exact(&mut magic)
        .ok()
        .filter(|_| magic == MAGIC)
        .with_context(|| format!("{} is not a rili checkpoint", path.display()))?;
    Ok(r)
}

fn floats(w: &mut impl Write, xs: &[f32]) -> std::io::Result<()> {
    w.write_all(&(xs.len() as u32).to_le_bytes())?;
    for x in xs {
        w.write_all(&x.to_le_bytes())?;
    }
    Ok(())
}

fn read_floats(r: &mut impl Read) -> anyhow::Result<Vec<f32>> {
    let mut len = [0u8; 4];
    r.read_exact(&mut len)?;
    let mut buf = vec![0u8; u32::from_le_bytes(len) as usize * 4];
    r.read_exact(&mut buf)?;
    Ok(buf
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Saves a replay memory (for `simulate --save`; the server rebuilds its memory from SQLite).
pub fn save_memory(memory: &Memory, path: &Path) -> anyhow::Result<()> {
    write_atomic(path, |w| write_memory(memory, w))
        .with_context(|| format!("saving the replay memory to {}", path.display()))
}

/// Writes a replay memory in the format of [`save_memory`].
pub fn write_memory(memory: &Memory, w: &mut impl Write) -> anyhow::Result<()> {
    w.write_all(MEMORY_MAGIC)?;
    w.write_all(&(memory.window() as u32).to_le_bytes())?;
    w.write_all(&(memory.len() as u64).to_le_bytes())?;
    for (stream, i) in memory.iter() {
        w.write_all(&stream.to_le_bytes())?;
        for xs in [&i.states, &i.actions, &i.rewards, &i.oracle, &i.next_oracle] {
            floats(w, xs)?;
        }
    }
    Ok(())
}

/// Loads a replay memory written by [`save_memory`].
pub fn load_memory(path: &Path) -> anyhow::Result<Memory> {
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    read_memory(&mut BufReader::new(file))
        .with_context(|| format!("reading the replay memory {}", path.display()))
}

/// Reads a replay memory written by [`write_memory`].
pub fn read_memory(r: &mut impl Read) -> anyhow::Result<Memory> {
    let mut magic = vec![0u8; MEMORY_MAGIC.len()];
    r.read_exact(&mut magic)?;
    ensure!(magic == MEMORY_MAGIC, "not a rili replay memory");
    let mut u32b = [0u8; 4];
    r.read_exact(&mut u32b)?;
    let mut memory = Memory::new(u32::from_le_bytes(u32b) as usize);
    let mut u64b = [0u8; 8];
    r.read_exact(&mut u64b)?;
    for _ in 0..u64::from_le_bytes(u64b) {
        r.read_exact(&mut u64b)?;
        let stream = u64::from_le_bytes(u64b);
        let interaction = Interaction {
            states: read_floats(r)?,
            actions: read_floats(r)?,
            rewards: read_floats(r)?,
            oracle: read_floats(r)?,
            next_oracle: read_floats(r)?,
        };
        memory.push(stream, interaction);
    }
    Ok(memory)
}
