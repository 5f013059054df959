//! Env configs and specs in their wire form, validated on the way in.

use crona_sim::env::{EnvConfig, EnvSpec, EpisodeOrder, TensorSpec};
use crona_sim::scene::benchmark::{benchmark_scene, scene_names};
use crona_sim::sensors::{Sensor, SensorSet, TeamPreset, parse_team};
use crona_sim::task::{METRICS, RewardConfig, RewardDesign, Split};

use crate::error::WireError;
use crate::pb::{self, ErrorCode};
use crate::tensor::{check_layout, spec_from_pb, spec_to_pb};

/// The wire split of a sim split.
pub fn split_to_pb(s: Split) -> pb::Split {
    match s {
        Split::Train => pb::Split::Train,
        Split::Val => pb::Split::Val,
    }
}

/// The sim split of a wire split (unspecified means train).
pub fn split_from_pb(s: i32) -> Result<Split, WireError> {
    match pb::Split::try_from(s) {
        Ok(pb::Split::Unspecified | pb::Split::Train) => Ok(Split::Train),
        Ok(pb::Split::Val) => Ok(Split::Val),
        Err(_) => Err(WireError::invalid(
            "split",
            format!("{s} is not a split; allowed: SPLIT_TRAIN (1), SPLIT_VAL (2)"),
        )),
    }
}

fn reward_to_pb(r: &RewardConfig) -> pb::RewardConfig {
    pb::RewardConfig {
        design: match r.design {
            RewardDesign::SingleObject => pb::RewardDesign::SingleObject,
            RewardDesign::MultiObject => pb::RewardDesign::MultiObject,
        } as i32,
        slack: r.slack,
        success_reward: r.success_reward,
        success_scale: r.success_scale,
        distance_scale: r.distance_scale,
        progressive_distance_scale: r.progressive_distance_scale,
        stop_penalty: r.stop_penalty,
    }
}

fn reward_from_pb(r: &pb::RewardConfig) -> Result<RewardConfig, WireError> {
    let design = match pb::RewardDesign::try_from(r.design) {
        Ok(pb::RewardDesign::SingleObject) => RewardDesign::SingleObject,
        Ok(pb::RewardDesign::MultiObject) => RewardDesign::MultiObject,
        _ => {
            return Err(WireError::invalid(
                "reward.design",
                format!(
                    "{} is not a design; allowed: REWARD_DESIGN_SINGLE_OBJECT (1), REWARD_DESIGN_MULTI_OBJECT (2)",
                    r.design
                ),
            ));
        }
    };
    let values = [
        ("reward.slack", r.slack),
        ("reward.success_reward", r.success_reward),
        ("reward.success_scale", r.success_scale),
        ("reward.distance_scale", r.distance_scale),
        (
            "reward.progressive_distance_scale",
            r.progressive_distance_scale,
        ),
        ("reward.stop_penalty", r.stop_penalty),
    ];
    if let Some((field, v)) = values.iter().find(|(_, v)| !v.is_finite()) {
        return Err(WireError::invalid(field, format!("is {v}, must be finite")));
    }
    Ok(RewardConfig {
        design,
        slack: r.slack,
        success_reward: r.success_reward,
        success_scale: r.success_scale,
        distance_scale: r.distance_scale,
        progressive_distance_scale: r.progressive_distance_scale,
        stop_penalty: r.stop_penalty,
    })
}

/// The team of a config's `team` field, with the codes the schema gives unknown names.
fn team_from_pb(team: &str) -> Result<Vec<SensorSet>, WireError> {
    let team = if team.trim().is_empty() {
        "crona"
    } else {
        team
    };
    parse_team(team).map_err(|problem| {
        let presets: Vec<&str> = TeamPreset::ALL.iter().map(|p| p.name()).collect();
        let sensors: Vec<&str> = Sensor::ALL.iter().map(|s| s.name()).collect();
        let is_list = team.contains('+') || team.contains(',') || Sensor::from_name(team).is_some();
        if is_list {
            WireError::new(ErrorCode::UnknownSensor, format!("team: {problem}"))
                .detail("allowed", sensors.join(", "))
        } else {
            WireError::new(ErrorCode::UnknownTeam, format!("team: {problem}"))
                .detail("allowed", presets.join(", "))
        }
    })
}

