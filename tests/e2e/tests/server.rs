//! The Zenoh service end to end, in one process: remote envs equal in-process ones bit for
//! bit (one server, and spread over two), every bad request gets its typed error while the
//! server keeps serving, and a vanished client's sessions are reclaimed.
#![allow(clippy::unwrap_used)]

use std::time::Duration;

use crona_client::{ClientError, RemoteVecEnv};
use crona_e2e::{
    Raw, actions, assert_same_batch, connect, connect_to_one, eventually, lockstep, make_code,
    make_error, server, step_code, step_error,
};
use crona_protocol::keys::{self, SessionOp};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{
    SCHEMA_VERSION, env_config_to_pb, envs_within, info_request, make_request, max_step_reply_bytes,
};
use crona_server::Limits;
use crona_sim::env::{EnvConfig, EnvError, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;
use prost::Message;

#[test]
fn remote_env_equals_the_in_process_env_bit_for_bit() {
    let (_server, endpoint) = server("bits", Limits::default());
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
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
    let (mut config, endpoint) = crona_e2e::server_config("shm", Limits::default());
    config.net.shared_memory_mb = Some(8);
    let _server = crona_server::RunningServer::start(config).unwrap();
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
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
        let l = local.step_holding(&actions, &hold).unwrap();
        assert_same_batch(&r, l, &format!("held step {t}"));
    }
    // Client-side checks: a bad batch reaches no server.
    let err = remote.step(&[9; 10]).err().unwrap();
    assert!(matches!(err, EnvError::ActionOutOfRange { .. }), "{err}");
    drop(remote);
    assert!(eventually(Duration::from_secs(5), || a.load() == (0, 0)
        && b.load() == (0, 0)));
}

#[test]
fn compact_batches_refresh_every_started_envs_instruction() {
    // Episodes of at most 3 steps: envs restart over and over, each on steps of its own, and
    // a compact reply carries the instruction rows of exactly those envs. A row the client
    // failed to refresh (or refreshed in the wrong env) differs from the in-process batch.
    let (_server, endpoint) = server("compact", Limits::default());
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
    let mut config = EnvConfig::new("apartment", 9, TeamPreset::Vla.agents());
    config.seed = 11;
    config.horizon = Some(3);
    let mut remote = RemoteVecEnv::make(&conn, &id, &config).unwrap();
    let mut local = SimVecEnv::new(&config).unwrap();
    let finished = lockstep(&mut remote, &mut local, 60);
    assert!(finished >= 9 * 15, "{finished} episodes finished");
    // Held envs start nothing, whatever they did the step before.
    let mut policy = RandomPolicy::new(8);
    let mut actions = vec![0u8; 18];
    for t in 0..30 {
        policy.act(&mut actions);
        let hold: Vec<bool> = (0..9).map(|i| (i + t) % 4 == 0).collect();
        let r = remote.step_holding(&actions, &hold).unwrap().clone();
        let l = local.step_holding(&actions, &hold).unwrap();
        assert_same_batch(&r, l, &format!("held step {t}"));
    }
    // Full batches (a client that does not ask for compact ones): the same batches.
    let mut full = RemoteVecEnv::make_full(&conn, &id, &config).unwrap();
    let mut local = SimVecEnv::new(&config).unwrap();
    assert!(lockstep(&mut full, &mut local, 20) > 0);
}

