//! How a crona process joins a Zenoh network: mode, endpoints, scouting, or a full Zenoh
//! configuration file (for TLS, authentication and anything else Zenoh offers).

use std::path::PathBuf;

use crate::error::ClientError;

/// Zenoh's role for this process.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Talks to peers and routers directly (servers by default).
    Peer,
    /// Reaches everything through the endpoints it connects to (clients by default).
    Client,
    /// Routes between clients, peers and other routers (`crona router`).
    Router,
}

impl Mode {
    /// Zenoh's name of the mode.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// The largest shared-memory pool a crona process offers, MB.
pub const MAX_SHARED_MEMORY_MB: usize = 64;

/// What a receiver of shared-memory messages may have to lock: the largest pool and Zenoh's
/// own bookkeeping segments.
pub const SHARED_MEMORY_LOCK_BYTES: u64 = 128 << 20;

/// Where the default server listens (loopback only).
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Network settings. Fields override what `config_file` says.
#[derive(Clone, Debug, PartialEq)]
pub struct NetConfig {
    pub mode: Mode,
    /// Endpoints to listen on, e.g. `tcp/0.0.0.0:7447`, `tls/host:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to (a server, a router).
    pub connect: Vec<String>,
    /// Zenoh's multicast scouting (off by default: nothing is announced on the LAN).
    pub multicast_scouting: bool,
    /// A Zenoh JSON5 configuration file to start from.
    pub config_file: Option<PathBuf>,
    /// Zenoh's shared-memory transport, for peers on this machine: `Some(0)` off,
    /// `Some(mb)` on with a pool of `mb` MB (at most [`MAX_SHARED_MEMORY_MB`]) for the large
    /// messages this process sends (its replies, for a server), `None` as `config_file` (or
    /// Zenoh's default: on, 16 MB) says.
    ///
    /// Off for servers unless asked for, and for clients that may not lock
    /// [`SHARED_MEMORY_LOCK_BYTES`]: a process that receives a shared-memory message maps and
    /// locks the sender's whole pool, and where it may not lock that much (`ulimit -l`, without
    /// `CAP_IPC_LOCK`) Zenoh loses the message rather than copying it.
    pub shared_memory_mb: Option<usize>,
}

impl NetConfig {
    /// A server's default: a peer listening on loopback, scouting off.
    pub fn server() -> NetConfig {
        NetConfig {
            mode: Mode::Peer,
            listen: vec![DEFAULT_ENDPOINT.to_string()],
            connect: Vec::new(),
            multicast_scouting: false,
            config_file: None,
            shared_memory_mb: Some(0),
        }
    }

    /// A client's default: connect to the local server, scouting off.
    pub fn client() -> NetConfig {
        NetConfig {
            mode: Mode::Client,
            listen: Vec::new(),
            connect: vec![DEFAULT_ENDPOINT.to_string()],
            multicast_scouting: false,
            config_file: None,
            shared_memory_mb: if may_lock(SHARED_MEMORY_LOCK_BYTES) {
                None
            } else {
                Some(0)
            },
        }
    }

    /// A client of the given endpoints. With several, it joins as a peer: a Zenoh client
    /// keeps one connection (to the first endpoint it reaches), a peer connects to all.
    pub fn connect_to(endpoints: &[&str]) -> NetConfig {
        NetConfig {
            mode: if endpoints.len() > 1 {
                Mode::Peer
            } else {
                Mode::Client
            },
            connect: endpoints.iter().map(|e| e.to_string()).collect(),
            ..NetConfig::client()
        }
    }

