//! Renders the five benchmark scenes, an episode overlay on Ranch, what agent 0 sees from its
//! start (depth, rgb) and sample spectrogram and heat-map images to PNG files.
//!
//! ```text
//! cargo run -p crona-render --example render_scenes [-- OUT_DIR]   # default /tmp/crona-render
//! ```

use std::path::PathBuf;

use crona_render::{
    ColourMap, Overlay, Style, birds_eye, depth_image_with_colour_bar, heatmap, rgb_image,
    spectrogram_image,
};
use crona_sim::scene::benchmark::BENCHMARK_SCENES;
use crona_sim::sensors::depth::{DepthConfig, render_depth, render_rgb};
use crona_sim::world::benchmark_world;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "/tmp/crona-render".to_string()),
    );
    std::fs::create_dir_all(&out)?;

    for spec in &BENCHMARK_SCENES {
        let world = benchmark_world(spec.name)?;
        let overlay = Overlay {
            title: Some(format!("{} ({})", spec.title, spec.paper_scan)),
            ..Overlay::default()
        };
        let png = birds_eye(&world, &overlay, &Style::default())?;
        let path = out.join(format!("{}.png", spec.name));
        std::fs::write(&path, png)?;
        println!("{}", path.display());
    }

    // An episode on Ranch: two starts, one target of each task category, and made-up paths
    // that follow grid edges (turn left whenever the way ahead is blocked).
    let world = benchmark_world("ranch")?;
    let grid = world.grid();
    let file = world.scene().file();
    let targets: Vec<usize> = file
        .targets
        .iter()
        .filter_map(|&c| world.reachable_targets(c).next().map(|t| t.object))
        .collect();
    let starts = [(0u32, 1u8), ((grid.len() / 2) as u32, 2u8)];
    let walk = |start: (u32, u8), steps: usize, seed: u32| {
        let mut path = vec![start];
        let (mut node, mut heading) = start;
        let mut state = seed;
        for _ in 0..steps {
            // A small xorshift, so that the paths wander but stay reproducible.
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            match grid.neighbour(node, heading) {
                Some(next) if !state.is_multiple_of(5) => node = next,
                _ => heading = (heading + if state.is_multiple_of(2) { 1 } else { 3 }) % 4,
            }
            path.push((node, heading));
        }
        path
    };
    let overlay = Overlay {
        title: Some("Ranch: an episode".to_string()),
        subtitle: Some(format!(
            "two agents, targets: {} · paths fade in from the start, dots mark the end",
            file.targets
                .iter()
                .map(|c| c.name())
                .collect::<Vec<_>>()
                .join(" and ")
        )),
        agent_starts: starts.to_vec(),
        targets,
        trajectories: vec![walk(starts[0], 60, 7), walk(starts[1], 60, 12345)],
    };
    let path = out.join("ranch_episode.png");
    std::fs::write(&path, birds_eye(&world, &overlay, &Style::default())?)?;
    println!("{}", path.display());

    // What agent 0 sees from its start: depth and flat-shaded colour, 64 × 64 over 90°.
    let config = DepthConfig {
        resolution: 64,
        hfov_deg: 90.0,
        max_depth_m: 10.0,
        camera_height_m: 1.25,
    };
    let (node, heading) = starts[0];
    let (xy_m, theta_rad) = (
        grid.position_m(node),
        heading as f32 * std::f32::consts::FRAC_PI_2,
    );
    let mut depth = vec![0.0f32; config.pixels()];
    render_depth(&world, &config, xy_m, theta_rad, &mut depth);
    let path = out.join("depth.png");
    std::fs::write(
        &path,
        depth_image_with_colour_bar(&depth, config.resolution, 4, config.max_depth_m)?,
    )?;
    println!("{}", path.display());
    let mut rgb = vec![0u8; config.pixels() * 3];
    render_rgb(&world, &config, xy_m, theta_rad, &mut rgb);
    let path = out.join("rgb.png");
    std::fs::write(
        &path,
        rgb_image(&rgb, config.resolution, config.resolution, 4)?,
    )?;
    println!("{}", path.display());

    // A synthetic binaural spectrogram (left ear louder) and a heat map.
    let (channels, rows, cols) = (2, 65, 26);
    let spectrogram: Vec<f32> = (0..channels * rows * cols)
        .map(|i| {
            let (ch, k, t) = (i / (rows * cols), (i / cols) % rows, i % cols);
            let ear = if ch == 0 { 1.0 } else { 0.6 };
            ear * (-(k as f32) / 20.0).exp() * (1.0 + 0.5 * (t as f32 / 3.0).sin())
        })
        .collect();
    let path = out.join("spectrogram.png");
    std::fs::write(
        &path,
        spectrogram_image(&spectrogram, channels, rows, cols, 4)?,
    )?;
    println!("{}", path.display());

    let field: Vec<f32> = (0..32 * 48)
        .map(|i| ((i % 48) as f32 / 6.0).sin() + ((i / 48) as f32 / 5.0).cos())
        .collect();
    let path = out.join("heatmap.png");
    std::fs::write(&path, heatmap(&field, 32, 48, 6, ColourMap::Turbo, None)?)?;
    println!("{}", path.display());
    Ok(())
}
