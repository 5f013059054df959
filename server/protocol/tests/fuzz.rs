//! The bounded fuzz run of the test suite: every request type and both client reply paths,
//! inputs made from valid encodings and mutated (see `tests/fuzzing`), each under
//! `catch_unwind`. No input may crash, hang (over 1 s), break an oracle or grow the heap past
//! the limit; and the run must be structure-aware, not noise: every kind sees inputs accepted
//! as well as refused for several distinct reasons.
//!
//! `CRONA_FUZZ_INPUTS` (inputs per kind, default 20 000) and `CRONA_FUZZ_SEED` (default 1)
//! change the run; the long run is `cargo run --release -p crona-protocol --example fuzz`.
#![allow(clippy::unwrap_used)]

mod fuzzing;

use std::time::{Duration, Instant};

use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{
    BatchReceiver, env_config_from_pb, env_config_to_pb, env_spec_from_pb, env_spec_to_pb,
};
use crona_sim::env::{EnvConfig, EnvSpec, SimVecEnv, VecEnv};
use crona_sim::sensors::{TeamPreset, parse_team};
use fuzzing::{Kind, Options};

/// The tests of this file one at a time: they read the process's heap counters.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn fuzzed_requests_and_replies_never_crash_hang_or_blow_up_memory() {
    let _serial = serial();
    let opts = Options {
        seed: env_u64("CRONA_FUZZ_SEED", 1),
        inputs: env_u64("CRONA_FUZZ_INPUTS", 20_000),
        hang: Duration::from_secs(1),
        ..Options::default()
    };
    let start = Instant::now();
    let reports = fuzzing::run(&opts);
    println!(
        "fuzz: seed {}, {:.1} s",
        opts.seed,
        start.elapsed().as_secs_f64()
    );
    for r in &reports {
        println!("{r}");
    }
    let failed: Vec<String> = reports
        .iter()
        .filter(|r| r.failed() > 0)
        .map(|r| r.to_string())
        .collect();
    assert!(failed.is_empty(), "fuzzing failed:\n{}", failed.join("\n"));
    for r in &reports {
        assert_eq!(r.inputs, opts.inputs);
        // Structure-aware: a real share of inputs gets past decoding and is accepted, and
        // the refusals are of several kinds (not all "not protobuf").
        let decode = r.outcomes.get("decode").copied().unwrap_or(0);
        assert!(
            r.ok() * 100 >= r.inputs && decode * 100 <= r.inputs * 90,
            "{}: too few accepted or too many undecodable inputs:\n{r}",
            r.kind.name()
        );
        let min_outcomes = if r.kind == Kind::Info { 3 } else { 5 };
        assert!(
            r.outcomes.len() >= min_outcomes,
            "{}: only {} distinct outcomes:\n{r}",
            r.kind.name(),
            r.outcomes.len()
        );
    }
}

#[test]
fn the_same_seed_makes_the_same_inputs() {
    let _serial = serial();
    let fx = fuzzing::Fixture::new();
    for kind in Kind::ALL {
        for index in [0, 1, 977] {
            let a = fuzzing::make_input(kind, 3, index, &fx, 1 << 20);
            let b = fuzzing::make_input(kind, 3, index, &fx, 1 << 20);
            assert_eq!(a.mutant.bytes, b.mutant.bytes, "{kind:?} {index}");
        }
    }
}

/// The wire spec and a real first batch of a Studio VLA session with the state group.
fn real_spec() -> (pb::EnvSpec, EnvSpec) {
    let mut config = EnvConfig::new("studio", 3, TeamPreset::Vla.agents());
    config.state = true;
    let env = SimVecEnv::new(&config).unwrap();
    (env_spec_to_pb(env.spec(), 0, 3), env.spec().clone())
}