    /// The Zenoh configuration.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, ClientError> {
        let mut config = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| ClientError::Config {
                problem: format!("zenoh config {}: {e}", path.display()),
            })?,
            None => zenoh::Config::default(),
        };
        let set = |config: &mut zenoh::Config, key: &str, value: String| {
            config
                .insert_json5(key, &value)
                .map_err(|e| ClientError::Config {
                    problem: format!("zenoh config {key} = {value}: {e}"),
                })
        };
        let list = |v: &[String]| {
            let quoted: Vec<String> = v.iter().map(|e| format!("{e:?}")).collect();
            format!("[{}]", quoted.join(","))
        };
        set(&mut config, "mode", format!("{:?}", self.mode.name()))?;
        if self.config_file.is_none() || !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", list(&self.listen))?;
        }
        if self.config_file.is_none() || !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", list(&self.connect))?;
        }
        set(
            &mut config,
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        if let Some(mb) = self.shared_memory_mb {
            if mb > MAX_SHARED_MEMORY_MB {
                return Err(ClientError::Config {
                    problem: format!(
                        "shared_memory_mb: is {mb}, must be at most {MAX_SHARED_MEMORY_MB}"
                    ),
                });
            }
            set(
                &mut config,
                "transport/shared_memory/enabled",
                (mb > 0).to_string(),
            )?;
            if mb > 0 {
                set(
                    &mut config,
                    "transport/shared_memory/transport_optimization/pool_size",
                    (mb << 20).to_string(),
                )?;
            }
        }
        Ok(config)
    }
}

/// Whether this process may lock `bytes` of memory: it holds `CAP_IPC_LOCK`, or its
/// `RLIMIT_MEMLOCK` allows that much (read from `/proc`; `false` where there is none).
pub fn may_lock(bytes: u64) -> bool {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let limits = std::fs::read_to_string("/proc/self/limits").unwrap_or_default();
    lock_allowed(&status, &limits, bytes)
}

/// [`may_lock`] from the texts of `/proc/self/status` and `/proc/self/limits`.
fn lock_allowed(status: &str, limits: &str, bytes: u64) -> bool {
    const CAP_IPC_LOCK: u64 = 1 << 14;
    let capable = status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        .is_some_and(|caps| caps & CAP_IPC_LOCK != 0);
    // "Max locked memory   8388608   8388608   bytes": the soft limit is the first number.
    let soft = limits
        .lines()
        .find_map(|l| l.strip_prefix("Max locked memory"))
        .and_then(|rest| rest.split_whitespace().next().map(str::to_string));
    capable
        || match soft.as_deref() {
            Some("unlimited") => true,
            Some(n) => n.parse::<u64>().is_ok_and(|n| n >= bytes),
            None => false,
        }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const ROOT: &str = "Name:\tcrona\nCapEff:\t000001ffffffffff\n";
    const USER: &str = "Name:\tcrona\nCapEff:\t0000000000000000\n";
    const LIMITS_8MB: &str = "Limit                     Soft Limit           Hard Limit           Units\n\
        Max locked memory         8388608              8388608              bytes\n";
    const LIMITS_NONE: &str =
        "Max locked memory         unlimited            unlimited            bytes\n";

    #[test]
    fn shared_memory_is_taken_only_where_the_pool_may_be_locked() {
        let pool = SHARED_MEMORY_LOCK_BYTES;
        assert!(lock_allowed(ROOT, LIMITS_8MB, pool), "CAP_IPC_LOCK");
        assert!(!lock_allowed(USER, LIMITS_8MB, pool), "8 MB limit");
        assert!(lock_allowed(USER, LIMITS_8MB, 8 << 20));
        assert!(lock_allowed(USER, LIMITS_NONE, pool), "unlimited");
        assert!(!lock_allowed("", "", pool), "nothing known");
    }

    #[test]
    fn a_servers_pool_is_bounded_and_reaches_zenoh() {
        let mut net = NetConfig::server();
        assert_eq!(net.shared_memory_mb, Some(0), "off unless asked for");
        let off = net.to_zenoh().unwrap();
        assert_eq!(
            off.get_json("transport/shared_memory/enabled").unwrap(),
            "false"
        );
        net.shared_memory_mb = Some(8);
        let on = net.to_zenoh().unwrap();
        assert_eq!(
            on.get_json("transport/shared_memory/enabled").unwrap(),
            "true"
        );
        assert_eq!(
            on.get_json("transport/shared_memory/transport_optimization/pool_size")
                .unwrap(),
            (8usize << 20).to_string()
        );
        net.shared_memory_mb = Some(MAX_SHARED_MEMORY_MB + 1);
        assert!(net.to_zenoh().is_err());
    }
}
