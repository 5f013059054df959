//! Both ends of every request. A client builds its requests here (`*_request`); the server
//! decodes them ([`decode_request`], [`check_version`]) and checks what a step asks for
//! ([`step_actions`], [`step_args`]) here, so the two ends cannot drift apart.

use crona_sim::env::{DType, EnvConfig};

use crate::SCHEMA_VERSION;
use crate::config::env_config_to_pb;
use crate::error::WireError;
use crate::pb::{self, ErrorCode};
use crate::tensor::{Mismatch, mismatch};

/// An info request.
pub fn info_request() -> pb::InfoRequest {
    pb::InfoRequest {
        schema_version: SCHEMA_VERSION,
    }
}

/// A make request for `config` under the lease of `client_id`; `eval` makes it an evaluation
/// session, `compact_batches` asks for compact step replies.
pub fn make_request(
    client_id: &str,
    config: &EnvConfig,
    eval: Option<pb::EvalRequest>,
    compact_batches: bool,
) -> pb::MakeRequest {
    pb::MakeRequest {
        schema_version: SCHEMA_VERSION,
        client_id: client_id.to_string(),
        config: Some(env_config_to_pb(config)),
        eval,
        compact_batches,
    }
}

/// A reset request of a session (`seed`: restart every env's episode stream from it).
pub fn reset_request(token: &str, client_id: &str, seed: Option<u64>) -> pb::ResetRequest {
    pb::ResetRequest {
        schema_version: SCHEMA_VERSION,
        token: token.to_string(),
        client_id: client_id.to_string(),
        seed,
    }
}

/// A step request of a session of `num_envs` envs of `num_agents` agents: `actions` row-major
/// `[num_envs, num_agents]`, and `hold`, one flag per env, for the envs that stay still.
pub fn step_request(
    token: &str,
    client_id: &str,
    actions: &[u8],
    (num_envs, num_agents): (usize, usize),
    hold: Option<&[bool]>,
) -> pb::StepRequest {
    pb::StepRequest {
        schema_version: SCHEMA_VERSION,
        token: token.to_string(),
        client_id: client_id.to_string(),
        actions: Some(u8_tensor(
            "actions",
            vec![num_envs as u32, num_agents as u32],
            actions.to_vec(),
        )),
        hold: hold.map(|hold| {
            u8_tensor(
                "hold",
                vec![num_envs as u32],
                hold.iter().map(|&h| u8::from(h)).collect(),
            )
        }),
    }
}

/// A close request of a session.
pub fn close_request(token: &str, client_id: &str) -> pb::CloseRequest {
    pb::CloseRequest {
        schema_version: SCHEMA_VERSION,
        token: token.to_string(),
        client_id: client_id.to_string(),
    }
}

/// A render request of env `env` of a session (`pixels_per_m`: the server's default if none).
pub fn render_request(
    token: &str,
    client_id: &str,
    env: u32,
    pixels_per_m: Option<u32>,
) -> pb::RenderRequest {
    pb::RenderRequest {
        schema_version: SCHEMA_VERSION,
        token: token.to_string(),
        client_id: client_id.to_string(),
        env,
        pixels_per_m,
    }
}

/// A `u8` wire tensor.
pub fn u8_tensor(name: &str, shape: Vec<u32>, data: Vec<u8>) -> pb::Tensor {
    pb::Tensor {
        name: name.into(),
        dtype: pb::DType::DtypeU8 as i32,
        shape,
        data: data.into(),
    }
}

/// Checks a request's `schema_version`.
pub fn check_version(got: u32) -> Result<(), WireError> {
    if got == SCHEMA_VERSION {
        Ok(())
    } else {
        Err(WireError::new(
            ErrorCode::UnsupportedVersion,
            format!(
                "schema_version {got} is not supported: this server speaks {SCHEMA_VERSION} (crona.v1); set schema_version = {SCHEMA_VERSION}"
            ),
        )
        .detail("supported", SCHEMA_VERSION.to_string())
        .detail("got", got.to_string()))
    }
}

