//! Helpers shared by the server tests: servers on free loopback ports, clients, comparisons.
#![allow(dead_code, clippy::unwrap_used)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use crona_client::{Connection, NetConfig, Timeouts};
use crona_server::server::{Limits, RunningServer, ServerConfig};
use crona_sim::env::Batch;

pub fn free_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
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

pub fn assert_same_batch(a: &Batch, b: &Batch, what: &str) {
    assert!(
        a.observations == b.observations,
        "{what}: observations differ"
    );
    assert!(
        a.final_observations == b.final_observations,
        "{what}: final observations differ"
    );
    assert_eq!(a.reward, b.reward, "{what}: reward");
    assert_eq!(a.terminated, b.terminated, "{what}: terminated");
    assert_eq!(a.truncated, b.truncated, "{what}: truncated");
    assert_eq!(a.collided, b.collided, "{what}: collided");
    assert_eq!(a.metrics, b.metrics, "{what}: metrics");
    assert_eq!(a.episode_id, b.episode_id, "{what}: episode ids");
    assert_eq!(
        a.final_episode_id, b.final_episode_id,
        "{what}: final episode ids"
    );
    assert_eq!(
        a.instruction_text, b.instruction_text,
        "{what}: instructions"
    );
    assert!(a.state == b.state, "{what}: state differs");
}

/// A child process killed when dropped.
pub struct Proc(pub std::process::Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A `crona` process (the binary of this build) with `args`, its stderr captured.
pub fn crona_process(args: &[&str]) -> Proc {
    Proc(
        std::process::Command::new(env!("CARGO_BIN_EXE_crona"))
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
        std::process::Command::new(env!("CARGO_BIN_EXE_crona"))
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
