//! The real server under fuzzed requests: a few thousand mutated payloads on each key kind
//! (info, make — ordinary and evaluation — and a session's reset, step, close and render),
//! made from valid requests that
//! carry the session's real token and its owner's client id, by crona-protocol's seeded
//! structure-aware mutator (`server/protocol/tests/fuzzing/mutate.rs`). Every query must get
//! exactly one reply, and that reply must decode as the key's reply type with a result; the
//! server must serve a valid step afterwards.
//!
//! `CRONA_FUZZ_SERVER_INPUTS` (per key kind, default 3000) and `CRONA_FUZZ_SEED` change the
//! run; a failure prints the seed, the key, the input's index and its hex.
#![allow(clippy::unwrap_used)]

#[path = "../../../server/protocol/tests/fuzzing/mutate.rs"]
mod mutate;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use crona_protocol::keys::{self, SessionOp};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{SCHEMA_VERSION, env_config_to_pb};
use crona_server::Limits;
use crona_sim::env::{EnvConfig, EpisodeOrder};
use crona_sim::sensors::TeamPreset;
use crona_sim::task::Split;
use mutate::{Donor, Rng, hex, input_seed, mutate};
use prost::Message;
use zenoh::Wait;

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// What a reply's payload decodes to: `Ok(outcome)` (`ok` or an error code), or why it is not
/// a reply of the key's type.
fn reply_outcome(op: Option<SessionOp>, is_make: bool, payload: &[u8]) -> Result<String, String> {
    fn code(e: &pb::Error) -> String {
        ErrorCode::try_from(e.code)
            .map(|c| c.as_str_name().to_string())
            .unwrap_or_else(|_| format!("code {}", e.code))
    }
    let bad = |e: prost::DecodeError| format!("the reply does not decode: {e}");
    let outcome = match (op, is_make) {
        (None, false) => match pb::InfoReply::decode(payload).map_err(bad)?.result {
            Some(pb::info_reply::Result::Info(_)) => "ok".to_string(),
            Some(pb::info_reply::Result::Error(e)) => code(&e),
            None => return Err("an InfoReply without a result".into()),
        },
        (None, true) => match pb::MakeReply::decode(payload).map_err(bad)?.result {
            Some(pb::make_reply::Result::Session(_)) => "ok".to_string(),
            Some(pb::make_reply::Result::Error(e)) => code(&e),
            None => return Err("a MakeReply without a result".into()),
        },
        (Some(SessionOp::Reset | SessionOp::Step), _) => {
            match pb::StepReply::decode(payload).map_err(bad)?.result {
                Some(pb::step_reply::Result::Batch(_)) => "ok".to_string(),
                Some(pb::step_reply::Result::Error(e)) => code(&e),
                None => return Err("a StepReply without a result".into()),
            }
        }
        (Some(SessionOp::Close), _) => match pb::CloseReply::decode(payload).map_err(bad)?.result {
            Some(pb::close_reply::Result::Closed(_)) => "ok".to_string(),
            Some(pb::close_reply::Result::Error(e)) => code(&e),
            None => return Err("a CloseReply without a result".into()),
        },
        (Some(SessionOp::Render), _) => {
            match pb::RenderReply::decode(payload).map_err(bad)?.result {
                Some(pb::render_reply::Result::Image(_)) => "ok".to_string(),
                Some(pb::render_reply::Result::Error(e)) => code(&e),
                None => return Err("a RenderReply without a result".into()),
            }
        }
    };
    Ok(outcome)
}

fn actions(n: u32, a: u32) -> pb::Tensor {
    pb::Tensor {
        name: "actions".into(),
        dtype: pb::DType::DtypeU8 as i32,
        shape: vec![n, a],
        data: (0..n * a)
            .map(|i| (i % 4) as u8)
            .collect::<Vec<u8>>()
            .into(),
    }
}

