//! The paper's reward designs (appendix "Reward Design"), every coefficient in config.
//!
//! * Single-object (one target): each agent gets `slack + Δd_i + success` (success when it
//!   calls STOP within the success distance of the target); the team reward is their sum.
//! * Multi-object: the team gets `slack + Σ_i Δd_i − stop_penalty · n_stop + goal`, where a
//!   discovery pays `success_reward · N_found / N_total` (10 then 20 for two targets).
//! * Maze adjustment: slack −0.002, success scale 3.0, distance scale 2.0, progressive
//!   distance scale 1.5.
//!
//! `Δd_i` is the reduction of agent i's geodesic distance to the nearest target unfound
//! at the start of the step, so finding a target never reads as moving away from the next.
//! The paper does not define "progressive distance reward scale"; crona reads it as a factor
//! applied once per target already found, `distance_scale · progressive^N_found`, which
//! strengthens guidance toward the remaining targets. Both scales apply to every design.

use serde::{Deserialize, Serialize};

/// Which of the paper's designs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardDesign {
    SingleObject,
    MultiObject,
}

/// Reward coefficients; see the module docs for the formulas.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardConfig {
    pub design: RewardDesign,
    /// Time penalty per step (per agent in single-object, per team in multi-object).
    pub slack: f32,
    /// Reward for a discovery before scaling (20 in the paper).
    pub success_reward: f32,
    /// Multiplies every success/goal reward.
    pub success_scale: f32,
    /// Multiplies every distance-progress term.
    pub distance_scale: f32,
    /// Further distance factor per target already found.
    pub progressive_distance_scale: f32,
    /// Penalty per agent calling STOP (multi-object design only; 0.2 in the paper).
    pub stop_penalty: f32,
}

impl RewardConfig {
    /// The paper's single-object design.
    pub const SINGLE_OBJECT: RewardConfig = RewardConfig {
        design: RewardDesign::SingleObject,
        slack: -0.02,
        success_reward: 20.0,
        success_scale: 1.0,
        distance_scale: 1.0,
        progressive_distance_scale: 1.0,
        stop_penalty: 0.0,
    };

    /// The paper's multi-object design.
    pub const MULTI_OBJECT: RewardConfig = RewardConfig {
        design: RewardDesign::MultiObject,
        slack: -0.02,
        success_reward: 20.0,
        success_scale: 1.0,
        distance_scale: 1.0,
        progressive_distance_scale: 1.0,
        stop_penalty: 0.2,
    };

    /// The paper's Maze adjustment of the multi-object design.
    pub const MAZE: RewardConfig = RewardConfig {
        slack: -0.002,
        success_scale: 3.0,
        distance_scale: 2.0,
        progressive_distance_scale: 1.5,
        ..RewardConfig::MULTI_OBJECT
    };

    /// The paper's design for a scene: Maze's adjustment for `maze`, otherwise single- or
    /// multi-object by the number of targets.
    pub fn paper_default(scene: &str, targets: usize) -> RewardConfig {
        if scene == "maze" {
            RewardConfig::MAZE
        } else if targets <= 1 {
            RewardConfig::SINGLE_OBJECT
        } else {
            RewardConfig::MULTI_OBJECT
        }
    }
}

/// What happened in one step, as the reward needs it.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepOutcome<'a> {
    /// Per agent: geodesic distance reduction to the nearest target unfound at the start of
    /// the step, metres.
    pub distance_reduction_m: &'a [f32],
    /// Per agent: called STOP.
    pub stopped: &'a [bool],
    /// Per agent: called STOP within the success distance of a target unfound at the start of
    /// the step.
    pub stopped_at_target: &'a [bool],
    /// Targets found before this step.
    pub found_before: usize,
    /// Targets newly found in this step.
    pub newly_found: usize,
    /// Targets in the episode.
    pub total: usize,
}

impl RewardConfig {
    /// The team reward of one step.
    pub fn team_reward(&self, o: &StepOutcome<'_>) -> f32 {
        let distance_factor =
            self.distance_scale * self.progressive_distance_scale.powi(o.found_before as i32);
        let success = self.success_reward * self.success_scale;
        match self.design {
            RewardDesign::SingleObject => o
                .distance_reduction_m
                .iter()
                .zip(o.stopped_at_target)
                .map(|(&dd, &hit)| {
                    self.slack + distance_factor * dd + if hit { success } else { 0.0 }
                })
                .sum(),
            RewardDesign::MultiObject => {
                let progress: f32 = o.distance_reduction_m.iter().sum();
                let n_stop = o.stopped.iter().filter(|&&s| s).count() as f32;
                let goal: f32 = (1..=o.newly_found)
                    .map(|k| success * (o.found_before + k) as f32 / o.total as f32)
                    .sum();
                self.slack + distance_factor * progress - self.stop_penalty * n_stop + goal
            }
        }
    }
}
