//! The paper's dataset-construction parameters per scene (appendix "Dataset Construction
//! Details"): target–target distance, start–goal distance, agent–agent distance, counts.
//! All distances are geodesic on the navigation grid, metres.

use serde::{Deserialize, Serialize};

/// An inclusive distance range, metres (`max_m: None` = unbounded).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub min_m: f32,
    pub max_m: Option<f32>,
}

impl Range {
    /// `[min, ∞)`.
    pub const fn at_least(min_m: f32) -> Range {
        Range { min_m, max_m: None }
    }

    /// `[min, max]`.
    pub const fn between(min_m: f32, max_m: f32) -> Range {
        Range {
            min_m,
            max_m: Some(max_m),
        }
    }

    /// Whether `d` lies in the range.
    pub fn contains(&self, d_m: f32) -> bool {
        d_m >= self.min_m && self.max_m.is_none_or(|max| d_m <= max)
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.max_m {
            Some(max) => write!(f, "{}–{} m", self.min_m, max),
            None => write!(f, "≥ {} m", self.min_m),
        }
    }
}

/// How a scene's episodes are constructed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetSpec {
    /// Distance between every pair of targets (goal regions); `None` for one target.
    pub target_distance: Option<Range>,
    /// Distance from every agent's start to every target.
    pub start_goal_distance: Range,
    /// Distance between every pair of agents' starts.
    pub agent_distance: Range,
    /// Training episodes (validation: a third as many).
    pub train_episodes: u32,
    /// Validation episodes.
    pub val_episodes: u32,
}

/// The paper's table, per benchmark scene (None for other scenes).
pub fn paper_dataset(scene: &str) -> Option<DatasetSpec> {
    let apart = Range::at_least(1.5);
    let spec = |target, start_goal, agent, train: u32| DatasetSpec {
        target_distance: target,
        start_goal_distance: start_goal,
        agent_distance: agent,
        train_episodes: train,
        val_episodes: (train + 1) / 3,
    };
    Some(match scene {
        "studio" => spec(None, Range::at_least(2.0), apart, 220),
        "corridor" => spec(
            None,
            Range::between(2.0, 5.0),
            Range::between(2.0, 5.0),
            218,
        ),
        "apartment" => spec(Some(Range::at_least(2.0)), Range::at_least(4.0), apart, 230),
        "ranch" => spec(Some(Range::at_least(2.0)), Range::at_least(4.0), apart, 228),
        "maze" => spec(
            Some(Range::between(3.0, 10.0)),
            Range::between(3.0, 10.0),
            Range::between(3.0, 10.0),
            252,
        ),
        _ => return None,
    })
}

/// A dataset spec for a scene outside the benchmark: the paper's most common constraints.
pub fn default_dataset() -> DatasetSpec {
    DatasetSpec {
        target_distance: Some(Range::at_least(2.0)),
        start_goal_distance: Range::at_least(2.0),
        agent_distance: Range::at_least(1.5),
        train_episodes: 200,
        val_episodes: 67,
    }
}
