//! Errors of remote envs.

use std::time::Duration;

use crona_protocol::WireError;

/// Why a remote request failed. Each says what happened and what to do.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The server answered with a typed error.
    #[error("server {server}: {error}")]
    Server { server: String, error: WireError },
    /// No reply within the timeout.
    #[error(
        "{what} on server {server}: no reply within {after:?} (is the server overloaded or gone? raise the timeout or check `crona client info`)"
    )]
    Timeout {
        server: String,
        what: &'static str,
        after: Duration,
    },
    /// Nobody serves the key any more: the server stopped or the network split.
    #[error(
        "{what} on server {server}: the server is gone (no queryable answered); its sessions are lost — make a new env"
    )]
    ServerLost { server: String, what: &'static str },
    /// The server is live, but the query ended at once with no reply: nothing on the way let
    /// it through (a Zenoh router's access control drops what a user may not send, and ends
    /// the query), or nothing serves that key.
    #[error(
        "{what} on server {server}: refused — the server is live, but the query on {key} ended without a reply: the Zenoh network's access control does not let this client's user send it (the router's `access_control`; deploy/secure/README.md), or nothing serves that key"
    )]
    Refused {
        server: String,
        what: &'static str,
        key: String,
    },
    /// No live crona server was found.
    #[error("no crona server is reachable via {endpoints}; start one with `crona serve`")]
    NoServer { endpoints: String },
    /// The network or configuration is unusable.
    #[error("zenoh: {problem}")]
    Zenoh { problem: String },
    /// A bad local configuration.
    #[error("{problem}")]
    Config { problem: String },
    /// The server's reply did not decode as the schema says.
    #[error("server {server}: malformed reply to {what}: {problem}")]
    Protocol {
        server: String,
        what: &'static str,
        problem: String,
    },
}

impl ClientError {
    /// The server's typed error, if that is what this is.
    pub fn wire(&self) -> Option<&WireError> {
        match self {
            ClientError::Server { error, .. } => Some(error),
            _ => None,
        }
    }
}

pub(crate) fn zenoh_error(e: impl std::fmt::Display) -> ClientError {
    ClientError::Zenoh {
        problem: e.to_string(),
    }
}
