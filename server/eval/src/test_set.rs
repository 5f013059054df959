//! The evaluation protocol: the fixed test set of each scene (its val split, versioned with
//! the scene) played once per episode, in file order, with every episode's own seed; agents
//! see only their sensors (no state group), on the scene's horizon.

use crona_sim::env::EpisodeOrder;
use crona_sim::sensors::SensorSet;
use crona_sim::task::{EpisodeSet, Split, benchmark_episodes};
use crona_sim::{EnvConfig, EnvError};

/// Version of this protocol, stored with every result. Bump it when what an evaluation plays
/// or measures changes: results of different versions are never ranked together (the store
/// keeps them apart, the leaderboard shows one version at a time, the current one by default).
///
/// History:
/// - **1**: `early_stop` = the episode had a wrong STOP (any STOP that found nothing, even in
///   a successful episode); `dist` = each agent's geodesic distance to the nearest unfound
///   target's 1 m goal region.
/// - **2**: the paper's definitions: `early_stop` = a failed episode that ended before the
///   horizon (not succ and not timeout, so succ + timeout + early_stop = 1); `dist` = each
///   agent's geodesic distance to the nearest target object's footprint.
pub const PROTOCOL_VERSION: u32 = 2;

/// What an evaluation refuses, or why it could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The request would break the protocol (reseed, skip, privileged state, ...).
    #[error("forbidden in an evaluation: {0}")]
    Forbidden(String),
    /// A value outside what is allowed.
    #[error("{field}: {problem}")]
    Invalid {
        field: &'static str,
        problem: String,
    },
    #[error(transparent)]
    Env(#[from] EnvError),
}

impl From<EvalError> for EnvError {
    fn from(e: EvalError) -> EnvError {
        match e {
            EvalError::Forbidden(why) => EnvError::Forbidden(why),
            EvalError::Invalid { field, problem } => EnvError::Config { field, problem },
            EvalError::Env(e) => e,
        }
    }
}

/// The episodes one scene's evaluation plays.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalPlan {
    pub scene: String,
    pub scene_hash: String,
    /// Hash of the val episodes (ids, seeds, targets, starts) and the scene hash.
    pub episode_set: String,
    /// The val episodes' ids, in file order: the order they are played and recorded in.
    pub episode_ids: Vec<u32>,
}

impl EvalPlan {
    /// The plan of a benchmark scene (name as the sim accepts it).
    pub fn for_scene(scene: &str) -> Result<EvalPlan, EvalError> {
        let set = benchmark_episodes(scene).map_err(EnvError::from)?;
        Ok(EvalPlan::from_set(&set))
    }

    /// The plan of an episode set: its val split.
    pub fn from_set(set: &EpisodeSet) -> EvalPlan {
        let file = set.file();
        let mut hasher = blake3::Hasher::new();
        hasher.update(file.scene_hash.as_bytes());
        let mut ids = Vec::new();
        for e in file.episodes.iter().filter(|e| e.split == Split::Val) {
            ids.push(e.id);
            // serde_json of a plain struct is deterministic (field order is declaration order).
            let json = serde_json::to_vec(e).unwrap_or_default();
            hasher.update(&(json.len() as u64).to_le_bytes());
            hasher.update(&json);
        }
        EvalPlan {
            scene: file.scene.clone(),
            scene_hash: file.scene_hash.clone(),
            episode_set: hasher.finalize().to_hex()[..16].to_string(),
            episode_ids: ids,
        }
    }

    pub fn episodes(&self) -> usize {
        self.episode_ids.len()
    }
}

/// The env config of an evaluation of `scene` by a team, on `num_envs` envs (at most the
/// number of val episodes: more would only replay episodes).
pub fn env_config(scene: &str, agents: Vec<SensorSet>, num_envs: usize) -> EnvConfig {
    let mut config = EnvConfig::new(scene, num_envs, agents);
    config.split = Split::Val;
    config.order = EpisodeOrder::Sequential;
    config
}

/// Checks that `config` (as a client asked for it) is an evaluation config, and refuses what
/// the protocol forbids: the train split, random order, a seed, the state group, another
/// horizon, sharding, more envs than episodes.
pub fn check_config(config: &EnvConfig, plan: &EvalPlan) -> Result<(), EvalError> {
    let forbid = |what: &str| Err(EvalError::Forbidden(what.to_string()));
    if config.split != Split::Val {
        return forbid("evaluations play the val split (leave split unset or set it to val)");
    }
    if config.order != EpisodeOrder::Sequential {
        return forbid(
            "evaluations play the episodes in their fixed order (leave order unset or set it to sequential)",
        );
    }
    if config.seed != 0 {
        return forbid("evaluations play every episode with its own fixed seed; leave seed at 0");
    }
    if config.state {
        return forbid(
            "the state group is privileged (training only); a policy under evaluation sees only its agents' observations",
        );
    }
    if config.horizon.is_some() {
        return forbid("evaluations run on the scene's horizon; leave horizon unset");
    }
    if config.first_env != 0 || config.total_envs.is_some_and(|t| t != config.num_envs) {
        return forbid("evaluation sessions cannot be sharded; make one session per scene");
    }
    if config.num_envs == 0 || config.num_envs > plan.episodes() {
        return Err(EvalError::Invalid {
            field: "num_envs",
            problem: format!(
                "{} envs for {} evaluation episodes; allowed: 1..={}",
                config.num_envs,
                plan.episodes(),
                plan.episodes()
            ),
        });
    }
    Ok(())
}
