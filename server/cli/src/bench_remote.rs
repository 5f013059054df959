//! `crona bench remote`: remote stepping through a local server against in-process stepping
//! and against the bare transport, all measured in the same run, with full and compact
//! batches, the step round trip's latency and where its time goes.
//!
//! The bare transport baseline is a Zenoh queryable on the server's own session
//! ([`declare_bare`]) that answers from its callback, with no decoding and no work, a payload
//! of the byte count the query asks for: the client queries it through the same connection
//! as its steps, with requests of the step request's size, right after each remote step,
//! asking for that step's reply bytes (counted on the in-process pass, which plays the same
//! trajectories). Pairing the two keeps a shared machine's load swings out of their ratio,
//! which is then what serving a step costs beyond moving its bytes.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use clap::Args;
use crona_client::{Connection, NetConfig, RemoteVecEnv};
use crona_protocol::{BatchReceiver, SCHEMA_VERSION, encode_step_reply, env_spec_to_pb, pb};
use crona_server::{RunningServer, ServerConfig};
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::parse_team;
use prost::Message;
use zenoh::Wait;

#[derive(Debug, Args)]
pub struct RemoteArgs {
    /// Benchmark scene.
    #[arg(long, default_value = "ranch")]
    scene: String,
    /// Env counts, comma-separated (two rows each: full and compact batches).
    #[arg(long, default_value = "1,16,64", value_delimiter = ',')]
    envs: Vec<usize>,
    /// Team preset or per-agent sensors.
    #[arg(long, default_value = "crona")]
    team: String,
    /// Timed steps per run (after an untimed pass that warms the caches on exactly these
    /// trajectories and counts each step's reply bytes).
    #[arg(long, default_value_t = 300)]
    steps: usize,
    /// Rounds per row: each runs in-process, remote and bare once, alternating, and the best
    /// run of each is reported (the machine may be shared).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// The server's shared-memory pool for its replies, MB (0: replies cross the socket, as
    /// `crona serve` does by default; see `crona serve --shm-mb`).
    #[arg(long = "shm-mb", default_value_t = 0,
          value_parser = clap::value_parser!(u32).range(0..=crona_client::net::MAX_SHARED_MEMORY_MB as i64))]
    shm_mb: u32,
    /// A Zenoh JSON5 configuration file for both the server and the client (as `crona serve
    /// --zenoh-config`; the endpoints and the shared-memory setting are this bench's own).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<std::path::PathBuf>,
    /// Bare queries go to a queryable that answers from a worker thread, as the server does
    /// (the transport and the server's thread hand-off), not from Zenoh's callback.
    #[arg(long)]
    bare_worker: bool,
    /// Print JSON rows.
    #[arg(long)]
    json: bool,
}

/// `crona bench serve` (hidden; `clients/python/bench.py` runs it): a local server, as
/// `crona serve --no-store`, that also answers bare queries ([`declare_bare`]).
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Endpoint to listen on.
    #[arg(long)]
    listen: String,
    /// Server id.
    #[arg(long, default_value = "bench")]
    id: String,
    /// Shared-memory pool for the replies, MB (0: off).
    #[arg(long = "shm-mb", default_value_t = 0,
          value_parser = clap::value_parser!(u32).range(0..=crona_client::net::MAX_SHARED_MEMORY_MB as i64))]
    shm_mb: u32,
}

/// The key of the bare transport baseline beside server `id` (outside the server's keys);
/// `worker`: the one answered from a worker thread, as the server answers.
pub fn bare_key(id: &str, worker: bool) -> String {
    format!(
        "crona/v1/bench/{id}/{}",
        if worker { "bare-worker" } else { "bare" }
    )
}

/// The largest bare reply, bytes.
const MAX_BARE_BYTES: usize = 256 << 20;

/// Answers a bare query: a payload that begins with a little-endian u64 `b` gets `b` bytes
/// (at most [`MAX_BARE_BYTES`]); each size's payload is made once and shared (a clone is a
/// reference).
fn answer_bare(query: &zenoh::query::Query, made: &Mutex<HashMap<usize, zenoh::bytes::ZBytes>>) {
    let size = query
        .payload()
        .map(|p| p.to_bytes())
        .and_then(|b| b.get(..8).and_then(|h| h.try_into().ok()))
        .map(u64::from_le_bytes)
        .unwrap_or(0)
        .min(MAX_BARE_BYTES as u64) as usize;
    let payload = {
        let mut made = made.lock().unwrap_or_else(|p| p.into_inner());
        made.entry(size)
            .or_insert_with(|| vec![0x5a; size].into())
            .clone()
    };
    let _ = query.reply(query.key_expr().clone(), payload).wait();
}

