//! The Zenoh service end to end, in one process: remote envs equal in-process ones bit for
//! bit (one server, and spread over two), every bad request gets its typed error while the
//! server keeps serving, and a vanished client's sessions are reclaimed.
#![allow(clippy::unwrap_used)]

mod common;

use std::time::Duration;

use common::{assert_same_batch, connect, eventually, server};
use crona_client::{ClientError, RemoteVecEnv};
use crona_protocol::keys::{self, SessionOp};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{SCHEMA_VERSION, env_config_to_pb};
use crona_server::server::Limits;
use crona_sim::env::{EnvConfig, EnvError, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;
use prost::Message;

/// Steps a remote and an in-process env with the same actions; returns finished episodes.
fn lockstep(remote: &mut dyn VecEnv, local: &mut dyn VecEnv, steps: usize) -> usize {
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
    // Reseeding restarts both the same way.
    let r = remote.reset(Some(5)).unwrap().clone();
    assert_same_batch(&r, local.reset(Some(5)).unwrap(), "reseeded reset");
    finished
}

#[test]
fn remote_env_equals_the_in_process_env_bit_for_bit() {
    let (_server, endpoint) = server("bits", Limits::default());
    let conn = connect(&[&endpoint], Duration::from_secs(60));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    assert_eq!(id, "bits");
    // CRONA's team: audio, depth, pose and instructions all cross the wire; with the state group.
    let mut config = EnvConfig::new("studio", 4, TeamPreset::Crona.agents());
    config.seed = 7;
    config.state = true;
    let mut remote = RemoteVecEnv::make(&conn, &id, &config).unwrap();
    let mut local = SimVecEnv::new(&config).unwrap();
    assert_eq!(remote.spec(), local.spec());
    let finished = lockstep(&mut remote, &mut local, 160);
    assert!(finished >= 4, "whole episodes ran ({finished} finished)");
    let png = remote.render(1, Some(32)).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
}

#[test]
fn replies_through_shared_memory_equal_the_in_process_env_bit_for_bit() {
    // Replies of 3 KB and more go through the server's pool where this process may lock it
    // (else over the socket, as Zenoh falls back): either way, the same bytes.
    let (mut config, endpoint) = common::server_config("shm", Limits::default());
    config.net.shared_memory_mb = Some(8);
    let _server = crona_server::server::RunningServer::start(config).unwrap();
    let conn = connect(&[&endpoint], Duration::from_secs(60));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    let mut config = EnvConfig::new("studio", 8, TeamPreset::Crona.agents());
    config.seed = 3;
    let mut remote = RemoteVecEnv::make(&conn, &id, &config).unwrap();
    let mut local = SimVecEnv::new(&config).unwrap();
    lockstep(&mut remote, &mut local, 60);
}

#[test]
fn envs_spread_over_two_servers_equal_one_in_process_env() {
    let (a, ea) = server("spread-a", Limits::default());
    let (b, eb) = server("spread-b", Limits::default());
    let conn = connect(&[&ea, &eb], Duration::from_secs(60));
    let servers = conn.wait_for_servers(2, Duration::from_secs(10)).unwrap();
    assert_eq!(servers, ["spread-a", "spread-b"]);
    let mut config = EnvConfig::new("apartment", 5, TeamPreset::Vla.agents());
    config.seed = 3;
    config.state = true;
    let mut remote = RemoteVecEnv::make_spread(&conn, &servers, &config).unwrap();
    let shards: Vec<usize> = remote.shards().iter().map(|s| s.2).collect();
    assert_eq!(shards, [3, 2]);
    assert_eq!((a.load(), b.load()), ((1, 3), (1, 2)));
    let mut local = SimVecEnv::new(&config).unwrap();
    let finished = lockstep(&mut remote, &mut local, 200);
    assert!(finished > 0);
    // Holding envs on both shards (the flags split at the shard boundary as the envs do).
    let mut policy = RandomPolicy::new(5);
    let mut actions = vec![0u8; 10];
    for t in 0..20 {
        policy.act(&mut actions);
        let hold: Vec<bool> = (0..5).map(|i| (i + t) % 3 == 0).collect();
        let r = remote.step_holding(&actions, &hold).unwrap().clone();
        let l = local.step_holding(&actions, &hold, None).unwrap();
        assert_same_batch(&r, l, &format!("held step {t}"));
    }
    // Client-side checks: a bad batch reaches no server.
    let err = remote.step(&[9; 10]).err().unwrap();
    assert!(matches!(err, EnvError::ActionOutOfRange { .. }), "{err}");
    drop(remote);
    assert!(eventually(Duration::from_secs(5), || a.load() == (0, 0)
        && b.load() == (0, 0)));
}

struct Raw {
    conn: std::sync::Arc<crona_client::Connection>,
    server: String,
}

impl Raw {
    fn send<R: Message + Default>(&self, key: &str, payload: Vec<u8>) -> R {
        let bytes = self
            .conn
            .request_raw(&self.server, key, payload, "raw", Duration::from_secs(30))
            .unwrap();
        R::decode(bytes).unwrap()
    }

    fn make(&self, config: pb::EnvConfig) -> pb::MakeReply {
        self.make_as(self.conn.client_id(), config)
    }

    fn make_as(&self, client: &str, config: pb::EnvConfig) -> pb::MakeReply {
        let request = pb::MakeRequest {
            schema_version: SCHEMA_VERSION,
            client_id: client.to_string(),
            config: Some(config),
            eval: None,
            ..Default::default()
        };
        self.send(&keys::make(&self.server), request.encode_to_vec())
    }

    fn step(&self, session: &str, token: &str, actions: pb::Tensor) -> pb::StepReply {
        let request = pb::StepRequest {
            schema_version: SCHEMA_VERSION,
            token: token.to_string(),
            actions: Some(actions),
            hold: None,
            ..Default::default()
        };
        self.send(
            &keys::session(&self.server, session, SessionOp::Step),
            request.encode_to_vec(),
        )
    }

    fn reset(&self, session: &str, token: &str) -> pb::StepReply {
        let request = pb::ResetRequest {
            schema_version: SCHEMA_VERSION,
            token: token.to_string(),
            seed: None,
            ..Default::default()
        };
        self.send(
            &keys::session(&self.server, session, SessionOp::Reset),
            request.encode_to_vec(),
        )
    }
}

fn make_code(r: &pb::MakeReply) -> ErrorCode {
    match &r.result {
        Some(pb::make_reply::Result::Error(e)) => {
            assert!(!e.message.is_empty());
            ErrorCode::try_from(e.code).unwrap()
        }
        other => panic!("expected an error, got {other:?}"),
    }
}

fn step_code(r: &pb::StepReply) -> ErrorCode {
    match &r.result {
        Some(pb::step_reply::Result::Error(e)) => {
            assert!(!e.message.is_empty());
            ErrorCode::try_from(e.code).unwrap()
        }
        Some(pb::step_reply::Result::Batch(_)) => panic!("expected an error, got a batch"),
        None => panic!("empty reply"),
    }
}

fn actions(n: u32, a: u32, value: u8) -> pb::Tensor {
    pb::Tensor {
        name: "actions".into(),
        dtype: pb::DType::DtypeU8 as i32,
        shape: vec![n, a],
        data: vec![value; (n * a) as usize].into(),
    }
}

#[test]
fn every_bad_request_gets_a_typed_error_and_the_server_keeps_serving() {
    let limits = Limits {
        max_sessions: 3,
        max_envs_per_session: 8,
        max_total_envs: 12,
        max_payload_bytes: 4096,
        ..Limits::default()
    };
    let (server, endpoint) = server("errors", limits);
    let conn = connect(&[&endpoint], Duration::from_secs(30));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    let raw = Raw {
        conn: conn.clone(),
        server: id.clone(),
    };
    let config = |scene: &str, n: u32, team: &str| {
        let mut c = env_config_to_pb(&EnvConfig::new(scene, n as usize, TeamPreset::Vla.agents()));
        c.team = team.to_string();
        c
    };

    // make: names, limits, lease, version, bytes.
    assert_eq!(
        make_code(&raw.make(config("mars", 2, "vla"))),
        ErrorCode::UnknownScene
    );
    assert_eq!(
        make_code(&raw.make(config("studio", 2, "quartet"))),
        ErrorCode::UnknownTeam
    );
    assert_eq!(
        make_code(&raw.make(config("studio", 2, "depth+smell,pose"))),
        ErrorCode::UnknownSensor
    );
    assert_eq!(
        make_code(&raw.make(config("studio", 9, "vla"))),
        ErrorCode::LimitExceeded
    );
    assert_eq!(
        make_code(&raw.make(config("studio", 0, "vla"))),
        ErrorCode::InvalidArgument
    );
    assert_eq!(
        make_code(&raw.make_as("nobody", config("studio", 2, "vla"))),
        ErrorCode::NoLease
    );
    let old = pb::MakeRequest {
        schema_version: 2,
        client_id: conn.client_id().into(),
        config: Some(config("studio", 2, "vla")),
        eval: None,
        ..Default::default()
    };
    let r: pb::MakeReply = raw.send(&keys::make(&id), old.encode_to_vec());
    assert_eq!(make_code(&r), ErrorCode::UnsupportedVersion);
    let r: pb::MakeReply = raw.send(&keys::make(&id), vec![0xff, 0xff, 0xff, 0x0f]);
    assert_eq!(make_code(&r), ErrorCode::MalformedRequest);
    let r: pb::MakeReply = raw.send(&keys::make(&id), vec![0u8; 5000]);
    assert_eq!(make_code(&r), ErrorCode::PayloadTooLarge);
    let r: pb::InfoReply = raw.send(
        &keys::info(&id),
        pb::InfoRequest { schema_version: 0 }.encode_to_vec(),
    );
    assert!(
        matches!(r.result, Some(pb::info_reply::Result::Error(ref e)) if e.code == ErrorCode::UnsupportedVersion as i32)
    );

    // A good session, and what may go wrong on it.
    let Some(pb::make_reply::Result::Session(s)) = raw.make(config("studio", 4, "vla")).result
    else {
        panic!("make failed")
    };
    let (sid, token) = (s.session_id.as_str(), s.token.as_str());
    assert_eq!(
        step_code(&raw.step(sid, token, actions(4, 2, 1))),
        ErrorCode::NotReset
    );
    assert!(matches!(
        raw.reset(sid, token).result,
        Some(pb::step_reply::Result::Batch(_))
    ));
    assert_eq!(
        step_code(&raw.step("s-nope", token, actions(4, 2, 1))),
        ErrorCode::UnknownSession
    );
    assert_eq!(
        step_code(&raw.step(sid, "wrong", actions(4, 2, 1))),
        ErrorCode::WrongToken
    );
    assert_eq!(
        step_code(&raw.step(sid, token, actions(4, 2, 7))),
        ErrorCode::ActionOutOfRange
    );
    assert_eq!(
        step_code(&raw.step(sid, token, actions(8, 1, 1))),
        ErrorCode::ActionShape
    );
    let mut f32_actions = actions(4, 2, 1);
    f32_actions.dtype = pb::DType::DtypeF32 as i32;
    assert_eq!(
        step_code(&raw.step(sid, token, f32_actions)),
        ErrorCode::ActionShape
    );
    let mut short = actions(4, 2, 1);
    short.data = vec![1u8; 3].into();
    assert_eq!(
        step_code(&raw.step(sid, token, short)),
        ErrorCode::ActionShape
    );
    let r: pb::StepReply = raw.send(&keys::session(&id, sid, SessionOp::Step), vec![0x0a, 0xff]);
    assert_eq!(step_code(&r), ErrorCode::MalformedRequest);
    for (shape, data) in [(vec![3u32], vec![0u8; 3]), (vec![4], vec![0, 1, 2, 0])] {
        let request = pb::StepRequest {
            schema_version: SCHEMA_VERSION,
            token: token.into(),
            actions: Some(actions(4, 2, 1)),
            hold: Some(pb::Tensor {
                name: "hold".into(),
                dtype: pb::DType::DtypeU8 as i32,
                shape,
                data: data.into(),
            }),
            ..Default::default()
        };
        let r: pb::StepReply = raw.send(
            &keys::session(&id, sid, SessionOp::Step),
            request.encode_to_vec(),
        );
        assert_eq!(step_code(&r), ErrorCode::ActionShape);
    }
    let big = pb::StepRequest {
        schema_version: SCHEMA_VERSION,
        token: token.into(),
        actions: Some(actions(4, 2, 1)),
        hold: None,
        ..Default::default()
    };
    let mut big = big.encode_to_vec();
    big.resize(5000, 0);
    let r: pb::StepReply = raw.send(&keys::session(&id, sid, SessionOp::Step), big);
    assert_eq!(step_code(&r), ErrorCode::PayloadTooLarge);
    let r: pb::StepReply = raw.send(
        &format!("crona/v1/server/{id}/session/{sid}/jump"),
        Vec::new(),
    );
    assert_eq!(step_code(&r), ErrorCode::InvalidArgument);
    // Render: a PNG, and a bad env index.
    let render = |env: u32| -> pb::RenderReply {
        let r = pb::RenderRequest {
            schema_version: SCHEMA_VERSION,
            token: token.into(),
            env,
            pixels_per_m: Some(16),
            ..Default::default()
        };
        raw.send(
            &keys::session(&id, sid, SessionOp::Render),
            r.encode_to_vec(),
        )
    };
    assert!(
        matches!(render(3).result, Some(pb::render_reply::Result::Image(ref i)) if i.png.starts_with(b"\x89PNG") && i.width > 0)
    );
    assert!(
        matches!(render(4).result, Some(pb::render_reply::Result::Error(ref e)) if e.code == ErrorCode::InvalidArgument as i32)
    );
    // The session still steps after all that.
    assert!(matches!(
        raw.step(sid, token, actions(4, 2, 1)).result,
        Some(pb::step_reply::Result::Batch(_))
    ));

    // Limits over sessions: 4 + 8 = 12 envs is the total; a third session of 1 is over it.
    let Some(pb::make_reply::Result::Session(_s2)) = raw.make(config("studio", 8, "vla")).result
    else {
        panic!("second make failed")
    };
    assert_eq!(
        make_code(&raw.make(config("studio", 1, "vla"))),
        ErrorCode::LimitExceeded
    );
    assert_eq!(server.load(), (2, 12));

    // Close, then the session is closed, not unknown.
    let close = pb::CloseRequest {
        schema_version: SCHEMA_VERSION,
        token: token.into(),
        ..Default::default()
    };
    let r: pb::CloseReply = raw.send(
        &keys::session(&id, sid, SessionOp::Close),
        close.encode_to_vec(),
    );
    assert!(matches!(
        r.result,
        Some(pb::close_reply::Result::Closed(pb::Closed { envs: 4 }))
    ));
    assert_eq!(
        step_code(&raw.step(sid, token, actions(4, 2, 1))),
        ErrorCode::SessionClosed
    );
    assert_eq!(server.load(), (1, 8));

    // Info reports it all, and the client API surfaces typed errors.
    let info = conn.info(&id).unwrap();
    assert_eq!((info.sessions, info.envs), (1, 8));
    assert_eq!(info.limits.unwrap().max_envs_per_session, 8);
    assert_eq!(info.scenes.len(), 5);
    let err = RemoteVecEnv::make(
        &conn,
        &id,
        &EnvConfig::new("studio", 100, TeamPreset::Vla.agents()),
    )
    .err()
    .unwrap();
    assert_eq!(
        err.wire().map(|w| w.code),
        Some(ErrorCode::LimitExceeded),
        "{err}"
    );
    assert!(err.to_string().contains("max_envs_per_session"), "{err}");
}

#[test]
fn a_vanished_clients_sessions_are_reclaimed() {
    let (server, endpoint) = server("leases", Limits::default());
    let conn = connect(&[&endpoint], Duration::from_secs(30));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    // A session made and never closed: only the end of the lease can reclaim it.
    let raw = Raw {
        conn: conn.clone(),
        server: id,
    };
    let made = raw.make(env_config_to_pb(&EnvConfig::new(
        "studio",
        3,
        TeamPreset::Vla.agents(),
    )));
    assert!(matches!(
        made.result,
        Some(pb::make_reply::Result::Session(_))
    ));
    assert_eq!(server.load(), (1, 3));
    drop(raw);
    drop(conn);
    assert!(
        eventually(Duration::from_secs(10), || server.load() == (0, 0)),
        "sessions reclaimed after the lease ended: {:?}",
        server.load()
    );
}

#[test]
fn a_stopped_server_is_a_typed_error_within_the_timeout() {
    let (mut server, endpoint) = server("gone", Limits::default());
    let conn = connect(&[&endpoint], Duration::from_secs(3));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    let mut env = RemoteVecEnv::make(
        &conn,
        &id,
        &EnvConfig::new("studio", 2, TeamPreset::Vla.agents()),
    )
    .unwrap();
    env.reset(None).unwrap();
    server.stop();
    let start = std::time::Instant::now();
    let err = env.step(&[1; 4]).err().unwrap();
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "within the 3 s timeout (+ margin)"
    );
    let EnvError::Backend(inner) = &err else {
        panic!("{err}")
    };
    let inner = inner.downcast_ref::<ClientError>().unwrap();
    assert!(
        matches!(
            inner,
            ClientError::ServerLost { .. } | ClientError::Timeout { .. }
        ),
        "{inner}"
    );
}
