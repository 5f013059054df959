//! Errors of building and stepping environments.

use crate::scene::SceneError;
use crate::sensors::depth::DepthConfigError;
use crate::task::{BenchmarkError, EpisodeError};

/// Why an env could not be built or stepped. Every variant says what was wrong and what is
/// allowed.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Benchmark(#[from] BenchmarkError),
    #[error(transparent)]
    Episodes(#[from] EpisodeError),
    #[error(transparent)]
    Depth(#[from] DepthConfigError),
    #[error("{field}: {problem}")]
    Config {
        field: &'static str,
        problem: String,
    },
    #[error("audio: {0}")]
    Acoustics(#[from] crona_acoustics::AcousticsError),
    #[error("instruction: {0}")]
    Instruction(#[from] crona_lang::LangError),
    /// A backend other than the in-process one failed (a remote server, say); the source is
    /// that backend's own typed error.
    #[error("{0}")]
    Backend(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// Caller-owned output buffers do not match the spec (see `SimVecEnv::step_into`).
    #[error("buffers: {0}")]
    Buffers(String),
    #[error("step before reset: call reset first")]
    NotReset,
    /// The request is not allowed on this env (an evaluation env refuses reseeding, for
    /// example); the message says what is allowed instead.
    #[error("forbidden: {0}")]
    Forbidden(String),
    #[error("actions: expected {expected} values (num_envs × num_agents), got {got}")]
    ActionCount { expected: usize, got: usize },
    #[error(
        "actions[{index}] (env {env}, agent {agent}) is {value}; allowed: 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT"
    )]
    ActionOutOfRange {
        index: usize,
        env: usize,
        agent: usize,
        value: u8,
    },
}
