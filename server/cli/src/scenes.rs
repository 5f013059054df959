//! `crona scenes list|stats|render|depth|generate`.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use crona_render::{Overlay, Style};
use crona_sim::scene::benchmark::{BENCHMARK_SCENES, benchmark_scene};
use crona_sim::scene::generate::{generate, layout};
use crona_sim::scene::{Category, Scene};
use crona_sim::sensors::depth::{DepthConfig, render_depth};
use crona_sim::task::benchmark_episodes;
use crona_sim::world::World;
use crona_sim::world::benchmark_world;
use serde::{Deserialize, Serialize};

#[derive(Debug, Subcommand)]
pub enum ScenesCommand {
    /// The benchmark scenes.
    List,
    /// Per scene: nodes, area, components, objects per category, targets, horizon.
    Stats {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Bird's-eye picture of a scene, optionally with an episode and trajectories.
    Render(RenderArgs),
    /// The depth image at a grid node and heading.
    Depth(DepthArgs),
    /// Generate a scene from a layout and seed (the benchmark scenes are frozen outputs).
    Generate(GenerateArgs),
    /// Build every cache of a scene (depth images, acoustic responses), with a progress bar.
    Prepare {
        /// Scene name.
        name: String,
        /// Rays per source for the late field.
        #[arg(long, default_value_t = 2000)]
        rays: u32,
    },
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Scene name.
    name: String,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Draw this episode's starts and targets (an id of the frozen episode set).
    #[arg(long)]
    episode: Option<u32>,
    /// Draw trajectories from a JSON file (as written by `crona demo`).
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Pixels per metre (default: chosen from the scene size).
    #[arg(long)]
    px_per_m: Option<f32>,
    /// Label map features: `nodes` writes every grid node's index (what `--node` takes).
    #[arg(long, value_enum)]
    labels: Option<MapLabels>,
}

/// What `crona scenes render --labels` writes on the map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MapLabels {
    /// Every navigation grid node's index.
    Nodes,
}

