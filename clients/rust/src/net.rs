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
        Ok(config)
    }
}
