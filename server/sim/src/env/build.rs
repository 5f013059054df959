//! Building a [`SimVecEnv`](super::SimVecEnv)'s parts from a config, one job per function:
//! the config's own checks, the episode split, the team's instructions, the outputs (camera
//! caches, the soundscape, row sizes), the batch, the slots and the thread pool.

use std::sync::Arc;

use crona_lang::{EmbeddingTable, Targets};

use crate::rng::env_rng;
use crate::sensors::Sensor;
use crate::sensors::audio::{Listener, MAX_IR_CACHE_MB, audio_world};
use crate::sensors::depth::{depth_cache, rgb_cache};
use crate::task::runner::{AgentPose, MAX_AGENTS};
use crate::task::{EpisodeMetrics, EpisodeRunner, EpisodeSet, ResolvedEpisode, RewardConfig};
use crate::world::World;

use super::Batch;
use super::config::{EnvConfig, MAX_ENVS};
use super::error::EnvError;
use super::parallel::Outputs;
use super::slot::{Slot, modality};
use super::tensor::{Tensor, TensorSpec};

pub(super) fn config_error(field: &'static str, problem: String) -> EnvError {
    EnvError::Config { field, problem }
}

/// The config's checks that need nothing else: env counts, the team, depth and audio
/// parameters. Returns the envs of the whole vectorized env.
pub(super) fn check_config(config: &EnvConfig) -> Result<usize, EnvError> {
    if config.num_envs == 0 || config.num_envs > MAX_ENVS {
        return Err(config_error(
            "num_envs",
            format!("is {}, must be in 1..={MAX_ENVS}", config.num_envs),
        ));
    }
    let total_envs = config.total_envs.unwrap_or(config.num_envs);
    if config.first_env + config.num_envs > total_envs || total_envs > MAX_ENVS {
        return Err(config_error(
            "total_envs",
            format!(
                "is {total_envs}, must be in first_env + num_envs ({})..={MAX_ENVS}",
                config.first_env + config.num_envs
            ),
        ));
    }
    let num_agents = config.agents.len();
    if num_agents == 0 || num_agents > MAX_AGENTS {
        return Err(config_error(
            "agents",
            format!("has {num_agents} agents, must have 1..={MAX_AGENTS}"),
        ));
    }
    for (a, sensors) in config.agents.iter().enumerate() {
        if sensors.iter().next().is_none() {
            return Err(config_error("agents", format!("agent {a} has no sensor")));
        }
    }
    config.depth.validate()?;
    if config.audio.ir_cache_mb > MAX_IR_CACHE_MB {
        return Err(config_error(
            "audio.ir_cache_mb",
            format!(
                "is {} MB, must be at most {MAX_IR_CACHE_MB} MB",
                config.audio.ir_cache_mb
            ),
        ));
    }
    Ok(total_envs)
}

/// The episodes of the config's split, checked against the world and the team.
pub(super) fn split_episodes(
    config: &EnvConfig,
    world: &World,
    episodes: &EpisodeSet,
) -> Result<Vec<ResolvedEpisode>, EnvError> {
    let num_agents = config.agents.len();
    if episodes.file().scene_hash != world.scene().content_hash() {
        return Err(EnvError::Episodes(
            crate::task::EpisodeError::SceneVersion {
                scene: episodes.file().scene.clone(),
                file_hash: episodes.file().scene_hash.clone(),
                scene_hash: format!(
                    "{} ({})",
                    world.scene().content_hash(),
                    world.scene().name()
                ),
            },
        ));
    }
    let split_episodes: Vec<ResolvedEpisode> =
        episodes.split(config.split).into_iter().cloned().collect();
    if split_episodes.is_empty() {
        return Err(config_error(
            "split",
            format!("the episode set has no {} episodes", config.split.name()),
        ));
    }
    let starts = split_episodes
        .iter()
        .map(|e| e.starts.len())
        .min()
        .unwrap_or(0);
    if num_agents > starts {
        return Err(config_error(
            "agents",
            format!(
                "{num_agents} agents, but the episodes have {starts} starts each; generate episodes with more agents"
            ),
        ));
    }
    Ok(split_episodes)
}

