//! The replay memory: whole interactions, grouped into streams, sampled as windows.
//!
//! A stream is one partner's sequence of interactions (one simulated run, or one study
//! participant with one robot). A window is `w` consecutive interactions of one stream, so
//! the representation learns how one partner's strategy changes, never a jump between people.

use std::collections::HashMap;

use crate::envs::{EnvConfig, EnvKind};
use crate::rng::SeededRng;
use rand::Rng;

/// One finished interaction, as the agents learn from it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interaction {
    /// The state before each action: `H × state_dim`, row-major.
    pub states: Vec<f32>,
    /// The clipped actions taken: `H × action_dim`.
    pub actions: Vec<f32>,
    /// The step rewards: `H`.
    pub rewards: Vec<f32>,
    /// The Oracle's view before each action: `H × oracle_dim` (empty outside simulation).
    pub oracle: Vec<f32>,
    /// The Oracle's view at the start of the next interaction (empty outside simulation).
    pub next_oracle: Vec<f32>,
}

impl Interaction {
    /// Number of steps.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// True for an interaction without steps (never stored).
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// The experience τ flattened as `[s_1, r_1, s_2, r_2, …, s_H, r_H]`, each reward multiplied
    /// by `reward_scale` (1 for the raw rewards).
    pub fn tau_into(&self, out: &mut Vec<f32>, reward_scale: f32) {
        let s = self.states.len() / self.len();
        for (state, r) in self.states.chunks_exact(s).zip(&self.rewards) {
            out.extend_from_slice(state);
            out.push(r * reward_scale);
        }
    }
}

/// All stored interactions, with the windows that can be drawn from them.
#[derive(Clone, Debug, Default)]
pub struct Memory {
    items: Vec<Interaction>,
    /// For each item, the index of the previous interaction of its stream.
    prev: Vec<Option<usize>>,
    /// For each item, how many predecessors it has in its stream (capped at `window − 1`).
    depth: Vec<usize>,
    /// The last item of each stream.
    last_of: HashMap<u64, usize>,
    /// Items that end a full window.
    ends: Vec<usize>,
    window: usize,
}

impl Memory {
    /// An empty memory that samples windows of `window` consecutive interactions.
    pub fn new(window: usize) -> Self {
        assert!(window >= 1, "a window holds at least one interaction");
        Self {
            window,
            ..Self::default()
        }
    }

    /// Interactions stored.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Windows that can be drawn.
    pub fn windows(&self) -> usize {
        self.ends.len()
    }

    /// The window length.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Appends an interaction to the end of `stream`.
    pub fn push(&mut self, stream: u64, interaction: Interaction) {
        let index = self.items.len();
        let prev = self.last_of.insert(stream, index);
        let depth = prev.map_or(0, |p| (self.depth[p] + 1).min(self.window - 1));
        self.items.push(interaction);
        self.prev.push(prev);
        self.depth.push(depth);
        if depth + 1 >= self.window {
            self.ends.push(index);
        }
    }

    /// Draws `n` windows uniformly (with replacement); each is oldest first.
    ///
    /// Returns an empty list when no full window exists yet.
    pub fn sample(&self, n: usize, rng: &mut SeededRng) -> Vec<Vec<&Interaction>> {
        if self.ends.is_empty() {
            return Vec::new();
        }
        (0..n)
            .map(|_| {
                let end = self.ends[rng.random_range(0..self.ends.len())];
                self.window_ending_at(end)
            })
            .collect()
    }

    fn window_ending_at(&self, end: usize) -> Vec<&Interaction> {
        let mut out = Vec::with_capacity(self.window);
        let mut at = Some(end);
        while out.len() < self.window {
            let i = at.expect("window ends have enough predecessors");
            out.push(&self.items[i]);
            at = self.prev[i];
        }
        out.reverse();
        out
    }

    /// Every stored interaction with its stream, in the order they were pushed.
    pub fn iter(&self) -> impl Iterator<Item = (u64, &Interaction)> {
        let mut stream_of = vec![0u64; self.items.len()];
        // Walk each stream back from its last item to label every item with its stream.
        for (&stream, &last) in &self.last_of {
            let mut at = Some(last);
            while let Some(i) = at {
                stream_of[i] = stream;
                at = self.prev[i];
            }
        }
        stream_of.into_iter().zip(self.items.iter())
    }
}

/// Feeds `agent` `n` interactions of uniformly random actions in a fresh `kind` environment,
/// as one stream (for benchmarks and tests that need a filled replay memory).
pub fn fill_memory(agent: &mut super::Agent, kind: EnvKind, n: usize, rng: &mut SeededRng) {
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
        for _ in 0..spec.horizon {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn tagged(x: f32) -> Interaction {
        Interaction {
            states: vec![x; 2],
            actions: vec![0.0; 2],
            rewards: vec![x],
            oracle: Vec::new(),
            next_oracle: Vec::new(),
        }
    }

    #[test]
    fn windows_never_mix_streams() {
        let mut m = Memory::new(3);
        // Two streams interleaved: stream 1 gets 1, 2, 3, 4; stream 2 gets 10, 20.
        for (s, x) in [(1, 1.0), (2, 10.0), (1, 2.0), (1, 3.0), (2, 20.0), (1, 4.0)] {
            m.push(s, tagged(x));
        }
        assert_eq!(m.len(), 6);
        assert_eq!(m.windows(), 2);
        let mut rng = SeededRng::seed_from_u64(0);
        for w in m.sample(50, &mut rng) {
            let xs: Vec<f32> = w.iter().map(|i| i.rewards[0]).collect();
            assert!(xs == [1.0, 2.0, 3.0] || xs == [2.0, 3.0, 4.0], "{xs:?}");
        }
    }

    #[test]
    fn no_window_is_drawn_before_one_exists() {
        let mut m = Memory::new(5);
        for x in 0..4 {
            m.push(0, tagged(x as f32));
        }
        assert!(m.sample(3, &mut SeededRng::seed_from_u64(0)).is_empty());
        m.push(0, tagged(4.0));
        assert_eq!(m.sample(3, &mut SeededRng::seed_from_u64(0)).len(), 3);
    }

    #[test]
    fn tau_interleaves_states_and_rewards() {
        let i = Interaction {
            states: vec![1.0, 2.0, 3.0, 4.0],
            actions: vec![0.0; 4],
            rewards: vec![-5.0, -6.0],
            oracle: Vec::new(),
            next_oracle: Vec::new(),
        };
        let mut tau = Vec::new();
        i.tau_into(&mut tau, 1.0);
        assert_eq!(tau, vec![1.0, 2.0, -5.0, 3.0, 4.0, -6.0]);
    }

    #[test]
    fn iteration_keeps_streams_and_order() {
        let mut m = Memory::new(1);
        for (s, x) in [(7, 1.0), (8, 2.0), (7, 3.0)] {
            m.push(s, tagged(x));
        }
        let seen: Vec<(u64, f32)> = m.iter().map(|(s, i)| (s, i.rewards[0])).collect();
        assert_eq!(seen, vec![(7, 1.0), (8, 2.0), (7, 3.0)]);
    }
}
