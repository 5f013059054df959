//! `crona bench env`: in-process env throughput against the copy limit, measured in the same
//! run: the rate at which plainly copying the same observation bytes goes.

use std::time::Instant;

use clap::{Args, Subcommand};
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::parse_team;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Agent-steps per second of the in-process env, and the copy limit.
    Env(EnvArgs),
    /// Cost of one audio observation: cold, with the IR cached, and a cache hit.
    Audio(AudioArgs),
    /// Remote stepping through a local server against in-process and the bare transport.
    Remote(super::bench_remote::RemoteArgs),
    /// A local server that also answers bare transport queries (for clients/python/bench.py).
    #[command(hide = true)]
    Serve(super::bench_remote::ServeArgs),
}

#[derive(Debug, Args)]
pub struct AudioArgs {
    /// Benchmark scene.
    #[arg(long, default_value = "ranch")]
    scene: String,
    /// Observations per measurement.
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct EnvArgs {
    /// Benchmark scene.
    #[arg(long, default_value = "ranch")]
    scene: String,
    /// Env counts, comma-separated (one row each).
    #[arg(long, default_value = "64", value_delimiter = ',')]
    envs: Vec<usize>,
    /// Fewest timed steps per row (it runs on until --min-time has passed as well).
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Fewest timed seconds per row: short runs are noise (2000 steps of 64 depth envs take
    /// 50 ms), so each row steps until both --steps and this much wall time are done.
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    min_time: f64,
    /// Team preset or per-agent sensors.
    #[arg(long, default_value = "depth+pose,depth+pose")]
    team: String,
    /// Depth resolution.
    #[arg(long, default_value_t = 16)]
    resolution: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Memory for the in-memory IR-spectra cache of hearing agents, MB.
    #[arg(long, default_value_t = crona_sim::sensors::audio::DEFAULT_IR_CACHE_MB)]
    ir_cache_mb: usize,
    /// Print JSON rows.
    #[arg(long)]
    json: bool,
}

pub fn run(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Env(a) => env(a),
        BenchCommand::Audio(a) => audio(a),
        BenchCommand::Remote(a) => super::bench_remote::remote(a),
        BenchCommand::Serve(a) => super::bench_remote::serve(a),
    }
}

fn env(args: EnvArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.steps > 0, "--steps must be > 0");
    anyhow::ensure!(
        args.min_time.is_finite() && args.min_time >= 0.0,
        "--min-time must be a number of seconds, 0 or more"
    );
    let agents = parse_team(&args.team).map_err(anyhow::Error::msg)?;
    let mut rows = Vec::new();
    for &n in &args.envs {
        let mut config = EnvConfig::new(&args.scene, n, agents.clone());
        config.depth.resolution = args.resolution;
        config.threads = args.threads;
        config.audio.ir_cache_mb = args.ir_cache_mb;
        let mut env = SimVecEnv::new(&config)?;
        let a = env.spec().num_agents;
        let obs_bytes: usize = env
            .spec()
            .observations
            .iter()
            .map(|s| s.len() * s.dtype.size())
            .sum();
        let mut policy = RandomPolicy::new(7);
        let warmup = (args.steps / 10).max(10);
        let mut actions = vec![vec![0u8; n * a]; 64];
        for row in &mut actions {
            policy.act(row);
        }
        env.reset(Some(0))?;
        for k in 0..warmup {
            env.step(&actions[k % actions.len()])?;
        }
        let audio_world = env.audio().cloned();
        let lookups = || audio_world.as_ref().map(|a| a.cache_lookups());
        let lookups_start = lookups();
        let (start, cpu_start) = (Instant::now(), process_cpu_seconds());
        let mut steps = 0usize;
        while steps < args.steps || start.elapsed().as_secs_f64() < args.min_time {
            env.step(&actions[steps % actions.len()])?;
            steps += 1;
        }
        let env_s = start.elapsed().as_secs_f64();
        let cpu_s = process_cpu_seconds() - cpu_start;
        // Hearing: how often the audio caches answered during the timed steps.
        let audio = lookups()
            .zip(lookups_start)
            .map(|(end, start)| end.since(&start));
        let copy_s = copy_limit_seconds(obs_bytes, steps, warmup);
        let agent_steps = (steps * n * a) as f64;
        let env_rate = agent_steps / env_s;
        let copy_rate = agent_steps / copy_s;
        rows.push(serde_json::json!({
            "scene": args.scene,
            "envs": n,
            "agents": a,
            "team": args.team,
            "depth_resolution": args.resolution,
            "steps": steps,
            "seconds": env_s,
            "threads": args.threads.unwrap_or_else(rayon::current_num_threads),
            "obs_bytes_per_step": obs_bytes,
            "agent_steps_per_s": env_rate,
            "cpu_s": cpu_s,
            "agent_steps_per_cpu_s": agent_steps / cpu_s,
            "copy_limit_agent_steps_per_s": copy_rate,
            "ratio_to_copy_limit": env_rate / copy_rate,
            "ir_cache_mb": args.ir_cache_mb,
            "audio_ir_cache_hit_rate": audio.and_then(|a| a.ir_hit_rate()),
            "audio_observation_cache_hit_rate": audio.and_then(|a| a.observation_hit_rate()),
        }));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "{:>6} {:>7} {:>8} {:>7} {:>16} {:>16} {:>20} {:>8} {:>12} {:>12}",
            "envs",
            "agents",
            "steps",
            "seconds",
            "agent-steps/s",
            "per CPU-second",
            "copy limit /s",
            "ratio",
            "IR hits",
            "obs hits"
        );
        for r in &rows {
            let percent = |key: &str| {
                r[key]
                    .as_f64()
                    .map_or_else(|| "-".to_string(), |v| format!("{:.1} %", 100.0 * v))
            };
            println!(
                "{:>6} {:>7} {:>8} {:>7.2} {:>16.0} {:>16.0} {:>20.0} {:>8.3} {:>12} {:>12}",
                r["envs"].to_string(),
                r["agents"].to_string(),
                r["steps"].to_string(),
                r["seconds"].as_f64().unwrap_or(0.0),
                r["agent_steps_per_s"].as_f64().unwrap_or(0.0),
                r["agent_steps_per_cpu_s"].as_f64().unwrap_or(0.0),
                r["copy_limit_agent_steps_per_s"].as_f64().unwrap_or(0.0),
                r["ratio_to_copy_limit"].as_f64().unwrap_or(0.0),
                percent("audio_ir_cache_hit_rate"),
                percent("audio_observation_cache_hit_rate"),
            );
        }
    }
    Ok(())
}

