//! crona-server: the crona service. It hosts crona-sim's vectorized envs as sessions behind the
//! crona.v1 schema — queryables for info, make, and each session's reset, step, close and
//! render; owned sessions (tokens), client leases (liveliness), configured limits, typed
//! errors, and a liveliness token that lets clients discover the server. The `crona` binary
//! that starts it (`crona serve`) is crona-cli.
//!
//! One server process hosts many sessions. Zenoh's callbacks only enqueue requests; a pool of
//! worker threads decodes, steps and replies, so a long step or a scene build never blocks the
//! Zenoh runtime. Every request gets exactly one reply — its result or a typed error — and
//! nothing a client sends can crash the server.

pub mod eval;
mod handlers;
mod sessions;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use crona_client::NetConfig;
use crona_protocol::keys;
use zenoh::Wait;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

pub use self::eval::{ResultSink, SharedSink};
use self::sessions::Sessions;

/// Limits a server enforces (and reports in errors and in its info).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    pub max_sessions: usize,
    pub max_envs_per_session: usize,
    pub max_total_envs: usize,
    /// Largest request payload accepted, in bytes.
    pub max_payload_bytes: usize,
    /// Largest reply sent, in bytes: `make` refuses a session whose largest batch could be
    /// larger (`LIMIT_EXCEEDED`, limit `max_reply_bytes`). At least [`MIN_REPLY_BYTES`], and
    /// [`TRANSPORT_HEADROOM_BYTES`] below the transport's `max_message_size`: a Zenoh receiver
    /// (client or router) silently drops a message larger than its own.
    pub max_reply_bytes: usize,
    /// Memory for each hearing scene's in-memory IR-spectra cache, MB (a server setting, not a
    /// client's: it is this machine's memory; see `AudioConfig::ir_cache_mb`).
    pub ir_cache_mb: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_sessions: 64,
            max_envs_per_session: 4096,
            max_total_envs: 16_384,
            max_payload_bytes: 16 << 20,
            max_reply_bytes: 512 << 20,
            ir_cache_mb: crona_sim::sensors::audio::DEFAULT_IR_CACHE_MB,
        }
    }
}

/// The smallest `max_reply_bytes` a server accepts: room for its info, make and error replies.
pub const MIN_REPLY_BYTES: usize = 64 << 10;

/// What Zenoh adds to a reply's payload on the wire (key expression, encoding, ids, message
/// headers: well under a kilobyte), with a wide margin: `max_reply_bytes` must stay this far
/// below the transport's `max_message_size`.
pub const TRANSPORT_HEADROOM_BYTES: usize = 1 << 20;

/// Zenoh's `transport/link/rx/max_message_size` where a config does not set it (1 GiB).
pub const ZENOH_DEFAULT_MAX_MESSAGE_BYTES: usize = 1 << 30;

/// How a server runs.
#[derive(Clone)]
pub struct ServerConfig {
    /// The server's id on the fabric (`[a-z0-9_-]`, 1–64 chars).
    pub id: String,
    pub net: NetConfig,
    pub limits: Limits,
    /// Worker threads that handle requests (each env's step also uses rayon's pool).
    pub workers: usize,
    /// Where complete evaluation sessions' results go (`None`: logged only).
    pub results: Option<SharedSink>,
}

impl std::fmt::Debug for ServerConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerConfig")
            .field("id", &self.id)
            .field("net", &self.net)
            .field("limits", &self.limits)
            .field("workers", &self.workers)
            .field("results", &self.results.as_ref().map(|_| "sink"))
            .finish()
    }
}

impl ServerConfig {
    /// Loopback, default limits, an id from the host name and process id.
    pub fn local() -> ServerConfig {
        ServerConfig {
            id: default_id(),
            net: NetConfig::server(),
            limits: Limits::default(),
            workers: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(2)
                .clamp(2, 16),
            results: None,
        }
    }
}

/// `{host}-{pid}`, lowercased, with characters a key chunk cannot hold replaced.
pub fn default_id() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "crona".into());
    let host: String = host
        .trim()
        .to_lowercase()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .take(40)
        .collect();
    format!(
        "{}-{}",
        if host.is_empty() { "crona" } else { &host },
        std::process::id()
    )
}

/// The largest message the transport of `config` receives (`transport/link/rx/max_message_size`).
pub fn max_message_size(config: &zenoh::Config) -> usize {
    config
        .get_json("transport/link/rx/max_message_size")
        .ok()
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(ZENOH_DEFAULT_MAX_MESSAGE_BYTES)
}