/// Declares the bare queryables beside server `id` on `session`: [`bare_key`]`(id, false)`
/// answers from Zenoh's callback (the transport alone); [`bare_key`]`(id, true)` hands each
/// query to a worker thread through a channel, as the server does, and answers from there
/// (the transport and the server's thread hand-off).
pub fn declare_bare(session: &zenoh::Session, id: &str) -> anyhow::Result<()> {
    let made = std::sync::Arc::new(Mutex::new(HashMap::new()));
    let here = made.clone();
    session
        .declare_queryable(bare_key(id, false))
        .callback(move |query| answer_bare(&query, &here))
        .background()
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the bare queryable: {e}"))?;
    let (tx, rx) = flume::unbounded::<zenoh::query::Query>();
    std::thread::Builder::new()
        .name("crona-bare".into())
        .spawn(move || {
            while let Ok(query) = rx.recv() {
                answer_bare(&query, &made);
            }
        })?;
    session
        .declare_queryable(bare_key(id, true))
        .callback(move |query| {
            let _ = tx.send(query);
        })
        .background()
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the bare queryable: {e}"))
}

/// A bare request of `len` bytes (at least 8) asking for `reply` bytes.
fn bare_request(reply: usize, len: usize) -> Vec<u8> {
    let mut r = (reply as u64).to_le_bytes().to_vec();
    r.resize(len.max(8), 0);
    r
}

pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let mut config = ServerConfig::local();
    config.id = args.id;
    config.net.listen = vec![args.listen];
    config.net.shared_memory_mb = Some(args.shm_mb as usize);
    let server = RunningServer::start(config)?;
    declare_bare(server.zenoh(), server.id())?;
    eprintln!(
        "crona bench serve: server {} with bare queryables on {} and {}",
        server.id(),
        bare_key(server.id(), false),
        bare_key(server.id(), true)
    );
    super::net::wait_for_signal()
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

/// One timed run: seconds and each step's latency, ms (sorted).
struct Run {
    secs: f64,
    lat_ms: Vec<f64>,
}

impl Run {
    fn better(self, other: Option<Run>) -> Option<Run> {
        match other {
            Some(o) if o.secs <= self.secs => Some(o),
            _ => Some(self),
        }
    }
}

/// Steps `env` from the config's seed: `warmup` untimed steps, then `steps` timed ones, each
/// timed; `each(t, batch)` sees the timed steps' batches (untimed work: only when `record`).
fn run_env(
    env: &mut dyn VecEnv,
    seed: u64,
    warmup: usize,
    steps: usize,
    mut each: Option<&mut dyn FnMut(&crona_sim::env::Batch)>,
) -> anyhow::Result<Run> {
    let n = env.spec().num_envs * env.spec().num_agents;
    let mut actions = vec![0u8; n];
    let mut policy = RandomPolicy::new(5);
    env.reset(Some(seed))?;
    for _ in 0..warmup {
        policy.act(&mut actions);
        env.step(&actions)?;
    }
    let mut lat_ms = Vec::with_capacity(steps);
    let mut busy = Duration::ZERO;
    let start = Instant::now();
    for _ in 0..steps {
        policy.act(&mut actions);
        let t = Instant::now();
        let batch = env.step(&actions)?;
        lat_ms.push(t.elapsed().as_secs_f64() * 1e3);
        if let Some(f) = each.as_mut() {
            let t = Instant::now();
            f(batch);
            busy += t.elapsed();
        }
    }
    let secs = (start.elapsed() - busy).as_secs_f64();
    lat_ms.sort_by(f64::total_cmp);
    Ok(Run { secs, lat_ms })
}

/// A remote env and its bare baseline, paired: after each remote step, one bare query asking
/// for that step's reply bytes (`sizes[t]`), with a request of `request` bytes; both see the
/// same moment's load. Each side's time is the sum of its round trips.
struct Paired<'a> {
    conn: &'a Connection,
    server: &'a str,
    request: usize,
    /// Ask the bare queryable that answers from a worker thread.
    worker: bool,
}

