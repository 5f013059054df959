//! `crona scenes prepare NAME`: builds every cache a scene's envs use — depth images and the
//! acoustic responses from each sounding target of its episodes to every grid node — with a
//! progress bar. Responses are kept on disk, keyed by scene content hash and parameters.

use std::path::PathBuf;

use crona_acoustics::{PropagationParams, ResponseCache, build_responses};
use crona_sim::acoustic::{EAR_HEIGHT_M, acoustic_scene, scene_hash_bytes, source_point};
use crona_sim::scene::benchmark::benchmark_world;
use crona_sim::sensors::depth::{DepthConfig, depth_cache};
use crona_sim::task::benchmark_episodes;

/// The cache directory: `$CRONA_CACHE_DIR`, else `$XDG_CACHE_HOME/crona`, else `~/.cache/crona`.
pub fn cache_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("CRONA_CACHE_DIR") {
        return PathBuf::from(dir);
    }
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(dir).join("crona");
    }
    std::env::var_os("HOME")
        .map(|h| PathBuf::from(h).join(".cache").join("crona"))
        .unwrap_or_else(|| PathBuf::from(".crona-cache"))
}

pub fn run(name: &str, rays: u32) -> anyhow::Result<()> {
    let world = benchmark_world(name)?;
    let started = std::time::Instant::now();
    let depth = depth_cache(&world, &DepthConfig::default());
    println!(
        "depth: {} images of {}×{} in {:.2} s",
        world.grid().len() * 4,
        DepthConfig::default().resolution,
        DepthConfig::default().resolution,
        started.elapsed().as_secs_f32()
    );
    drop(depth);
    let episodes = benchmark_episodes(name)?;
    let mut objects: Vec<usize> = episodes
        .episodes()
        .iter()
        .flat_map(|e| e.targets.iter().map(|&t| world.target_objects()[t].object))
        .collect();
    objects.sort_unstable();
    objects.dedup();
    let scene = acoustic_scene(&world)?;
    let sources: Vec<[f32; 3]> = objects
        .iter()
        .map(|&o| source_point(&scene, &world, o))
        .collect();
    let receivers: Vec<[f32; 3]> = (0..world.grid().len() as u32)
        .map(|n| {
            let [x, y] = world.grid().position_m(n);
            [x, y, EAR_HEIGHT_M]
        })
        .collect();
    let dir = cache_dir().join("responses").join(name);
    let cache = ResponseCache::new(&dir)?;
    let params = PropagationParams {
        rays,
        ..PropagationParams::default()
    };
    let started = std::time::Instant::now();
    let responses = build_responses(
        &scene,
        &scene_hash_bytes(&world),
        &sources,
        &receivers,
        &params,
        Some(&cache),
        true,
    )?;
    println!(
        "acoustics: {} sources × {} nodes = {} responses in {:.1} s (cache: {})",
        sources.len(),
        receivers.len(),
        responses.iter().map(Vec::len).sum::<usize>(),
        started.elapsed().as_secs_f32(),
        dir.display()
    );
    Ok(())
}
