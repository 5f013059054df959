//! What one evaluation produces and who submitted it.

use std::fmt;
use std::str::FromStr;

use crona_sim::task::{EpisodeMetrics, METRIC_NAMES};
use serde::{Deserialize, Serialize};

/// How the policy picked its actions: recorded with every result, since a sampled policy's
/// numbers also depend on its own random draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyMode {
    /// The most likely action (argmax).
    Deterministic,
    /// Actions drawn from the policy's distribution.
    Sampled,
}

impl PolicyMode {
    pub const ALL: [PolicyMode; 2] = [PolicyMode::Deterministic, PolicyMode::Sampled];

    pub fn name(self) -> &'static str {
        match self {
            PolicyMode::Deterministic => "deterministic",
            PolicyMode::Sampled => "sampled",
        }
    }
}

impl fmt::Display for PolicyMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for PolicyMode {
    type Err = String;

    fn from_str(s: &str) -> Result<PolicyMode, String> {
        PolicyMode::ALL
            .into_iter()
            .find(|m| m.name() == s.to_ascii_lowercase())
            .ok_or_else(|| format!("unknown policy mode {s:?}; allowed: deterministic, sampled"))
    }
}

/// One evaluated episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The episode's id in the scene's episode file.
    pub episode_id: u32,
    pub metrics: EpisodeMetrics,
}

/// Every episode of one scene's fixed set, played once each by one policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Version of the evaluation protocol ([`crate::PROTOCOL_VERSION`]).
    pub protocol_version: u32,
    pub scene: String,
    /// Content hash of the scene version.
    pub scene_hash: String,
    /// Hash of the episode set played (the scene's val split): results are comparable only
    /// under the same one.
    pub episode_set: String,
    /// Per agent, its sensors joined by '+': the team, part of what identifies an evaluation
    /// (another team's evaluation of the same run is another result, its own leaderboard row).
    pub agent_sensors: Vec<String>,
    pub policy_mode: PolicyMode,
    /// In the episode set's order, one per episode.
    pub episodes: Vec<EpisodeRecord>,
}

impl EvalRecord {
    /// The mean of each metric over the episodes, in [`METRIC_NAMES`] order (uniform
    /// averaging over episodes).
    pub fn means(&self) -> [f64; METRIC_NAMES.len()] {
        let mut sums = [0.0f64; METRIC_NAMES.len()];
        for e in &self.episodes {
            for (s, v) in sums.iter_mut().zip(e.metrics.values()) {
                *s += f64::from(v);
            }
        }
        let n = self.episodes.len().max(1) as f64;
        sums.map(|s| s / n)
    }

    /// The values of metric `name` over the episodes, in order.
    pub fn metric(&self, name: &str) -> Option<Vec<f64>> {
        let k = METRIC_NAMES.iter().position(|m| *m == name)?;
        Some(
            self.episodes
                .iter()
                .map(|e| f64::from(e.metrics.values()[k]))
                .collect(),
        )
    }
}

/// One point of a training curve (from a run's `metrics.jsonl`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Environment agent-steps so far.
    pub step: u64,
    /// Success rate of the episodes that ended in the logging window.
    pub succ: f64,
    /// Mean episode return in the window.
    pub ret: f64,
}

/// What an evaluation of one submission reports: who was evaluated and one record per scene.
/// `crona-train eval` writes it as JSON and `crona eval --checkpoint` reads it back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    pub submission: Submission,
    pub records: Vec<EvalRecord>,
}

/// Who and what was evaluated.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Submission {
    /// The method's name on the leaderboard (e.g. `crona`, `vla-collab`, `sb3-ppo`).
    pub method: String,
    /// Training seed of this run (results over seeds of a method are aggregated).
    pub seed: Option<u64>,
    /// Where the policy came from (a checkpoint path, a script), for people.
    pub checkpoint: Option<String>,
    /// Hash of the checkpoint's bytes, when there is one: the same checkpoint (and budget)
    /// evaluated on the same episodes with the same team, policy mode and protocol version
    /// replaces its earlier result (the store says so).
    pub checkpoint_hash: Option<String>,
    /// The run's configuration, as JSON.
    pub config: Option<serde_json::Value>,
    /// What ran it: `crona-train`, `python`, `remote`, ...
    pub source: String,
    /// Training curve, when the run logged one.
    pub curve: Vec<CurvePoint>,
    /// What the run was trained with, when it says (trainers do; a bare policy program
    /// need not): results of different budgets are never ranked as one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget: Option<TrainBudget>,
    /// Trainable parameters of the policy's networks (fp32 MiB = params · 4 / 2²⁰), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_params: Option<u64>,
}

/// The training budget of a run, in the three units the paper's numbers are read in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TrainBudget {
    /// Environment steps, summed over parallel envs (one step moves every agent of an env).
    pub env_steps: u64,
    /// PPO updates (one rollout of `rollout_steps` per env, then the optimisation epochs).
    pub updates: u64,
    /// Optimizer steps (updates × epochs × mini-batches).
    pub optimizer_steps: u64,
}

impl TrainBudget {
    /// Short form for tables: `500k env steps / 417 updates`.
    pub fn label(&self) -> String {
        format!(
            "{} env steps / {} updates",
            si(self.env_steps),
            self.updates
        )
    }
}

/// 1234 → "1.2k", 500000 → "500k", 2000000 → "2M".
fn si(n: u64) -> String {
    let (v, unit) = match n {
        0..1_000 => return n.to_string(),
        1_000..1_000_000 => (n as f64 / 1e3, "k"),
        _ => (n as f64 / 1e6, "M"),
    };
    if v >= 100.0 || v.fract() == 0.0 {
        format!("{v:.0}{unit}")
    } else {
        format!("{v:.1}{unit}")
    }
}

/// Parameter count as fp32 MiB (the paper's Table 2a "Size").
pub fn params_mib(params: u64) -> f64 {
    params as f64 * 4.0 / (1u64 << 20) as f64
}
