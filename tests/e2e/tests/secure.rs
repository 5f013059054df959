//! The secure deployment of `deploy/secure/`, end to end with the real binary: its scripts make
//! a CA, the router's certificate and credentials in a temporary directory and render the
//! shipped config templates there; a `crona router` and a `crona serve` run on those configs
//! alone (TLS, user/password, access control). A trainer makes, resets, steps and closes
//! envs (bit-identical to in-process); every refused case is shown refused, and how:
//!
//! - a wrong password, an unknown user, no credentials, TLS without the deployment's CA, plain
//!   tcp to the TLS port: the session does not open, at once (`ClientError::Zenoh`);
//! - the guest (authenticated, not trusted): `info` and discovery work; `make`, and a close
//!   with a trainer's real session id, token and client id, end at once with no reply
//!   (`ClientError::Refused`, which names access control) and change nothing on the server;
//!   a wildcard query beyond `info` gets no reply; its lease token never reaches the server
//!   (a make under its client id is `NO_LEASE`, where a trainer's token for any id is taken);
//! - neither a trainer nor a guest can pose as a server (token and queryable dropped) or list
//!   another client's lease; `crona client` on the same files: info works, a guest's run fails
//!   saying why;
//! - what the policy does trust a `server` user with: it receives a trainer's requests.
//!
//! A second test shows what the security model says of the default deployment (a peer reads
//! and replays other clients' requests, lists their ids, keeps their leases, poses as a server).
#![allow(clippy::unwrap_used)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crona_client::{ClientError, Connection, NetConfig, RemoteVecEnv, Timeouts};
use crona_e2e::{Raw, assert_same_batch, eventually, free_port, same_step};
use crona_protocol::keys::{self, SessionOp};
use crona_protocol::{close_request, env_config_to_pb, pb};
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;
use prost::Message;
use zenoh::Wait;

const SERVER: &str = "secure-a";

/// A `crona` child process, killed when dropped; its stderr is kept (shown on failure) and
/// passed on line by line.
struct Proc {
    child: Child,
    name: &'static str,
    lines: Receiver<String>,
    log: Arc<Mutex<String>>,
}

impl Proc {
    fn start(name: &'static str, args: &[&str]) -> Proc {
        let mut child = crona_e2e::crona()
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, lines) = channel();
        let log = Arc::new(Mutex::new(String::new()));
        let stderr = BufReader::new(child.stderr.take().unwrap());
        let keep = log.clone();
        std::thread::spawn(move || {
            for line in stderr.lines().map_while(Result::ok) {
                keep.lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push_str(&format!("{line}\n"));
                let _ = tx.send(line);
            }
        });
        Proc {
            child,
            name,
            lines,
            log,
        }
    }

    /// Waits until a line of its stderr contains `what`; panics with the log if it ends first.
    fn wait_for(&self, what: &str, timeout: Duration) {
        let start = Instant::now();
        loop {
            match self
                .lines
                .recv_timeout(timeout.saturating_sub(start.elapsed()))
            {
                Ok(line) if line.contains(what) => return,
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    let log = self.log();
                    panic!("{} never said {what:?}:\n{log}", self.name)
                }
            }
        }
    }

    fn log(&self) -> String {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if std::thread::panicking() {
            eprintln!("--- {} stderr:\n{}", self.name, self.log());
        }
    }
}

fn deploy_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/secure")
}

