//! Every request decoder and the client's batch receiver on arbitrary bytes: they may reject
//! the input, never panic. (The stable-toolchain fuzzer of the same paths, structure-aware,
//! is `tests/fuzzing`: `cargo test -p crona-protocol --test fuzz`, and for a long run
//! `cargo run --release -p crona-protocol --example fuzz`.)
#![no_main]

use std::sync::OnceLock;

use crona_protocol::pb;
use crona_protocol::{BatchReceiver, decode_request, env_config_from_pb, env_spec_from_pb};
use crona_sim::env::{EnvConfig, EnvSpec, SimVecEnv, VecEnv};
use crona_sim::sensors::TeamPreset;
use libfuzzer_sys::fuzz_target;
use prost::Message;

fn spec() -> &'static EnvSpec {
    static SPEC: OnceLock<EnvSpec> = OnceLock::new();
    SPEC.get_or_init(|| {
        let config = EnvConfig::new("studio", 3, TeamPreset::Vla.agents());
        SimVecEnv::new(&config)
            .expect("studio builds")
            .spec()
            .clone()
    })
}

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = decode_request::<pb::MakeRequest>("MakeRequest", data)
        && let Some(c) = m.config
    {
        let _ = env_config_from_pb(&c);
    }
    let _ = decode_request::<pb::StepRequest>("StepRequest", data);
    let _ = decode_request::<pb::ResetRequest>("ResetRequest", data);
    let _ = decode_request::<pb::CloseRequest>("CloseRequest", data);
    let _ = decode_request::<pb::RenderRequest>("RenderRequest", data);
    let _ = decode_request::<pb::InfoRequest>("InfoRequest", data);
    if let Ok(reply) = pb::StepReply::decode(data)
        && let Some(pb::step_reply::Result::Batch(b)) = reply.result
    {
        let _ = BatchReceiver::new(spec().clone()).apply(&b);
    }
    // A client builds its batch from the spec a make reply holds: a spec it accepts must not
    // make it allocate more than the batch it describes.
    if let Ok(reply) = pb::MakeReply::decode(data)
        && let Some(pb::make_reply::Result::Session(s)) = reply.result
        && let Some(wire) = s.spec
        && let Ok(spec) = env_spec_from_pb(&wire)
        && let Ok(mut rx) = BatchReceiver::compact(spec, &wire.per_episode)
    {
        let _ = rx.apply(&pb::Batch::default());
    }
});