#[test]
fn only_a_compact_session_leaves_per_episode_rows_out() {
    let (_server, endpoint) = server("raw-compact", Limits::default());
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(30));
    let raw = Raw::new(&conn, &id);
    let config = env_config_to_pb(&EnvConfig::new("studio", 3, TeamPreset::Vla.agents()));
    let session = |reply: pb::MakeReply| match reply.result {
        Some(pb::make_reply::Result::Session(s)) => s,
        other => panic!("expected a session, got {other:?}"),
    };
    let batch = |reply: pb::StepReply| match reply.result {
        Some(pb::step_reply::Result::Batch(b)) => b,
        other => panic!("expected a batch, got {other:?}"),
    };
    let names =
        |b: &pb::Batch| -> Vec<String> { b.observations.iter().map(|t| t.name.clone()).collect() };
    // A make without compact_batches (every client before it existed): full batches.
    let old = session(raw.make(config.clone()));
    let spec = old.spec.as_ref().unwrap();
    assert_eq!(spec.per_episode, ["instruction"]);
    let all: Vec<String> = spec.observations.iter().map(|t| t.name.clone()).collect();
    for reply in [
        raw.reset(&old.session_id, &old.token),
        raw.step(&old.session_id, &old.token, actions(3, 2, 2)),
    ] {
        let b = batch(reply);
        assert_eq!(names(&b), all);
        assert!(b.started.is_none() && b.per_episode.is_empty());
    }
    // A compact session: every env's row after reset, none on a step where no env restarted.
    let request = pb::MakeRequest {
        schema_version: SCHEMA_VERSION,
        client_id: conn.client_id().to_string(),
        config: Some(config),
        compact_batches: true,
        ..Default::default()
    };
    let new = session(raw.send(&keys::make(&id), request.encode_to_vec()));
    let others: Vec<String> = all
        .iter()
        .filter(|n| *n != "instruction")
        .cloned()
        .collect();
    let b = batch(raw.reset(&new.session_id, &new.token));
    assert_eq!(names(&b), others);
    let started = b.started.as_ref().unwrap();
    assert_eq!(started.shape, [3]);
    assert_eq!(&started.data[..], [0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    assert_eq!(b.per_episode.len(), 1);
    assert_eq!(
        (b.per_episode[0].name.as_str(), &b.per_episode[0].shape[..]),
        ("instruction", &[3, 2, 384][..])
    );
    let b = batch(raw.step(&new.session_id, &new.token, actions(3, 2, 2)));
    assert_eq!(names(&b), others);
    assert!(b.started.is_none() && b.per_episode.is_empty());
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
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(30));
    let raw = Raw::new(&conn, &id);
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
            client_id: conn.client_id().into(),
            actions: Some(actions(4, 2, 1)),
            hold: Some(pb::Tensor {
                name: "hold".into(),
                dtype: pb::DType::DtypeU8 as i32,
                shape,
                data: data.into(),
            }),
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
        client_id: conn.client_id().into(),
        actions: Some(actions(4, 2, 1)),
        hold: None,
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
            client_id: conn.client_id().into(),
            env,
            pixels_per_m: Some(16),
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
        client_id: conn.client_id().into(),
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
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(30));
    // A session made and never closed: only the end of the lease can reclaim it.
    let raw = Raw::new(&conn, &id);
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
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(3));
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

/// Every reply to one query on `key` (Zenoh's default consolidation), with the key each came on.
fn replies(conn: &crona_client::Connection, key: &str, payload: Vec<u8>) -> Vec<(String, Vec<u8>)> {
    use zenoh::Wait;
    let replies = conn
        .session()
        .get(key)
        .payload(payload)
        .timeout(Duration::from_secs(30))
        .wait()
        .unwrap();
    let mut out = Vec::new();
    while let Ok(reply) = replies.recv() {
        let sample = reply.result().unwrap();
        out.push((
            sample.key_expr().as_str().to_string(),
            sample.payload().to_bytes().into_owned(),
        ));
    }
    out.sort();
    out
}

fn wire_error<R: Message + Default>(
    bytes: &[u8],
    error: impl Fn(R) -> Option<pb::Error>,
) -> pb::Error {
    error(R::decode(bytes).unwrap()).expect("an error reply")
}