impl Paired<'_> {
    fn ask(&self, size: usize) -> anyhow::Result<()> {
        let got = self.conn.request_raw(
            self.server,
            &bare_key(self.server, self.worker),
            bare_request(size, self.request),
            "bare",
            self.conn.timeouts.request,
        )?;
        anyhow::ensure!(
            got.len() == size,
            "bare reply of {} bytes, asked for {size}",
            got.len()
        );
        Ok(())
    }

    fn run(
        &self,
        env: &mut RemoteVecEnv,
        seed: u64,
        warmup: usize,
        sizes: &[usize],
    ) -> anyhow::Result<(Run, Run)> {
        let n = env.spec().num_envs * env.spec().num_agents;
        let mut actions = vec![0u8; n];
        let mut policy = RandomPolicy::new(5);
        env.reset(Some(seed))?;
        for t in 0..warmup {
            policy.act(&mut actions);
            env.step(&actions)?;
            self.ask(sizes[t % sizes.len()])?;
        }
        let (mut remote, mut bare) = (Vec::new(), Vec::new());
        for &size in sizes {
            policy.act(&mut actions);
            let t = Instant::now();
            env.step(&actions)?;
            remote.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            self.ask(size)?;
            bare.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let run = |mut lat_ms: Vec<f64>| {
            let secs = lat_ms.iter().sum::<f64>() / 1e3;
            lat_ms.sort_by(f64::total_cmp);
            Run { secs, lat_ms }
        };
        Ok((run(remote), run(bare)))
    }
}

/// Mean milliseconds of `f` over `reps` calls.
fn time_ms(reps: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    let t = Instant::now();
    for _ in 0..reps {
        f()?;
    }
    Ok(t.elapsed().as_secs_f64() * 1e3 / reps as f64)
}

