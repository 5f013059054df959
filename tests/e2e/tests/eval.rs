//! Evaluation sessions over the wire: they play exactly the fixed episodes, record them on the
//! server (equal to an in-process evaluation), and refuse everything the protocol forbids with
//! a typed error.
#![allow(clippy::unwrap_used)]

use std::sync::{Arc, Mutex};
use std::time::Duration;

use crona_client::{ClientError, RemoteVecEnv};
use crona_e2e::{connect_to_one, free_endpoint};
use crona_eval::{EvalEnv, EvalRecord, PolicyMode, Submission};
use crona_protocol::keys;
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{SCHEMA_VERSION, env_config_to_pb};
use crona_server::{ResultSink, RunningServer, ServerConfig};
use crona_sim::env::{EnvConfig, EnvError, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;
use prost::Message;

#[derive(Default)]
struct Recorded(Mutex<Vec<(Submission, EvalRecord)>>);

impl ResultSink for Recorded {
    fn record(&self, submission: &Submission, record: &EvalRecord) -> Result<i64, String> {
        let mut all = self.0.lock().unwrap();
        all.push((submission.clone(), record.clone()));
        Ok(all.len() as i64)
    }
}

fn eval_server(id: &str) -> (RunningServer, String, Arc<Recorded>) {
    let endpoint = free_endpoint();
    let sink = Arc::new(Recorded::default());
    let mut config = ServerConfig::local();
    config.id = id.to_string();
    config.net.listen = vec![endpoint.clone()];
    config.workers = 2;
    config.results = Some(sink.clone());
    (RunningServer::start(config).unwrap(), endpoint, sink)
}

fn request(method: &str) -> pb::EvalRequest {
    pb::EvalRequest {
        method: method.into(),
        training_seed: Some(3),
        policy_mode: pb::PolicyMode::Sampled as i32,
        checkpoint: "runs/x".into(),
        checkpoint_hash: "abc".into(),
        config_json: r#"{"lr": 0.001}"#.into(),
        source: "test".into(),
    }
}

/// The server's error code inside an env error from the remote backend.
fn code(e: &EnvError) -> Option<ErrorCode> {
    let EnvError::Backend(inner) = e else {
        return None;
    };
    inner.downcast_ref::<ClientError>()?.wire().map(|w| w.code)
}

#[test]
fn remote_evaluation_records_every_episode_as_in_process() {
    let (server, endpoint, sink) = eval_server("eval-equal");
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
    let config = EnvConfig::new("studio", 5, TeamPreset::Vla.agents());
    let mut remote = RemoteVecEnv::make_eval(&conn, &id, &config, request("walker")).unwrap();
    let mut local = EvalEnv::open("studio", TeamPreset::Vla.agents(), 5).unwrap();
    let plan = remote.eval_plan().unwrap().clone();
    assert_eq!(plan.episode_ids, local.tracker().plan().episode_ids);
    assert_eq!(plan.episode_set, local.tracker().plan().episode_set);
    assert!(remote.spec().state.is_empty());

    let n = 5 * remote.spec().num_agents;
    let mut policy = RandomPolicy::new(11);
    let mut actions = vec![0u8; n];
    let b = remote.reset(None).unwrap().clone();
    crona_e2e::assert_same_batch(&b, local.reset(None).unwrap(), "reset");
    let mut steps = 0;
    loop {
        policy.act(&mut actions);
        let b = remote.step(&actions).unwrap().clone();
        crona_e2e::assert_same_batch(&b, local.step(&actions).unwrap(), &format!("step {steps}"));
        steps += 1;
        let p = remote.eval_progress().unwrap().clone();
        assert_eq!(p.episodes_done as usize, local.progress().done);
        assert_eq!(p.episodes_total as usize, plan.episode_ids.len());
        if p.complete {
            assert_eq!(p.result_id, 1, "stored once, as the sink's first record");
            break;
        }
        assert!(steps < 10_000, "the evaluation never completed");
    }
    let e = remote.step(&actions).unwrap_err();
    assert_eq!(code(&e), Some(ErrorCode::Forbidden), "{e}");
    let recorded = sink.0.lock().unwrap().clone();
    assert_eq!(recorded.len(), 1);
    let (submission, record) = &recorded[0];
    assert_eq!(record, &local.record(PolicyMode::Sampled).unwrap());
    assert_eq!(submission.method, "walker");
    assert_eq!(submission.seed, Some(3));
    assert_eq!(submission.checkpoint_hash.as_deref(), Some("abc"));
    assert_eq!(submission.config, Some(serde_json::json!({"lr": 0.001})));
    assert_eq!(submission.source, "test");
    remote.close().unwrap();
    drop(server);
}

/// Sends a raw make with `config` and `eval`; returns the error code (None on success).
fn make_code(
    conn: &crona_client::Connection,
    server: &str,
    config: pb::EnvConfig,
    eval: pb::EvalRequest,
) -> Option<ErrorCode> {
    let request = pb::MakeRequest {
        schema_version: SCHEMA_VERSION,
        client_id: conn.client_id().to_string(),
        config: Some(config),
        eval: Some(eval),
        ..Default::default()
    };
    let bytes = conn
        .request_raw(
            server,
            &keys::make(server),
            request.encode_to_vec(),
            "make",
            Duration::from_secs(60),
        )
        .unwrap();
    match pb::MakeReply::decode(bytes).unwrap().result {
        Some(pb::make_reply::Result::Error(e)) => Some(ErrorCode::try_from(e.code).unwrap()),
        Some(pb::make_reply::Result::Session(_)) => None,
        None => panic!("empty reply"),
    }
}

/// A change to a wire config.
type Change = dyn Fn(&mut pb::EnvConfig);

#[test]
fn evaluation_sessions_refuse_what_the_protocol_forbids() {
    let (server, endpoint, sink) = eval_server("eval-forbid");
    let (conn, id) = connect_to_one(&endpoint, Duration::from_secs(60));
    let base = env_config_to_pb(&EnvConfig::new("studio", 2, TeamPreset::Vla.agents()));
    let with = |f: &dyn Fn(&mut pb::EnvConfig)| {
        let mut c = base.clone();
        // Unset split and order mean val and sequential in an evaluation.
        c.split = pb::Split::Unspecified as i32;
        c.order = pb::EpisodeOrder::Unspecified as i32;
        f(&mut c);
        c
    };
    let forbidden: [(&str, &Change); 6] = [
        ("train split", &|c| c.split = pb::Split::Train as i32),
        ("random order", &|c| {
            c.order = pb::EpisodeOrder::Random as i32
        }),
        ("a seed", &|c| c.seed = 7),
        ("the state group", &|c| c.state = true),
        ("a horizon", &|c| c.horizon = Some(5)),
        ("sharding", &|c| {
            c.first_env = 2;
            c.total_envs = Some(4);
        }),
    ];
    for (what, f) in forbidden {
        assert_eq!(
            make_code(&conn, &id, with(f), request("m")),
            Some(ErrorCode::Forbidden),
            "{what}"
        );
    }
    let invalid: [(&str, &Change, pb::EvalRequest); 4] = [
        ("too many envs", &|c| c.num_envs = 1000, request("m")),
        ("bad method", &|_| {}, request("no spaces allowed")),
        (
            "bad policy mode",
            &|_| {},
            pb::EvalRequest {
                policy_mode: 9,
                ..request("m")
            },
        ),
        (
            "config not JSON",
            &|_| {},
            pb::EvalRequest {
                config_json: "{".into(),
                ..request("m")
            },
        ),
    ];
    for (what, f, eval) in invalid {
        assert_eq!(
            make_code(&conn, &id, with(f), eval),
            Some(ErrorCode::InvalidArgument),
            "{what}"
        );
    }
    assert_eq!(make_code(&conn, &id, with(&|_| {}), request("m")), None);

    // On a session: no step before reset, no reseed, one reset, no render.
    let config = EnvConfig::new("studio", 2, TeamPreset::Vla.agents());
    let mut env = RemoteVecEnv::make_eval(&conn, &id, &config, request("m")).unwrap();
    let n = 2 * env.spec().num_agents;
    assert_eq!(
        code(&env.step(&vec![1; n]).unwrap_err()),
        Some(ErrorCode::NotReset)
    );
    assert_eq!(
        code(&env.reset(Some(4)).unwrap_err()),
        Some(ErrorCode::Forbidden)
    );
    let first = env.reset(None).unwrap();
    assert!(first.state.is_empty());
    assert_eq!(
        code(&env.reset(None).unwrap_err()),
        Some(ErrorCode::Forbidden)
    );
    let e = env.render(0, None).unwrap_err();
    assert_eq!(e.wire().map(|w| w.code), Some(ErrorCode::Forbidden), "{e}");
    // The session still serves after every refusal.
    env.step(&vec![1; n]).unwrap();
    assert_eq!(env.eval_progress().unwrap().episodes_done, 0);
    // An ordinary session on the same server still renders and reseeds.
    let mut plain = RemoteVecEnv::make(&conn, &id, &config).unwrap();
    plain.reset(Some(4)).unwrap();
    plain.render(0, None).unwrap();
    assert!(plain.eval_plan().is_none() && plain.eval_progress().is_none());
    assert!(
        sink.0.lock().unwrap().is_empty(),
        "nothing complete, nothing stored"
    );
    drop(server);
}
