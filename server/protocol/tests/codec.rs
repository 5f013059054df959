//! The wire codec: step replies encoded in place equal the reference message byte for byte,
//! a client's batch rebuilt from replies equals the in-process batch, every message
//! round-trips, and arbitrary bytes never panic a decoder.
#![allow(clippy::unwrap_used)]

use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{
    BatchReceiver, batch_difference, decode_request, encode_step_reply, env_config_from_pb,
    env_config_to_pb, env_spec_from_pb, env_spec_to_pb, step_reply_message,
};
use crona_sim::env::{EnvConfig, EpisodeOrder, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::{TeamPreset, parse_team};
use crona_sim::task::Split;
use proptest::prelude::*;
use prost::Message;

/// Steps an in-process env and a receiver fed by encoded replies side by side (compact
/// replies when `compact`); returns the finished episodes.
fn mirror(config: &EnvConfig, steps: usize, compact: bool) -> usize {
    let mut env = SimVecEnv::new(config).unwrap();
    let spec = env.spec().clone();
    let wire_spec = env_spec_to_pb(&spec, 0, spec.num_envs);
    assert_eq!(
        env_spec_from_pb(&wire_spec).unwrap(),
        spec,
        "spec round-trips"
    );
    let mut rx = if compact {
        BatchReceiver::compact(spec.clone(), &wire_spec.per_episode).unwrap()
    } else {
        BatchReceiver::new(spec.clone())
    };
    let has_instruction = spec.observations.iter().any(|t| t.name == "instruction");
    assert_eq!(
        wire_spec.per_episode,
        if has_instruction {
            vec!["instruction".to_string()]
        } else {
            Vec::new()
        }
    );
    let mut policy = RandomPolicy::new(3);
    let mut actions = vec![0u8; spec.num_envs * spec.num_agents];
    let mut finished = 0;
    for t in 0..=steps {
        let reset = t == 0;
        let batch = if reset {
            env.reset(None).unwrap()
        } else {
            policy.act(&mut actions);
            env.step(&actions).unwrap()
        };
        finished += (0..spec.num_envs)
            .filter(|&i| !reset && batch.done(i))
            .count();
        // Odd steps carry an evaluation session's progress too.
        let eval = (t % 2 == 1).then(|| pb::EvalProgress {
            episodes_done: t as u32,
            episodes_total: 99,
            complete: t == steps,
            result_id: t as i64,
            store_error: if t == steps {
                "disk full".into()
            } else {
                String::new()
            },
        });
        let bytes = encode_step_reply(batch, reset, eval.as_ref(), compact);
        let reference = step_reply_message(batch, reset, eval.as_ref(), compact);
        assert!(
            bytes == reference.encode_to_vec(),
            "step {t}: in-place encoding differs from the reference message"
        );
        let full = encode_step_reply(batch, reset, eval.as_ref(), false).len();
        let started = if reset {
            spec.num_envs
        } else {
            (0..spec.num_envs).filter(|&i| batch.done(i)).count()
        };
        if compact && has_instruction && started < spec.num_envs {
            assert!(bytes.len() < full, "step {t}: a compact reply is smaller");
        } else if !compact {
            assert_eq!(bytes.len(), full);
        }
        let decoded = pb::StepReply::decode(bytes::Bytes::from(bytes)).unwrap();
        assert_eq!(decoded, reference);
        let Some(pb::step_reply::Result::Batch(b)) = decoded.result else {
            panic!("a batch")
        };
        let got = rx.apply(&b).unwrap();
        assert_eq!(batch_difference(got, batch), None, "step {t}");
    }
    finished
}

#[test]
fn replies_rebuild_the_in_process_batch_exactly() {
    let mut config = EnvConfig::new("studio", 6, TeamPreset::Vla.agents());
    config.seed = 17;
    config.state = true;
    for compact in [false, true] {
        assert!(
            mirror(&config, 90, compact) > 6,
            "episodes ended and were reset"
        );
    }
    // Many short episodes: a compact receiver must refresh every restarted env's instruction.
    let mut config = EnvConfig::new("apartment", 7, TeamPreset::Crona.agents());
    config.seed = 4;
    config.horizon = Some(5);
    assert!(mirror(&config, 60, true) >= 7 * 10);
    let mut config = EnvConfig::new("ranch", 5, parse_team("rgb+pose,depth").unwrap());
    config.order = EpisodeOrder::Sequential;
    config.split = Split::Val;
    assert!(mirror(&config, 40, false) > 0);
    assert!(mirror(&config, 40, true) > 0);
}

#[test]
fn a_compact_receiver_refuses_replies_that_do_not_fit() {
    let config = EnvConfig::new("studio", 3, TeamPreset::Vla.agents());
    let mut env = SimVecEnv::new(&config).unwrap();
    let spec = env.spec().clone();
    let per_episode = vec!["instruction".to_string()];
    assert!(BatchReceiver::compact(spec.clone(), &["depth_map".to_string()]).is_err());
    let decode = |bytes: Vec<u8>| match pb::StepReply::decode(bytes.as_slice()).unwrap().result {
        Some(pb::step_reply::Result::Batch(b)) => b,
        _ => panic!("a batch"),
    };
    let reset = decode(encode_step_reply(
        env.reset(None).unwrap(),
        true,
        None,
        true,
    ));
    let mut rx = BatchReceiver::compact(spec.clone(), &per_episode).unwrap();
    assert!(rx.apply(&reset).is_ok());
    // A full reply is not a compact one, and a compact one is not a full one.
    let full = decode(encode_step_reply(
        env.reset(None).unwrap(),
        true,
        None,
        false,
    ));
    assert!(rx.apply(&full).is_err());
    assert!(BatchReceiver::new(spec.clone()).apply(&reset).is_err());
    // Started envs out of order, or rows missing.
    let mut bad = reset.clone();
    bad.started.as_mut().unwrap().data = [2u32, 1, 0]
        .iter()
        .flat_map(|e| e.to_le_bytes())
        .collect::<Vec<u8>>()
        .into();
    assert!(rx.apply(&bad).is_err());
    let mut bad = reset.clone();
    bad.per_episode.clear();
    assert!(rx.apply(&bad).is_err());
    // No env started: no per-episode rows at all.
    let step = decode(encode_step_reply(
        env.step(&[2; 6]).unwrap(),
        false,
        None,
        true,
    ));
    assert!(step.started.is_none() && step.per_episode.is_empty());
    assert!(rx.apply(&step).is_ok());
}

#[test]
fn metric_specs_bound_detect_by_the_scenes_targets_and_say_what_each_is() {
    // The paper's Detect is a count of targets found (up to 2 on Ranch, 3 on Maze): a client
    // checking bounds must accept a Ranch episode with detect = 2.
    for (scene, targets) in [("studio", 1.0), ("ranch", 2.0), ("maze", 3.0)] {
        let env = SimVecEnv::new(&EnvConfig::new(scene, 1, TeamPreset::Vla.agents())).unwrap();
        let wire = env_spec_to_pb(env.spec(), 0, 1);
        let detect = wire.metrics.iter().find(|m| m.name == "detect").unwrap();
        assert_eq!((detect.low, detect.high), (0.0, targets), "{scene}");
        assert!(
            detect.description.contains("targets found"),
            "{}",
            detect.description
        );
        let steps = wire.metrics.iter().find(|m| m.name == "steps").unwrap();
        assert_eq!(steps.high, env.spec().horizon as f32);
        let dist = wire.metrics.iter().find(|m| m.name == "dist").unwrap();
        assert!(
            dist.description.contains("target object"),
            "{}",
            dist.description
        );
        // The client's spec keeps the bound.
        assert_eq!(
            env_spec_from_pb(&wire).unwrap().max_targets,
            targets as usize
        );
    }
    // A spec whose detect bound is no number of targets is refused.
    let env = SimVecEnv::new(&EnvConfig::new("studio", 1, TeamPreset::Vla.agents())).unwrap();
    let mut wire = env_spec_to_pb(env.spec(), 0, 1);
    for m in wire.metrics.iter_mut().filter(|m| m.name == "detect") {
        m.high = 0.5;
    }
    let e = env_spec_from_pb(&wire).unwrap_err();
    assert!(e.to_string().contains("detect"), "{e}");
}

#[test]
fn configs_round_trip_and_bad_ones_get_their_codes() {
    let mut config = EnvConfig::new("maze", 12, TeamPreset::Crona.agents());
    config.seed = 99;
    config.state = true;
    config.horizon = Some(33);
    config.first_env = 4;
    config.total_envs = Some(20);
    config.order = EpisodeOrder::Sequential;
    config.depth.resolution = 8;
    assert_eq!(
        env_config_from_pb(&env_config_to_pb(&config)).unwrap(),
        config
    );

    let base = env_config_to_pb(&config);
    let code = |f: &dyn Fn(&mut pb::EnvConfig)| {
        let mut c = base.clone();
        f(&mut c);
        let e = env_config_from_pb(&c).unwrap_err();
        assert!(!e.message.is_empty());
        e.code
    };
    assert_eq!(code(&|c| c.scene = "mars".into()), ErrorCode::UnknownScene);
    assert_eq!(code(&|c| c.team = "quartet".into()), ErrorCode::UnknownTeam);
    assert_eq!(
        code(&|c| c.team = "depth+smell".into()),
        ErrorCode::UnknownSensor
    );
    assert_eq!(code(&|c| c.num_envs = 0), ErrorCode::InvalidArgument);
    assert_eq!(code(&|c| c.split = 9), ErrorCode::InvalidArgument);
    assert_eq!(code(&|c| c.horizon = Some(0)), ErrorCode::InvalidArgument);
    assert_eq!(
        code(&|c| c.depth.as_mut().unwrap().resolution = Some(0)),
        ErrorCode::InvalidArgument
    );
    // An empty team means CRONA's.
    let mut c = base.clone();
    c.team = String::new();
    assert_eq!(
        env_config_from_pb(&c).unwrap().agents,
        TeamPreset::Crona.agents()
    );
}

fn tensor() -> impl Strategy<Value = pb::Tensor> {
    (
        "[a-z_]{0,12}",
        0i32..5,
        prop::collection::vec(0u32..70, 0..5),
        prop::collection::vec(any::<u8>(), 0..300),
    )
        .prop_map(|(name, dtype, shape, data)| pb::Tensor {
            name,
            dtype,
            shape,
            data: data.into(),
        })
}

fn error() -> impl Strategy<Value = pb::Error> {
    (
        0i32..20,
        ".{0,40}",
        prop::collection::hash_map("[a-z]{1,8}", ".{0,10}", 0..4),
    )
        .prop_map(|(code, message, details)| pb::Error {
            code,
            message,
            details,
        })
}

fn batch() -> impl Strategy<Value = pb::Batch> {
    (
        prop::collection::vec(tensor(), 0..4),
        prop::option::of(tensor()),
        prop::option::of(tensor()),
        prop::collection::vec(tensor(), 0..2),
        prop::option::of((
            prop::option::of(tensor()),
            prop::collection::vec(tensor(), 0..3),
        )),
        prop::collection::vec((0u32..9, 0u32..3, ".{0,30}"), 0..4),
    )
        .prop_map(|(observations, reward, collided, state, finals, texts)| {
            let texts_len = texts.len() as u32;
            pb::Batch {
                observations,
                reward,
                terminated: None,
                truncated: None,
                collided,
                episode_id: None,
                state,
                finals: finals.map(|(envs, metrics)| pb::Finals {
                    envs,
                    observations: Vec::new(),
                    episode_id: None,
                    metrics,
                }),
                instructions: texts
                    .into_iter()
                    .map(|(env, agent, text)| pb::Instruction { env, agent, text })
                    .collect(),
                // Sometimes an evaluation session's progress too.
                eval: (texts_len % 2 == 1).then(|| pb::EvalProgress {
                    episodes_done: texts_len,
                    episodes_total: 73,
                    complete: false,
                    result_id: 0,
                    store_error: String::new(),
                }),
                ..Default::default()
            }
        })
}

fn env_config() -> impl Strategy<Value = pb::EnvConfig> {
    (
        "[a-z]{0,10}",
        any::<u32>(),
        "[a-z+,_]{0,30}",
        0i32..4,
        0i32..4,
        any::<u64>(),
        prop::option::of(any::<u32>()),
        any::<bool>(),
        prop::option::of(0u32..2000),
        prop::option::of(0u32..300),
    )
        .prop_map(
            |(scene, num_envs, team, split, order, seed, total_envs, state, horizon, res)| {
                pb::EnvConfig {
                    scene,
                    num_envs,
                    team,
                    split,
                    order,
                    seed,
                    first_env: 0,
                    total_envs,
                    state,
                    horizon,
                    reward: None,
                    depth: res.map(|r| pb::DepthConfig {
                        resolution: Some(r),
                        ..Default::default()
                    }),
                }
            },
        )
}

fn round_trips<M: Message + Default + PartialEq + std::fmt::Debug>(m: &M) {
    let bytes = m.encode_to_vec();
    assert_eq!(&M::decode(bytes.as_slice()).unwrap(), m);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn every_message_round_trips(
        t in tensor(),
        e in error(),
        b in batch(),
        c in env_config(),
        token in "[0-9a-f]{0,32}",
        seed in prop::option::of(any::<u64>()),
        version in any::<u32>(),
    ) {
        round_trips(&t);
        round_trips(&e);
        round_trips(&b);
        round_trips(&c);
        round_trips(&pb::StepReply { result: Some(pb::step_reply::Result::Batch(b.clone())) });
        round_trips(&pb::StepReply { result: Some(pb::step_reply::Result::Error(e.clone())) });
        round_trips(&pb::StepRequest { schema_version: version, token: token.clone(), actions: Some(t.clone()), hold: None, ..Default::default() });
        round_trips(&pb::StepRequest { schema_version: version, token: token.clone(), actions: Some(t.clone()), hold: Some(t.clone()), ..Default::default() });
        round_trips(&pb::ResetRequest { schema_version: version, token: token.clone(), seed, ..Default::default() });
        round_trips(&pb::CloseRequest { schema_version: version, token: token.clone(), ..Default::default() });
        round_trips(&pb::RenderRequest { schema_version: version, token: token.clone(), env: version % 7, pixels_per_m: seed.map(|s| s as u32), ..Default::default() });
        round_trips(&pb::MakeRequest { schema_version: version, client_id: token.clone(), config: Some(c.clone()), eval: None, ..Default::default() });
        let eval = pb::EvalRequest {
            method: token.clone(),
            training_seed: seed,
            policy_mode: (version % 3) as i32,
            checkpoint: token.clone(),
            checkpoint_hash: token.clone(),
            config_json: String::new(),
            source: "proptest".into(),
        };
        round_trips(&pb::MakeRequest { schema_version: version, client_id: token.clone(), config: Some(c.clone()), eval: Some(eval), ..Default::default() });
        round_trips(&pb::MakeReply { result: Some(pb::make_reply::Result::Error(e.clone())) });
        round_trips(&pb::InfoRequest { schema_version: version });
        round_trips(&pb::CloseReply { result: Some(pb::close_reply::Result::Closed(pb::Closed { envs: version })) });
        round_trips(&pb::RenderReply { result: Some(pb::render_reply::Result::Image(pb::Image { png: t.data.clone(), width: 3, height: version })) });
    }

    #[test]
    fn configs_from_the_wire_are_validated_never_panic(c in env_config()) {
        // Either a valid config or a typed error with a message.
        if let Err(e) = env_config_from_pb(&c) {
            prop_assert!(!e.message.is_empty());
            prop_assert!(e.code != ErrorCode::Internal, "{e}");
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_a_decoder(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = decode_request::<pb::MakeRequest>("MakeRequest", &bytes);
        let _ = decode_request::<pb::StepRequest>("StepRequest", &bytes);
        let _ = decode_request::<pb::ResetRequest>("ResetRequest", &bytes);
        let _ = decode_request::<pb::RenderRequest>("RenderRequest", &bytes);
        if let Ok(reply) = pb::StepReply::decode(bytes.as_slice())
            && let Some(pb::step_reply::Result::Batch(b)) = reply.result
        {
            let spec = SimVecEnv::new(&EnvConfig::new("studio", 2, TeamPreset::Vla.agents())).unwrap().spec().clone();
            let _ = BatchReceiver::new(spec).apply(&b);
        }
    }

    #[test]
    fn arbitrary_batches_never_panic_a_receiver(b in batch()) {
        let spec = SimVecEnv::new(&EnvConfig::new("studio", 3, TeamPreset::Vla.agents())).unwrap().spec().clone();
        let mut rx = BatchReceiver::new(spec);
        prop_assert!(rx.apply(&b).is_err(), "a random batch is not a valid reply");
    }
}
