//! `crona bench remote`: remote stepping through a local server against in-process stepping,
//! measured in the same run, with the step round trip's latency and where its time goes.

use std::time::Instant;

use clap::Args;
use crona_client::{Connection, NetConfig, RemoteVecEnv};
use crona_protocol::{BatchReceiver, encode_step_reply, pb};
use crona_server::server::{RunningServer, ServerConfig};
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::parse_team;
use prost::Message;

#[derive(Debug, Args)]
pub struct RemoteArgs {
    /// Benchmark scene.
    #[arg(long, default_value = "ranch")]
    scene: String,
    /// Env counts, comma-separated (one row each).
    #[arg(long, default_value = "1,16,64", value_delimiter = ',')]
    envs: Vec<usize>,
    /// Team preset or per-agent sensors.
    #[arg(long, default_value = "crona")]
    team: String,
    /// Timed steps per row (each row runs them three times: untimed to warm the caches, then
    /// in-process and remote).
    #[arg(long, default_value_t = 300)]
    steps: usize,
    /// The server's shared-memory pool for its replies, MB (0: replies cross the socket, as
    /// `crona serve` does by default; see `crona serve --shm-mb`).
    #[arg(long = "shm-mb", default_value_t = 0,
          value_parser = clap::value_parser!(u32).range(0..=crona_client::net::MAX_SHARED_MEMORY_MB as i64))]
    shm_mb: u32,
    /// Print JSON rows.
    #[arg(long)]
    json: bool,
}

fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

fn percentile(sorted_ms: &[f64], p: f64) -> f64 {
    let i = ((sorted_ms.len() as f64 - 1.0) * p).round() as usize;
    sorted_ms[i.min(sorted_ms.len() - 1)]
}

pub fn remote(args: RemoteArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.steps > 0, "--steps must be > 0");
    let agents = parse_team(&args.team).map_err(anyhow::Error::msg)?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let mut server_config = ServerConfig::local();
    server_config.net.listen = vec![endpoint.clone()];
    server_config.net.shared_memory_mb = Some(args.shm_mb as usize);
    let _server = RunningServer::start(server_config)?;
    let conn = Connection::open(&NetConfig::connect_to(&[&endpoint]))?;
    let server = conn
        .wait_for_servers(1, std::time::Duration::from_secs(10))?
        .remove(0);
    let warmup = 20;
    let mut rows = Vec::new();
    for &n in &args.envs {
        let config = EnvConfig::new(&args.scene, n, agents.clone());
        let a = agents.len();
        // In-process, same config, same actions. A first, untimed pass fills the process-wide
        // sensor caches (which the in-process server shares) for exactly these trajectories, so
        // both timed runs below see the same warm caches.
        let mut actions = vec![0u8; n * a];
        let mut local_s = 0.0;
        let mut local = SimVecEnv::new(&config)?;
        for pass in 0..2 {
            local = SimVecEnv::new(&config)?;
            let mut policy = RandomPolicy::new(5);
            local.reset(None)?;
            for _ in 0..warmup {
                policy.act(&mut actions);
                local.step(&actions)?;
            }
            let start = Instant::now();
            for _ in 0..args.steps {
                policy.act(&mut actions);
                local.step(&actions)?;
            }
            if pass == 1 {
                local_s = start.elapsed().as_secs_f64();
            }
        }
        // The codec alone, on the last batch: encode, decode, apply.
        let spec = local.spec().clone();
        let batch = local.step(&actions)?.clone();
        let reps = 50;
        let t = Instant::now();
        let mut bytes = Vec::new();
        for _ in 0..reps {
            bytes = encode_step_reply(&batch, false, None);
        }
        let encode_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
        let mut rx = BatchReceiver::new(spec.clone());
        let wire = bytes::Bytes::from(bytes.clone());
        let t = Instant::now();
        for _ in 0..reps {
            let reply = pb::StepReply::decode(wire.clone())?;
            if let Some(pb::step_reply::Result::Batch(b)) = reply.result {
                rx.apply(&b)?;
            }
        }
        let decode_ms = t.elapsed().as_secs_f64() * 1e3 / reps as f64;
        drop(local);

        let mut remote = RemoteVecEnv::make(&conn, &server, &config)?;
        let mut policy = RandomPolicy::new(5);
        remote.reset(None)?;
        for _ in 0..warmup {
            policy.act(&mut actions);
            remote.step(&actions)?;
        }
        let mut lat = Vec::with_capacity(args.steps);
        let start = Instant::now();
        for _ in 0..args.steps {
            policy.act(&mut actions);
            let t = Instant::now();
            remote.step(&actions)?;
            lat.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let remote_s = start.elapsed().as_secs_f64();
        drop(remote);
        lat.sort_by(f64::total_cmp);
        let agent_steps = (args.steps * n * a) as f64;
        let sim_ms = local_s * 1e3 / args.steps as f64;
        let p50 = percentile(&lat, 0.5);
        rows.push(serde_json::json!({
            "scene": args.scene,
            "team": args.team,
            "envs": n,
            "shm_mb": args.shm_mb,
            "in_process_agent_steps_per_s": agent_steps / local_s,
            "remote_agent_steps_per_s": agent_steps / remote_s,
            "ratio": local_s / remote_s,
            "p50_ms": p50,
            "p99_ms": percentile(&lat, 0.99),
            "reply_bytes": bytes.len(),
            "sim_step_ms": sim_ms,
            "encode_ms": encode_ms,
            "decode_ms": decode_ms,
            "transport_ms": (p50 - sim_ms - encode_ms - decode_ms).max(0.0),
        }));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "{:>5} {:>14} {:>14} {:>6} {:>8} {:>8} {:>9} {:>7} {:>7} {:>7} {:>9}",
            "envs",
            "in-proc a-s/s",
            "remote a-s/s",
            "ratio",
            "p50 ms",
            "p99 ms",
            "reply KB",
            "sim ms",
            "enc ms",
            "dec ms",
            "net ms"
        );
        for r in &rows {
            let f = |k: &str| r[k].as_f64().unwrap_or(0.0);
            println!(
                "{:>5} {:>14.0} {:>14.0} {:>6.2} {:>8.3} {:>8.3} {:>9.1} {:>7.3} {:>7.3} {:>7.3} {:>9.3}",
                f("envs"),
                f("in_process_agent_steps_per_s"),
                f("remote_agent_steps_per_s"),
                f("ratio"),
                f("p50_ms"),
                f("p99_ms"),
                f("reply_bytes") / 1024.0,
                f("sim_step_ms"),
                f("encode_ms"),
                f("decode_ms"),
                f("transport_ms")
            );
        }
    }
    Ok(())
}