/// Decodes a request of type `M`, mapping a bad payload to `MALFORMED_REQUEST`.
pub fn decode_request<M: prost::Message + Default>(
    what: &'static str,
    payload: &[u8],
) -> Result<M, WireError> {
    M::decode(payload).map_err(|e| {
        WireError::new(
            ErrorCode::MalformedRequest,
            format!("the payload is not a valid crona.v1.{what}: {e}"),
        )
        .detail("expected", format!("crona.v1.{what}"))
    })
}

/// What a step request asks of a session, checked: the actions, row-major
/// `[num_envs, num_agents]` (their values are the env's to check), and the envs to hold.
#[derive(Debug)]
pub struct StepArgs<'a> {
    pub actions: &'a [u8],
    pub hold: Option<Vec<bool>>,
}

/// What a step's action tensor must be.
fn actions_shape(n: usize, a: usize) -> String {
    format!("actions: u8 [{n}, {a}] ({} bytes)", n * a)
}

/// The actions tensor a step request of a session of `n` envs of `a` agents must carry
/// (`ACTION_SHAPE` if it has none). Checked by [`step_args`]; a server may check the session's
/// state in between.
pub fn step_actions(r: &pb::StepRequest, n: usize, a: usize) -> Result<&pb::Tensor, WireError> {
    r.actions.as_ref().ok_or_else(|| {
        WireError::new(
            ErrorCode::ActionShape,
            format!(
                "the step request has no actions tensor; expected {}",
                actions_shape(n, a)
            ),
        )
        .detail("expected", actions_shape(n, a))
    })
}

/// Checks a step's action tensor (dtype and shape; values are checked by the env) and decodes
/// its hold flags, `u8 [n]`, each 0 or 1 (`ACTION_SHAPE` if either is wrong).
pub fn step_args<'a>(
    actions: &'a pb::Tensor,
    hold: Option<&pb::Tensor>,
    n: usize,
    a: usize,
) -> Result<StepArgs<'a>, WireError> {
    check_actions(actions, n, a)?;
    let hold = hold.map(|t| hold_flags(t, n)).transpose()?;
    Ok(StepArgs {
        actions: &actions.data,
        hold,
    })
}

fn check_actions(t: &pb::Tensor, n: usize, a: usize) -> Result<(), WireError> {
    let Some(m) = mismatch(t, DType::U8, &[n, a]) else {
        return Ok(());
    };
    let expected = actions_shape(n, a);
    let problem = match m {
        Mismatch::DType => format!("dtype is {}", crate::tensor::dtype_name(t.dtype)),
        Mismatch::Shape => format!("shape is {:?}", t.shape),
        Mismatch::Bytes { .. } => format!("data has {} bytes", t.data.len()),
    };
    Err(WireError::new(
        ErrorCode::ActionShape,
        format!("actions: {problem}; expected {expected}"),
    )
    .detail("expected", expected))
}

