//! Shared fixtures: a one-row "line" scene whose geodesic distances are easy to compute by
//! hand. Nodes at x = 1.5 … 6.5 (y = 0.5); a bed blocks x = 0.5 and makes x = 1.5 its only
//! goal node; a sink blocks x = 7.5 and makes x = 6.5 its only goal node.
#![allow(dead_code, clippy::unwrap_used)]

use std::sync::Arc;

use crona_sim::World;
use crona_sim::scene::Scene;

pub fn line_scene(targets: &[&str]) -> Arc<World> {
    let targets_json = targets
        .iter()
        .map(|t| format!("\"{t}\""))
        .collect::<Vec<_>>()
        .join(", ");
    let json = format!(
        r#"{{
        "format": "crona-scene", "version": 1, "name": "line",
        "ceiling_height_m": 2.5,
        "targets": [{targets_json}],
        "rooms": [{{"name": "line", "kind": "corridor", "min_m": [0, 0], "max_m": [8, 1]}}],
        "walls": [
            {{"from_m": [0, 0], "to_m": [8, 0]}}, {{"from_m": [8, 0], "to_m": [8, 1]}},
            {{"from_m": [8, 1], "to_m": [0, 1]}}, {{"from_m": [0, 1], "to_m": [0, 0]}}
        ],
        "objects": [
            {{"category": "bed", "center_m": [0.325, 0.5, 0.3], "size_m": [0.55, 0.8, 0.6]}},
            {{"category": "sink", "center_m": [7.7, 0.5, 0.45], "size_m": [0.6, 0.5, 0.9]}}
        ]
    }}"#
    );
    Arc::new(World::build(Scene::from_json(&json).unwrap()).unwrap())
}

/// The node at x (metres) on the line.
pub fn node(world: &World, x: f32) -> u32 {
    world.grid().node_at([x, 0.5]).unwrap()
}

/// Index into `world.target_objects()` of the target of `category`.
pub fn target(world: &World, category: &str) -> usize {
    world
        .target_objects()
        .iter()
        .position(|t| t.category.name() == category)
        .unwrap()
}