#[test]
fn wildcard_queries_in_a_fabric_of_two_servers_behind_a_router() {
    let router = crona_e2e::free_endpoint();
    let _router = crona_e2e::crona_router(&router);
    let a = crona_e2e::server_behind("fab-a", &router, Limits::default());
    let b = crona_e2e::server_behind("fab-b", &router, Limits::default());
    let conn = crona_e2e::connect_when_up(&router, Duration::from_secs(30));
    assert_eq!(
        conn.wait_for_servers(2, Duration::from_secs(30)).unwrap(),
        ["fab-a", "fab-b"]
    );

    // info on every server: one reply each, on its own key, with the default consolidation.
    let info = info_request().encode_to_vec();
    let got = replies(&conn, keys::ALL_INFO, info);
    let on: Vec<&str> = got.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(on, [keys::info("fab-a"), keys::info("fab-b")]);
    let ids: Vec<String> = conn
        .infos()
        .unwrap()
        .into_iter()
        .map(|i| i.server_id)
        .collect();
    assert_eq!(ids, ["fab-a", "fab-b"]);

    // make on a wildcard: refused by each server, on its own key, and nothing is made.
    let studio = EnvConfig::new("studio", 2, TeamPreset::Vla.agents());
    let make = make_request(conn.client_id(), &studio, None, false).encode_to_vec();
    let make_error = |bytes: &[u8]| make_error(pb::MakeReply::decode(bytes).unwrap());
    let step_error = |bytes: &[u8]| step_error(pb::StepReply::decode(bytes).unwrap());
    for key in ["crona/v1/server/*/make", "crona/v1/server/fab-$*/make"] {
        let got = replies(&conn, key, make.clone());
        let on: Vec<&str> = got.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(on, [keys::make("fab-a"), keys::make("fab-b")], "{key}");
        for (_, bytes) in &got {
            let e = make_error(bytes);
            assert_eq!(e.code, ErrorCode::AmbiguousKey as i32, "{key}: {e:?}");
            assert_eq!(e.details.get("key").map(String::as_str), Some(key));
            assert!(e.message.contains("names one server"), "{}", e.message);
        }
    }
    // `**` also spans `session/{id}`: each server's session queryable refuses it as well, on
    // its own session keys.
    let key = "crona/v1/server/**/make";
    let got = replies(&conn, key, make.clone());
    let on: Vec<&str> = got.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        on,
        [
            keys::make("fab-a"),
            keys::sessions_of("fab-a"),
            keys::make("fab-b"),
            keys::sessions_of("fab-b")
        ]
    );
    for (k, bytes) in &got {
        let e = if k.ends_with("/make") {
            make_error(bytes)
        } else {
            step_error(bytes)
        };
        assert_eq!(e.code, ErrorCode::AmbiguousKey as i32, "{k}: {e:?}");
        assert_eq!(e.details.get("key").map(String::as_str), Some(key));
    }
    // Everything under crona/v1 reaches info, make and the session keys of both servers: info
    // answers (the payload decodes as an InfoRequest), the rest refuse.
    let got = replies(&conn, "crona/v1/**", make.clone());
    assert_eq!(
        got.len(),
        6,
        "{:?}",
        got.iter().map(|g| &g.0).collect::<Vec<_>>()
    );
    assert_eq!(
        (a.load(), b.load()),
        ((0, 0), (0, 0)),
        "no session anywhere"
    );
    for i in conn.infos().unwrap() {
        assert_eq!((i.sessions, i.envs), (0, 0), "{}", i.server_id);
    }

    // Session operations on a wildcard are refused too, and touch no session.
    let raw = Raw::new(&conn, "fab-a");
    let Some(pb::make_reply::Result::Session(s)) = raw
        .make(env_config_to_pb(&EnvConfig::new(
            "studio",
            2,
            TeamPreset::Vla.agents(),
        )))
        .result
    else {
        panic!("make on fab-a")
    };
    assert_eq!((a.load(), b.load()), ((1, 2), (0, 0)));
    let step = pb::StepRequest {
        schema_version: SCHEMA_VERSION,
        token: s.token.clone(),
        client_id: conn.client_id().into(),
        actions: Some(actions(2, 2, 1)),
        hold: None,
    }
    .encode_to_vec();
    let wild = format!("crona/v1/server/*/session/{}/step", s.session_id);
    let got = replies(&conn, &wild, step.clone());
    assert_eq!(got.len(), 2, "one refusal per server");
    for (_, bytes) in &got {
        assert_eq!(step_error(bytes).code, ErrorCode::AmbiguousKey as i32);
    }
    let close = pb::CloseRequest {
        schema_version: SCHEMA_VERSION,
        token: s.token.clone(),
        client_id: conn.client_id().into(),
    }
    .encode_to_vec();
    let got = replies(&conn, "crona/v1/server/fab-a/session/*/close", close);
    assert_eq!(got.len(), 1);
    let e = wire_error(&got[0].1, |r: pb::CloseReply| match r.result {
        Some(pb::close_reply::Result::Error(e)) => Some(e),
        _ => None,
    });
    assert_eq!(e.code, ErrorCode::AmbiguousKey as i32, "{e:?}");
    assert_eq!(a.load(), (1, 2), "the session is still open");
    // The concrete key still works: the session was never stepped (NOT_RESET, not a batch).
    assert_eq!(
        step_code(&raw.step(&s.session_id, &s.token, actions(2, 2, 1))),
        ErrorCode::NotReset
    );
}

