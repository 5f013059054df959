//! crona-protocol: the wire protocol of crona. Types generated at build time from
//! `schemas/crona/v1/*.proto` (protox + prost: no system protoc), the key expressions, the
//! typed wire error, the tensor codec, both ends of every request (built by clients, decoded
//! and checked by the server), and conversions between crona-sim's configs, specs and
//! batches and their wire form. Nothing here knows about Zenoh: the server and the clients
//! move these bytes.
//!
//! A step reply is encoded straight from the sim's [`Batch`](crona_sim::env::Batch) into the
//! outgoing buffer ([`encode_step_reply`]): tensor bytes are copied once, into the wire buffer,
//! and the finished episodes' final rows are gathered there directly. A client decodes the
//! reply (tensor data stays a view of the received buffer) and applies it onto its own
//! `Batch` ([`BatchReceiver`]), one copy into aligned buffers. In a compact session the
//! per-episode observations (the instruction embedding, [`is_per_episode`]) travel only for the
//! envs that started an episode, and the receiver keeps the other envs' rows.

mod batch;
mod config;
mod error;
pub mod keys;
mod reply_size;
mod request;
mod tensor;

/// The generated protobuf types of package `crona.v1`.
#[allow(clippy::all, missing_docs)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/crona.v1.rs"));
}

pub use batch::{BatchReceiver, batch_difference, encode_step_reply, step_reply_message};
pub use config::{
    env_config_from_pb, env_config_to_pb, env_spec_from_pb, env_spec_to_pb, is_per_episode,
    split_from_pb, split_to_pb,
};
pub use error::{WireError, env_error};
pub use reply_size::{MAX_STORE_ERROR_BYTES, clip_store_error, envs_within, max_step_reply_bytes};
pub use request::{
    StepArgs, check_version, close_request, decode_request, info_request, make_request,
    render_request, reset_request, step_actions, step_args, step_request, u8_tensor,
};
pub use tensor::{dtype_from_pb, dtype_to_pb, spec_from_pb, spec_to_pb, tensor_to_pb};

/// The schema version this crate speaks (package `crona.v1`).
pub const SCHEMA_VERSION: u32 = 1;

/// Names of the per-episode metrics, in wire order.
pub use crona_sim::task::METRIC_NAMES;
