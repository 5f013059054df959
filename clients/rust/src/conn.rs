//! A client's connection to the fabric: its Zenoh session, its lease, discovery and requests.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crona_protocol::{WireError, info_request, keys, pb};
use prost::Message;
use zenoh::Wait;

use crate::error::{ClientError, zenoh_error};
use crate::net::NetConfig;

/// How long each kind of request may take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timeouts {
    /// reset, step, close, render, info.
    pub request: Duration,
    /// make (a server may first build a scene's acoustics: up to a minute for Maze).
    pub make: Duration,
    /// How long discovery waits for liveliness replies.
    pub discovery: Duration,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            request: Duration::from_secs(30),
            make: Duration::from_secs(600),
            discovery: Duration::from_secs(2),
        }
    }
}

/// One process's connection: a Zenoh session and the lease (a liveliness token) that keeps its
/// sessions on the servers alive. Dropping it ends the lease: servers reclaim its sessions.
pub struct Connection {
    session: zenoh::Session,
    client_id: String,
    _lease: zenoh::liveliness::LivelinessToken,
    endpoints: String,
    pub timeouts: Timeouts,
}

impl Connection {
    /// Opens a Zenoh session with `net` and declares this client's lease.
    pub fn open(net: &NetConfig) -> Result<Arc<Connection>, ClientError> {
        Connection::open_with(net, Timeouts::default())
    }

    /// [`Connection::open`] with other timeouts.
    pub fn open_with(net: &NetConfig, timeouts: Timeouts) -> Result<Arc<Connection>, ClientError> {
        let endpoints = match &net.config_file {
            Some(file) if net.connect.is_empty() => format!("the endpoints of {}", file.display()),
            _ => format!("{:?}", net.connect),
        };
        let session = zenoh::open(net.to_zenoh()?)
            .wait()
            .map_err(|e| ClientError::Zenoh {
                problem: format!(
                    "cannot open a session to {endpoints}: {e} (is `crona serve` or `crona router` running there? A secure fabric refuses a wrong user or password, a certificate this side does not trust and plain tcp with this same error: deploy/secure/README.md)"
                ),
            })?;
        let client_id = format!("c{:032x}", rand::random::<u128>());
        let lease = session
            .liveliness()
            .declare_token(keys::client_alive(&client_id))
            .wait()
            .map_err(zenoh_error)?;
        Ok(Arc::new(Connection {
            session,
            client_id,
            _lease: lease,
            endpoints,
            timeouts,
        }))
    }

    /// A connection on the default local endpoint.
    pub fn local() -> Result<Arc<Connection>, ClientError> {
        Connection::open(&NetConfig::client())
    }

    /// This client's id (the last chunk of its lease key).
    pub fn client_id(&self) -> &str {
        &self.client_id
    }