#[test]
fn mutated_requests_each_get_one_reply_of_their_type_and_the_server_keeps_serving() {
    let inputs = env_u64("CRONA_FUZZ_SERVER_INPUTS", 3000);
    let seed = env_u64("CRONA_FUZZ_SEED", 1);
    // Small limits: a mutated make that succeeds builds a small env, never a big one.
    let limits = Limits {
        max_sessions: 32,
        max_envs_per_session: 4,
        max_total_envs: 64,
        ..Limits::default()
    };
    let (server, endpoint) = crona_e2e::server("fuzz", limits);
    let (conn, id) = crona_e2e::connect_to_one(&endpoint, Duration::from_secs(30));
    let client = conn.client_id().to_string();
    let config = EnvConfig::new("studio", 2, TeamPreset::Vla.agents());
    let make = pb::MakeRequest {
        schema_version: SCHEMA_VERSION,
        client_id: client.clone(),
        config: Some(env_config_to_pb(&config)),
        ..Default::default()
    };
    let new_session = || {
        let bytes = conn
            .request_raw(
                &id,
                &keys::make(&id),
                make.encode_to_vec(),
                "make",
                Duration::from_secs(60),
            )
            .unwrap();
        match pb::MakeReply::decode(bytes).unwrap().result {
            Some(pb::make_reply::Result::Session(s)) => (s.session_id, s.token),
            other => panic!("make: {other:?}"),
        }
    };
    // One session for reset, step and render; others for close: a valid close ends one, and
    // the next inputs go to a new one (their seed carrying its token).
    let (session, token) = new_session();
    let close_seed = |(closing, token): (String, String)| {
        (
            keys::session(&id, &closing, SessionOp::Close),
            pb::CloseRequest {
                schema_version: SCHEMA_VERSION,
                token,
                client_id: client.clone(),
            }
            .encode_to_vec(),
        )
    };
    let (close_key, close_request) = close_seed(new_session());
    let step = pb::StepRequest {
        schema_version: SCHEMA_VERSION,
        token: token.clone(),
        client_id: client.clone(),
        actions: Some(actions(2, 2)),
        hold: Some(pb::Tensor {
            name: "hold".into(),
            dtype: pb::DType::DtypeU8 as i32,
            shape: vec![2],
            data: vec![0u8, 1].into(),
        }),
    };
    let kinds: Vec<(&str, String, Option<SessionOp>, Vec<u8>)> = vec![
        (
            "info",
            keys::info(&id),
            None,
            pb::InfoRequest {
                schema_version: SCHEMA_VERSION,
            }
            .encode_to_vec(),
        ),
        (
            "reset",
            keys::session(&id, &session, SessionOp::Reset),
            Some(SessionOp::Reset),
            pb::ResetRequest {
                schema_version: SCHEMA_VERSION,
                token: token.clone(),
                client_id: client.clone(),
                seed: Some(3),
            }
            .encode_to_vec(),
        ),
        (
            "step",
            keys::session(&id, &session, SessionOp::Step),
            Some(SessionOp::Step),
            step.encode_to_vec(),
        ),
        (
            "render",
            keys::session(&id, &session, SessionOp::Render),
            Some(SessionOp::Render),
            pb::RenderRequest {
                schema_version: SCHEMA_VERSION,
                token: token.clone(),
                client_id: client.clone(),
                env: 1,
                pixels_per_m: Some(8),
            }
            .encode_to_vec(),
        ),
        ("close", close_key, Some(SessionOp::Close), close_request),
        // Sessions that mutated makes open are closed at once (below).
        ("make", keys::make(&id), None, {
            let mut m = make.clone();
            m.config.as_mut().unwrap().num_envs = 1;
            m.encode_to_vec()
        }),
        // An evaluation session (the service checks its EvalRequest and its config).
        ("make_eval", keys::make(&id), None, {
            let mut c = EnvConfig::new("studio", 1, TeamPreset::Vla.agents());
            c.split = Split::Val;
            c.order = EpisodeOrder::Sequential;
            let mut m = make.clone();
            m.config = Some(env_config_to_pb(&c));
            m.eval = Some(pb::EvalRequest {
                method: "fuzz-1.0".into(),
                training_seed: Some(1),
                policy_mode: pb::PolicyMode::Sampled as i32,
                checkpoint: "runs/fuzz.pt".into(),
                checkpoint_hash: "ab12".into(),
                config_json: "{\"lr\": 0.001}".into(),
                source: "fuzz_server".into(),
            });
            m.encode_to_vec()
        }),
    ];
    // Reset first, so that steps find a reset session.
    let reset = kinds[1].clone();
    let bytes = conn
        .request_raw(
            &id,
            &reset.1,
            reset.3.clone(),
            "reset",
            Duration::from_secs(30),
        )
        .unwrap();
    assert_eq!(reply_outcome(reset.2, false, &bytes).unwrap(), "ok");
    let seeds: Vec<Vec<u8>> = kinds.iter().map(|k| k.3.clone()).collect();
    let start = Instant::now();
    let mut report = Vec::new();
    // Up to this many queries in flight at once (the server's workers take them in parallel).
    const WINDOW: u64 = 16;
    for (stream, (name, key, op, valid)) in kinds.iter().enumerate() {
        let (mut key, mut valid) = (key.clone(), valid.clone());
        let is_make = name.starts_with("make");
        let mut outcomes: BTreeMap<String, u64> = BTreeMap::new();
        let kind_start = Instant::now();
        let mut next = 0;
        let mut closed = false;
        while next < inputs {
            let batch: Vec<(u64, Vec<u8>)> = (next..(next + WINDOW).min(inputs))
                .map(|index| {
                    let mut rng = Rng::new(input_seed(seed, stream as u64 + 100, index));
                    let mut donor = |rng: &mut Rng| rng.pick(&seeds).clone();
                    let m = mutate(&mut rng, &valid, &mut Donor::new(&mut donor), 64 << 10);
                    (index, m.bytes)
                })
                .collect();
            next += batch.len() as u64;
            let pending: Vec<_> = batch
                .into_iter()
                .map(|(index, payload)| {
                    let replies = conn
                        .session()
                        .get(key.as_str())
                        .payload(payload.clone())
                        .timeout(Duration::from_secs(30))
                        .wait()
                        .unwrap();
                    (index, payload, replies)
                })
                .collect();
            for (index, payload, replies) in pending {
                let what = || {
                    format!(
                        "{name} (seed {seed}, index {index}, key {key}), input {} bytes: {}",
                        payload.len(),
                        hex(&payload)
                    )
                };
                let mut got = Vec::new();
                while let Ok(reply) = replies.recv() {
                    got.push(reply);
                }
                assert_eq!(got.len(), 1, "{} replies to {}", got.len(), what());
                let reply = got.pop().unwrap();
                let sample = match reply.result() {
                    Ok(sample) => sample,
                    Err(e) => panic!("an error reply ({e:?}) to {}", what()),
                };
                let payload_back = sample.payload().to_bytes();
                let outcome = reply_outcome(*op, is_make, &payload_back)
                    .unwrap_or_else(|e| panic!("{e}: {}", what()));
                closed |= *op == Some(SessionOp::Close) && outcome == "ok";
                if is_make
                    && let Ok(pb::MakeReply {
                        result: Some(pb::make_reply::Result::Session(s)),
                    }) = pb::MakeReply::decode(&payload_back[..])
                {
                    // Keep room for the next makes: close what a mutated make opened.
                    let close = pb::CloseRequest {
                        schema_version: SCHEMA_VERSION,
                        token: s.token,
                        client_id: client.clone(),
                    };
                    let bytes = conn
                        .request_raw(
                            &id,
                            &keys::session(&id, &s.session_id, SessionOp::Close),
                            close.encode_to_vec(),
                            "close",
                            Duration::from_secs(30),
                        )
                        .unwrap();
                    assert_eq!(
                        reply_outcome(Some(SessionOp::Close), false, &bytes).as_deref(),
                        Ok("ok"),
                        "closing what {} made",
                        what()
                    );
                }
                *outcomes.entry(outcome).or_default() += 1;
            }
            if closed {
                (key, valid) = close_seed(new_session());
                closed = false;
            }
        }
        let elapsed = kind_start.elapsed();
        println!(
            "{name}: {inputs} mutated requests in {:.1} s, each one reply of its type: {outcomes:?}",
            elapsed.as_secs_f64()
        );
        report.push((name.to_string(), outcomes));
    }
    println!(
        "fuzz_server: {} requests in {:.1} s",
        inputs * kinds.len() as u64,
        start.elapsed().as_secs_f64()
    );
    // Structure-aware, not noise: on every key some mutants are served and the refusals are
    // of several kinds.
    for (name, outcomes) in &report {
        assert!(outcomes.len() >= 3, "{name}: {outcomes:?}");
        assert!(
            outcomes.keys().any(|k| k != "MALFORMED_REQUEST"),
            "{name}: {outcomes:?}"
        );
    }
    for name in [
        "info",
        "reset",
        "step",
        "render",
        "close",
        "make",
        "make_eval",
    ] {
        let (_, outcomes) = report.iter().find(|(n, _)| n == name).unwrap();
        assert!(
            outcomes.get("ok").copied().unwrap_or(0) > 0,
            "{name}: {outcomes:?}"
        );
    }
    // The server still serves: a valid step on the session gets a batch.
    let mut valid = step.clone();
    valid.hold = None;
    let bytes = conn
        .request_raw(
            &id,
            &keys::session(&id, &session, SessionOp::Step),
            valid.encode_to_vec(),
            "step",
            Duration::from_secs(30),
        )
        .unwrap();
    assert_eq!(
        reply_outcome(Some(SessionOp::Step), false, &bytes).unwrap(),
        "ok"
    );
    assert!(conn.info(&id).is_ok());
    drop(server);
}