fn hold_flags(t: &pb::Tensor, n: usize) -> Result<Vec<bool>, WireError> {
    let expected = format!("hold: u8 [{n}], each 0 or 1");
    let bad = |problem: String| {
        WireError::new(
            ErrorCode::ActionShape,
            format!("hold: {problem}; expected {expected}"),
        )
        .detail("expected", expected.clone())
    };
    match mismatch(t, DType::U8, &[n]) {
        None => {}
        Some(Mismatch::DType) => return Err(bad(format!("dtype is {}", t.dtype))),
        Some(Mismatch::Shape | Mismatch::Bytes { .. }) => {
            return Err(bad(format!(
                "shape is {:?} with {} bytes",
                t.shape,
                t.data.len()
            )));
        }
    }
    t.data
        .iter()
        .enumerate()
        .map(|(i, &v)| match v {
            0 | 1 => Ok(v == 1),
            _ => Err(bad(format!("hold[{i}] is {v}"))),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn code(e: &WireError) -> ErrorCode {
        e.code
    }

    #[test]
    fn a_built_step_request_passes_the_servers_checks() {
        let r = step_request(
            "t",
            "c",
            &[1, 2, 3, 0, 1, 2],
            (3, 2),
            Some(&[true, false, true]),
        );
        let actions = step_actions(&r, 3, 2).unwrap();
        let args = step_args(actions, r.hold.as_ref(), 3, 2).unwrap();
        assert_eq!(args.actions, [1, 2, 3, 0, 1, 2]);
        assert_eq!(args.hold, Some(vec![true, false, true]));
        let r = step_request("t", "c", &[0; 4], (4, 1), None);
        let args = step_args(step_actions(&r, 4, 1).unwrap(), None, 4, 1).unwrap();
        assert!(args.hold.is_none());
    }

    #[test]
    fn bad_step_tensors_are_action_shape_errors_that_say_what_was_expected() {
        let mut r = step_request("t", "c", &[1; 4], (2, 2), None);
        // A session of 4 envs of 1 agent: the same bytes in the wrong shape.
        let e = step_args(step_actions(&r, 4, 1).unwrap(), None, 4, 1).unwrap_err();
        assert_eq!(code(&e), ErrorCode::ActionShape);
        assert_eq!(
            e.message,
            "actions: shape is [2, 2]; expected actions: u8 [4, 1] (4 bytes)"
        );
        assert_eq!(e.details["expected"], "actions: u8 [4, 1] (4 bytes)");
        r.actions.as_mut().unwrap().dtype = pb::DType::DtypeF32 as i32;
        let e = step_args(step_actions(&r, 2, 2).unwrap(), None, 2, 2).unwrap_err();
        assert_eq!(
            e.message,
            "actions: dtype is DTYPE_F32; expected actions: u8 [2, 2] (4 bytes)"
        );
        r.actions = Some(u8_tensor("actions", vec![2, 2], vec![1; 3]));
        let e = step_args(step_actions(&r, 2, 2).unwrap(), None, 2, 2).unwrap_err();
        assert_eq!(
            e.message,
            "actions: data has 3 bytes; expected actions: u8 [2, 2] (4 bytes)"
        );
        r.actions = None;
        let e = step_actions(&r, 2, 2).unwrap_err();
        assert_eq!(code(&e), ErrorCode::ActionShape);
        let actions = u8_tensor("actions", vec![2, 2], vec![1; 4]);
        let hold = u8_tensor("hold", vec![2], vec![0, 2]);
        let e = step_args(&actions, Some(&hold), 2, 2).unwrap_err();
        assert_eq!(
            e.message,
            "hold: hold[1] is 2; expected hold: u8 [2], each 0 or 1"
        );
        let hold = u8_tensor("hold", vec![3], vec![0, 1, 0]);
        let e = step_args(&actions, Some(&hold), 2, 2).unwrap_err();
        assert_eq!(
            e.message,
            "hold: shape is [3] with 3 bytes; expected hold: u8 [2], each 0 or 1"
        );
    }

    #[test]
    fn requests_carry_the_schema_version_and_the_callers_ids() {
        let config = EnvConfig::new("studio", 2, crona_sim::sensors::TeamPreset::Vla.agents());
        let m = make_request("c1", &config, None, true);
        assert_eq!(
            (m.schema_version, m.client_id.as_str()),
            (SCHEMA_VERSION, "c1")
        );
        assert!(m.compact_batches && m.eval.is_none());
        assert_eq!(m.config.unwrap().num_envs, 2);
        let r = reset_request("tok", "c1", Some(5));
        assert_eq!((r.token.as_str(), r.seed), ("tok", Some(5)));
        let c = close_request("tok", "c1");
        assert_eq!(
            (c.schema_version, c.token.as_str()),
            (SCHEMA_VERSION, "tok")
        );
        let r = render_request("tok", "c1", 3, None);
        assert_eq!((r.env, r.pixels_per_m), (3, None));
        assert_eq!(info_request().schema_version, SCHEMA_VERSION);
        assert!(check_version(SCHEMA_VERSION).is_ok());
        assert_eq!(
            check_version(2).unwrap_err().code,
            ErrorCode::UnsupportedVersion
        );
    }
}
