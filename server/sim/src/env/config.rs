//! Configuration of a vectorized env.

use serde::{Deserialize, Serialize};

use crate::sensors::SensorSet;
use crate::sensors::audio::AudioConfig;
use crate::sensors::depth::DepthConfig;
use crate::task::{RewardConfig, Split};

/// How each env picks its next episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeOrder {
    /// Uniformly at random from the split, from the env's own seeded stream.
    Random,
    /// Env i plays the split's episodes i, i + N, i + 2N, … in file order, cycling.
    Sequential,
}

/// A vectorized env's configuration. Defaults: the paper's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvConfig {
    /// Benchmark scene name.
    pub scene: String,
    pub num_envs: usize,
    /// Sensors of each agent (1..=4 agents).
    pub agents: Vec<SensorSet>,
    pub split: Split,
    pub order: EpisodeOrder,
    pub depth: DepthConfig,
    pub audio: AudioConfig,
    /// `None`: the paper's design for the scene.
    pub reward: Option<RewardConfig>,
    /// `None`: the scene's horizon.
    pub horizon: Option<u32>,
    /// Expose the centralized-training `state` group (never part of an agent's observation).
    pub state: bool,
    /// Base seed: env i's episode stream follows from (seed, first_env + i).
    pub seed: u64,
    /// Global index of this batch's first env when it is one shard of a larger vectorized env
    /// (spread across servers, say); 0 otherwise.
    pub first_env: usize,
    /// Envs in the whole vectorized env this batch is a shard of (`None`: `num_envs`). The
    /// sequential order strides by it, so shards play exactly the episodes the whole would.
    pub total_envs: Option<usize>,
    /// Worker threads for stepping; `None`: rayon's global pool.
    pub threads: Option<usize>,
}

impl EnvConfig {
    /// A config for `scene` with `num_envs` envs of the given team, paper defaults otherwise.
    pub fn new(scene: &str, num_envs: usize, agents: Vec<SensorSet>) -> EnvConfig {
        EnvConfig {
            scene: scene.to_string(),
            num_envs,
            agents,
            split: Split::Train,
            order: EpisodeOrder::Random,
            depth: DepthConfig::default(),
            audio: AudioConfig::default(),
            reward: None,
            horizon: None,
            state: false,
            seed: 0,
            first_env: 0,
            total_envs: None,
            threads: None,
        }
    }
}

/// Most envs in one vectorized env.
pub const MAX_ENVS: usize = 65_536;
