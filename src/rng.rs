//! The one random number generator of the crate, whose state can be saved and restored.
//!
//! [`SeededRng`] is ChaCha with 12 rounds, the algorithm behind rand 0.9's `StdRng`: the same
//! seed gives the same stream as `StdRng::seed_from_u64`. Unlike `StdRng` it exposes its
//! position, so a learning run can be checkpointed and continued exactly.

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

/// The seeded generator every environment, agent and run draws from.
pub type SeededRng = rand_chacha::ChaCha12Rng;

/// Where a [`SeededRng`] stands: enough to rebuild it mid-stream.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: u128,
}

impl RngState {
    /// The state of `rng`.
    pub fn of(rng: &SeededRng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos(),
        }
    }

    /// A generator at exactly this state.
    pub fn restore(&self) -> SeededRng {
        let mut rng = SeededRng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// The generator for `seed` on its own `stream`: stream 0 is `SeededRng::seed_from_u64(seed)`;
/// other streams give independent sequences from the same seed (a run's later phases).
pub fn stream(seed: u64, stream: u64) -> SeededRng {
    let mut rng = SeededRng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, RngCore};

    #[test]
    fn the_generator_draws_what_rands_std_rng_draws_for_the_same_seed() {
        let mut ours = SeededRng::seed_from_u64(3);
        let mut std = rand::rngs::StdRng::seed_from_u64(3);
        for _ in 0..1000 {
            assert_eq!(ours.next_u32(), std.next_u32());
            assert_eq!(ours.random::<f64>(), std.random::<f64>());
            assert_eq!(
                ours.random_range(-0.2f32..=0.2),
                std.random_range(-0.2f32..=0.2)
            );
        }
    }

    #[test]
    fn a_restored_generator_continues_the_same_stream() {
        let mut rng = SeededRng::seed_from_u64(11);
        // An odd number of 32-bit draws leaves the position inside a 64-bit word.
        for _ in 0..77 {
            rng.next_u32();
        }
        let saved = RngState::of(&rng);
        let mut restored = saved.restore();
        for _ in 0..500 {
            assert_eq!(rng.next_u64(), restored.next_u64());
            assert_eq!(rng.next_u32(), restored.next_u32());
        }
    }

    #[test]
    fn stream_zero_is_the_seeded_generator_and_other_streams_differ() {
        let mut a = stream(5, 0);
        let mut b = SeededRng::seed_from_u64(5);
        assert_eq!(a.next_u64(), b.next_u64());
        let mut c = stream(5, 1);
        assert_ne!(stream(5, 0).next_u64(), c.next_u64());
    }
}
