//! Seed derivation: independent, reproducible streams from (base seed, index).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// SplitMix64's finaliser: a bijective 64-bit mix.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of stream `index` under `base`.
pub fn stream_seed(base: u64, index: u64) -> u64 {
    mix64(mix64(base) ^ mix64(index.wrapping_add(0x5eed)))
}

/// The random stream of env `index` under base seed `base`.
pub fn env_rng(base: u64, index: usize) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(stream_seed(base, index as u64))
}

/// The stream that picks which of an episode's starts a smaller team takes when episodes are
/// played in the fixed (sequential) order: a function of the episode's seed alone.
pub fn episode_start_rng(episode_seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(stream_seed(episode_seed, 0x57a7))
}