/// Why a server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("server id {0:?}: must be 1–64 characters of [a-z0-9_-]")]
    BadId(String),
    #[error("workers: must be >= 1")]
    NoWorkers,
    #[error(
        "max_reply_bytes {max_reply_bytes}: must be at least {MIN_REPLY_BYTES} and at most \
         {TRANSPORT_HEADROOM_BYTES} below the transport's max_message_size ({max_message_size}, \
         so at most {}); a Zenoh receiver drops a larger message unanswered: raise \
         transport/link/rx/max_message_size in the --zenoh-config of this server, its routers and \
         its clients alike, or ask for fewer reply bytes",
        max_message_size.saturating_sub(TRANSPORT_HEADROOM_BYTES)
    )]
    ReplyLimit {
        max_reply_bytes: usize,
        max_message_size: usize,
    },
    #[error(transparent)]
    Net(#[from] crona_client::ClientError),
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zenoh_error(e: impl std::fmt::Display) -> ServerError {
    ServerError::Zenoh(e.to_string())
}

/// What the workers take from the queue.
pub(crate) enum Job {
    Info(Query),
    Make(Query),
    Session(Query),
    /// A client's lease ended: reclaim its sessions.
    LeaseEnded(String),
    LeaseStarted(String),
    Stop,
}

/// A running server. Dropping it (or [`RunningServer::stop`]) undeclares everything, closes
/// every session and stops the workers.
pub struct RunningServer {
    id: String,
    session: zenoh::Session,
    /// Announces the server on the fabric while it lives.
    _alive: zenoh::liveliness::LivelinessToken,
    queue: flume::Sender<Job>,
    workers: Vec<JoinHandle<()>>,
    sessions: Arc<Sessions>,
    stopped: AtomicBool,
}

impl RunningServer {
    /// Opens the Zenoh session, declares the queryables and the liveliness token, and starts
    /// the workers.
    pub fn start(config: ServerConfig) -> Result<RunningServer, ServerError> {
        if !keys::valid_id(&config.id) {
            return Err(ServerError::BadId(config.id));
        }
        if config.workers == 0 {
            return Err(ServerError::NoWorkers);
        }
        let zenoh_config = config.net.to_zenoh()?;
        let max_message_size = max_message_size(&zenoh_config);
        let reply = config.limits.max_reply_bytes;
        if reply < MIN_REPLY_BYTES
            || reply > max_message_size.saturating_sub(TRANSPORT_HEADROOM_BYTES)
        {
            return Err(ServerError::ReplyLimit {
                max_reply_bytes: reply,
                max_message_size,
            });
        }
        let session = zenoh::open(zenoh_config).wait().map_err(|e| {
            ServerError::Zenoh(format!(
                "cannot open a session on {:?}: {e}",
                config.net.listen
            ))
        })?;
        let (queue, jobs) = flume::unbounded::<Job>();
        let sessions = Arc::new(Sessions::new(
            config.id.clone(),
            config.limits,
            session.clone(),
            config.results.clone(),
        ));
        let id = config.id.clone();
        let declare = |key: String, wrap: fn(Query) -> Job| {
            let q = queue.clone();
            session
                .declare_queryable(key)
                .callback(move |query| {
                    let _ = q.send(wrap(query));
                })
                .background()
                .wait()
                .map_err(zenoh_error)
        };
        declare(keys::info(&id), Job::Info)?;
        declare(keys::make(&id), Job::Make)?;
        declare(keys::sessions_of(&id), Job::Session)?;
        let q = queue.clone();
        session
            .liveliness()
            .declare_subscriber(keys::ALL_CLIENTS_ALIVE)
            .history(true)
            .callback(move |sample| {
                let client = keys::last_chunk(sample.key_expr().as_str()).to_string();
                let _ = q.send(match sample.kind() {
                    SampleKind::Put => Job::LeaseStarted(client),
                    SampleKind::Delete => Job::LeaseEnded(client),
                });
            })
            .background()
            .wait()
            .map_err(zenoh_error)?;
        let alive = session
            .liveliness()
            .declare_token(keys::server_alive(&id))
            .wait()
            .map_err(zenoh_error)?;
        let workers = (0..config.workers)
            .map(|w| {
                let jobs = jobs.clone();
                let sessions = sessions.clone();
                std::thread::Builder::new()
                    .name(format!("crona-worker-{w}"))
                    .spawn(move || handlers::work(&jobs, &sessions))
                    .map_err(|e| ServerError::Zenoh(format!("cannot start a worker: {e}")))
            })
            .collect::<Result<_, _>>()?;
        Ok(RunningServer {
            id,
            session,
            _alive: alive,
            queue,
            workers,
            sessions,
            stopped: AtomicBool::new(false),
        })
    }

    /// The server's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The server's Zenoh session (for benchmarks that query something beside the server
    /// through the same session, e.g. `crona bench remote`'s bare transport baseline).
    pub fn zenoh(&self) -> &zenoh::Session {
        &self.session
    }

    /// Open sessions and the envs they hold.
    pub fn load(&self) -> (usize, usize) {
        self.sessions.load()
    }

    /// Stops serving: closes the Zenoh session (undeclaring the queryables and the
    /// liveliness token), then the workers.
    pub fn stop(&mut self) {
        if self.stopped.swap(true, Ordering::SeqCst) {
            return;
        }
        let _ = self.session.close().wait();
        for _ in &self.workers {
            let _ = self.queue.send(Job::Stop);
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
        self.sessions.close_all();
    }
}

impl Drop for RunningServer {
    fn drop(&mut self) {
        self.stop();
    }
}
