//! crona-e2e: the tests that cross a process boundary — real servers on loopback ports,
//! Rust clients, `crona` processes — in `tests/`, and this, their one support module: servers
//! on free ports, clients, raw requests, processes, comparisons.
#![allow(clippy::unwrap_used)]

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crona_client::{Connection, NetConfig, Timeouts};
use crona_protocol::keys::{self, SessionOp};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{SCHEMA_VERSION, batch_difference, close_request, reset_request, u8_tensor};
use crona_server::{Limits, RunningServer, ServerConfig};
use crona_sim::env::{Batch, VecEnv};
use crona_sim::policy::RandomPolicy;
use prost::Message;

/// A loopback port no one listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A loopback endpoint no one listens on now.
pub fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

/// A server's config on a free loopback port, and that endpoint.
pub fn server_config(id: &str, limits: Limits) -> (ServerConfig, String) {
    let endpoint = free_endpoint();
    let mut config = ServerConfig::local();
    config.id = id.to_string();
    config.net.listen = vec![endpoint.clone()];
    config.limits = limits;
    config.workers = 2;
    (config, endpoint)
}

/// A server on a free loopback port.
pub fn server(id: &str, limits: Limits) -> (RunningServer, String) {
    let (config, endpoint) = server_config(id, limits);
    (RunningServer::start(config).unwrap(), endpoint)
}

pub fn connect(endpoints: &[&str], request_timeout: Duration) -> Arc<Connection> {
    let timeouts = Timeouts {
        request: request_timeout,
        ..Timeouts::default()
    };
    Connection::open_with(&NetConfig::connect_to(endpoints), timeouts).unwrap()
}

/// [`connect`] to one server's endpoint, and that server's id once it is live.
pub fn connect_to_one(endpoint: &str, request_timeout: Duration) -> (Arc<Connection>, String) {
    let conn = connect(&[endpoint], request_timeout);
    let id = conn
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    (conn, id)
}

