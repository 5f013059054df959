//! How large a session's replies can be, known before the session is built.
//!
//! A Zenoh receiver drops, without a word to anyone, a message larger than its
//! `transport/link/rx/max_message_size` (1 GiB by default): a batch over it would leave a
//! request unanswered. So a server sizes a session's largest reply from its config at `make`
//! and refuses one that could exceed its `max_reply_bytes` ([`max_step_reply_bytes`]).
//!
//! The largest `StepReply` of a session is a step on which every env finishes: the batch holds
//! every observation, state and step tensor, and `finals` holds every env's final observations,
//! episode id and metrics, and `instructions` every env's text; an evaluation session adds its
//! progress, a compact session (`MakeRequest.compact_batches`) its `started` envs (its
//! per-episode tensors move out of `observations`, so they add nothing). The bound counts each
//! of them at its largest, with its protobuf framing; a reset's reply (no finals) is smaller.

use std::sync::OnceLock;

use crona_lang::EmbeddingTable;
use crona_sim::env::{DType, EnvConfig, TensorSpec, observation_specs, state_specs};
use crona_sim::sensors::Sensor;
use crona_sim::task::METRIC_NAMES;
use prost::encoding::{encoded_len_varint, key_len};

use crate::tensor::dtype_to_pb;

/// The longest `EvalProgress.store_error` a reply carries, in bytes (a longer message is cut
/// at a character boundary below it).
pub const MAX_STORE_ERROR_BYTES: usize = 1024;

/// `s` cut to at most [`MAX_STORE_ERROR_BYTES`] bytes, at a character boundary.
pub fn clip_store_error(s: &str) -> &str {
    let mut end = s.len().min(MAX_STORE_ERROR_BYTES);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    &s[..end]
}

fn varint(v: u64) -> u64 {
    encoded_len_varint(v) as u64
}

fn key(tag: u32) -> u64 {
    key_len(tag) as u64
}

/// A length-delimited field of `len` bytes.
fn len_field(tag: u32, len: u64) -> u64 {
    key(tag) + varint(len) + len
}

/// A `Tensor` field at its largest: name, dtype, packed shape and `product(shape) × size`
/// data bytes (fields the encoder leaves out when empty are counted anyway).
fn tensor_field(tag: u32, name: &str, dtype: DType, shape: &[u64]) -> u64 {
    let data = shape.iter().product::<u64>() * dtype.size() as u64;
    let packed: u64 = shape.iter().map(|&d| varint(d)).sum();
    let body = len_field(1, name.len() as u64)
        + key(2)
        + varint(dtype_to_pb(dtype) as u64)
        + len_field(3, packed)
        + len_field(4, data);
    len_field(tag, body)
}

fn spec_field(tag: u32, t: &TensorSpec, rows: u64) -> u64 {
    let mut shape: Vec<u64> = t.shape.iter().map(|&d| d as u64).collect();
    shape[0] = rows;
    tensor_field(tag, &t.name, t.dtype, &shape)
}

/// The longest instruction text an env can be given: every instruction is one of the
/// committed embedding table's texts (checked when an env is built).
fn max_instruction_text() -> u64 {
    static LONGEST: OnceLock<u64> = OnceLock::new();
    *LONGEST.get_or_init(|| {
        EmbeddingTable::benchmark()
            .texts()
            .map(|t| t.len() as u64)
            .max()
            .unwrap_or(0)
    })
}

/// An upper bound of the encoded size, in bytes, of every `StepReply` batch (reset or step) of
/// a session made with `config`; `eval`: an evaluation session (its batches carry progress).
/// Computed from the tensor layout alone, nothing is built. A unit test checks it against
/// real replies on which every env finishes.
pub fn max_step_reply_bytes(config: &EnvConfig, eval: bool) -> u64 {
    let n = config.num_envs;
    let a = config.agents.len();
    let observations = observation_specs(n, &config.agents, &config.depth);
    let state = if config.state {
        state_specs(n, a)
    } else {
        Vec::new()
    };
    let instructed = config
        .agents
        .iter()
        .filter(|s| s.has(Sensor::Instruction))
        .count() as u64;
    let (n, a) = (n as u64, a as u64);
    let mut body = 0;
    // Current observations, step tensors, state.
    body += observations
        .iter()
        .map(|t| spec_field(1, t, n))
        .sum::<u64>();
    body += tensor_field(2, "reward", DType::F32, &[n]);
    body += tensor_field(3, "terminated", DType::U8, &[n]);
    body += tensor_field(4, "truncated", DType::U8, &[n]);
    body += tensor_field(5, "collided", DType::U8, &[n, a]);
    body += tensor_field(6, "episode_id", DType::U32, &[n]);
    body += state.iter().map(|t| spec_field(7, t, n)).sum::<u64>();
    // Finals of every env.
    let mut finals = tensor_field(1, "envs", DType::U32, &[n]);
    finals += observations
        .iter()
        .map(|t| spec_field(2, t, n))
        .sum::<u64>();
    finals += tensor_field(3, "episode_id", DType::U32, &[n]);
    finals += METRIC_NAMES
        .iter()
        .map(|m| tensor_field(4, m, DType::F32, &[n]))
        .sum::<u64>();
    body += len_field(8, finals);
    // One instruction per (env, instructed agent), each at the longest text.
    let instruction = key(1)
        + varint(n.saturating_sub(1))
        + key(2)
        + varint(a.saturating_sub(1))
        + len_field(3, max_instruction_text());
    body += n * instructed * len_field(9, instruction);
    if eval {
        // episodes_done, episodes_total (u32), complete (bool), result_id (i64), store_error.
        let progress = key(1)
            + 5
            + key(2)
            + 5
            + key(3)
            + 1
            + key(4)
            + 10
            + len_field(5, MAX_STORE_ERROR_BYTES as u64);
        body += len_field(10, progress);
    }
    // A compact session's started envs (all of them after a reset).
    body += tensor_field(11, "started", DType::U32, &[n]);
    // StepReply.result = batch (field 1).
    len_field(1, body)
}