#[derive(Debug, Args)]
pub struct DepthArgs {
    /// Scene name.
    name: String,
    /// Grid node index (see `crona scenes stats`).
    #[arg(long)]
    node: u32,
    /// Heading in degrees: 0, 90, 180 or 270.
    #[arg(long, default_value_t = 0)]
    heading: u16,
    /// Image side R.
    #[arg(long, default_value_t = 16)]
    resolution: usize,
    /// Maximum depth, metres.
    #[arg(long, default_value_t = 5.0)]
    max_depth: f32,
    /// Pixels per depth pixel.
    #[arg(long, default_value_t = 16)]
    scale: u32,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Layout name (one of the benchmark layouts).
    layout: String,
    /// Generator seed.
    #[arg(long)]
    seed: u64,
    /// Output JSON (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// A trajectory file: per agent, the poses visited.
#[derive(Debug, Serialize, Deserialize)]
pub struct TrajectoryFile {
    pub scene: String,
    pub episode: u32,
    /// Per agent: (x m, y m, heading degrees) per step, starting with the start pose.
    pub agents: Vec<Vec<[f32; 3]>>,
}

pub fn run(command: ScenesCommand) -> anyhow::Result<()> {
    match command {
        ScenesCommand::List => {
            for s in BENCHMARK_SCENES {
                println!("{:<10} {:<12} {}", s.name, s.paper_scan, s.title);
            }
            Ok(())
        }
        ScenesCommand::Stats { json } => stats(json),
        ScenesCommand::Render(a) => render_scene(a),
        ScenesCommand::Depth(a) => depth(a),
        ScenesCommand::Generate(a) => generate_scene(a),
        ScenesCommand::Prepare { name, rays } => super::prepare::run(&name, rays),
    }
}

fn stats(json: bool) -> anyhow::Result<()> {
    let mut rows = Vec::new();
    for spec in BENCHMARK_SCENES {
        let world = benchmark_world(spec.name)?;
        rows.push(scene_stats(
            &world,
            spec.horizon,
            spec.paper_nodes,
            spec.paper_area_m2,
        ));
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!(
        "{:<10} {:>6} {:>7} {:>9} {:>10} {:>5} {:>8}  targets (eligible objects)",
        "scene", "nodes", "paper", "area m²", "paper m²", "comp", "horizon"
    );
    for r in &rows {
        let targets: Vec<String> = r["targets"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|t| {
                format!(
                    "{} ({})",
                    t["category"].as_str().unwrap_or(""),
                    t["reachable_objects"]
                )
            })
            .collect();
        println!(
            "{:<10} {:>6} {:>7} {:>9.1} {:>10.2} {:>5} {:>8}  {}",
            r["name"].as_str().unwrap_or(""),
            r["nodes"].to_string(),
            r["paper_nodes"].to_string(),
            r["area_m2"].as_f64().unwrap_or(0.0),
            r["paper_area_m2"].as_f64().unwrap_or(0.0),
            r["components"].to_string(),
            r["horizon"].to_string(),
            targets.join(", ")
        );
    }
    Ok(())
}

fn scene_stats(
    world: &World,
    horizon: u32,
    paper_nodes: u32,
    paper_area: f32,
) -> serde_json::Value {
    let file = world.scene().file();
    let grid = world.grid();
    let mut per_category = serde_json::Map::new();
    for c in Category::ALL {
        let n = file.objects.iter().filter(|o| o.category == c).count();
        if n > 0 {
            per_category.insert(c.name().into(), n.into());
        }
    }
    let targets: Vec<serde_json::Value> = file
        .targets
        .iter()
        .map(|&c| {
            serde_json::json!({
                "category": c.name(),
                "objects": file.objects.iter().filter(|o| o.category == c).count(),
                "reachable_objects": world.reachable_targets(c).count(),
            })
        })
        .collect();
    let nodes = grid.len();
    serde_json::json!({
        "name": file.name,
        "nodes": nodes,
        "paper_nodes": paper_nodes,
        "nodes_off_percent": (nodes as f64 - paper_nodes as f64) / paper_nodes as f64 * 100.0,
        "edges": grid.edge_count(),
        "area_m2": world.free_area_m2(),
        "paper_area_m2": paper_area,
        "components": grid.component_sizes().len(),
        "component_sizes": grid.component_sizes(),
        "rooms": file.rooms.len(),
        "walls": file.walls.len(),
        "doors": file.walls.iter().map(|w| w.doors.len()).sum::<usize>(),
        "objects": file.objects.len(),
        "objects_per_category": per_category,
        "targets": targets,
        "horizon": horizon,
        "content_hash": world.scene().content_hash(),
    })
}

fn render_scene(args: RenderArgs) -> anyhow::Result<()> {
    super::require_png(&args.out, "--out")?;
    let spec = benchmark_scene(&args.name)?;
    let world = benchmark_world(spec.name)?;
    let mut overlay = Overlay {
        title: Some(format!("{} | {}", spec.title, targets_label(&world))),
        ..Overlay::default()
    };
    if let Some(id) = args.episode {
        let set = benchmark_episodes(spec.name)?;
        let episode = set
            .episodes()
            .iter()
            .find(|e| e.id == id)
            .with_context(|| {
                format!(
                    "--episode {id}: no such episode (ids 0..{})",
                    set.episodes().len()
                )
            })?;
        overlay.agent_starts = episode.starts.clone();
        overlay.targets = episode
            .targets
            .iter()
            .map(|&t| world.target_objects()[t].object)
            .collect();
        overlay.subtitle = Some(format!("episode {id} ({})", episode.split.name()));
    }
    if let Some(path) = &args.trajectory {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let traj: TrajectoryFile =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        overlay.trajectories = trajectory_nodes(&world, &traj)?;
    }
    let style = Style {
        px_per_m: args.px_per_m,
        show_node_labels: args.labels == Some(MapLabels::Nodes),
        ..Style::default()
    };
    let png = crona_render::birds_eye(&world, &overlay, &style)?;
    std::fs::write(&args.out, png).with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

/// "Picture & Table" style label of a scene's targets.
pub fn targets_label(world: &World) -> String {
    world
        .scene()
        .file()
        .targets
        .iter()
        .map(|c| c.name().replace('_', " "))
        .collect::<Vec<_>>()
        .join(" & ")
}

/// Converts a trajectory file's poses to grid nodes.
pub fn trajectory_nodes(
    world: &World,
    traj: &TrajectoryFile,
) -> anyhow::Result<Vec<Vec<(u32, u8)>>> {
    traj.agents
        .iter()
        .enumerate()
        .map(|(a, poses)| {
            poses
                .iter()
                .enumerate()
                .map(|(k, &[x, y, h])| {
                    let node = world.grid().node_at([x, y]).with_context(|| {
                        format!("agents[{a}][{k}]: ({x}, {y}) is not a grid node")
                    })?;
                    Ok((node, ((h.rem_euclid(360.0) / 90.0).round() as u8) & 3))
                })
                .collect()
        })
        .collect()
}

fn depth(args: DepthArgs) -> anyhow::Result<()> {
    super::require_png(&args.out, "--out")?;
    let world = benchmark_world(&args.name)?;
    let grid = world.grid();
    anyhow::ensure!(
        (args.node as usize) < grid.len(),
        "--node {} is out of range: the scene has nodes 0..{}",
        args.node,
        grid.len()
    );
    anyhow::ensure!(
        args.heading.is_multiple_of(90) && args.heading < 360,
        "--heading {} must be 0, 90, 180 or 270",
        args.heading
    );
    let config = DepthConfig {
        resolution: args.resolution,
        max_depth_m: args.max_depth,
        ..DepthConfig::default()
    };
    config.validate()?;
    let mut image = vec![0.0; config.pixels()];
    let theta = (args.heading as f32).to_radians();
    render_depth(
        &world,
        &config,
        grid.position_m(args.node),
        theta,
        &mut image,
    );
    let p = grid.position_m(args.node);
    let title = [
        format!(
            "{} · node {} at ({:.1}, {:.1}) m",
            world.scene().file().name,
            args.node,
            p[0],
            p[1]
        ),
        format!(
            "heading {}° · {:.0}° field of view · {}×{} px",
            args.heading, config.hfov_deg, config.resolution, config.resolution
        ),
    ];
    let png = crona_render::depth_image_titled(
        &image,
        config.resolution,
        args.scale,
        config.max_depth_m,
        &[&title[0], &title[1]],
    )?;
    std::fs::write(&args.out, png).with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "wrote {} (node {} at ({:.1}, {:.1}) m, heading {}°)",
        args.out.display(),
        args.node,
        p[0],
        p[1],
        args.heading
    );
    Ok(())
}

fn generate_scene(args: GenerateArgs) -> anyhow::Result<()> {
    let spec = layout(&args.layout).with_context(|| {
        format!(
            "unknown layout `{}`; known: studio, corridor, apartment, ranch, maze",
            args.layout
        )
    })?;
    let scene = Scene::new(generate(spec, args.seed))?;
    let world = World::build(scene)?;
    let json = world.scene().to_json_pretty();
    match args.out {
        Some(path) => {
            std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
            eprintln!(
                "wrote {} ({} nodes, hash {})",
                path.display(),
                world.grid().len(),
                world.scene().content_hash()
            );
        }
        None => print!("{json}"),
    }
    Ok(())
}