/// Runs one of deploy/secure's scripts.
fn script(name: &str, args: &[&str]) {
    let out = Command::new(deploy_dir().join(name))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("deploy/secure/{name}: {e} (bash and openssl are needed)"));
    assert!(
        out.status.success(),
        "deploy/secure/{name} {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A client's network settings: the rendered config file only.
fn from_file(file: &Path) -> NetConfig {
    NetConfig {
        config_file: Some(file.to_path_buf()),
        connect: Vec::new(),
        ..NetConfig::client()
    }
}

fn timeouts() -> Timeouts {
    Timeouts {
        request: Duration::from_secs(20),
        make: Duration::from_secs(60),
        discovery: Duration::from_secs(2),
    }
}

fn open(net: &NetConfig) -> Result<Arc<Connection>, ClientError> {
    Connection::open_with(net, timeouts())
}

/// A copy of the rendered `user.json5` with `edit` applied (for the wrong-credential cases).
fn variant(dir: &Path, user: &str, name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let text = std::fs::read_to_string(dir.join(format!("{user}.json5"))).unwrap();
    let edited = edit(&text);
    assert_ne!(edited, text, "{name}: the edit changed nothing");
    let path = dir.join(format!("{name}.json5"));
    std::fs::write(&path, edited).unwrap();
    path
}

/// The password of `user` in credentials.txt.
fn password_of(dir: &Path, user: &str) -> String {
    let text = std::fs::read_to_string(dir.join("credentials.txt")).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{user}:")))
        .unwrap()
        .trim()
        .to_string()
}

/// A session can't be opened with `net`: returns the error's text, checked to be quick.
fn refused_at_open(what: &str, net: &NetConfig) -> String {
    let start = Instant::now();
    let e = match open(net) {
        Ok(_) => panic!("{what}: the session opened"),
        Err(e) => e,
    };
    assert!(matches!(e, ClientError::Zenoh { .. }), "{what}: {e}");
    assert!(
        e.to_string().contains("wrong user or password"),
        "{what}: {e}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(15),
        "{what}: took {:?}",
        start.elapsed()
    );
    eprintln!("{what}: refused in {:?}: {e}", start.elapsed());
    e.to_string()
}

/// A make request of `config` under `client_id`, from `conn`.
fn raw_make(conn: &Arc<Connection>, client_id: &str, config: &EnvConfig) -> pb::make_reply::Result {
    let raw = Raw::new(conn, SERVER);
    raw.make_as(client_id, env_config_to_pb(config))
        .result
        .unwrap()
}

/// Replies to a plain Zenoh query on `key` (the query's own end, however it ends).
fn replies_to(conn: &Connection, key: &str) -> (usize, Duration) {
    let start = Instant::now();
    let replies = conn
        .session()
        .get(key)
        .timeout(Duration::from_secs(10))
        .wait()
        .unwrap();
    let n = std::iter::from_fn(|| replies.recv().ok()).count();
    (n, start.elapsed())
}

fn sessions_on_server(conn: &Connection) -> u32 {
    conn.info(SERVER).unwrap().sessions
}

/// What a guest's refused request looks like: `ClientError::Refused`, at once, naming access
/// control.
fn assert_refused(what: &str, e: &ClientError, took: Duration) {
    assert!(matches!(e, ClientError::Refused { .. }), "{what}: {e}");
    let text = e.to_string();
    assert!(text.contains("access control"), "{what}: {text}");
    assert!(
        took < Duration::from_secs(5),
        "{what}: refused after {took:?}, not at once"
    );
    eprintln!("{what}: refused in {took:?}: {text}");
}

#[test]
fn the_secure_deployment_serves_trainers_and_refuses_the_rest() {
    let t0 = Instant::now();
    let dir = std::env::temp_dir().join(format!("crona-secure-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let dir_s = dir.to_str().unwrap().to_string();
    let port = free_port();
    script("make-certs", &[&dir_s]);
    script(
        "configure",
        &[
            &dir_s,
            &format!("localhost:{port}"),
            "--listen",
            &format!("tls/127.0.0.1:{port}"),
        ],
    );
    let file = |name: &str| dir.join(format!("{name}.json5"));
    eprintln!("certificates and configs: {:?}", t0.elapsed());

    // The router and the server, on the rendered configs alone.
    let router = Proc::start(
        "crona router",
        &["router", "--zenoh-config", file("router").to_str().unwrap()],
    );
    router.wait_for("crona router: routing on", Duration::from_secs(30));
    let server = Proc::start(
        "crona serve",
        &[
            "serve",
            "--zenoh-config",
            file("server").to_str().unwrap(),
            "--id",
            SERVER,
            "--no-store",
            "--workers",
            "2",
        ],
    );
    server.wait_for("crona serve: server", Duration::from_secs(30));
    assert!(
        server.log().contains("(client mode)"),
        "the server takes its mode from the file: {}",
        server.log()
    );

    // The trainer over TLS: discovery, make, reset, step, close — the in-process bytes.
    let trainer = open(&from_file(&file("trainer"))).unwrap();
    let servers = trainer
        .wait_for_servers(1, Duration::from_secs(30))
        .unwrap();
    assert_eq!(servers, [SERVER]);
    eprintln!("router, server and trainer up: {:?}", t0.elapsed());
    let mut config = EnvConfig::new("studio", 2, TeamPreset::Vla.agents());
    config.seed = 5;
    let mut remote = RemoteVecEnv::make(&trainer, SERVER, &config).unwrap();
    let mut local = SimVecEnv::new(&config).unwrap();
    let r = remote.reset(None).unwrap().clone();
    assert_same_batch(&r, local.reset(None).unwrap(), "reset");
    let mut policy = RandomPolicy::new(3);
    let mut actions = vec![0u8; 4];
    for t in 0..20 {
        policy.act(&mut actions);
        same_step(&mut remote, &mut local, &actions, &format!("step {t}"));
    }
    assert_eq!(sessions_on_server(&trainer), 1);
    eprintln!("trainer made, reset and stepped: {:?}", t0.elapsed());

    // No session without the right credentials, and none except over TLS with our CA.
    let wrong = variant(&dir, "trainer", "wrong-password", |t| {
        t.replace(&password_of(&dir, "trainer"), "not-the-password")
    });
    refused_at_open("a wrong password", &from_file(&wrong));
    let unknown = variant(&dir, "trainer", "unknown-user", |t| {
        t.replace("user: \"trainer\"", "user: \"mallory\"")
    });
    refused_at_open("an unknown user", &from_file(&unknown));
    let anonymous = variant(&dir, "trainer", "no-credentials", |t| {
        t.lines()
            .filter(|l| !l.contains("usrpwd"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    refused_at_open("no credentials", &from_file(&anonymous));
    let untrusting = variant(&dir, "trainer", "no-ca", |t| {
        t.lines()
            .filter(|l| !l.contains("root_ca_certificate"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    refused_at_open("TLS without the deployment's CA", &from_file(&untrusting));
    refused_at_open(
        "plain tcp to the TLS port",
        &NetConfig::connect_to(&[&format!("tcp/127.0.0.1:{port}")]),
    );
    eprintln!("refused at open: {:?}", t0.elapsed());

    // The guest: authenticated, so it connects, finds the server and reads its info...
    let guest = open(&from_file(&file("guest"))).unwrap();
    assert_eq!(
        guest.wait_for_servers(1, Duration::from_secs(10)).unwrap(),
        [SERVER]
    );
    let info = guest.info(SERVER).unwrap();
    assert_eq!(info.server_id, SERVER);
    assert_eq!(replies_to(&guest, keys::ALL_INFO).0, 1, "wildcard info");
    // ... but may make nothing: the router drops the query and ends it with no reply.
    let start = Instant::now();
    let e = match RemoteVecEnv::make(&guest, SERVER, &config) {
        Ok(_) => panic!("the guest made a session"),
        Err(e) => e,
    };
    assert_refused("the guest's make", &e, start.elapsed());
    assert_eq!(
        sessions_on_server(&trainer),
        1,
        "the guest's make made nothing"
    );
    // Even with a trainer's session id, token and client id it cannot touch the session.
    let pb::make_reply::Result::Session(own) = raw_make(&trainer, trainer.client_id(), &config)
    else {
        panic!("the trainer's make")
    };
    assert_eq!(sessions_on_server(&trainer), 2);
    let stolen = close_request(&own.token, trainer.client_id());
    let start = Instant::now();
    let e = guest
        .request_raw(
            SERVER,
            &keys::session(SERVER, &own.session_id, SessionOp::Close),
            stolen.encode_to_vec(),
            "close",
            guest.timeouts.request,
        )
        .err()
        .unwrap();
    assert_refused(
        "the guest's close of a trainer's session",
        &e,
        start.elapsed(),
    );
    assert_eq!(sessions_on_server(&trainer), 2, "the guest closed nothing");
    // The same request from the trainer reaches the server and closes it.
    Raw::new(&trainer, SERVER).close_as(trainer.client_id(), &own.session_id, &own.token);
    assert_eq!(sessions_on_server(&trainer), 1);
    // Any key beyond info: no reply at all (Zenoh ends the query at once).
    let (n, took) = replies_to(&guest, &format!("crona/v1/server/{SERVER}/**"));
    assert_eq!(n, 0, "the guest's wildcard query");
    assert!(took < Duration::from_secs(5), "ended after {took:?}");
    let (n, _) = replies_to(&trainer, &format!("crona/v1/server/{SERVER}/info"));
    assert_eq!(n, 1, "the trainer's info");
    eprintln!("guest refused: {:?}", t0.elapsed());

    // The guest's lease token (Connection::open declared it) never reaches the server: a make
    // under its client id is NO_LEASE. A trainer's token for any id is taken (ACL cannot tie a
    // key to the user that declares it), which shows the check can fail.
    match raw_make(&trainer, guest.client_id(), &config) {
        pb::make_reply::Result::Error(e) => {
            assert_eq!(e.code, pb::ErrorCode::NoLease as i32, "{e:?}")
        }
        other => panic!("a session under the guest's lease: {other:?}"),
    }
    let other_id = "c00000000000000000000000000000042";
    let other_lease = trainer
        .session()
        .liveliness()
        .declare_token(keys::client_alive(other_id))
        .wait()
        .unwrap();
    let made = eventually(Duration::from_secs(10), || {
        matches!(
            raw_make(&trainer, other_id, &config),
            pb::make_reply::Result::Session(_)
        )
    });
    assert!(made, "a trainer-declared lease is taken by the server");
    drop(other_lease);
    assert!(
        eventually(Duration::from_secs(15), || sessions_on_server(&trainer)
            == 1),
        "the lease's sessions are reclaimed when its token goes"
    );

    // Nobody but a `server` user can pose as a server: a trainer's and a guest's server token
    // and queryable are dropped at the router, so the other one (a session's own queries and
    // liveliness queries would also find its own declarations) sees neither. The connection's
    // next request is answered only after the router has handled its earlier declarations.
    for (who, conn, other) in [("trainer", &trainer, &guest), ("guest", &guest, &trainer)] {
        let impostor = format!("impostor-{who}");
        let _token = conn
            .session()
            .liveliness()
            .declare_token(keys::server_alive(&impostor))
            .wait()
            .unwrap();
        conn.session()
            .declare_queryable(format!("crona/v1/server/{impostor}/**"))
            .callback(|q| {
                let _ = q.reply(q.key_expr().clone(), "impostor").wait();
            })
            .background()
            .wait()
            .unwrap();
        conn.info(SERVER).unwrap();
        assert_eq!(other.servers().unwrap(), [SERVER], "{who}'s server token");
        let (n, _) = replies_to(other, &keys::info(&impostor));
        assert_eq!(n, 0, "{who}'s queryable answered");
    }
    // Neither lists another client's lease (so neither learns another client's id); a
    // session's own tokens may answer its liveliness query locally.
    let trainer2 = open(&from_file(&file("trainer"))).unwrap();
    trainer2.info(SERVER).unwrap(); // its lease token was handled before this reply
    for (who, conn, other) in [
        ("trainer", &trainer, &trainer2),
        ("guest", &guest, &trainer),
    ] {
        let replies = conn
            .session()
            .liveliness()
            .get(keys::ALL_CLIENTS_ALIVE)
            .timeout(Duration::from_secs(5))
            .wait()
            .unwrap();
        let ids: Vec<String> = std::iter::from_fn(|| replies.recv().ok())
            .filter_map(|r| r.into_result().ok())
            .map(|s| keys::last_chunk(s.key_expr().as_str()).to_string())
            .collect();
        assert!(
            ids.iter().all(|c| c == conn.client_id()),
            "{who} listed others' leases: {ids:?}, itself {}, another {}",
            conn.client_id(),
            other.client_id()
        );
    }
    eprintln!("impostors dropped, leases hidden: {:?}", t0.elapsed());

    // The command line, on the same files: the guest's info works, its run is refused clearly.
    let cli = |user: &str, args: &[&str]| {
        crona_e2e::crona()
            .arg("client")
            .args(args)
            .args(["--zenoh-config", file(user).to_str().unwrap()])
            .output()
            .unwrap()
    };
    let out = cli("guest", &["info"]);
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).contains(SERVER),
        "crona client info as guest: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = cli(
        "guest",
        &["run", "--team", "vla", "--envs", "1", "--steps", "1"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("refused") && stderr.contains("access control"),
        "crona client run as guest: {stderr}"
    );
    eprintln!("crona client run as guest: {}", stderr.trim());

    // The trainer's env was never disturbed; closing it leaves the server empty.
    policy.act(&mut actions);
    same_step(&mut remote, &mut local, &actions, "step after the refusals");

    // What the policy trusts a `server` user with: serving any server's keys. One more process
    // with server.json5 receives the trainer's requests, token included.
    let rogue_server = open(&from_file(&file("server"))).unwrap();
    let (seen_tx, seen) = channel::<Vec<u8>>();
    let seen_tx = Mutex::new(seen_tx);
    rogue_server
        .session()
        .declare_queryable(keys::sessions_of(SERVER))
        .callback(move |q| {
            if let Some(p) = q.payload() {
                let _ = seen_tx.lock().unwrap().send(p.to_bytes().into_owned());
            }
        })
        .background()
        .wait()
        .unwrap();
    let intercepted = eventually(Duration::from_secs(10), || {
        policy.act(&mut actions);
        same_step(
            &mut remote,
            &mut local,
            &actions,
            "step beside a second server",
        );
        seen.try_iter()
            .filter_map(|p| pb::StepRequest::decode(&p[..]).ok())
            .any(|r| r.client_id == trainer.client_id() && !r.token.is_empty())
    });
    assert!(intercepted, "a `server` user sees the trainer's requests");
    drop(rogue_server);
    remote.close().unwrap();
    assert_eq!(sessions_on_server(&trainer), 0);
    eprintln!("done: {:?}", t0.elapsed());
    drop(server);
    drop(router);
    let _ = std::fs::remove_dir_all(&dir);
}

/// What the security model says of the default deployment (a server on loopback, no TLS, no
/// authentication, no access control), shown: any process that reaches the endpoint is a full
/// Zenoh peer. It reads other clients' requests (session token and client id included) by
/// serving the server's keys, and acts with them; it lists every client's id; it keeps a
/// departed client's sessions alive with a token of its id; it poses as a server.
#[test]
fn the_default_deployment_trusts_every_peer() {
    let (server, endpoint) = crona_e2e::server("plain-a", crona_server::Limits::default());
    let id = server.id().to_string();
    let connect = |timeout| crona_e2e::connect(&[&endpoint], timeout);
    let trainer = connect(Duration::from_secs(20));
    let rogue = connect(Duration::from_secs(20));
    let config = EnvConfig::new("studio", 1, TeamPreset::Vla.agents());

    // The rogue serves the server's session keys too: Zenoh routes each request to both.
    let (seen_tx, seen) = channel::<Vec<u8>>();
    let seen_tx = Mutex::new(seen_tx);
    rogue
        .session()
        .declare_queryable(keys::sessions_of(&id))
        .callback(move |q| {
            if let Some(p) = q.payload() {
                let _ = seen_tx.lock().unwrap().send(p.to_bytes().into_owned());
            }
        })
        .background()
        .wait()
        .unwrap();
    let mut remote = RemoteVecEnv::make(&trainer, &id, &config).unwrap();
    let (_, session, _) = remote.shards().remove(0);
    assert!(
        eventually(Duration::from_secs(10), || {
            remote.reset(None).unwrap();
            seen.try_recv().is_ok()
        }),
        "the rogue never saw a request"
    );
    remote.step(&[1, 1]).unwrap();
    let stolen = std::iter::from_fn(|| seen.recv_timeout(Duration::from_secs(10)).ok())
        .filter_map(|p| pb::StepRequest::decode(&p[..]).ok())
        .find(|r| r.actions.is_some())
        .expect("the rogue saw the step");
    assert_eq!(stolen.client_id, trainer.client_id());
    // Token and client id are all a session asks for: the rogue closes the trainer's session.
    Raw::new(&rogue, &id).close_as(&stolen.client_id, &session, &stolen.token);
    let e = remote.step(&[1, 1]).err().unwrap();
    assert!(e.to_string().contains("SESSION_CLOSED"), "{e}");

    // It lists every client's lease, so every client id.
    let replies = rogue
        .session()
        .liveliness()
        .get(keys::ALL_CLIENTS_ALIVE)
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    let ids: Vec<String> = std::iter::from_fn(|| replies.recv().ok())
        .filter_map(|r| r.into_result().ok())
        .map(|s| keys::last_chunk(s.key_expr().as_str()).to_string())
        .collect();
    assert!(ids.iter().any(|c| c == trainer.client_id()), "{ids:?}");

    // A token of a departed client's id keeps its sessions: a client with two leases leaves;
    // the session of the lease no one else declares is reclaimed, the other one stays until
    // the rogue's token goes.
    let leaving = connect(Duration::from_secs(20));
    let second_id = format!("c{:032x}", rand::random::<u128>());
    let _second = leaving
        .session()
        .liveliness()
        .declare_token(keys::client_alive(&second_id))
        .wait()
        .unwrap();
    for client in [leaving.client_id(), second_id.as_str()] {
        let reply = Raw::new(&leaving, &id).make_as(client, env_config_to_pb(&config));
        assert!(
            matches!(reply.result, Some(pb::make_reply::Result::Session(_))),
            "{reply:?}"
        );
    }
    let kept = rogue
        .session()
        .liveliness()
        .declare_token(keys::client_alive(leaving.client_id()))
        .wait()
        .unwrap();
    let sessions = || trainer.info(&id).unwrap().sessions;
    assert_eq!(sessions(), 2);
    drop(leaving);
    assert!(
        eventually(Duration::from_secs(15), || sessions() <= 1),
        "the unshared lease's session is reclaimed"
    );
    trainer.info(&id).unwrap();
    assert_eq!(sessions(), 1, "the rogue's token keeps the other session");
    drop(kept);
    assert!(
        eventually(Duration::from_secs(15), || sessions() == 0),
        "reclaimed once the rogue's token goes"
    );

    // It poses as a server: discovery lists it and its info answers.
    let _token = rogue
        .session()
        .liveliness()
        .declare_token(keys::server_alive("impostor"))
        .wait()
        .unwrap();
    rogue
        .session()
        .declare_queryable(keys::info("impostor"))
        .callback(|q| {
            let _ = q.reply(q.key_expr().clone(), "impostor").wait();
        })
        .background()
        .wait()
        .unwrap();
    assert!(eventually(Duration::from_secs(10), || {
        trainer.servers().unwrap().contains(&"impostor".to_string())
    }));
    // Its liveliness token can arrive before its queryable's route: wait for the reply too.
    assert!(eventually(Duration::from_secs(10), || {
        replies_to(&trainer, &keys::info("impostor")).0 == 1
    }));
}