/// [`connect`], retrying while the server process starts.
pub fn connect_when_up(endpoint: &str, request_timeout: Duration) -> Arc<Connection> {
    let timeouts = Timeouts {
        request: request_timeout,
        ..Timeouts::default()
    };
    let start = Instant::now();
    loop {
        match Connection::open_with(&NetConfig::connect_to(&[endpoint]), timeouts) {
            Ok(c) => return c,
            Err(e) if start.elapsed() > Duration::from_secs(60) => panic!("{e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// Polls `f` until it holds or `timeout` passes; returns whether it held.
pub fn eventually(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    f()
}

/// Panics, naming the part and `what`, unless the batches are the same bytes
/// ([`crona_protocol::batch_difference`]).
pub fn assert_same_batch(a: &Batch, b: &Batch, what: &str) {
    if let Some(part) = batch_difference(a, b) {
        panic!("{what}: {part} differ");
    }
}

/// Steps a remote and an in-process env with the same actions and checks the batches are the
/// same.
pub fn same_step(remote: &mut dyn VecEnv, local: &mut dyn VecEnv, actions: &[u8], what: &str) {
    let r = remote.step(actions).unwrap().clone();
    assert_same_batch(&r, local.step(actions).unwrap(), what);
}

/// Steps a remote and an in-process env with the same random actions, from a reset; returns
/// the finished episodes. Both are reseeded at the end, and must restart the same way.
pub fn lockstep(remote: &mut dyn VecEnv, local: &mut dyn VecEnv, steps: usize) -> usize {
    let n = local.spec().num_envs * local.spec().num_agents;
    let mut policy = RandomPolicy::new(21);
    let mut actions = vec![0u8; n];
    let r = remote.reset(None).unwrap().clone();
    assert_same_batch(&r, local.reset(None).unwrap(), "reset");
    let mut finished = 0;
    for t in 0..steps {
        policy.act(&mut actions);
        let r = remote.step(&actions).unwrap().clone();
        let l = local.step(&actions).unwrap();
        assert_same_batch(&r, l, &format!("step {t}"));
        finished += (0..l.reward.len()).filter(|&i| l.done(i)).count();
    }
    let r = remote.reset(Some(5)).unwrap().clone();
    assert_same_batch(&r, local.reset(Some(5)).unwrap(), "reseeded reset");
    finished
}

/// A child process killed when dropped.
pub struct Proc(pub std::process::Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A command that runs `crona`: crona-cli's program as this package builds it
/// (`src/cli.rs`, beside the test executables), started under the name `crona`.
pub fn crona() -> Command {
    let exe = std::env::current_exe().unwrap();
    // target/<profile>/deps/<test> → target/<profile>/crona-e2e-cli
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let mut command =
        Command::new(dir.join(format!("crona-e2e-cli{}", std::env::consts::EXE_SUFFIX)));
    command.arg0("crona");
    command
}

/// A `crona` process with `args`, its stderr captured.
pub fn crona_process(args: &[&str]) -> Proc {
    Proc(
        crona()
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

/// A real `crona router` process listening on `endpoint`.
pub fn crona_router(endpoint: &str) -> Proc {
    Proc(
        crona()
            .args(["router", "--listen", endpoint])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::inherit())
            .spawn()
            .unwrap(),
    )
}

/// A server (in this process) that listens nowhere and joins the fabric through the router at
/// `router`, as `crona serve --connect ROUTER` does.
pub fn server_behind(id: &str, router: &str, limits: Limits) -> RunningServer {
    let (mut config, _) = server_config(id, limits);
    config.net.listen.clear();
    config.net.connect = vec![router.to_string()];
    let start = Instant::now();
    loop {
        // The router process may still be starting.
        match RunningServer::start(config.clone()) {
            Ok(s) => return s,
            Err(e) if start.elapsed() > Duration::from_secs(30) => panic!("{e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// A client that sends hand-made requests to one server and decodes the replies: for the
/// cases no well-behaved client sends.
pub struct Raw {
    pub conn: Arc<Connection>,
    pub server: String,
}

impl Raw {
    pub fn new(conn: &Arc<Connection>, server: &str) -> Raw {
        Raw {
            conn: conn.clone(),
            server: server.to_string(),
        }
    }

    /// The reply's bytes to `payload` on `key`.
    pub fn bytes(&self, key: &str, payload: Vec<u8>) -> bytes::Bytes {
        self.conn
            .request_raw(&self.server, key, payload, "raw", Duration::from_secs(60))
            .unwrap()
    }

    /// The reply to `payload` on `key`, decoded as `R`.
    pub fn send<R: Message + Default>(&self, key: &str, payload: Vec<u8>) -> R {
        R::decode(self.bytes(key, payload)).unwrap()
    }

    /// A make request of `config` from this connection's lease.
    pub fn request(&self, config: pb::EnvConfig) -> pb::MakeRequest {
        pb::MakeRequest {
            schema_version: SCHEMA_VERSION,
            client_id: self.conn.client_id().to_string(),
            config: Some(config),
            ..Default::default()
        }
    }

    pub fn make(&self, config: pb::EnvConfig) -> pb::MakeReply {
        self.make_with(self.request(config))
    }

    pub fn make_with(&self, request: pb::MakeRequest) -> pb::MakeReply {
        self.make_at(&keys::make(&self.server), request)
    }

    pub fn make_at(&self, key: &str, request: pb::MakeRequest) -> pb::MakeReply {
        self.send(key, request.encode_to_vec())
    }

    /// A make that says it comes from client `client`.
    pub fn make_as(&self, client: &str, config: pb::EnvConfig) -> pb::MakeReply {
        let mut request = self.request(config);
        request.client_id = client.to_string();
        self.make_with(request)
    }

    /// Makes a session; returns its id and token.
    pub fn session(&self, config: pb::EnvConfig) -> (String, String) {
        match self.make(config).result {
            Some(pb::make_reply::Result::Session(s)) => (s.session_id, s.token),
            other => panic!("make failed: {other:?}"),
        }
    }

    /// The reply's bytes to `payload` on operation `op` of `session`.
    pub fn op(&self, session: &str, op: SessionOp, payload: Vec<u8>) -> bytes::Bytes {
        self.bytes(&keys::session(&self.server, session, op), payload)
    }

    /// A step request from this connection with `actions` (none: a request without them).
    pub fn step_request(&self, token: &str, actions: Option<pb::Tensor>) -> pb::StepRequest {
        pb::StepRequest {
            schema_version: SCHEMA_VERSION,
            token: token.to_string(),
            client_id: self.conn.client_id().to_string(),
            actions,
            hold: None,
        }
    }

    pub fn step(&self, session: &str, token: &str, actions: pb::Tensor) -> pb::StepReply {
        self.step_with(session, self.step_request(token, Some(actions)))
    }

    /// A step from this connection that says it comes from client `client`.
    pub fn step_as(
        &self,
        client: &str,
        session: &str,
        token: &str,
        actions: pb::Tensor,
    ) -> pb::StepReply {
        let mut request = self.step_request(token, Some(actions));
        request.client_id = client.to_string();
        self.step_with(session, request)
    }

    pub fn step_with(&self, session: &str, request: pb::StepRequest) -> pb::StepReply {
        pb::StepReply::decode(self.op(session, SessionOp::Step, request.encode_to_vec())).unwrap()
    }

    pub fn reset(&self, session: &str, token: &str) -> pb::StepReply {
        let request = reset_request(token, self.conn.client_id(), None);
        pb::StepReply::decode(self.op(session, SessionOp::Reset, request.encode_to_vec())).unwrap()
    }

    /// Closes a session as client `client`; panics unless it closed.
    pub fn close_as(&self, client: &str, session: &str, token: &str) {
        let request = close_request(token, client);
        let reply: pb::CloseReply = self.send(
            &keys::session(&self.server, session, SessionOp::Close),
            request.encode_to_vec(),
        );
        assert!(
            matches!(reply.result, Some(pb::close_reply::Result::Closed(_))),
            "{reply:?}"
        );
    }
}

/// The error of a make reply.
pub fn make_error(r: pb::MakeReply) -> pb::Error {
    match r.result {
        Some(pb::make_reply::Result::Error(e)) => e,
        other => panic!("expected an error, got {other:?}"),
    }
}

/// The error of a step (or reset) reply.
pub fn step_error(r: pb::StepReply) -> pb::Error {
    match r.result {
        Some(pb::step_reply::Result::Error(e)) => e,
        Some(pb::step_reply::Result::Batch(_)) => panic!("expected an error, got a batch"),
        None => panic!("empty reply"),
    }
}

/// The code of a make reply's error, which must say something.
pub fn make_code(r: &pb::MakeReply) -> ErrorCode {
    code(&make_error(r.clone()))
}

/// The code of a step reply's error, which must say something.
pub fn step_code(r: &pb::StepReply) -> ErrorCode {
    code(&step_error(r.clone()))
}

fn code(e: &pb::Error) -> ErrorCode {
    assert!(!e.message.is_empty());
    ErrorCode::try_from(e.code).unwrap()
}

/// An actions tensor of `shape` holding `data`.
pub fn tensor(shape: Vec<u32>, data: Vec<u8>) -> pb::Tensor {
    u8_tensor("actions", shape, data)
}

/// Actions `[n, a]`, every one `value`.
pub fn actions(n: u32, a: u32, value: u8) -> pb::Tensor {
    tensor(vec![n, a], vec![value; (n * a) as usize])
}
