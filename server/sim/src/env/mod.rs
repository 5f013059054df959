//! The vectorized env: the [`VecEnv`] trait every backend implements (in-process here, remote
//! in crona-client) and [`SimVecEnv`], the in-process implementation.
//!
//! A batch holds one contiguous buffer per observation key laid out `[env, agent, ...]`
//! (the agent axis runs over the agents that carry that sensor, listed in its spec), plus
//! rewards, termination flags and collisions. Envs reset on the same step they finish: the
//! batch then holds the new episode's first observation, and beside it the finished
//! episode's final observation and metrics (valid where `terminated | truncated`).

mod build;
mod checks;
mod config;
mod error;
mod observe;
mod parallel;
pub mod rollout;
mod schedule;
mod sim;
mod slot;
mod tensor;

use std::sync::Arc;

pub use checks::{check_actions, check_hold};
pub use config::{EnvConfig, EpisodeOrder, MAX_ENVS};
pub use error::EnvError;
/// The tensor layout a config gives, without building the env (what [`SimVecEnv::new`] puts in
/// its spec): a server sizes a session's replies from it before making anything.
pub use observe::{observation_specs, state_specs};
pub use sim::SimVecEnv;
pub use tensor::{DType, ObservationsMut, Tensor, TensorData, TensorMut, TensorSpec};

use crate::sensors::SensorSet;
use crate::task::{EpisodeMetrics, RewardConfig, Split};

/// What a vectorized env offers: static facts clients need before stepping.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvSpec {
    pub scene: String,
    /// Content hash of the scene version.
    pub scene_hash: String,
    pub num_envs: usize,
    pub num_agents: usize,
    /// Sensors of each agent.
    pub agent_sensors: Vec<SensorSet>,
    /// Discrete actions per agent (4).
    pub num_actions: u8,
    pub horizon: u32,
    pub split: Split,
    /// Episodes in the split.
    pub episodes: usize,
    /// The most targets in one episode of the split (the upper bound of `detect`).
    pub max_targets: usize,
    pub reward: RewardConfig,
    /// Observation tensors, in batch order.
    pub observations: Vec<TensorSpec>,
    /// Centralized-training tensors (empty unless requested).
    pub state: Vec<TensorSpec>,
}

/// One step's (or reset's) output.
#[derive(Clone, Debug)]
pub struct Batch {
    /// Current observations (after any same-step reset), in spec order.
    pub observations: Vec<Tensor>,
    /// Final observations of episodes that ended this step (rows valid where done).
    pub final_observations: Vec<Tensor>,
    /// Team reward per env `[env]`.
    pub reward: Vec<f32>,
    /// `[env]`: the episode ended by success or by all agents stopping.
    pub terminated: Vec<u8>,
    /// `[env]`: the episode hit the horizon.
    pub truncated: Vec<u8>,
    /// `[env, agent]`: MOVE_FORWARD found no edge.
    pub collided: Vec<u8>,
    /// `[env]`: metrics of the episode that ended this step (valid where done).
    pub metrics: Vec<EpisodeMetrics>,
    /// `[env]`: id of the episode in play (after any reset).
    pub episode_id: Vec<u32>,
    /// `[env]`: id of the episode that ended this step (valid where done).
    pub final_episode_id: Vec<u32>,
    /// `[env, agent]`: instruction text of agents with the instruction sensor (else empty).
    pub instruction_text: Vec<Arc<str>>,
    /// Centralized-training tensors (empty unless requested), in spec order.
    pub state: Vec<Tensor>,
}

impl Batch {
    /// Whether env `i`'s episode ended this step.
    pub fn done(&self, i: usize) -> bool {
        self.terminated[i] != 0 || self.truncated[i] != 0
    }

    /// The current observation tensor named `name`.
    pub fn observation(&self, name: &str) -> Option<&Tensor> {
        self.observations.iter().find(|t| t.spec.name == name)
    }
}

/// A batch of environments stepped together.
pub trait VecEnv {
    /// Static facts: shapes, dtypes, agents, horizon.
    fn spec(&self) -> &EnvSpec;

    /// Starts every env on a new episode. `Some(seed)` reseeds every env's episode stream
    /// from (seed, env index) first.
    fn reset(&mut self, seed: Option<u64>) -> Result<&Batch, EnvError>;

    /// Steps every env with one action per (env, agent), `actions[env * num_agents + agent]`.
    fn step(&mut self, actions: &[u8]) -> Result<&Batch, EnvError>;

    /// Steps like [`VecEnv::step`], except that the envs with `hold[env]` set do not move:
    /// their episode, clock and audio stay where they are, their observation rows keep what
    /// they hold, and their reward, flags and collisions read zero. Gymnasium's NEXT_STEP
    /// autoreset is this: one step after an episode ended, the env shows its next episode's
    /// first observation (made on the step the last one ended) while the others step
    /// (`StepRequest.hold` on the wire). The action of a held env is checked and ignored;
    /// `hold` is checked with [`check_hold`].
    ///
    /// Every backend should hold envs; the default refuses (`EnvError::Forbidden`), for
    /// wrappers that have not said what holding means for them.
    fn step_holding(&mut self, actions: &[u8], hold: &[bool]) -> Result<&Batch, EnvError> {
        let _ = (actions, hold);
        Err(EnvError::Forbidden(
            "this env cannot hold envs still for a step; use step".into(),
        ))
    }
}
