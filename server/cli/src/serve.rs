//! `crona serve` (host envs over Zenoh) and `crona router` (join servers and clients on
//! many hosts into one fabric).

use anyhow::Context;
use clap::Args;
use crona_client::{Mode, NetConfig};
use crona_server::{Limits, ResultSink, RunningServer, ServerConfig, default_id};
use crona_sim::sensors::audio::MAX_IR_CACHE_MB;
use zenoh::Wait;

use super::net::{NetArgs, wait_for_signal};

#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    net: NetArgs,
    /// Server id on the fabric ([a-z0-9_-]; default: host name and process id).
    #[arg(long)]
    id: Option<String>,
    /// Most sessions at once.
    #[arg(long, default_value_t = Limits::default().max_sessions)]
    max_sessions: usize,
    /// Most envs in one session.
    #[arg(long, default_value_t = Limits::default().max_envs_per_session)]
    max_envs_per_session: usize,
    /// Most envs over all sessions.
    #[arg(long, default_value_t = Limits::default().max_total_envs)]
    max_total_envs: usize,
    /// Largest request payload accepted, bytes.
    #[arg(long, default_value_t = Limits::default().max_payload_bytes)]
    max_payload_bytes: usize,
    /// Largest reply sent, bytes: make refuses a session whose largest batch could be larger
    /// (LIMIT_EXCEEDED, saying how many envs fit). At least 64 KiB, and 1 MiB below the
    /// transport's max_message_size (Zenoh's default 1 GiB; a receiver drops larger messages
    /// unanswered): to go higher, raise transport/link/rx/max_message_size in the
    /// --zenoh-config of this server, its routers and its clients.
    #[arg(long, default_value_t = Limits::default().max_reply_bytes)]
    max_reply_bytes: usize,
    /// Memory for each hearing scene's in-memory IR-spectra cache, MB (more: fewer IRs
    /// rendered again; `crona bench env --ir-cache-mb` shows the hit rate).
    #[arg(long, default_value_t = Limits::default().ir_cache_mb as u32,
          value_parser = clap::value_parser!(u32).range(0..=MAX_IR_CACHE_MB as i64))]
    ir_cache_mb: u32,
    /// Request worker threads (default: one per core, 2..=16).
    #[arg(long)]
    workers: Option<usize>,
    /// The result store (SQLite) that complete evaluation sessions are written to (default:
    /// $CRONA_STORE, else ~/.local/share/crona/results.sqlite).
    #[arg(long)]
    store: Option<std::path::PathBuf>,
    /// Keep evaluation results in no store (they are only logged).
    #[arg(long, conflicts_with = "store")]
    no_store: bool,
}

/// A result store shared by the request workers.
pub struct StoreSink {
    store: std::sync::Mutex<crona_eval::store::Store>,
}

impl StoreSink {
    pub fn open(path: &std::path::Path) -> anyhow::Result<StoreSink> {
        let store = crona_eval::store::Store::open(path)
            .with_context(|| format!("opening the result store {}", path.display()))?;
        Ok(StoreSink {
            store: std::sync::Mutex::new(store),
        })
    }

    /// Stores one evaluation; says on stderr when it replaced an earlier one.
    pub fn insert(
        &self,
        submission: &crona_eval::Submission,
        record: &crona_eval::EvalRecord,
    ) -> Result<crona_eval::Inserted, String> {
        let mut store = self
            .store
            .lock()
            .map_err(|_| "the store lock is poisoned".to_string())?;
        let stored = store
            .insert(submission, record)
            .map_err(|e| e.to_string())?;
        if let Some(old) = &stored.replaced {
            eprintln!("crona serve: evaluation {} {old}", stored.id);
        }
        Ok(stored)
    }
}

impl ResultSink for StoreSink {
    fn record(
        &self,
        submission: &crona_eval::Submission,
        record: &crona_eval::EvalRecord,
    ) -> Result<i64, String> {
        self.insert(submission, record).map(|s| s.id)
    }
}

pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let mut config = ServerConfig::local();
    config.id = args.id.unwrap_or_else(default_id);
    config.net = args.net.over(NetConfig::server());
    config.limits = Limits {
        max_sessions: args.max_sessions,
        max_envs_per_session: args.max_envs_per_session,
        max_total_envs: args.max_total_envs,
        max_payload_bytes: args.max_payload_bytes,
        max_reply_bytes: args.max_reply_bytes,
        ir_cache_mb: args.ir_cache_mb as usize,
    };
    if let Some(w) = args.workers {
        config.workers = w;
    }
    let store_path = (!args.no_store).then(|| {
        args.store
            .clone()
            .unwrap_or_else(crona_eval::store::default_path)
    });
    if let Some(path) = &store_path {
        config.results = Some(std::sync::Arc::new(StoreSink::open(path)?));
    }
    let net = config.net.clone();
    let mut server = RunningServer::start(config)
        .map_err(|e| in_use_hint(anyhow::Error::from(e), &net.listen, "serve"))
        .context("starting the server")?;
    let endpoints = match (net.listen.is_empty(), &net.config_file) {
        (true, Some(file)) => format!("the endpoints of {}", file.display()),
        (true, None) => "no endpoint of its own".to_string(),
        (false, _) => net.listen.join(", "),
    };
    eprintln!(
        "crona serve: server {} ({} mode) listening on {endpoints}{}",
        server.id(),
        net.mode.name(),
        if net.connect.is_empty() {
            String::new()
        } else {
            format!(", connected to {}", net.connect.join(", "))
        }
    );
    let connect = net.listen.first().or(net.connect.first()).cloned();
    match (connect, &net.config_file) {
        (None, Some(_)) => eprintln!(
            "  connect: with a client config for the same network, `crona client info --zenoh-config FILE`, Rust `NetConfig {{ config_file: Some(FILE), .. }}`, Python `crona.make_vec(..., backend=\"remote\", zenoh_config=FILE)`"
        ),
        (connect, _) => {
            let connect =
                connect.unwrap_or_else(|| crona_client::net::DEFAULT_ENDPOINT.to_string());
            eprintln!(
                "  connect: `crona client info --connect {connect}`, Rust `crona_client::NetConfig::connect_to(&[\"{connect}\"])`, Python `crona.make_vec(..., backend=\"remote\", connect=\"{connect}\")`"
            );
        }
    }
    eprintln!(
        "  limits: {} sessions, {} envs per session, {} envs in all, {} payload bytes, {} reply bytes; Ctrl-C stops",
        args.max_sessions,
        args.max_envs_per_session,
        args.max_total_envs,
        args.max_payload_bytes,
        args.max_reply_bytes
    );
    if let Some(mb) = net.shared_memory_mb.filter(|&mb| mb > 0) {
        eprintln!(
            "  replies of 3 KB or more reach clients on this machine through a {mb} MB shared-memory pool"
        );
    }
    match &store_path {
        Some(p) => eprintln!(
            "  evaluation sessions are recorded in {} (`crona leaderboard --store {}`)",
            p.display(),
            p.display()
        ),
        None => eprintln!("  evaluation sessions are logged, not stored (--no-store)"),
    }
    wait_for_signal()?;
    eprintln!("crona serve: stopping ({} sessions open)", server.load().0);
    server.stop();
    Ok(())
}

#[derive(Debug, Args)]
pub struct RouterArgs {
    #[command(flatten)]
    net: NetArgs,
}

pub fn router(args: RouterArgs) -> anyhow::Result<()> {
    let mut net = args.net.over(NetConfig {
        mode: Mode::Router,
        listen: vec!["tcp/0.0.0.0:7448".into()],
        connect: Vec::new(),
        multicast_scouting: false,
        config_file: None,
        shared_memory_mb: Some(0),
    });
    net.mode = Mode::Router;
    let session = zenoh::open(net.to_zenoh()?)
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot start the router on {:?}: {e}", net.listen))
        .map_err(|e| in_use_hint(e, &net.listen, "router"))?;
    match (net.listen.first(), &net.config_file) {
        (None, Some(file)) => eprintln!(
            "crona router: routing on the endpoints of {}; start servers and clients with configs that connect there",
            file.display()
        ),
        (first, _) => eprintln!(
            "crona router: routing on {}; start servers with `crona serve --connect {}` and point clients at it",
            net.listen.join(", "),
            first.map(String::as_str).unwrap_or("ENDPOINT")
        ),
    }
    wait_for_signal()?;
    let _ = session.close().wait();
    Ok(())
}

/// Adds what to do to Zenoh's "Address already in use": another process (most often another
/// `crona serve`) holds the port.
fn in_use_hint(e: anyhow::Error, listen: &[String], what: &str) -> anyhow::Error {
    if !format!("{e:#}").contains("Address already in use") {
        return e;
    }
    let endpoint = listen
        .first()
        .map(String::as_str)
        .unwrap_or("tcp/127.0.0.1:7447");
    let other = match endpoint.rsplit_once(':') {
        Some((host, port)) => format!(
            "{host}:{}",
            port.parse::<u16>().map_or(7448, |p| p.wrapping_add(1))
        ),
        None => "tcp/127.0.0.1:7448".to_string(),
    };
    e.context(format!(
        "{endpoint} is already in use: another crona server (or another program) listens there. \
         Stop it, connect to it (`crona client info --connect {endpoint}`), or listen elsewhere \
         with `crona {what} --listen {other}`"
    ))
}
