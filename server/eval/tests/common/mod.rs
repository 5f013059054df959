//! Synthetic results for the store, leaderboard, export and page tests.

#![allow(dead_code)]

use crona_eval::record::CurvePoint;
use crona_eval::{EpisodeRecord, EvalRecord, PolicyMode, Submission, TrainBudget};
use crona_sim::task::EpisodeMetrics;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Targets per scene, as in the benchmark (studio and corridor one, the others more).
pub fn targets(scene: &str) -> u32 {
    match scene {
        "studio" | "corridor" => 1,
        "apartment" | "ranch" => 2,
        _ => 3,
    }
}

/// An evaluation of `episodes` episodes on `scene` by a policy that succeeds with probability
/// `skill`, drawn from `seed`.
pub fn record(scene: &str, skill: f64, episodes: u32, seed: u64, mode: PolicyMode) -> EvalRecord {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (scene.len() as u64) << 32);
    let horizon = 500.0;
    let n = targets(scene);
    let eps = (0..episodes)
        .map(|i| {
            let succ = rng.random_bool(skill);
            let detect = if succ { n } else { rng.random_range(0..n) };
            let timeout = !succ && rng.random_bool(0.5);
            let steps = if timeout {
                horizon
            } else {
                f64::from(rng.random_range(10..400u32))
            };
            let spl = if succ {
                rng.random_range(0.3..1.0)
            } else {
                0.0
            };
            EpisodeRecord {
                episode_id: 1000 + i * 3,
                metrics: EpisodeMetrics {
                    succ: f32::from(u8::from(succ)),
                    detect: detect as f32,
                    dist: if succ {
                        rng.random_range(0.0..1.0)
                    } else {
                        rng.random_range(1.0..12.0)
                    },
                    steps: steps as f32,
                    timeout: f32::from(u8::from(timeout)),
                    spl: spl as f32,
                    soft_spl: (spl * 0.9) as f32,
                    early_stop: f32::from(u8::from(!succ && !timeout)),
                },
            }
        })
        .collect();
    EvalRecord {
        protocol_version: crona_eval::PROTOCOL_VERSION,
        scene: scene.to_string(),
        scene_hash: format!("{scene}-hash-0123"),
        episode_set: format!("{scene}-set-abcd"),
        agent_sensors: team(crona_sim::sensors::TeamPreset::Crona),
        policy_mode: mode,
        episodes: eps,
    }
}

/// A submission of `method`'s run `seed`, with a rising training curve when `curve`.
pub fn submission(method: &str, seed: u64, skill: f64, curve: bool) -> Submission {
    Submission {
        method: method.to_string(),
        seed: Some(seed),
        checkpoint: Some(format!("runs/{method}/seed{seed}/final.ot")),
        checkpoint_hash: Some(format!("{method}-{seed}-hash")),
        config: Some(serde_json::json!({"lr": 3e-4, "method": method, "seed": seed})),
        source: "crona-train".into(),
        budget: None,
        model_params: None,
        curve: if curve {
            (0..=20u32)
                .map(|k| {
                    let t = f64::from(k) / 20.0;
                    CurvePoint {
                        step: u64::from(k) * 250_000,
                        succ: skill * (1.0 - (-4.0 * t).exp()) + 0.01 * (seed as f64),
                        ret: 10.0 * t,
                    }
                })
                .collect()
        } else {
            Vec::new()
        },
    }
}

/// Methods with per-scene skills.
pub const METHODS: [(&str, [f64; 5]); 5] = [
    ("crona", [0.95, 0.22, 0.68, 0.65, 0.12]),
    ("avla-collab", [0.86, 0.14, 0.63, 0.19, 0.26]),
    ("ala-collab", [0.88, 0.25, 0.38, 0.42, 0.20]),
    ("vla-collab", [0.93, 0.15, 0.79, 0.39, 0.19]),
    ("single-agent", [0.33, 0.06, 0.32, 0.12, 0.01]),
];

pub const SCENES: [&str; 5] = ["studio", "corridor", "apartment", "ranch", "maze"];

/// The agents' sensors of a preset team, as an evaluation records them.
pub fn team(preset: crona_sim::sensors::TeamPreset) -> Vec<String> {
    preset.agents().iter().map(|s| s.to_string()).collect()
}

/// `record` with the team `agents`.
pub fn with_team(mut record: EvalRecord, agents: Vec<String>) -> EvalRecord {
    record.agent_sensors = agents;
    record
}

/// The paper's team of a method of [`METHODS`] (CRONA's for any other name).
pub fn paper_team(method: &str) -> Vec<String> {
    use crona_sim::sensors::TeamPreset;
    team(match method {
        "avla-collab" => TeamPreset::Avla,
        "ala-collab" => TeamPreset::Ala,
        "vla-collab" => TeamPreset::Vla,
        "single-agent" => TeamPreset::Single,
        _ => TeamPreset::Crona,
    })
}

/// The paper's model size (Table 2a, embedding size 60) of a method of [`METHODS`], as
/// parameters (fp32), and crona-train's default budget, for the methods that have them.
pub fn paper_size_and_budget(method: &str) -> (Option<u64>, Option<TrainBudget>) {
    let mib = match method {
        "crona" => 27.1,
        "avla-collab" => 37.0,
        _ => return (None, None),
    };
    let params = (mib * f64::from(1u32 << 20) / 4.0).round() as u64;
    let budget = TrainBudget {
        env_steps: 500_000,
        updates: 417,
        optimizer_steps: 417 * 16,
    };
    (Some(params), Some(budget))
}