/// The scene's targets, with every instruction the team can be given checked to be in the
/// embedding table.
pub(super) fn team_targets(config: &EnvConfig, world: &World) -> Result<Targets, EnvError> {
    let scene = world.scene();
    let names: Vec<&str> = scene.file().targets.iter().map(|c| c.name()).collect();
    let targets = Targets::parse(&names)?;
    // Every instruction the team can be given must be in the embedding table.
    for sensors in &config.agents {
        if sensors.has(Sensor::Instruction) {
            for instruction in crona_lang::enumerate(&targets, modality(*sensors)) {
                EmbeddingTable::benchmark().lookup(&instruction.text)?;
            }
        }
    }
    Ok(targets)
}

/// What every pass writes, and from what: carriers and row sizes of each sensor and state
/// key, the camera caches and, when an agent hears, the soundscape of the split's targets.
pub(super) fn outputs(
    config: &EnvConfig,
    world: &Arc<World>,
    split_episodes: &[ResolvedEpisode],
    observations: &[TensorSpec],
    state: &[TensorSpec],
) -> Result<Outputs, EnvError> {
    let has = |s: Sensor| config.agents.iter().any(|a| a.has(s));
    let depth = has(Sensor::Depth).then(|| depth_cache(world, &config.depth));
    let rgb = has(Sensor::Rgb).then(|| rgb_cache(world, &config.depth));
    let audio = if config.agents.iter().any(|a| a.has_hearing()) {
        // Sources: every target object the split's episodes use.
        let objects = crate::task::episode::sounding_objects(split_episodes, world);
        Some(audio_world(world, &objects, &config.audio)?)
    } else {
        None
    };
    let mut carriers: [Option<Vec<usize>>; Sensor::ALL.len()] = std::array::from_fn(|_| None);
    let mut per_env = [0usize; Sensor::ALL.len()];
    for spec in observations {
        if let Some(s) = Sensor::from_name(&spec.name) {
            carriers[s as usize] = spec.agents.clone();
            per_env[s as usize] = spec.per_env();
        }
    }
    Ok(Outputs {
        agents: config.agents.len(),
        carriers,
        per_env,
        state_per_env: state.iter().map(|t| t.per_env()).collect(),
        depth,
        rgb,
        audio,
        hearing: config.agents.iter().map(|a| a.has_hearing()).collect(),
    })
}

/// A batch of zeros for these tensors, `n` envs of `num_agents` agents.
pub(super) fn new_batch(
    observations: &[TensorSpec],
    state: &[TensorSpec],
    n: usize,
    num_agents: usize,
) -> Batch {
    let empty: Arc<str> = Arc::from("");
    Batch {
        observations: observations.iter().cloned().map(Tensor::zeros).collect(),
        final_observations: observations.iter().cloned().map(Tensor::zeros).collect(),
        reward: vec![0.0; n],
        terminated: vec![0; n],
        truncated: vec![0; n],
        collided: vec![0; n * num_agents],
        metrics: vec![EpisodeMetrics::default(); n],
        episode_id: vec![0; n],
        final_episode_id: vec![0; n],
        instruction_text: vec![empty; n * num_agents],
        state: state.iter().cloned().map(Tensor::zeros).collect(),
    }
}

/// The slots of the config's envs, each with its episode stream seeded from (seed, its
/// global index).
pub(super) fn new_slots(
    config: &EnvConfig,
    world: &Arc<World>,
    reward: RewardConfig,
    horizon: u32,
) -> Vec<Slot> {
    let empty: Arc<str> = Arc::from("");
    let num_agents = config.agents.len();
    (0..config.num_envs)
        .map(|i| Slot {
            runner: EpisodeRunner::new(world.clone(), reward, horizon, num_agents),
            global: config.first_env + i,
            rng: env_rng(config.seed, config.first_env + i),
            cursor: config.first_env + i,
            episode_id: 0,
            instructions: [None; MAX_AGENTS],
            texts: std::array::from_fn(|_| empty.clone()),
            final_poses: [AgentPose::default(); MAX_AGENTS],
            listeners: config.agents.iter().map(|_| Listener::default()).collect(),
        })
        .collect()
}

/// The pool a pass runs on: `None` for rayon's global pool (`threads: None`) or for the
/// calling thread alone (`Some(1)`).
pub(super) fn thread_pool(threads: Option<usize>) -> Result<Option<rayon::ThreadPool>, EnvError> {
    Ok(match threads {
        None => None,
        Some(0) => {
            return Err(config_error(
                "threads",
                "must be > 0 (or unset for all cores)".into(),
            ));
        }
        // One thread: the calling one, with no pool to hand work to.
        Some(1) => None,
        Some(t) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .map_err(|e| config_error("threads", e.to_string()))?,
        ),
    })
}
