//! `crona scenes prepare NAME`: builds every cache a scene's envs use — depth images and the
//! acoustic responses from each sounding target of its episodes to every grid node — with a
//! progress bar. Responses are kept on disk (see `crona_sim::sensors::audio`), keyed by scene
//! content hash and parameters, exactly where the env looks for them.

use crona_sim::sensors::audio::{AudioConfig, audio_world, default_cache_dir};
use crona_sim::sensors::depth::{DepthConfig, depth_cache};
use crona_sim::task::benchmark_episodes;
use crona_sim::task::episode::sounding_objects;
use crona_sim::world::benchmark_world;

pub fn run(name: &str, rays: u32) -> anyhow::Result<()> {
    let world = benchmark_world(name)?;
    let started = std::time::Instant::now();
    let depth = DepthConfig::default();
    drop(depth_cache(&world, &depth));
    println!(
        "depth: {} images of {r}×{r} in {:.2} s",
        world.grid().len() * 4,
        started.elapsed().as_secs_f32(),
        r = depth.resolution,
    );
    // Every target object of every episode, train and val.
    let episodes = benchmark_episodes(name)?;
    let objects = sounding_objects(episodes.episodes(), &world);
    let config = AudioConfig {
        rays,
        ..AudioConfig::default()
    };
    let started = std::time::Instant::now();
    audio_world(&world, &objects, &config)?;
    println!(
        "acoustics: {} sources × {} nodes in {:.1} s (cache: {})",
        objects.len(),
        world.grid().len(),
        started.elapsed().as_secs_f32(),
        default_cache_dir().join("responses").join(name).display()
    );
    Ok(())
}