#[test]
fn a_session_whose_replies_would_not_fit_is_refused_at_make() {
    let limit = 1usize << 20;
    let limits = Limits {
        max_reply_bytes: limit,
        ..Limits::default()
    };
    let (server, endpoint) = server("reply-cap", limits);
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
    let info = conn.info(&id).unwrap();
    assert_eq!(info.limits.unwrap().max_reply_bytes, limit as u64);
    let raw = Raw::new(&conn, &id);
    // CRONA's team hears: ~14 KB of spectrogram per env, twice (current and final rows).
    let mut config = EnvConfig::new("studio", 64, TeamPreset::Crona.agents());
    config.horizon = Some(1);
    let needed = max_step_reply_bytes(&config, false);
    assert!(needed > limit as u64);
    let r = raw.make(env_config_to_pb(&config));
    let Some(pb::make_reply::Result::Error(e)) = &r.result else {
        panic!("expected LIMIT_EXCEEDED, got {r:?}")
    };
    assert_eq!(e.code, ErrorCode::LimitExceeded as i32, "{e:?}");
    let detail = |k: &str| e.details.get(k).cloned().unwrap_or_default();
    assert_eq!(detail("limit"), "max_reply_bytes");
    assert_eq!(detail("allowed"), limit.to_string());
    assert_eq!(detail("requested"), needed.to_string());
    let fit = envs_within(&config, false, limit as u64);
    assert!((1..64).contains(&fit), "{fit}");
    assert!(
        e.message.contains(&format!("at most {fit} envs")),
        "{}",
        e.message
    );
    assert_eq!(server.load(), (0, 0), "nothing was made");

    // As many envs as fit: every reply is answered, and the largest (every env finishing, as
    // horizon 1 makes each step) comes within one env's rows of the limit.
    config.num_envs = fit;
    let Some(pb::make_reply::Result::Session(s)) = raw.make(env_config_to_pb(&config)).result
    else {
        panic!("make of {fit} envs")
    };
    let reset = raw.reset(&s.session_id, &s.token);
    assert!(matches!(
        reset.result,
        Some(pb::step_reply::Result::Batch(_))
    ));
    assert!(reset.encoded_len() <= limit);
    let a = config.agents.len() as u32;
    let step = raw.step(&s.session_id, &s.token, actions(fit as u32, a, 1));
    let Some(pb::step_reply::Result::Batch(b)) = &step.result else {
        panic!("{step:?}")
    };
    assert_eq!(
        b.finals.as_ref().unwrap().envs.as_ref().unwrap().shape,
        [fit as u32]
    );
    let len = step.encoded_len() as u64;
    let mut more = config.clone();
    more.num_envs = fit + 1;
    let per_env = max_step_reply_bytes(&more, false) - max_step_reply_bytes(&config, false);
    assert!(
        len <= limit as u64 && len + per_env > limit as u64,
        "{len} of {limit}"
    );

    // The case, within every other default limit: Studio, two depth agents at 256 px,
    // 2048 envs (2 GiB a step) is refused under the default max_reply_bytes, and nothing is
    // built (refused in well under the time building it would take).
    let (server, endpoint) = crona_e2e::server("reply-default", Limits::default());
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
    let raw = Raw::new(&conn, &id);
    let mut big = EnvConfig::new(
        "studio",
        2048,
        crona_sim::sensors::parse_team("depth,depth").unwrap(),
    );
    big.depth.resolution = 256;
    let needed = max_step_reply_bytes(&big, false);
    assert!(needed > 1 << 30, "over Zenoh's 1 GiB");
    let start = std::time::Instant::now();
    let r = raw.make(env_config_to_pb(&big));
    let Some(pb::make_reply::Result::Error(e)) = &r.result else {
        panic!("expected LIMIT_EXCEEDED, got {r:?}")
    };
    assert_eq!(e.code, ErrorCode::LimitExceeded as i32, "{e:?}");
    assert_eq!(e.details["requested"], needed.to_string());
    assert_eq!(
        e.details["allowed"],
        Limits::default().max_reply_bytes.to_string()
    );
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(server.load(), (0, 0));
}

