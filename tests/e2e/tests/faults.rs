//! Faults across processes, with the real `crona` binary: a killed client's sessions are
//! reclaimed within the lease; a killed server is a clear error within the client's timeout and
//! a restarted one serves new sessions; a router joins two server processes into one fabric.
#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use crona_client::RemoteVecEnv;
use crona_e2e::{assert_same_batch, connect_when_up, eventually, free_endpoint, same_step, server};
use crona_server::Limits;
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;

/// A child process killed when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn crona(args: &[&str]) -> Proc {
    Proc(
        crona_e2e::crona()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    )
}

/// Reads the child's stdout until a line contains `what` (or the child ends).
fn wait_for_line(p: &mut Proc, what: &str) -> bool {
    let Some(out) = p.0.stdout.take() else {
        return false;
    };
    let mut lines = BufReader::new(out).lines();
    let found = lines.any(|l| l.is_ok_and(|l| l.contains(what)));
    // Keep draining so the child never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    found
}

#[test]
fn a_killed_clients_sessions_are_reclaimed_within_the_lease() {
    let (server, endpoint) = server("faults-lease", Limits::default());
    let mut client = crona(&[
        "client",
        "run",
        "--connect",
        &endpoint,
        "--scene",
        "studio",
        "--envs",
        "3",
        "--team",
        "vla",
        "--steps",
        "5",
        "--hold",
    ]);
    assert!(
        wait_for_line(&mut client, "holding"),
        "the client made its session"
    );
    assert_eq!(server.load(), (1, 3));
    let killed = Instant::now();
    client.0.kill().unwrap();
    client.0.wait().unwrap();
    assert!(
        eventually(Duration::from_secs(15), || server.load() == (0, 0)),
        "sessions of the killed client are reclaimed: {:?}",
        server.load()
    );
    eprintln!("reclaimed {:?} after the kill", killed.elapsed());
}

#[test]
fn a_killed_server_is_a_clear_error_and_a_restarted_one_serves() {
    let endpoint = free_endpoint();
    let serve = || {
        crona(&[
            "serve",
            "--no-store",
            "--listen",
            &endpoint,
            "--id",
            "faults-restart",
        ])
    };
    let mut first = serve();
    let conn = connect_when_up(&endpoint, Duration::from_secs(4));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(30))
        .unwrap()
        .remove(0);
    let config = EnvConfig::new("studio", 2, TeamPreset::Vla.agents());
    let mut env = RemoteVecEnv::make(&conn, &id, &config).unwrap();
    env.reset(None).unwrap();
    env.step(&[1; 4]).unwrap();
    first.0.kill().unwrap();
    first.0.wait().unwrap();
    let start = Instant::now();
    let err = env.step(&[1; 4]).err().unwrap();
    assert!(
        start.elapsed() < Duration::from_secs(6),
        "an error within the 4 s timeout"
    );
    let text = err.to_string();
    assert!(
        text.contains("faults-restart") && (text.contains("gone") || text.contains("no reply")),
        "{text}"
    );
    drop(env);

    let _second = serve();
    assert!(
        eventually(Duration::from_secs(30), || conn
            .servers()
            .is_ok_and(|s| s == ["faults-restart"])),
        "the client finds the restarted server"
    );
    let mut env = RemoteVecEnv::make(&conn, &id, &config).unwrap();
    env.reset(None).unwrap();
    env.step(&[1; 4]).unwrap();
}

#[test]
fn a_router_joins_two_server_processes_into_one_fabric() {
    let router_ep = free_endpoint();
    let _router = crona(&["router", "--listen", &router_ep]);
    let _a = crona(&[
        "serve",
        "--no-store",
        "--connect",
        &router_ep,
        "--id",
        "fabric-a",
    ]);
    let _b = crona(&[
        "serve",
        "--no-store",
        "--connect",
        &router_ep,
        "--id",
        "fabric-b",
    ]);
    let conn = connect_when_up(&router_ep, Duration::from_secs(30));
    let servers = conn.wait_for_servers(2, Duration::from_secs(30)).unwrap();
    assert_eq!(servers, ["fabric-a", "fabric-b"]);
    let mut config = EnvConfig::new("ranch", 6, TeamPreset::Vla.agents());
    config.seed = 11;
    let mut remote = RemoteVecEnv::make_spread(&conn, &servers, &config).unwrap();
    let on: Vec<(String, usize)> = remote.shards().into_iter().map(|s| (s.0, s.2)).collect();
    assert_eq!(
        on,
        [("fabric-a".to_string(), 3), ("fabric-b".to_string(), 3)]
    );
    let mut local = SimVecEnv::new(&config).unwrap();
    let r = remote.reset(None).unwrap().clone();
    assert_same_batch(&r, local.reset(None).unwrap(), "reset");
    let mut policy = RandomPolicy::new(2);
    let mut actions = vec![0u8; 12];
    for t in 0..40 {
        policy.act(&mut actions);
        same_step(&mut remote, &mut local, &actions, &format!("step {t}"));
    }
    for s in &servers {
        assert_eq!(conn.info(s).unwrap().envs, 3);
    }
}