/// A sim config from a wire config: every field checked, unset ones defaulted.
pub fn env_config_from_pb(c: &pb::EnvConfig) -> Result<EnvConfig, WireError> {
    let bench = benchmark_scene(&c.scene).map_err(|_| {
        let known = scene_names().join(", ");
        WireError::new(
            ErrorCode::UnknownScene,
            format!(
                "scene: {:?} is not a benchmark scene; allowed: {known}",
                c.scene
            ),
        )
        .detail("allowed", known)
    })?;
    if c.num_envs == 0 {
        return Err(WireError::invalid("num_envs", "is 0, must be >= 1"));
    }
    let agents = team_from_pb(&c.team)?;
    let mut config = EnvConfig::new(bench.name, c.num_envs as usize, agents);
    config.split = split_from_pb(c.split)?;
    config.order = match pb::EpisodeOrder::try_from(c.order) {
        Ok(pb::EpisodeOrder::Unspecified | pb::EpisodeOrder::Random) => EpisodeOrder::Random,
        Ok(pb::EpisodeOrder::Sequential) => EpisodeOrder::Sequential,
        Err(_) => {
            return Err(WireError::invalid(
                "order",
                format!(
                    "{} is not an episode order; allowed: EPISODE_ORDER_RANDOM (1), EPISODE_ORDER_SEQUENTIAL (2)",
                    c.order
                ),
            ));
        }
    };
    config.seed = c.seed;
    config.first_env = c.first_env as usize;
    config.total_envs = c.total_envs.map(|t| t as usize);
    config.state = c.state;
    if c.horizon == Some(0) {
        return Err(WireError::invalid(
            "horizon",
            "is 0, must be >= 1 (or unset)",
        ));
    }
    config.horizon = c.horizon;
    config.reward = c.reward.as_ref().map(reward_from_pb).transpose()?;
    if let Some(d) = &c.depth {
        if let Some(r) = d.resolution {
            config.depth.resolution = r as usize;
        }
        if let Some(v) = d.hfov_deg {
            config.depth.hfov_deg = v;
        }
        if let Some(v) = d.max_depth_m {
            config.depth.max_depth_m = v;
        }
        if let Some(v) = d.camera_height_m {
            config.depth.camera_height_m = v;
        }
        config
            .depth
            .validate()
            .map_err(|e| WireError::invalid(&format!("depth.{}", e.field), e.problem.clone()))?;
    }
    Ok(config)
}

/// The wire config of a sim config (what a client sends).
pub fn env_config_to_pb(c: &EnvConfig) -> pb::EnvConfig {
    let team: Vec<String> = c.agents.iter().map(|a| a.to_string()).collect();
    pb::EnvConfig {
        scene: c.scene.clone(),
        num_envs: c.num_envs as u32,
        team: team.join(","),
        split: split_to_pb(c.split) as i32,
        order: match c.order {
            EpisodeOrder::Random => pb::EpisodeOrder::Random,
            EpisodeOrder::Sequential => pb::EpisodeOrder::Sequential,
        } as i32,
        seed: c.seed,
        first_env: c.first_env as u32,
        total_envs: c.total_envs.map(|t| t as u32),
        state: c.state,
        horizon: c.horizon,
        reward: c.reward.as_ref().map(reward_to_pb),
        depth: Some(pb::DepthConfig {
            resolution: Some(c.depth.resolution as u32),
            hfov_deg: Some(c.depth.hfov_deg),
            max_depth_m: Some(c.depth.max_depth_m),
            camera_height_m: Some(c.depth.camera_height_m),
        }),
    }
}

fn fixed_spec(
    name: &str,
    dtype: crona_sim::env::DType,
    shape: Vec<usize>,
    high: f32,
    what: &str,
) -> TensorSpec {
    TensorSpec {
        name: name.to_string(),
        dtype,
        shape,
        agents: None,
        low: 0.0,
        high,
        description: what.to_string(),
    }
}

/// Specs of the action, the fixed per-step tensors and the metrics of an env.
pub fn step_specs(spec: &EnvSpec) -> (TensorSpec, Vec<TensorSpec>, Vec<TensorSpec>) {
    use crona_sim::env::DType::{F32, U8, U32};
    let (n, a) = (spec.num_envs, spec.num_agents);
    let action = fixed_spec(
        "actions",
        U8,
        vec![n, a],
        f32::from(spec.num_actions - 1),
        "one action per (env, agent): 0 STOP, 1 MOVE_FORWARD (1 m), 2 TURN_LEFT, 3 TURN_RIGHT (90°)",
    );
    let mut reward = fixed_spec(
        "reward",
        F32,
        vec![n],
        f32::INFINITY,
        "team reward of the step",
    );
    reward.low = f32::NEG_INFINITY;
    let step = vec![
        reward,
        fixed_spec(
            "terminated",
            U8,
            vec![n],
            1.0,
            "1: the episode ended by success or by every agent stopping",
        ),
        fixed_spec(
            "truncated",
            U8,
            vec![n],
            1.0,
            "1: the episode hit the horizon",
        ),
        fixed_spec(
            "collided",
            U8,
            vec![n, a],
            1.0,
            "1: MOVE_FORWARD found no edge",
        ),
        fixed_spec(
            "episode_id",
            U32,
            vec![n],
            u32::MAX as f32,
            "id of the episode in play",
        ),
    ];
    let metrics = METRICS
        .iter()
        .map(|m| {
            let high = m.upper_bound(spec.max_targets, spec.horizon);
            let what = format!("{} ({})", m.definition, m.unit);
            fixed_spec(m.name, F32, vec![n], high, &what)
        })
        .collect();
    (action, step, metrics)
}