pub fn remote(args: RemoteArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.steps > 0, "--steps must be > 0");
    anyhow::ensure!(args.repeat > 0, "--repeat must be > 0");
    let agents = parse_team(&args.team).map_err(anyhow::Error::msg)?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let mut server_config = ServerConfig::local();
    server_config.net.listen = vec![endpoint.clone()];
    server_config.net.shared_memory_mb = Some(args.shm_mb as usize);
    server_config.net.config_file = args.zenoh_config.clone();
    let server_handle = RunningServer::start(server_config)?;
    declare_bare(server_handle.zenoh(), server_handle.id())?;
    let mut client = NetConfig::connect_to(&[&endpoint]);
    client.config_file = args.zenoh_config.clone();
    let conn = Connection::open(&client)?;
    let server = conn
        .wait_for_servers(1, std::time::Duration::from_secs(10))?
        .remove(0);
    let warmup = 20;
    let mut rows = Vec::new();
    for &n in &args.envs {
        let config = EnvConfig::new(&args.scene, n, agents.clone());
        let a = agents.len();
        let seed = config.seed;
        // In-process, same config, same actions. A first, untimed pass fills the process-wide
        // sensor caches (which the in-process server shares) for exactly these trajectories, so
        // every timed run below sees the same warm caches; it also counts the bytes of each
        // step's reply, full and compact (the remote runs play the same steps).
        let mut local = SimVecEnv::new(&config)?;
        let mut sizes = [Vec::new(), Vec::new()];
        let mut count = |batch: &crona_sim::env::Batch| {
            for (compact, s) in sizes.iter_mut().enumerate() {
                s.push(encode_step_reply(batch, false, None, compact == 1).len());
            }
        };
        run_env(&mut local, seed, warmup, args.steps, Some(&mut count))?;
        let spec = local.spec().clone();
        let per_episode = env_spec_to_pb(&spec, 0, n).per_episode;
        // The codec alone, on the last batch: encode, decode, apply.
        let batch = local.step(&vec![1u8; n * a])?.clone();
        let mut codec = [(0.0, 0.0); 2];
        for (compact, c) in codec.iter_mut().enumerate() {
            let compact = compact == 1;
            let reps = 50;
            let mut bytes = Vec::new();
            let encode_ms = time_ms(reps, || {
                bytes = encode_step_reply(&batch, false, None, compact);
                Ok(())
            })?;
            let mut rx = if compact {
                BatchReceiver::compact(spec.clone(), &per_episode)?
            } else {
                BatchReceiver::new(spec.clone())
            };
            let wire = bytes::Bytes::from(bytes);
            let decode_ms = time_ms(reps, || {
                let reply = pb::StepReply::decode(wire.clone())?;
                if let Some(pb::step_reply::Result::Batch(b)) = reply.result {
                    rx.apply(&b)?;
                }
                Ok(())
            })?;
            *c = (encode_ms, decode_ms);
        }
        // The step request's size (its token is 32 hex digits).
        let request = pb::StepRequest {
            schema_version: SCHEMA_VERSION,
            token: "0".repeat(32),
            client_id: conn.client_id().to_string(),
            actions: Some(pb::Tensor {
                name: "actions".into(),
                dtype: pb::DType::DtypeU8 as i32,
                shape: vec![n as u32, a as u32],
                data: vec![0u8; n * a].into(),
            }),
            hold: None,
        }
        .encoded_len();

        let mut full = RemoteVecEnv::make_full(&conn, &server, &config)?;
        let mut compact = RemoteVecEnv::make(&conn, &server, &config)?;
        let mut best_local: Option<Run> = None;
        let mut best_remote: [Option<Run>; 2] = [None, None];
        let mut best_bare: [Option<Run>; 2] = [None, None];
        let paired = Paired {
            conn: &conn,
            server: &server,
            request,
            worker: args.bare_worker,
        };
        for _ in 0..args.repeat {
            best_local = run_env(&mut local, seed, warmup, args.steps, None)?.better(best_local);
            for (m, env) in [&mut full, &mut compact].into_iter().enumerate() {
                let (r, b) = paired.run(env, seed, warmup, &sizes[m])?;
                best_remote[m] = r.better(best_remote[m].take());
                best_bare[m] = b.better(best_bare[m].take());
            }
        }
        drop((full, compact, local));
        let local = best_local.ok_or_else(|| anyhow::anyhow!("no run"))?;
        let agent_steps = (args.steps * n * a) as f64;
        let sim_ms = local.secs * 1e3 / args.steps as f64;
        for (m, mode) in ["full", "compact"].into_iter().enumerate() {
            let (Some(remote), Some(bare)) = (&best_remote[m], &best_bare[m]) else {
                continue;
            };
            let mean_bytes = sizes[m].iter().sum::<usize>() as f64 / sizes[m].len() as f64;
            rows.push(serde_json::json!({
                "scene": args.scene,
                "team": args.team,
                "envs": n,
                "batches": mode,
                "shm_mb": args.shm_mb,
                "bare_worker": args.bare_worker,
                "steps": args.steps,
                "repeat": args.repeat,
                "in_process_agent_steps_per_s": agent_steps / local.secs,
                "remote_agent_steps_per_s": agent_steps / remote.secs,
                "bare_agent_steps_per_s": agent_steps / bare.secs,
                "remote_vs_bare": bare.secs / remote.secs,
                "remote_vs_in_process": local.secs / remote.secs,
                "reply_bytes": mean_bytes,
                "request_bytes": request,
                "p50_ms": percentile(&remote.lat_ms, 0.5),
                "p99_ms": percentile(&remote.lat_ms, 0.99),
                "bare_p50_ms": percentile(&bare.lat_ms, 0.5),
                "sim_step_ms": sim_ms,
                "encode_ms": codec[m].0,
                "decode_ms": codec[m].1,
            }));
        }
    }
    drop(conn);
    drop(server_handle);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "{:>5} {:>8} {:>14} {:>14} {:>14} {:>6} {:>9} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7}",
            "envs",
            "batches",
            "in-proc a-s/s",
            "remote a-s/s",
            "bare a-s/s",
            "r/bare",
            "reply KB",
            "p50 ms",
            "p99 ms",
            "bare p50",
            "sim ms",
            "enc ms",
            "dec ms",
        );
        for r in &rows {
            let f = |k: &str| r[k].as_f64().unwrap_or(0.0);
            println!(
                "{:>5} {:>8} {:>14.0} {:>14.0} {:>14.0} {:>6.2} {:>9.1} {:>8.3} {:>8.3} {:>8.3} {:>7.3} {:>7.3} {:>7.3}",
                f("envs"),
                r["batches"].as_str().unwrap_or(""),
                f("in_process_agent_steps_per_s"),
                f("remote_agent_steps_per_s"),
                f("bare_agent_steps_per_s"),
                f("remote_vs_bare"),
                f("reply_bytes") / 1024.0,
                f("p50_ms"),
                f("p99_ms"),
                f("bare_p50_ms"),
                f("sim_step_ms"),
                f("encode_ms"),
                f("decode_ms"),
            );
        }
    }
    Ok(())
}
