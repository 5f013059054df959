//! `crona demo`: a random and a shortest-path policy on a scene's val episodes.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use crona_render::{Overlay, Style};
use crona_sim::env::{EnvConfig, EpisodeOrder, SimVecEnv, VecEnv};
use crona_sim::policy::{RandomPolicy, ShortestPathPolicy};
use crona_sim::sensors::parse_team;
use crona_sim::task::{EpisodeMetrics, METRIC_NAMES, Split};
use indicatif::{ProgressBar, ProgressStyle};

use super::scenes::{TrajectoryFile, targets_label};

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Benchmark scene.
    #[arg(long, default_value = "ranch")]
    scene: String,
    /// Team preset (single, vla, ala, avla, crona) or per-agent sensors (depth+pose,depth+pose).
    #[arg(long, default_value = "vla")]
    team: String,
    /// Seed of the random policy and the env.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Picture of the shortest-path policy's first val episode.
    #[arg(long, default_value = "crona-demo.png")]
    out: PathBuf,
}

/// Per policy: the mean of each metric over the split's episodes, and the trajectory of the
/// first episode.
struct Rollout {
    means: [f32; 8],
    episodes: usize,
    first: Vec<Vec<(u32, u8)>>,
    first_id: u32,
}

pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    super::require_png(&args.out, "--out")?;
    let agents = parse_team(&args.team).map_err(anyhow::Error::msg)?;
    let mut config = EnvConfig::new(&args.scene, 1, agents);
    config.split = Split::Val;
    config.order = EpisodeOrder::Sequential;
    config.seed = args.seed;
    // One env per val episode: each env plays its episode once.
    let probe = SimVecEnv::new(&config)?;
    config.num_envs = probe.spec().episodes;
    drop(probe);
    println!(
        "crona demo: {} ({}), team {}, {} val episodes",
        args.scene,
        targets_label(&SimVecEnv::new(&config)?.world().clone()),
        args.team,
        config.num_envs
    );
    let random = rollout(
        &config,
        "random",
        |env, actions, policy: &mut RandomPolicy| {
            let _ = env;
            policy.act(actions)
        },
        RandomPolicy::new(args.seed),
    )?;
    let oracle = rollout(
        &config,
        "shortest path",
        |env, actions, policy: &mut ShortestPathPolicy| policy.act(env, actions),
        ShortestPathPolicy::new(config.num_envs),
    )?;
    println!();
    print!("{:<14}", "policy");
    for name in METRIC_NAMES {
        print!("{name:>11}");
    }
    println!();
    for (name, r) in [("random", &random), ("shortest path", &oracle)] {
        print!("{name:<14}");
        for v in r.means {
            print!("{v:>11.3}");
        }
        println!("   ({} episodes)", r.episodes);
    }
    println!("\nmetrics (means over the episodes), as the paper defines them:");
    print!("{}", crona_sim::task::metric_definitions());
    let env = SimVecEnv::new(&config)?;
    let world = env.world().clone();
    let set = crona_sim::task::benchmark_episodes(&args.scene)?;
    let episode = set
        .episodes()
        .iter()
        .find(|e| e.id == oracle.first_id)
        .context("first episode vanished")?;
    let overlay = Overlay {
        title: Some(format!("{} | {}", args.scene, targets_label(&world))),
        subtitle: Some(format!(
            "episode {} (val), shortest-path policy, team {}",
            episode.id, args.team
        )),
        agent_starts: episode.starts.clone(),
        targets: episode
            .targets
            .iter()
            .map(|&t| world.target_objects()[t].object)
            .collect(),
        trajectories: oracle.first.clone(),
    };
    let png = crona_render::birds_eye(&world, &overlay, &Style::default())?;
    std::fs::write(&args.out, png).with_context(|| format!("writing {}", args.out.display()))?;
    let traj = TrajectoryFile {
        scene: args.scene.clone(),
        episode: episode.id,
        agents: oracle
            .first
            .iter()
            .map(|poses| {
                poses
                    .iter()
                    .map(|&(n, h)| {
                        let [x, y] = world.grid().position_m(n);
                        [x, y, h as f32 * 90.0]
                    })
                    .collect()
            })
            .collect(),
    };
    let traj_path = args.out.with_extension("trajectory.json");
    std::fs::write(&traj_path, serde_json::to_string_pretty(&traj)?)?;
    println!(
        "\nwrote {} and {} (render again with `crona scenes render {} --episode {} --trajectory {} --out F.png`)",
        args.out.display(),
        traj_path.display(),
        args.scene,
        episode.id,
        traj_path.display()
    );
    Ok(())
}

fn rollout<P>(
    config: &EnvConfig,
    label: &str,
    mut act: impl FnMut(&SimVecEnv, &mut [u8], &mut P),
    mut policy: P,
) -> anyhow::Result<Rollout> {
    let mut env = SimVecEnv::new(config)?;
    let n = env.spec().num_envs;
    let a = env.spec().num_agents;
    let horizon = env.spec().horizon as u64;
    env.reset(None)?;
    let mut actions = vec![0u8; n * a];
    let mut finished: Vec<Option<EpisodeMetrics>> = vec![None; n];
    let mut first: Vec<Vec<(u32, u8)>> = env
        .poses(0)
        .iter()
        .map(|p| vec![(p.node, p.heading)])
        .collect();
    let first_id = env.episode_id(0);
    let mut recording = true;
    let bar = ProgressBar::new(horizon);
    bar.set_style(
        ProgressStyle::with_template("{msg:>14} [{bar:40}] {pos}/{len} steps, {per_sec}")
            .map_err(anyhow::Error::msg)?
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    while finished.iter().any(Option::is_none) {
        act(&env, &mut actions, &mut policy);
        let batch = env.step(&actions)?;
        for (i, slot) in finished.iter_mut().enumerate() {
            if slot.is_none() && batch.done(i) {
                *slot = Some(batch.metrics[i]);
            }
        }
        if recording {
            let poses = if batch.done(0) {
                recording = false;
                env.final_poses(0)
            } else {
                env.poses(0)
            };
            for (traj, p) in first.iter_mut().zip(poses) {
                traj.push((p.node, p.heading));
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let done: Vec<EpisodeMetrics> = finished.into_iter().flatten().collect();
    let mut means = [0.0f32; 8];
    for m in &done {
        for (acc, v) in means.iter_mut().zip(m.values()) {
            *acc += v;
        }
    }
    for v in &mut means {
        *v /= done.len().max(1) as f32;
    }
    Ok(Rollout {
        means,
        episodes: done.len(),
        first,
        first_id,
    })
}
