//! One env's state beside its episode runner, and how it starts an episode: which episode,
//! which starts, its listeners' sources and its agents' instructions.

use std::sync::Arc;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crona_lang::{Embedding, Modality, Targets};

use crate::rng::{env_rng, episode_start_rng};
use crate::sensors::audio::{AudioWorld, Listener};
use crate::sensors::{Sensor, SensorSet};
use crate::task::runner::{AgentPose, MAX_AGENTS, MAX_TARGETS};
use crate::task::{EpisodeRunner, ResolvedEpisode};
use crate::world::World;

use super::config::EpisodeOrder;

/// One env's state beside its episode runner.
pub(super) struct Slot {
    pub(super) runner: EpisodeRunner,
    /// The env's global index (its position in the whole vectorized env, across shards).
    pub(super) global: usize,
    pub(super) rng: ChaCha8Rng,
    /// Next index into the split for sequential order.
    pub(super) cursor: usize,
    pub(super) episode_id: u32,
    pub(super) instructions: [Option<&'static Embedding>; MAX_AGENTS],
    pub(super) texts: [Arc<str>; MAX_AGENTS],
    /// The finished episode's last poses (valid when it ended on the latest step).
    pub(super) final_poses: [AgentPose; MAX_AGENTS],
    /// Per agent: its ears (used by agents with the audio sensor).
    pub(super) listeners: Vec<Listener>,
}

impl Slot {
    /// Restarts the env's episode stream from base seed `seed`.
    pub(super) fn reseed(&mut self, seed: u64) {
        self.rng = env_rng(seed, self.global);
        self.cursor = self.global;
    }
}

/// What resetting a slot needs, shared across the parallel loop.
pub(super) struct ResetContext<'a> {
    pub(super) episodes: &'a [ResolvedEpisode],
    pub(super) agents: &'a [SensorSet],
    pub(super) targets: &'a Targets,
    pub(super) order: EpisodeOrder,
    /// Envs of the whole vectorized env (the sequential order's stride).
    pub(super) num_envs: usize,
    pub(super) world: &'a World,
    pub(super) audio: Option<&'a AudioWorld>,
}

impl ResetContext<'_> {
    pub(super) fn reset(&self, slot: &mut Slot) {
        let index = match self.order {
            EpisodeOrder::Random => slot.rng.random_range(0..self.episodes.len()),
            EpisodeOrder::Sequential => {
                let i = slot.cursor % self.episodes.len();
                slot.cursor += self.num_envs;
                i
            }
        };
        let episode = &self.episodes[index];
        let n = self.agents.len();
        // Which of the episode's starts the agents take: all in order when the team has as many
        // agents as the episode has starts, else a seeded choice (the paper's Single-Agent
        // baseline starts at one of the collaborative episode's starts, chosen at random).
        // In the sequential (evaluation) order the choice follows from the episode's own seed,
        // so an episode starts the same whichever env plays it.
        let mut chosen: [(u32, u8); MAX_AGENTS] = [(0, 0); MAX_AGENTS];
        if n == episode.starts.len() {
            chosen[..n].copy_from_slice(&episode.starts);
        } else {
            let mut pool: [usize; 16] = std::array::from_fn(|i| i);
            let s = episode.starts.len().min(16);
            let mut fixed = match self.order {
                EpisodeOrder::Sequential => Some(episode_start_rng(episode.seed)),
                EpisodeOrder::Random => None,
            };
            for k in 0..n {
                let j = match fixed.as_mut() {
                    Some(rng) => rng.random_range(k..s),
                    None => slot.rng.random_range(k..s),
                };
                pool.swap(k, j);
                chosen[k] = episode.starts[pool[k]];
            }
        }
        slot.runner.reset(episode, &chosen[..n]);
        slot.episode_id = episode.id;
        if let Some(audio) = self.audio {
            let mut objects = [0usize; MAX_TARGETS];
            let count = episode.targets.len().min(objects.len());
            for (o, &t) in objects.iter_mut().zip(&episode.targets) {
                *o = self.world.target_objects()[t].object;
            }
            for (a, sensors) in self.agents.iter().enumerate() {
                if sensors.has_hearing() {
                    slot.listeners[a].reset(audio, &objects[..count], episode.seed);
                }
            }
        }
        for (a, sensors) in self.agents.iter().enumerate() {
            if sensors.has(Sensor::Instruction) {
                let instruction =
                    crona_lang::sample(self.targets, modality(*sensors), episode.seed, a);
                // Checked at construction: every instruction of the team is in the table.
                slot.instructions[a] = instruction.embedding().ok();
                slot.texts[a] = Arc::from(instruction.text.as_str());
            }
        }
    }
}

/// The language modality of an agent: its instruction family follows its senses.
pub(super) fn modality(sensors: SensorSet) -> Modality {
    match (sensors.has_hearing(), sensors.has_vision()) {
        (true, false) => Modality::Audio,
        (false, true) => Modality::Vision,
        // Both senses, or neither: every family.
        _ => Modality::AudioVision,
    }
}
