//! Network flags shared by `serve`, `router`, `client` and `bench remote`.

use std::path::PathBuf;

use clap::Args;
use crona_client::{Mode, NetConfig};

#[derive(Debug, Clone, Args)]
pub struct NetArgs {
    /// Endpoint to listen on (repeatable), e.g. tcp/0.0.0.0:7447 or tls/0.0.0.0:7447.
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Endpoint to connect to (repeatable): a router, another server, ...
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh mode: peer, client or router.
    #[arg(long, value_parser = ["peer", "client", "router"])]
    pub mode: Option<String>,
    /// A Zenoh JSON5 config file (TLS, authentication, ...); the flags above override it.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Announce and discover on the LAN by multicast (off by default).
    #[arg(long)]
    pub multicast_scouting: bool,
    /// Zenoh's shared-memory transport for peers on this machine, with a pool of this many MB
    /// for the large messages this process sends; 0 turns it off. Servers default to 0 (or what
    /// --zenoh-config says): a receiver maps and locks the sender's whole pool, and crona's
    /// clients take shared memory only where they may lock 128 MB (`ulimit -l`, or
    /// CAP_IPC_LOCK), since elsewhere those messages would be lost.
    #[arg(long = "shm-mb", value_name = "MB",
          value_parser = clap::value_parser!(u32).range(0..=crona_client::net::MAX_SHARED_MEMORY_MB as i64))]
    pub shm_mb: Option<u32>,
}

impl NetArgs {
    /// The flags over `base` (what the command does by default).
    pub fn over(&self, mut base: NetConfig) -> NetConfig {
        if let Some(path) = &self.zenoh_config {
            // The file says where to listen and connect, and in which mode, where no flag
            // does: the command's defaults (a loopback tcp endpoint, peer mode) would quietly
            // replace a file's tls endpoints.
            base.listen.clear();
            base.connect.clear();
            if let Some(mode) = file_mode(path) {
                base.mode = mode;
            }
        }
        if !self.listen.is_empty() {
            base.listen = self.listen.clone();
        }
        if !self.connect.is_empty() {
            base.connect = self.connect.clone();
            // A server told where to connect listens only where told.
            if self.listen.is_empty() && base.mode == Mode::Peer {
                base.listen.clear();
            }
        }
        if let Some(m) = &self.mode {
            base.mode = match m.as_str() {
                "client" => Mode::Client,
                "router" => Mode::Router,
                _ => Mode::Peer,
            };
        }
        base.config_file = self.zenoh_config.clone();
        base.multicast_scouting = self.multicast_scouting;
        base.shared_memory_mb = match (self.shm_mb, &self.zenoh_config) {
            (Some(mb), _) => Some(mb as usize),
            (None, Some(_)) => None,
            (None, None) => base.shared_memory_mb,
        };
        base
    }
}

/// The `mode` a Zenoh config file sets, if it loads and sets one (a file that does not load is
/// reported when the session is opened).
fn file_mode(path: &std::path::Path) -> Option<Mode> {
    let config = zenoh::Config::from_file(path).ok()?;
    let mode: String = serde_json::from_str(&config.get_json("mode").ok()?).ok()?;
    match mode.as_str() {
        "client" => Some(Mode::Client),
        "router" => Some(Mode::Router),
        "peer" => Some(Mode::Peer),
        _ => None,
    }
}

/// Blocks until SIGINT or SIGTERM.
pub fn wait_for_signal() -> anyhow::Result<()> {
    let (tx, rx) = std::sync::mpsc::channel();
    ctrlc::set_handler(move || {
        let _ = tx.send(());
    })?;
    let _ = rx.recv();
    Ok(())
}
