//! The task: episodes (generation and files), dataset constraints, rewards, metrics and the
//! per-env episode runner.

pub mod dataset;
pub mod episode;
mod limits;
pub mod metrics;
pub mod reward;
pub mod runner;

use std::sync::{Arc, OnceLock};

pub use dataset::{DatasetSpec, Range, paper_dataset};
pub use episode::{EpisodeError, EpisodeSet, ResolvedEpisode, Split};
pub use limits::{MAX_AGENTS, MAX_TARGETS};
pub use metrics::{
    EpisodeMetrics, METRIC_NAMES, METRICS, MetricBound, MetricDef, metric, metric_definitions,
};
pub use reward::{RewardConfig, RewardDesign};
pub use runner::{AgentPose, EpisodeRunner, NUM_ACTIONS, StepResult};

use crate::scene::SceneError;
use crate::scene::benchmark::{BENCHMARK_SCENES, benchmark_scene};
use crate::world::benchmark_world;

/// Generator seed of the frozen benchmark episode files.
pub const BENCHMARK_EPISODE_SEED: u64 = 2026;
/// Starts per benchmark episode (the paper's two agents).
pub const BENCHMARK_AGENTS: usize = 2;

/// The frozen episode file text of a benchmark scene.
pub fn benchmark_episodes_json(scene: &str) -> Result<&'static str, SceneError> {
    let spec = benchmark_scene(scene)?;
    Ok(match spec.name {
        "studio" => include_str!("../../data/episodes/studio.json"),
        "corridor" => include_str!("../../data/episodes/corridor.json"),
        "apartment" => include_str!("../../data/episodes/apartment.json"),
        "ranch" => include_str!("../../data/episodes/ranch.json"),
        _ => include_str!("../../data/episodes/maze.json"),
    })
}

/// Error loading a benchmark scene's episodes.
#[derive(Debug, thiserror::Error)]
pub enum BenchmarkError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error("data/episodes/{scene}.json: {source}")]
    Episodes {
        scene: String,
        #[source]
        source: EpisodeError,
    },
}

/// The frozen episodes of a benchmark scene, loaded once per process.
pub fn benchmark_episodes(scene: &str) -> Result<Arc<EpisodeSet>, BenchmarkError> {
    static SETS: [OnceLock<Result<Arc<EpisodeSet>, String>>; BENCHMARK_SCENES.len()] =
        [const { OnceLock::new() }; BENCHMARK_SCENES.len()];
    let spec = benchmark_scene(scene)?;
    let world = benchmark_world(spec.name)?;
    SETS[spec.index()]
        .get_or_init(|| {
            let json = benchmark_episodes_json(spec.name).map_err(|e| e.to_string())?;
            EpisodeSet::from_json(json, &world)
                .map(Arc::new)
                .map_err(|e| e.to_string())
        })
        .clone()
        .map_err(|problem| BenchmarkError::Episodes {
            scene: spec.name.to_string(),
            source: EpisodeError::Field {
                path: "(file)".into(),
                problem,
            },
        })
}