/// CPU seconds (user + system, all threads) this process has used so far, from
/// `/proc/self/stat` (clock ticks of 1/100 s); 0 where that file is missing. Per-core rates
/// divide by it, so they hold on a machine shared with other work.
fn process_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let ticks: u64 = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|v| v.parse::<u64>().ok())
        .sum();
    ticks as f64 / 100.0
}

/// Seconds to copy `bytes` from one buffer to another `steps` times (after `warmup` copies).
fn copy_limit_seconds(bytes: usize, steps: usize, warmup: usize) -> f64 {
    let src: Vec<u8> = (0..bytes).map(|i| (i * 31 % 251) as u8).collect();
    let mut dst = vec![0u8; bytes];
    for _ in 0..warmup {
        dst.copy_from_slice(std::hint::black_box(&src));
    }
    let start = Instant::now();
    for _ in 0..steps {
        dst.copy_from_slice(std::hint::black_box(&src));
        std::hint::black_box(&mut dst);
    }
    start.elapsed().as_secs_f64()
}

fn audio(args: AudioArgs) -> anyhow::Result<()> {
    use crona_sim::sensors::audio::{AUDIO_LEN, AudioConfig, Listener, audio_world};
    use crona_sim::task::runner::AgentPose;
    use rand::{Rng, SeedableRng};

    anyhow::ensure!(args.steps > 0, "--steps must be > 0");
    let world = crona_sim::world::benchmark_world(&args.scene)?;
    let episodes = crona_sim::task::benchmark_episodes(&args.scene)?;
    let episode = &episodes.episodes()[0];
    let objects: Vec<usize> = episode
        .targets
        .iter()
        .map(|&t| world.target_objects()[t].object)
        .collect();
    let audio = audio_world(&world, &objects, &AudioConfig::default())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let poses: Vec<AgentPose> = (0..args.steps)
        .map(|_| AgentPose {
            node: rng.random_range(0..world.grid().len() as u32),
            heading: rng.random_range(0..4),
        })
        .collect();
    let mut listener = Listener::default();
    listener.reset(&audio, &objects, episode.seed);
    let mut out = vec![0.0f32; AUDIO_LEN];
    let found = vec![false; objects.len()];
    let mut time = |clear_irs: bool, clear_observations: bool| {
        let start = Instant::now();
        for (t, &pose) in poses.iter().enumerate() {
            if clear_irs {
                audio.clear_irs();
            }
            if clear_observations {
                audio.clear_observations();
            }
            listener.observe(&audio, pose, t as u32, &found, &mut out);
        }
        start.elapsed().as_secs_f64() / poses.len() as f64
    };
    let cold = time(true, true);
    // Fill the IR cache, then time with it warm (observations still computed).
    time(false, true);
    let ir_warm = time(false, true);
    // Fill the observation cache, then time hits.
    time(false, false);
    let hit = time(false, false);
    let copy = {
        let src = vec![1.0f32; AUDIO_LEN];
        let start = Instant::now();
        for _ in 0..poses.len() {
            out.copy_from_slice(std::hint::black_box(&src));
        }
        start.elapsed().as_secs_f64() / poses.len() as f64
    };
    let row = serde_json::json!({
        "scene": args.scene,
        "sources": objects.len(),
        "observations": poses.len(),
        "cold_ms": cold * 1e3,
        "ir_cached_ms": ir_warm * 1e3,
        "hit_ms": hit * 1e3,
        "copy_ms": copy * 1e3,
        "cold_per_s": 1.0 / cold,
        "ir_cached_per_s": 1.0 / ir_warm,
        "hit_per_s": 1.0 / hit,
        "hit_ratio_to_copy": copy / hit,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&row)?);
    } else {
        println!(
            "{} ({} sources): cold {:.3} ms, IR cached {:.3} ms, cache hit {:.4} ms (copy {:.4} ms) per observation",
            args.scene,
            objects.len(),
            cold * 1e3,
            ir_warm * 1e3,
            hit * 1e3,
            copy * 1e3
        );
    }
    Ok(())
}
