//! Counter-based random streams (ARCHITECTURE.md §5): every draw of the crate comes from ChaCha8
//! keyed by the 32 bytes `(seed, env_index, episode, group)` (little endian u64s), one stream per
//! group, so a sample depends on nothing but its key: not on the thread, the batch size, or what
//! else was sampled before.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Key groups of the counter-based streams.
#[derive(Clone, Copy, Debug)]
#[repr(u64)]
pub enum Stream {
    /// Gimbal parameters.
    Params = 1,
    /// Disturbances.
    Disturbance = 2,
    /// Base motion.
    Base = 3,
    /// Sensor parameters.
    Sensors = 4,
    /// Sensor noise during the episode.
    Noise = 5,
    /// Task-level draws (initial state, reference) made by the environments.
    Task = 6,
}

/// The 32-byte key of `(seed, env_index, episode, stream)`.
pub fn key(seed: u64, env_index: u64, episode: u64, stream: Stream) -> [u8; 32] {
    let mut k = [0u8; 32];
    k[..8].copy_from_slice(&seed.to_le_bytes());
    k[8..16].copy_from_slice(&env_index.to_le_bytes());
    k[16..24].copy_from_slice(&episode.to_le_bytes());
    k[24..].copy_from_slice(&(stream as u64).to_le_bytes());
    k
}

/// The generator of `(seed, env_index, episode, stream)`.
pub fn stream(seed: u64, env_index: u64, episode: u64, s: Stream) -> ChaCha8Rng {
    ChaCha8Rng::from_seed(key(seed, env_index, episode, s))
}
