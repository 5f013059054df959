//! Freezes the benchmark scenes: for each layout, finds the first seed (from 1) whose scene
//! validates and has its navigable-point count within ±3 % of the paper's, writes
//! `data/scenes/NAME.json` and prints the seed and content hash to record in
//! `src/scene/benchmark.rs`.
//!
//! `cargo run --release -p crona-sim --example freeze_benchmark [NAME...] [--dry-run]`

use crona_sim::World;
use crona_sim::scene::Scene;
use crona_sim::scene::benchmark::BENCHMARK_SCENES;
use crona_sim::scene::generate::{LAYOUTS, generate};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dry = args.iter().any(|a| a == "--dry-run");
    let names: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    for spec in LAYOUTS {
        if !names.is_empty() && !names.iter().any(|n| *n == spec.name) {
            continue;
        }
        let bench = BENCHMARK_SCENES
            .iter()
            .find(|b| b.name == spec.name)
            .ok_or("layout without benchmark record")?;
        let target = bench.paper_nodes as f32;
        let mut found = None;
        for seed in 1..=400u64 {
            let file = generate(&spec, seed);
            let world = match Scene::new(file).and_then(World::build) {
                Ok(w) => w,
                Err(e) => {
                    println!("{:<10} seed {seed:>3}: invalid: {e}", spec.name);
                    continue;
                }
            };
            let nodes = world.grid().len() as f32;
            let off = (nodes - target) / target * 100.0;
            println!(
                "{:<10} seed {seed:>3}: {nodes} nodes ({off:+.1} %), {} components",
                spec.name,
                world.grid().component_sizes().len()
            );
            // Only Corridor and Maze have disconnected parts, as in the paper's scans.
            let single_piece = !matches!(spec.name, "corridor" | "maze");
            if off.abs() <= 3.0 && (!single_piece || world.grid().component_sizes().len() == 1) {
                found = Some((seed, world));
                break;
            }
        }
        let Some((seed, world)) = found else {
            println!("{}: no seed within ±3 %", spec.name);
            continue;
        };
        let scene = world.scene();
        println!(
            "FROZEN {} seed {seed} hash {} nodes {}",
            spec.name,
            scene.content_hash(),
            world.grid().len()
        );
        if !dry {
            let path = format!(
                "{}/data/scenes/{}.json",
                env!("CARGO_MANIFEST_DIR"),
                spec.name
            );
            std::fs::write(&path, scene.to_json_pretty())?;
        }
    }
    Ok(())
}