    /// The Zenoh session, for anything the client API does not cover.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// Ids of the live servers, sorted.
    pub fn servers(&self) -> Result<Vec<String>, ClientError> {
        let replies = self
            .session
            .liveliness()
            .get(keys::ALL_SERVERS_ALIVE)
            .timeout(self.timeouts.discovery)
            .wait()
            .map_err(zenoh_error)?;
        let mut ids = Vec::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                ids.push(keys::last_chunk(sample.key_expr().as_str()).to_string());
            }
        }
        ids.sort();
        ids.dedup();
        Ok(ids)
    }

    /// Waits until at least `n` servers are live (or `timeout` passes) and lists them.
    pub fn wait_for_servers(
        &self,
        n: usize,
        timeout: Duration,
    ) -> Result<Vec<String>, ClientError> {
        let start = Instant::now();
        loop {
            let ids = self.servers()?;
            if ids.len() >= n {
                return Ok(ids);
            }
            if start.elapsed() >= timeout {
                if ids.is_empty() {
                    return Err(ClientError::NoServer {
                        endpoints: self.endpoints.clone(),
                    });
                }
                return Ok(ids);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// The info of server `server`.
    pub fn info(&self, server: &str) -> Result<pb::ServerInfo, ClientError> {
        let request = info_request();
        let reply: pb::InfoReply = self.request(
            server,
            &keys::info(server),
            request.encode_to_vec(),
            "info",
            self.timeouts.request,
        )?;
        match reply.result {
            Some(pb::info_reply::Result::Info(info)) => Ok(info),
            Some(pb::info_reply::Result::Error(e)) => Err(server_error(server, e)),
            None => Err(empty_reply(server, "info")),
        }
    }

    /// The info of every server on the fabric, sorted by server id: one query on
    /// `crona/v1/server/*/info` with Zenoh's default consolidation (each server replies on its
    /// own key, `crona/v1/server/{id}/info`, so no reply is merged away). Waits up to the
    /// request timeout for the slowest server.
    pub fn infos(&self) -> Result<Vec<pb::ServerInfo>, ClientError> {
        let request = info_request();
        let replies = self
            .session
            .get(keys::ALL_INFO)
            .payload(request.encode_to_vec())
            .timeout(self.timeouts.request)
            .wait()
            .map_err(zenoh_error)?;
        let mut infos = Vec::new();
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            let server =
                keys::last_chunk(sample.key_expr().as_str().trim_end_matches("/info")).to_string();
            let bytes = sample.payload().to_bytes();
            let reply = pb::InfoReply::decode(&*bytes).map_err(|e| ClientError::Protocol {
                server: server.clone(),
                what: "info",
                problem: e.to_string(),
            })?;
            match reply.result {
                Some(pb::info_reply::Result::Info(info)) => infos.push(info),
                Some(pb::info_reply::Result::Error(e)) => return Err(server_error(&server, e)),
                None => return Err(empty_reply(&server, "info")),
            }
        }
        infos.sort_by(|a, b| a.server_id.cmp(&b.server_id));
        Ok(infos)
    }

    /// Sends raw bytes to `key` and returns the first reply's payload.
    pub fn request_raw(
        &self,
        server: &str,
        key: &str,
        payload: Vec<u8>,
        what: &'static str,
        timeout: Duration,
    ) -> Result<bytes::Bytes, ClientError> {
        self.send(server, key, payload, what, timeout)?.bytes()
    }

    /// Sends a request without waiting for its reply (so requests to several servers overlap).
    pub(crate) fn send(
        &self,
        server: &str,
        key: &str,
        payload: Vec<u8>,
        what: &'static str,
        timeout: Duration,
    ) -> Result<Pending, ClientError> {
        let start = Instant::now();
        let replies = self
            .session
            .get(key)
            .payload(payload)
            .timeout(timeout)
            .wait()
            .map_err(zenoh_error)?;
        Ok(Pending {
            replies,
            start,
            timeout,
            server: server.to_string(),
            what,
            key: key.to_string(),
            session: self.session.clone(),
        })
    }

    /// Sends a request and decodes the reply as `R`.
    pub(crate) fn request<R: Message + Default>(
        &self,
        server: &str,
        key: &str,
        payload: Vec<u8>,
        what: &'static str,
        timeout: Duration,
    ) -> Result<R, ClientError> {
        self.send(server, key, payload, what, timeout)?.decode()
    }
}

/// A request on its way: its reply is waited for with [`Pending::bytes`] or [`Pending::decode`].
pub(crate) struct Pending {
    replies: zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>,
    start: Instant,
    timeout: Duration,
    server: String,
    what: &'static str,
    key: String,
    session: zenoh::Session,
}

impl Pending {
    /// Waits for the first reply's payload.
    pub(crate) fn bytes(self) -> Result<bytes::Bytes, ClientError> {
        match self.replies.recv() {
            Ok(reply) => match reply.into_result() {
                Ok(sample) => Ok(bytes::Bytes::from(sample.payload().to_bytes().into_owned())),
                Err(e) => Err(ClientError::Protocol {
                    server: self.server,
                    what: self.what,
                    problem: format!(
                        "error reply: {}",
                        String::from_utf8_lossy(&e.payload().to_bytes())
                    ),
                }),
            },
            Err(_) => {
                let waited = self.start.elapsed();
                let alive = || self.server_alive();
                Err(no_reply(
                    &self.server,
                    self.what,
                    &self.key,
                    (waited, self.timeout),
                    alive,
                ))
            }
        }
    }

    /// Whether the server's liveliness token is still there (asked when a query ended with no
    /// reply: a live server answers every query that reaches it).
    fn server_alive(&self) -> bool {
        self.session
            .liveliness()
            .get(keys::server_alive(&self.server))
            .timeout(Duration::from_secs(2))
            .wait()
            .is_ok_and(|replies| replies.recv().is_ok_and(|r| r.result().is_ok()))
    }

    /// Waits for the reply and decodes it as `R`.
    pub(crate) fn decode<R: Message + Default>(self) -> Result<R, ClientError> {
        let (server, what) = (self.server.clone(), self.what);
        R::decode(self.bytes()?).map_err(|e| ClientError::Protocol {
            server,
            what,
            problem: e.to_string(),
        })
    }
}

/// Why a query ended without a reply, after `waited` of its `timeout`: the timeout passed; or
/// nothing serves the key (Zenoh ends such queries at once) — because a router's access
/// control dropped the query, while the server is `alive`, or because the server is gone.
fn no_reply(
    server: &str,
    what: &'static str,
    key: &str,
    (waited, timeout): (Duration, Duration),
    alive: impl FnOnce() -> bool,
) -> ClientError {
    let server = server.to_string();
    if waited + Duration::from_millis(50) >= timeout {
        ClientError::Timeout {
            server,
            what,
            after: timeout,
        }
    } else if alive() {
        ClientError::Refused {
            server,
            what,
            key: key.to_string(),
        }
    } else {
        ClientError::ServerLost { server, what }
    }
}

pub(crate) fn server_error(server: &str, e: pb::Error) -> ClientError {
    ClientError::Server {
        server: server.to_string(),
        error: WireError::from_pb(e),
    }
}

pub(crate) fn empty_reply(server: &str, what: &'static str) -> ClientError {
    ClientError::Protocol {
        server: server.to_string(),
        what,
        problem: "the reply has neither a result nor an error".into(),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crona_protocol::pb::ErrorCode;

    #[test]
    fn a_query_without_a_reply_is_a_timeout_a_refusal_or_a_lost_server() {
        let timeout = Duration::from_secs(10);
        let ended = |waited, alive: bool| {
            no_reply(
                "s1",
                "step",
                "crona/v1/server/s1/x",
                (waited, timeout),
                || alive,
            )
        };
        // Past the timeout (or within 50 ms of it) it timed out, whatever the server does.
        for alive in [true, false] {
            let e = ended(Duration::from_millis(9_960), alive);
            assert!(matches!(e, ClientError::Timeout { after, .. } if after == timeout));
            assert!(e.to_string().contains("raise the timeout"), "{e}");
        }
        // Ended early: a live server means something on the way dropped it.
        let e = ended(Duration::from_millis(3), true);
        assert!(
            matches!(&e, ClientError::Refused { key, .. } if key == "crona/v1/server/s1/x"),
            "{e}"
        );
        assert!(e.to_string().contains("access control"), "{e}");
        let e = ended(Duration::from_millis(3), false);
        assert!(matches!(e, ClientError::ServerLost { .. }), "{e}");
        assert!(e.to_string().contains("make a new env"), "{e}");
        // The liveliness of the server is asked only when it decides.
        let e = no_reply("s1", "step", "k", (timeout, timeout), || {
            panic!("asked after the timeout")
        });
        assert!(matches!(e, ClientError::Timeout { .. }));
    }

    #[test]
    fn a_servers_error_keeps_its_code_message_and_details() {
        let wire = WireError::new(ErrorCode::LimitExceeded, "too many envs")
            .detail("limit", "max_envs_per_session");
        let e = server_error("s1", wire.to_pb());
        assert_eq!(e.wire(), Some(&wire));
        let text = e.to_string();
        assert!(text.starts_with("server s1: LIMIT_EXCEEDED"), "{text}");
        assert!(text.contains("limit=max_envs_per_session"), "{text}");
        let e = empty_reply("s1", "make");
        assert!(e.wire().is_none());
        assert!(e.to_string().contains("malformed reply to make"), "{e}");
    }
}
