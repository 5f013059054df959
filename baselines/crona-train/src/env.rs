//! Backends: the in-process `SimVecEnv`, or a remote server (through crona-client, once built).

use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::sensors::{Sensor, SensorSet, parse_team};

use crate::config::EnvSection;

/// Where the env runs.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// In-process `crona_sim::env::SimVecEnv`.
    Local,
    /// A crona server over Zenoh (`crona_client::RemoteVecEnv`).
    Remote,
}

/// Env errors with what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("env.team: {0}")]
    Team(String),
    #[error(
        "env.team: agent {agent} carries `{sensors}`; crona-train needs `pose` on every agent and reads depth, audio and instruction (not rgb or audio_wave)"
    )]
    Sensors { agent: usize, sensors: String },
    #[error(
        "remote backend not built into this crona-train: rebuild it with `--features remote` (crona-client over Zenoh), or use --backend local"
    )]
    RemoteNotBuilt,
    #[cfg(feature = "remote")]
    #[error("remote backend: {0}")]
    Remote(#[from] crona_client::ClientError),
    #[error(transparent)]
    Env(#[from] crona_sim::env::EnvError),
}

/// The team's sensors, checked against what the trainer reads.
pub fn team(section: &EnvSection) -> Result<Vec<SensorSet>, BackendError> {
    let agents = parse_team(&section.team).map_err(BackendError::Team)?;
    for (agent, s) in agents.iter().enumerate() {
        if !s.has(Sensor::Pose) || s.has(Sensor::Rgb) || s.has(Sensor::AudioWave) {
            return Err(BackendError::Sensors {
                agent,
                sensors: s.to_string(),
            });
        }
    }
    Ok(agents)
}

/// The env config a run trains on (with the state group for the critic and belief labels).
pub fn env_config(section: &EnvSection, seed: u64) -> Result<EnvConfig, BackendError> {
    let mut c = EnvConfig::new(&section.scene, section.num_envs, team(section)?);
    c.depth.resolution = section.depth_resolution;
    c.audio.ir_cache_mb = section.ir_cache_mb;
    c.horizon = section.horizon;
    c.state = true;
    c.seed = seed;
    Ok(c)
}

/// Opens the env on `backend`.
pub fn open(
    section: &EnvSection,
    backend: Backend,
    seed: u64,
) -> Result<Box<dyn VecEnv>, BackendError> {
    let config = env_config(section, seed)?;
    match backend {
        Backend::Local => Ok(Box::new(SimVecEnv::new(&config)?)),
        Backend::Remote => open_remote(&config, section.endpoint.as_deref()),
    }
}

/// The remote backend: `crona_client::RemoteVecEnv` spread over every live server reachable
/// from `endpoint` (comma-separated Zenoh endpoints; default: the local server). Needs the
/// `remote` feature.
#[cfg(feature = "remote")]
pub fn open_remote(
    config: &EnvConfig,
    endpoint: Option<&str>,
) -> Result<Box<dyn VecEnv>, BackendError> {
    use crona_client::{Connection, NetConfig, RemoteVecEnv};
    let net = match endpoint {
        Some(e) => NetConfig::connect_to(&e.split(',').map(str::trim).collect::<Vec<_>>()),
        None => NetConfig::client(),
    };
    let conn = Connection::open(&net)?;
    Ok(Box::new(RemoteVecEnv::make_on_all(&conn, config)?))
}

/// The remote backend: not in this build (see the `remote` feature).
#[cfg(not(feature = "remote"))]
pub fn open_remote(
    _config: &EnvConfig,
    _endpoint: Option<&str>,
) -> Result<Box<dyn VecEnv>, BackendError> {
    Err(BackendError::RemoteNotBuilt)
}
