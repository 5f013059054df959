//! Times a whole-scene response build on the Maze-sized grid scene (1600 lattice receivers,
//! three sources), with the progress bar: `cargo run --release -p crona-acoustics --example
//! scene_build [SOURCES] [RAYS]`.

#[path = "../benches/support/grid_scene.rs"]
mod grid_scene;

use crona_acoustics::{PropagationParams, build_responses};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let sources: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);
    let rays: u32 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(2000);
    let scene = grid_scene::grid_scene();
    let receivers = grid_scene::lattice_receivers();
    let sources: Vec<[f32; 3]> = (0..sources)
        .map(|k| {
            [
                6.0 + 11.0 * k as f32 % 38.0,
                10.0 + 7.0 * k as f32 % 28.0,
                1.0,
            ]
        })
        .collect();
    let params = PropagationParams {
        rays,
        ..PropagationParams::default()
    };
    let start = std::time::Instant::now();
    let responses = build_responses(&scene, &[0; 32], &sources, &receivers, &params, None, true)?;
    let elapsed = start.elapsed().as_secs_f64();
    let pairs = sources.len() * receivers.len();
    println!(
        "{} sources × {} receivers = {pairs} pairs in {elapsed:.1} s on {} threads ({:.2} ms per pair per thread); {} late bins per response",
        sources.len(),
        receivers.len(),
        rayon::current_num_threads(),
        1000.0 * elapsed * rayon::current_num_threads() as f64 / pairs as f64,
        responses[0][0].late.bins()
    );
    Ok(())
}
