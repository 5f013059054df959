//! `crona client`: look at a fabric and drive remote envs from the command line.

use std::time::{Duration, Instant};

use clap::{Args, Subcommand};
use crona_client::{Connection, NetConfig, RemoteVecEnv};
use crona_sim::env::{EnvConfig, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::parse_team;
use crona_sim::task::METRIC_NAMES;

use super::net::NetArgs;

#[derive(Debug, Subcommand)]
pub enum ClientCommand {
    /// List the live servers and what each offers.
    Info(InfoArgs),
    /// Make an env on every live server, step it with a random policy, print rates and metrics.
    Run(RunArgs),
    /// The conformance rollout on remote envs (spread over --servers): the seeded action
    /// stream, the spec and one digest over every batch, or `--golden FILE` compared.
    Rollout(RolloutRemoteArgs),
}

#[derive(Debug, Args)]
pub struct RolloutRemoteArgs {
    #[command(flatten)]
    net: NetArgs,
    /// Wait for this many servers and spread the envs over the first so many.
    #[arg(long, default_value_t = 1)]
    servers: usize,
    #[command(flatten)]
    options: super::rollout::RolloutOptions,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    net: NetArgs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    net: NetArgs,
    /// Benchmark scene (any case).
    #[arg(long, default_value = "studio")]
    scene: String,
    /// Envs in all (spread over the --servers).
    #[arg(long, default_value_t = 4)]
    envs: usize,
    /// Team preset or per-agent sensors.
    #[arg(long, default_value = "crona")]
    team: String,
    /// Steps of every env.
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Seed of the envs and the random policy.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Wait for this many servers before spreading the envs over them.
    #[arg(long, default_value_t = 1)]
    servers: usize,
    /// After stepping, keep the sessions open until killed (for lease tests).
    #[arg(long)]
    hold: bool,
}

pub fn run(command: ClientCommand) -> anyhow::Result<()> {
    match command {
        ClientCommand::Info(a) => info(a),
        ClientCommand::Run(a) => drive(a),
        ClientCommand::Rollout(a) => rollout(a),
    }
}

/// At least `k` live servers (waiting up to 10 s for them to appear), or why not.
fn live_servers(conn: &Connection, k: usize) -> anyhow::Result<Vec<String>> {
    let servers = conn.wait_for_servers(k, Duration::from_secs(10))?;
    anyhow::ensure!(
        servers.len() >= k,
        "found {} live servers, --servers asks for {k}",
        servers.len()
    );
    Ok(servers)
}

fn rollout(args: RolloutRemoteArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.servers > 0, "--servers must be > 0");
    let conn = Connection::open(&args.net.over(NetConfig::client()))?;
    let servers = live_servers(&conn, args.servers)?;
    let servers = &servers[..args.servers];
    let backend = format!("remote, {} server(s)", servers.len());
    super::rollout::play(&args.options, &backend, &mut |config| {
        Ok(Box::new(RemoteVecEnv::make_spread(&conn, servers, config)?))
    })
}

fn info(args: InfoArgs) -> anyhow::Result<()> {
    let conn = Connection::open(&args.net.over(NetConfig::client()))?;
    let servers = conn.wait_for_servers(1, Duration::from_secs(3))?;
    let mut rows = Vec::new();
    for id in &servers {
        let i = conn.info(id)?;
        if args.json {
            let scenes: Vec<serde_json::Value> = i
                .scenes
                .iter()
                .map(|s| serde_json::json!({"name": s.name, "hash": s.scene_hash, "nodes": s.nodes,
                    "horizon": s.horizon, "train_episodes": s.train_episodes, "val_episodes": s.val_episodes}))
                .collect();
            let l = i.limits.unwrap_or_default();
            rows.push(serde_json::json!({"server": i.server_id, "version": i.crona_version,
                "schema_versions": i.schema_versions, "sessions": i.sessions, "envs": i.envs,
                "limits": {"max_sessions": l.max_sessions, "max_envs_per_session": l.max_envs_per_session,
                    "max_total_envs": l.max_total_envs, "max_payload_bytes": l.max_payload_bytes,
                    "max_reply_bytes": l.max_reply_bytes},
                "scenes": scenes}));
        } else {
            let l = i.limits.unwrap_or_default();
            println!(
                "{}  crona {}  schema v{:?}  {} sessions, {} envs  (limits: {} sessions, {}/session, {} total, {} reply bytes)",
                i.server_id,
                i.crona_version,
                i.schema_versions,
                i.sessions,
                i.envs,
                l.max_sessions,
                l.max_envs_per_session,
                l.max_total_envs,
                l.max_reply_bytes
            );
            let names: Vec<String> = i
                .scenes
                .iter()
                .map(|s| format!("{} ({} nodes)", s.name, s.nodes))
                .collect();
            println!("  scenes: {}", names.join(", "));
            let teams: Vec<&str> = i.teams.iter().map(|t| t.name.as_str()).collect();
            println!(
                "  teams: {}; sensors: {}",
                teams.join(", "),
                i.sensors.join(", ")
            );
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    }
    Ok(())
}

fn drive(args: RunArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.envs > 0, "--envs must be > 0");
    let conn = Connection::open(&args.net.over(NetConfig::client()))?;
    let servers = live_servers(&conn, args.servers)?;
    let agents = parse_team(&args.team).map_err(anyhow::Error::msg)?;
    let mut config = EnvConfig::new(&args.scene, args.envs, agents);
    config.seed = args.seed;
    let mut env = RemoteVecEnv::make_spread(&conn, &servers, &config)?;
    for (server, session, n) in env.shards() {
        println!("session {session} on {server}: {n} envs");
    }
    let a = env.spec().num_agents;
    let mut actions = vec![0u8; args.envs * a];
    let mut policy = RandomPolicy::new(args.seed);
    env.reset(None)?;
    let start = Instant::now();
    let mut sums = [0f64; 8];
    let mut episodes = 0usize;
    for _ in 0..args.steps {
        policy.act(&mut actions);
        let b = env.step(&actions)?;
        for i in 0..args.envs {
            if b.done(i) {
                episodes += 1;
                for (s, v) in sums.iter_mut().zip(b.metrics[i].values()) {
                    *s += f64::from(v);
                }
            }
        }
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{} steps × {} envs × {a} agents in {secs:.2} s: {:.0} agent-steps/s; {episodes} episodes",
        args.steps,
        args.envs,
        (args.steps * args.envs * a) as f64 / secs
    );
    if episodes > 0 {
        let means: Vec<String> = METRIC_NAMES
            .iter()
            .zip(sums)
            .map(|(m, s)| format!("{m} {:.3}", s / episodes as f64))
            .collect();
        println!("random policy: {}", means.join(", "));
    }
    if args.hold {
        println!("holding the sessions open; kill this process to end its lease");
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
    Ok(())
}
