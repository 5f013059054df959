//! The five frozen benchmark scenes: their seeds, content hashes, horizons and episode counts,
//! with the scene files embedded in the binary.
//!
//! A benchmark scene is generated once from its seed and frozen: `data/scenes/NAME.json` is
//! the file, `hash` its content hash. A test regenerates every scene from its seed and fails
//! if the generator no longer reproduces the frozen file.

use crate::scene::SceneError;

/// A benchmark scene's record.
#[derive(Clone, Copy, Debug)]
pub struct BenchmarkScene {
    /// Lowercase name (the file stem).
    pub name: &'static str,
    /// The paper's display name.
    pub title: &'static str,
    /// The Matterport3D scan the scene stands in for.
    pub paper_scan: &'static str,
    /// Generator seed the frozen file was made from.
    pub seed: u64,
    /// Content hash of the frozen file.
    pub hash: &'static str,
    /// Episode horizon (steps).
    pub horizon: u32,
    /// Navigable points of the paper's scan (ours must be within ±3 %).
    pub paper_nodes: u32,
    /// Navigable area of the paper's scan, m².
    pub paper_area_m2: f32,
    /// Train episodes (the val split has a third as many: train:val = 3:1).
    pub train_episodes: u32,
    json: &'static str,
}

impl BenchmarkScene {
    /// Validation episodes: a third of the training episodes, rounded.
    pub fn val_episodes(&self) -> u32 {
        (self.train_episodes + 1) / 3
    }

    /// The frozen scene file's text.
    pub fn json(&self) -> &'static str {
        self.json
    }

    /// Its place in [`BENCHMARK_SCENES`], by which per-scene caches index.
    pub fn index(&self) -> usize {
        BENCHMARK_SCENES
            .iter()
            .position(|s| s.name == self.name)
            .unwrap_or(0)
    }
}

/// The five benchmark scenes, in the paper's order.
pub const BENCHMARK_SCENES: [BenchmarkScene; 5] = [
    BenchmarkScene {
        name: "studio",
        title: "Studio",
        paper_scan: "GdvgFV5R1Z5",
        seed: 1,
        hash: "6bb3aabd7a8820d57270c62196471a7a0b1987b5a6792a5e6682ef7e6f29ef75",
        horizon: 70,
        paper_nodes: 20,
        paper_area_m2: 20.49,
        train_episodes: 220,
        json: include_str!("../../data/scenes/studio.json"),
    },
    BenchmarkScene {
        name: "corridor",
        title: "Corridor",
        paper_scan: "ac26ZMwG7aT",
        seed: 1,
        hash: "c0d190f1598ede8fd3ef2e0740a5821b0414e76847a21c09e33d32c2a48c9f1a",
        horizon: 150,
        paper_nodes: 619,
        paper_area_m2: 369.33,
        train_episodes: 218,
        json: include_str!("../../data/scenes/corridor.json"),
    },
    BenchmarkScene {
        name: "apartment",
        title: "Apartment",
        paper_scan: "17DRP5sb8fy",
        seed: 6,
        hash: "193baab1cc2b17b71e326d02e7d2d0b2801e8ec930d469096bef017762162dd0",
        horizon: 500,
        paper_nodes: 83,
        paper_area_m2: 52.04,
        train_episodes: 230,
        json: include_str!("../../data/scenes/apartment.json"),
    },
    BenchmarkScene {
        name: "ranch",
        title: "Ranch",
        paper_scan: "JeFG25nYj2p",
        seed: 1,
        hash: "1c51a6b2877d2141b484312e6e584b0c5f942c8972c6f52b02580865fed04165",
        horizon: 1000,
        paper_nodes: 193,
        paper_area_m2: 166.22,
        train_episodes: 228,
        json: include_str!("../../data/scenes/ranch.json"),
    },
    BenchmarkScene {
        name: "maze",
        title: "Maze",
        paper_scan: "B6ByNegPMKs",
        seed: 1,
        hash: "3b262d448e1aa51e6729ad89f4b8ff87275a605e2308e673f7bdcdff9f540840",
        horizon: 1500,
        paper_nodes: 1603,
        paper_area_m2: 1348.31,
        train_episodes: 252,
        json: include_str!("../../data/scenes/maze.json"),
    },
];

/// Looks up a benchmark scene by (case-insensitive) name.
pub fn benchmark_scene(name: &str) -> Result<&'static BenchmarkScene, SceneError> {
    BENCHMARK_SCENES
        .iter()
        .find(|s| s.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| SceneError::UnknownScene {
            name: name.to_string(),
            known: scene_names().join(", "),
        })
}

/// Names of the benchmark scenes.
pub fn scene_names() -> Vec<&'static str> {
    BENCHMARK_SCENES.iter().map(|s| s.name).collect()
}