/// Whether the observation named `name` changes only when an episode starts (its sensor's
/// [`Sensor::per_episode`]): listed in `EnvSpec.per_episode`, and in a compact session sent
/// only for the envs that started an episode.
pub fn is_per_episode(name: &str) -> bool {
    Sensor::ALL
        .iter()
        .any(|s| s.per_episode() && s.name() == name)
}

/// The wire spec of a sim spec (the server sends it with the session).
pub fn env_spec_to_pb(spec: &EnvSpec, first_env: usize, total_envs: usize) -> pb::EnvSpec {
    let (action, step, metrics) = step_specs(spec);
    pb::EnvSpec {
        scene: spec.scene.clone(),
        scene_hash: spec.scene_hash.clone(),
        num_envs: spec.num_envs as u32,
        num_agents: spec.num_agents as u32,
        agent_sensors: spec.agent_sensors.iter().map(|s| s.to_string()).collect(),
        num_actions: u32::from(spec.num_actions),
        horizon: spec.horizon,
        split: split_to_pb(spec.split) as i32,
        episodes: spec.episodes as u32,
        reward: Some(reward_to_pb(&spec.reward)),
        observations: spec.observations.iter().map(spec_to_pb).collect(),
        state: spec.state.iter().map(spec_to_pb).collect(),
        action: Some(spec_to_pb(&action)),
        step: step.iter().map(spec_to_pb).collect(),
        metrics: metrics.iter().map(spec_to_pb).collect(),
        first_env: first_env as u32,
        total_envs: total_envs as u32,
        per_episode: spec
            .observations
            .iter()
            .filter(|t| is_per_episode(&t.name))
            .map(|t| t.name.clone())
            .collect(),
    }
}

/// The most targets in one episode: the upper bound of the `detect` metric's spec.
fn max_targets_from_pb(s: &pb::EnvSpec) -> Result<usize, WireError> {
    let detect = s
        .metrics
        .iter()
        .find(|m| m.name == "detect")
        .ok_or_else(|| WireError::invalid("spec.metrics", "has no `detect` metric"))?;
    let high = detect.high;
    let max = crona_sim::task::runner::MAX_TARGETS;
    if !(high >= 1.0 && high <= max as f32 && high.fract() == 0.0) {
        return Err(WireError::invalid(
            "spec.metrics.detect.high",
            format!(
                "must be the most targets in one episode, a whole number in 1..={max}; got {high}"
            ),
        ));
    }
    Ok(high as usize)
}

/// A sim spec from the wire spec (what a client builds its batch from).
pub fn env_spec_from_pb(s: &pb::EnvSpec) -> Result<EnvSpec, WireError> {
    let agent_sensors = s
        .agent_sensors
        .iter()
        .map(|a| SensorSet::parse(a).map_err(|p| WireError::new(ErrorCode::UnknownSensor, p)))
        .collect::<Result<Vec<_>, _>>()?;
    let reward = s
        .reward
        .as_ref()
        .ok_or_else(|| WireError::invalid("spec.reward", "missing"))
        .and_then(reward_from_pb)?;
    let spec = EnvSpec {
        scene: s.scene.clone(),
        scene_hash: s.scene_hash.clone(),
        num_envs: s.num_envs as usize,
        num_agents: s.num_agents as usize,
        agent_sensors,
        num_actions: u8::try_from(s.num_actions)
            .map_err(|_| WireError::invalid("spec.num_actions", "must fit in u8"))?,
        horizon: s.horizon,
        split: split_from_pb(s.split)?,
        episodes: s.episodes as usize,
        reward,
        max_targets: max_targets_from_pb(s)?,
        observations: s
            .observations
            .iter()
            .map(spec_from_pb)
            .collect::<Result<_, _>>()?,
        state: s.state.iter().map(spec_from_pb).collect::<Result<_, _>>()?,
    };
    // A client allocates its batch from the spec: refuse one it could not hold first.
    check_layout(&spec)?;
    Ok(spec)
}