#[test]
fn a_spec_a_client_could_not_hold_is_refused_before_anything_is_allocated() {
    let _serial = serial();
    // Found by the fuzzer (make_reply): a make reply whose spec said num_envs = 4294967295 made
    // BatchReceiver::new ask for 16 GiB (reward alone); shapes whose product overflows panicked
    // (debug) or wrapped (release); an observation with an empty shape was accepted and then
    // indexed (`shape[0] = k`) by the finals and compact-row paths.
    let (wire, spec) = real_spec();
    assert_eq!(
        env_spec_from_pb(&wire).unwrap(),
        spec,
        "the real spec is accepted"
    );
    let depth = wire
        .observations
        .iter()
        .position(|t| t.name == "depth")
        .unwrap();
    type Edit = Box<dyn Fn(&mut pb::EnvSpec)>;
    let cases: Vec<(&str, Edit)> = vec![
        ("num_envs u32::MAX", Box::new(|s| s.num_envs = u32::MAX)),
        (
            "num_envs u32::MAX, every shape to match",
            Box::new(|s| {
                s.num_envs = u32::MAX;
                for t in s.observations.iter_mut().chain(&mut s.state) {
                    t.shape[0] = u32::MAX;
                }
            }),
        ),
        ("no envs", Box::new(|s| s.num_envs = 0)),
        ("no agents", Box::new(|s| s.num_agents = 0)),
        (
            "more agents than sensor sets",
            Box::new(|s| s.num_agents = 3),
        ),
        (
            "five agents",
            Box::new(|s| {
                s.num_agents = 5;
                s.agent_sensors = vec!["depth+pose".into(); 5];
            }),
        ),
        (
            "an empty shape",
            Box::new(move |s| s.observations[depth].shape.clear()),
        ),
        (
            "a shape not led by num_envs",
            Box::new(move |s| s.observations[depth].shape[0] = 4),
        ),
        (
            "an agent axis that is not the agents'",
            Box::new(move |s| s.observations[depth].shape[1] = 7),
        ),
        (
            "an agent outside the team",
            Box::new(move |s| s.observations[depth].agents = vec![0, 9]),
        ),
        (
            "a product that overflows u64",
            Box::new(move |s| {
                s.observations[depth].shape = vec![3, 2, u32::MAX, u32::MAX, u32::MAX];
            }),
        ),
        (
            "a batch over 2 GiB",
            Box::new(move |s| s.observations[depth].shape = vec![3, 2, 1 << 14, 1 << 14]),
        ),
        (
            "a state tensor over 2 GiB",
            Box::new(|s| s.state[0].shape = vec![3, 1 << 30]),
        ),
    ];
    for (what, edit) in &cases {
        let mut bad = wire.clone();
        edit(&mut bad);
        let (result, grew) = fuzzing::heap_growth(|| env_spec_from_pb(&bad));
        let e = result.expect_err(what);
        assert_eq!(e.code, ErrorCode::InvalidArgument, "{what}: {e}");
        assert!(e.message.contains("spec."), "{what}: {e}");
        assert!(grew < 1 << 20, "{what}: the check allocated {grew} bytes");
    }
    // Up to the limit a big spec is accepted; its receiver's memory is the batch it describes
    // (zeroed, so the kernel backs only what replies write).
    let mut big = wire.clone();
    big.observations[depth].shape = vec![3, 2, 1 << 12, 1 << 12];
    let spec = env_spec_from_pb(&big).unwrap();
    let (_, grew) = fuzzing::heap_growth(|| BatchReceiver::new(spec));
    assert!(grew < 2 * 3 * 2 * (4 << 24) + (64 << 20), "{grew}");
}

#[test]
fn an_agent_without_sensors_is_refused_rather_than_sent_as_another_team() {
    let _serial = serial();
    // Found by the fuzzer (make): team "+" parsed as one agent with no sensors, which
    // env_config_to_pb writes as the empty team, which the server reads as CRONA's.
    for team in ["+", "depth+pose,", ",depth", "depth+pose,+"] {
        assert!(parse_team(team).is_err(), "{team:?}");
        let mut c = env_config_to_pb(&EnvConfig::new("studio", 2, TeamPreset::Vla.agents()));
        c.team = team.into();
        let e = env_config_from_pb(&c).unwrap_err();
        assert_eq!(e.code, ErrorCode::UnknownSensor, "{team:?}: {e}");
        assert!(e.message.contains("no sensors"), "{e}");
    }
    // Every team that is accepted reaches the server as itself.
    for team in ["depth", "depth+pose,audio+pose", "crona", "rgb+pose,depth"] {
        let mut c = env_config_to_pb(&EnvConfig::new("studio", 2, TeamPreset::Vla.agents()));
        c.team = team.into();
        let config = env_config_from_pb(&c).unwrap();
        assert_eq!(
            env_config_from_pb(&env_config_to_pb(&config)).unwrap(),
            config
        );
    }
}