/// The most envs a session like `config` may have for its replies to stay within `limit`
/// bytes (0: not even one env fits).
pub fn envs_within(config: &EnvConfig, eval: bool, limit: u64) -> usize {
    let fits = |n: usize| {
        let mut c = config.clone();
        c.num_envs = n;
        max_step_reply_bytes(&c, eval) <= limit
    };
    // The bound grows with the envs: the largest n in 0..=num_envs that fits.
    let (mut lo, mut hi) = (0usize, config.num_envs);
    while lo < hi {
        let mid = lo + (hi - lo).div_ceil(2);
        if fits(mid) {
            lo = mid;
        } else {
            hi = mid - 1;
        }
    }
    lo
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::{encode_step_reply, pb};
    use crona_sim::env::{SimVecEnv, VecEnv};
    use crona_sim::sensors::parse_team;

    fn progress() -> pb::EvalProgress {
        pb::EvalProgress {
            episodes_done: u32::MAX,
            episodes_total: u32::MAX,
            complete: true,
            result_id: i64::MIN,
            store_error: "é".repeat(MAX_STORE_ERROR_BYTES / 2),
        }
    }

    #[test]
    fn the_bound_holds_for_a_reset_and_a_step_on_which_every_env_finishes() {
        // Every sensor, two agents (one instructed), the state group; horizon 1: every env
        // is truncated on the first step, so its reply holds every final and every instruction.
        let team = parse_team("pose+depth+rgb+instruction,audio+audio_wave+pose").unwrap();
        let mut config = EnvConfig::new("studio", 3, team);
        config.state = true;
        config.horizon = Some(1);
        config.seed = 4;
        let mut env = SimVecEnv::new(&config).unwrap();
        // The bound reads the layout the env is built with.
        assert_eq!(
            env.spec().observations,
            observation_specs(3, &config.agents, &config.depth)
        );
        assert_eq!(env.spec().state, state_specs(3, 2));
        let p = progress();
        assert_eq!(clip_store_error(&p.store_error), p.store_error);
        let eval = Some(&p);
        let bound = max_step_reply_bytes(&config, true);
        let plain = max_step_reply_bytes(&config, false);
        assert!(plain < bound, "progress counts");
        let mut largest = 0;
        for compact in [false, true] {
            let reset = env.reset(None).unwrap();
            let r = encode_step_reply(reset, true, eval, compact).len() as u64;
            assert!(r <= bound, "reset (compact {compact}): {r} > bound {bound}");
            let step = env.step(&[1; 6]).unwrap();
            assert!((0..3).all(|i| step.truncated[i] == 1), "every env finished");
            let s = encode_step_reply(step, false, eval, compact).len() as u64;
            assert!(s <= bound, "step (compact {compact}): {s} > bound {bound}");
            let without = encode_step_reply(step, false, None, compact).len() as u64;
            assert!(without <= plain, "{without} > {plain}");
            largest = largest.max(s);
        }
        // Not loose either: past the largest real reply, at most what the instruction texts
        // could add (3 envs × 1 instructed agent at the longest text) and a few framing bytes.
        let slack = 3 * max_instruction_text() + 64;
        assert!(
            bound <= largest + slack,
            "bound {bound}, largest reply {largest}"
        );
    }

    #[test]
    fn the_bound_of_two_256_px_depth_agents_on_2048_envs_is_past_the_transport() {
        // Built by no test: 2 × 2048 × 2 × 256² f32 of depth (current and final rows) is 2 GiB.
        let team = parse_team("depth,depth").unwrap();
        let mut config = EnvConfig::new("studio", 2048, team);
        config.depth.resolution = 256;
        let bound = max_step_reply_bytes(&config, false);
        let depth = 2 * 2048 * 2 * 256 * 256 * 4u64;
        assert!(bound > depth, "{bound}");
        assert!(
            bound < depth + (1 << 20),
            "{bound}: framing adds well under 1 MiB"
        );
        assert!(
            bound > 1 << 30,
            "over Zenoh's default max_message_size (1 GiB)"
        );
        // What fits in 512 MiB: 2 × n × 512 KiB of depth, so a little under 512 envs.
        let fit = envs_within(&config, false, 512 << 20);
        assert!((500..512).contains(&fit), "{fit}");
        let mut c = config.clone();
        c.num_envs = fit;
        assert!(max_step_reply_bytes(&c, false) <= 512 << 20);
        c.num_envs = fit + 1;
        assert!(max_step_reply_bytes(&c, false) > 512 << 20);
        assert_eq!(envs_within(&config, false, 1000), 0);
    }

    #[test]
    fn store_errors_are_cut_at_a_character_boundary() {
        let long = "é".repeat(MAX_STORE_ERROR_BYTES);
        let cut = clip_store_error(&long);
        assert_eq!(cut.len(), MAX_STORE_ERROR_BYTES);
        let odd = format!("x{long}");
        assert_eq!(clip_store_error(&odd).len(), MAX_STORE_ERROR_BYTES - 1);
        assert_eq!(clip_store_error("short"), "short");
    }
}