#[test]
fn max_reply_bytes_must_fit_the_transport() {
    use crona_server::{RunningServer, ServerError};
    let start = |reply: usize, config_file: Option<std::path::PathBuf>| {
        let (mut config, _) = crona_e2e::server_config("reply-limits", Limits::default());
        config.limits.max_reply_bytes = reply;
        config.net.config_file = config_file;
        RunningServer::start(config)
    };
    // Zenoh's receivers drop messages over 1 GiB: a limit at it leaves no room for framing.
    let err = start(1 << 30, None).err().unwrap();
    assert!(matches!(err, ServerError::ReplyLimit { .. }), "{err}");
    assert!(
        err.to_string().contains("max_message_size (1073741824"),
        "{err}"
    );
    let err = start(1000, None).err().unwrap();
    assert!(matches!(err, ServerError::ReplyLimit { .. }), "{err}");
    // A transport that allows 2 GiB messages allows a 1.5 GiB limit.
    let dir = std::env::temp_dir().join(format!("crona-reply-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("zenoh.json5");
    std::fs::write(
        &file,
        "{transport: {link: {rx: {max_message_size: 2147483648}}}}",
    )
    .unwrap();
    let server = start(3 << 29, Some(file.clone())).unwrap();
    drop(server);
    let err = start(2 << 30, Some(file)).err().unwrap();
    assert!(err.to_string().contains("2147483648"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn session_operations_come_only_from_the_lease_that_made_the_session() {
    let (server, endpoint) = server("owners", Limits::default());
    let victim = connect(&[&endpoint], Duration::from_secs(30));
    let attacker = connect(&[&endpoint], Duration::from_secs(30));
    let id = victim
        .wait_for_servers(1, Duration::from_secs(10))
        .unwrap()
        .remove(0);
    let mine = Raw::new(&victim, &id);
    let theirs = Raw::new(&attacker, &id);
    let Some(pb::make_reply::Result::Session(s)) = mine
        .make(env_config_to_pb(&EnvConfig::new(
            "studio",
            2,
            TeamPreset::Vla.agents(),
        )))
        .result
    else {
        panic!("make")
    };
    let (sid, token) = (s.session_id.as_str(), s.token.as_str());
    assert!(matches!(
        mine.reset(sid, token).result,
        Some(pb::step_reply::Result::Batch(_))
    ));
    let not_owner = |r: &pb::StepReply, client: &str| {
        let Some(pb::step_reply::Result::Error(e)) = &r.result else {
            panic!("expected NOT_OWNER, got a batch")
        };
        assert_eq!(e.code, ErrorCode::NotOwner as i32, "{e:?}");
        assert_eq!(e.details["client_id"], client);
        assert!(e.message.contains("client_id"), "{}", e.message);
        assert!(
            !e.message.contains(victim.client_id()),
            "the owner's id is not given away: {}",
            e.message
        );
    };
    // A stolen token with the thief's own id, or with none, does not work.
    let me = attacker.client_id();
    not_owner(&theirs.step(sid, token, actions(2, 2, 1)), me);
    not_owner(&theirs.step_as("", sid, token, actions(2, 2, 1)), "");
    not_owner(&theirs.reset(sid, token), me);
    let render = pb::RenderRequest {
        schema_version: SCHEMA_VERSION,
        token: token.into(),
        client_id: me.into(),
        env: 0,
        pixels_per_m: Some(16),
    };
    let r: pb::RenderReply = theirs.send(
        &keys::session(&id, sid, SessionOp::Render),
        render.encode_to_vec(),
    );
    assert!(
        matches!(r.result, Some(pb::render_reply::Result::Error(ref e)) if e.code == ErrorCode::NotOwner as i32),
        "{r:?}"
    );
    let close = pb::CloseRequest {
        schema_version: SCHEMA_VERSION,
        token: token.into(),
        client_id: me.into(),
    };
    let r: pb::CloseReply = theirs.send(
        &keys::session(&id, sid, SessionOp::Close),
        close.encode_to_vec(),
    );
    assert!(
        matches!(r.result, Some(pb::close_reply::Result::Error(ref e)) if e.code == ErrorCode::NotOwner as i32),
        "{r:?}"
    );
    assert_eq!(server.load(), (1, 2), "the session survives");
    // Unknown session and wrong token come first, whoever asks.
    assert_eq!(
        step_code(&theirs.step("s-nope", token, actions(2, 2, 1))),
        ErrorCode::UnknownSession
    );
    assert_eq!(
        step_code(&theirs.step(sid, "wrong", actions(2, 2, 1))),
        ErrorCode::WrongToken
    );
    // The owner goes on.
    assert!(matches!(
        mine.step(sid, token, actions(2, 2, 1)).result,
        Some(pb::step_reply::Result::Batch(_))
    ));
    // The residual: token and owner id together are a bearer capability, from any connection.
    assert!(matches!(
        theirs
            .step_as(victim.client_id(), sid, token, actions(2, 2, 1))
            .result,
        Some(pb::step_reply::Result::Batch(_))
    ));
}

#[test]
fn crona_serve_takes_max_reply_bytes_and_reports_it() {
    use std::io::Read;
    let endpoint = crona_e2e::free_endpoint();
    let _serve = crona_e2e::crona_process(&[
        "serve",
        "--no-store",
        "--listen",
        &endpoint,
        "--id",
        "reply-flag",
        "--max-reply-bytes",
        "1048576",
    ]);
    let conn = crona_e2e::connect_when_up(&endpoint, Duration::from_secs(30));
    let id = conn
        .wait_for_servers(1, Duration::from_secs(30))
        .unwrap()
        .remove(0);
    assert_eq!(
        conn.info(&id).unwrap().limits.unwrap().max_reply_bytes,
        1 << 20
    );
    let err = RemoteVecEnv::make(
        &conn,
        &id,
        &EnvConfig::new("studio", 64, TeamPreset::Crona.agents()),
    )
    .err()
    .unwrap();
    assert_eq!(
        err.wire().map(|w| w.code),
        Some(ErrorCode::LimitExceeded),
        "{err}"
    );
    assert!(err.to_string().contains("max_reply_bytes 1048576"), "{err}");
    // Over what the transport carries: the server does not start, and says what to change.
    let mut over = crona_e2e::crona_process(&[
        "serve",
        "--no-store",
        "--listen",
        &crona_e2e::free_endpoint(),
        "--max-reply-bytes",
        "1073741824",
    ]);
    let status = over.0.wait().unwrap();
    assert!(!status.success());
    let mut text = String::new();
    over.0
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    assert!(text.contains("max_message_size"), "{text}");
}
