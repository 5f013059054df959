//! `crona episodes generate|stats`.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand};
use crona_sim::task::{
    BENCHMARK_AGENTS, BENCHMARK_EPISODE_SEED, EpisodeSet, Split, benchmark_episodes, episode,
    paper_dataset,
};
use crona_sim::world::benchmark_world;

#[derive(Debug, Subcommand)]
pub enum EpisodesCommand {
    /// Generate a scene's episodes per the paper's dataset table.
    Generate(GenerateArgs),
    /// Statistics of a scene's episodes (the frozen set, or --file).
    Stats(StatsArgs),
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Benchmark scene name.
    scene: String,
    /// Generator seed.
    #[arg(long, default_value_t = BENCHMARK_EPISODE_SEED)]
    seed: u64,
    /// Starts per episode (agents).
    #[arg(long, default_value_t = BENCHMARK_AGENTS)]
    agents: usize,
    /// Output file (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct StatsArgs {
    /// Benchmark scene name.
    scene: String,
    /// An episode file instead of the frozen set.
    #[arg(long)]
    file: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(command: EpisodesCommand) -> anyhow::Result<()> {
    match command {
        EpisodesCommand::Generate(a) => generate(a),
        EpisodesCommand::Stats(a) => stats(a),
    }
}

fn generate(args: GenerateArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=4).contains(&args.agents),
        "--agents is {}, must be 1..=4",
        args.agents
    );
    let world = benchmark_world(&args.scene)?;
    let spec = paper_dataset(world.scene().name())
        .with_context(|| format!("no dataset table for scene {}", args.scene))?;
    let set = episode::generate(&world, &spec, args.agents, args.seed)?;
    let json = set.to_json_pretty();
    match args.out {
        Some(path) => {
            std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
            eprintln!(
                "wrote {} episodes ({} train, {} val) of {} to {}",
                set.episodes().len(),
                set.split(Split::Train).len(),
                set.split(Split::Val).len(),
                args.scene,
                path.display()
            );
        }
        None => print!("{json}"),
    }
    Ok(())
}

fn stats(args: StatsArgs) -> anyhow::Result<()> {
    let world = benchmark_world(&args.scene)?;
    let set = match &args.file {
        Some(path) => std::sync::Arc::new(EpisodeSet::from_path(path, &world)?),
        None => benchmark_episodes(&args.scene)?,
    };
    let objects = world.target_objects();
    let grid = world.grid();
    let mut rows = Vec::new();
    for split in [Split::Train, Split::Val] {
        let episodes = set.split(split);
        let start_goal: Vec<f32> = episodes
            .iter()
            .flat_map(|e| {
                e.starts.iter().flat_map(move |&(n, _)| {
                    e.targets
                        .iter()
                        .map(move |&t| objects[t].distance_m(n).unwrap_or(f32::NAN))
                })
            })
            .collect();
        let agent_gap: Vec<f32> = episodes
            .iter()
            .filter(|e| e.starts.len() > 1)
            .filter_map(|e| grid.distance(e.starts[0].0, e.starts[1].0).map(f32::from))
            .collect();
        let distinct_targets: std::collections::BTreeSet<Vec<usize>> =
            episodes.iter().map(|e| e.targets.clone()).collect();
        rows.push(serde_json::json!({
            "split": split.name(),
            "episodes": episodes.len(),
            "distinct_target_sets": distinct_targets.len(),
            "start_goal_m": summary(&start_goal),
            "agent_distance_m": summary(&agent_gap),
        }));
    }
    let out = serde_json::json!({
        "scene": set.file().scene,
        "scene_hash": set.file().scene_hash,
        "seed": set.file().seed,
        "dataset": set.file().dataset,
        "splits": rows,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("{} (seed {})", set.file().scene, set.file().seed);
        for row in out["splits"].as_array().into_iter().flatten() {
            println!(
                "  {:<5} {:>4} episodes, {:>3} target sets, start–goal {} m, agents apart {} m",
                row["split"].as_str().unwrap_or(""),
                row["episodes"],
                row["distinct_target_sets"],
                fmt_summary(&row["start_goal_m"]),
                fmt_summary(&row["agent_distance_m"]),
            );
        }
    }
    Ok(())
}

fn summary(values: &[f32]) -> serde_json::Value {
    if values.is_empty() {
        return serde_json::Value::Null;
    }
    let min = values.iter().copied().fold(f32::INFINITY, f32::min);
    let max = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mean = values.iter().sum::<f32>() / values.len() as f32;
    serde_json::json!({"min": min, "mean": mean, "max": max})
}

fn fmt_summary(v: &serde_json::Value) -> String {
    match (v["min"].as_f64(), v["mean"].as_f64(), v["max"].as_f64()) {
        (Some(a), Some(m), Some(b)) => format!("{a:.0}–{b:.0} (mean {m:.1})"),
        _ => "-".into(),
    }
}
