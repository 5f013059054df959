//! The tensor codec: dtypes, specs, and tensor data as little-endian row-major bytes.

use crona_sim::env::{DType, EnvSpec, MAX_ENVS, Tensor, TensorData, TensorSpec};
use crona_sim::task::runner::MAX_AGENTS;

use crate::error::WireError;
use crate::pb::{self, ErrorCode};

/// The wire dtype of a sim dtype.
pub fn dtype_to_pb(d: DType) -> pb::DType {
    match d {
        DType::F32 => pb::DType::DtypeF32,
        DType::U8 => pb::DType::DtypeU8,
        DType::U32 => pb::DType::DtypeU32,
    }
}

/// The sim dtype of a wire dtype (`None` for unspecified or unknown values).
pub fn dtype_from_pb(d: i32) -> Option<DType> {
    match pb::DType::try_from(d).ok()? {
        pb::DType::DtypeF32 => Some(DType::F32),
        pb::DType::DtypeU8 => Some(DType::U8),
        pb::DType::DtypeU32 => Some(DType::U32),
        pb::DType::DtypeUnspecified => None,
    }
}

fn shape_u32(shape: &[usize]) -> Vec<u32> {
    shape.iter().map(|&d| d as u32).collect()
}

/// The wire form of a spec.
pub fn spec_to_pb(s: &TensorSpec) -> pb::TensorSpec {
    pb::TensorSpec {
        name: s.name.clone(),
        dtype: dtype_to_pb(s.dtype) as i32,
        shape: shape_u32(&s.shape),
        agents: s
            .agents
            .as_ref()
            .map(|a| a.iter().map(|&x| x as u32).collect())
            .unwrap_or_default(),
        low: s.low,
        high: s.high,
        description: s.description.clone(),
    }
}

/// A spec from its wire form.
pub fn spec_from_pb(s: &pb::TensorSpec) -> Result<TensorSpec, WireError> {
    let dtype = dtype_from_pb(s.dtype).ok_or_else(|| {
        WireError::invalid(
            &format!("spec {}.dtype", s.name),
            format!("{} is not a known dtype (f32, u8, u32)", s.dtype),
        )
    })?;
    Ok(TensorSpec {
        name: s.name.clone(),
        dtype,
        shape: s.shape.iter().map(|&d| d as usize).collect(),
        agents: (!s.agents.is_empty()).then(|| s.agents.iter().map(|&a| a as usize).collect()),
        low: s.low,
        high: s.high,
        description: s.description.clone(),
    })
}

/// An owned wire tensor of a sim tensor (copies the data; the step path encodes in place).
pub fn tensor_to_pb(t: &Tensor) -> pb::Tensor {
    pb::Tensor {
        name: t.spec.name.clone(),
        dtype: dtype_to_pb(t.spec.dtype) as i32,
        shape: shape_u32(&t.spec.shape),
        data: bytes::Bytes::copy_from_slice(t.as_bytes()),
    }
}

/// How a wire tensor differs from the dtype and shape it must have (the first difference).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Mismatch {
    DType,
    Shape,
    /// The data is not the `want` bytes the shape and dtype imply.
    Bytes {
        want: usize,
    },
}

/// The first way `t` differs from `dtype` and `shape`, if any: the one rule of what a tensor
/// must be, behind the reply decoder's [`check`] and the request checks (`request.rs`).
pub(crate) fn mismatch(t: &pb::Tensor, dtype: DType, shape: &[usize]) -> Option<Mismatch> {
    if dtype_from_pb(t.dtype) != Some(dtype) {
        return Some(Mismatch::DType);
    }
    if t.shape.len() != shape.len() || t.shape.iter().zip(shape).any(|(&g, &w)| g as usize != w) {
        return Some(Mismatch::Shape);
    }
    let want = shape.iter().product::<usize>() * dtype.size();
    (t.data.len() != want).then_some(Mismatch::Bytes { want })
}

/// A wire dtype's name (`DTYPE_F32`), or its number when it is no known dtype.
pub(crate) fn dtype_name(d: i32) -> String {
    pb::DType::try_from(d)
        .map(|d| d.as_str_name().to_string())
        .unwrap_or_else(|_| d.to_string())
}

/// Checks that a wire tensor has the given name, dtype and shape and exactly the bytes
/// they imply.
pub fn check(
    t: &pb::Tensor,
    name: &str,
    dtype: DType,
    shape: &[usize],
    code: ErrorCode,
) -> Result<(), WireError> {
    let want_shape = shape_u32(shape);
    let bad = |problem: String| {
        WireError::new(code, format!("tensor {name:?}: {problem}")).detail(
            "expected",
            format!("{name}: {} {:?}", dtype.name(), want_shape),
        )
    };
    if t.name != name {
        return Err(bad(format!("got a tensor named {:?}", t.name)));
    }
    match mismatch(t, dtype, shape) {
        None => Ok(()),
        Some(Mismatch::DType) => Err(bad(format!(
            "dtype is {}, must be {}",
            dtype_name(t.dtype),
            dtype.name()
        ))),
        Some(Mismatch::Shape) => Err(bad(format!(
            "shape is {:?}, must be {want_shape:?}",
            t.shape
        ))),
        Some(Mismatch::Bytes { want }) => Err(bad(format!(
            "data has {} bytes, shape × dtype size needs {want}",
            t.data.len()
        ))),
    }
}

/// Copies little-endian bytes into a sim tensor's data from element `at` on (lengths already
/// checked).
pub fn copy_bytes_at(src: &[u8], dst: &mut TensorData, at: usize) {
    match dst {
        TensorData::F32(v) => copy_le(src, &mut v[at..], f32::from_le_bytes),
        TensorData::U8(v) => v[at..at + src.len()].copy_from_slice(src),
        TensorData::U32(v) => copy_le(src, &mut v[at..], u32::from_le_bytes),
    }
}

/// Decodes little-endian 4-byte elements of `src` into `dst`.
pub fn copy_le<T>(src: &[u8], dst: &mut [T], f: fn([u8; 4]) -> T) {
    for (d, s) in dst.iter_mut().zip(src.chunks_exact(4)) {
        *d = f([s[0], s[1], s[2], s[3]]);
    }
}

/// The most bytes one batch may hold (observations, state and the per-step tensors of every
/// env): a protobuf message is less than 2 GiB, so no reply could carry a larger batch.
pub const MAX_BATCH_BYTES: u64 = i32::MAX as u64;

/// Checks that a spec from the wire describes a batch a client can hold, before anything is
/// allocated for it: 1..=[`MAX_ENVS`] envs, 1..=[`MAX_AGENTS`] agents with one sensor set
/// each, every observation and state tensor `[num_envs, ...]` (per-agent ones
/// `[num_envs, agents.len(), ...]` over ascending agents of the team), and at most
/// [`MAX_BATCH_BYTES`] in all, every size computed without overflow.
pub fn check_layout(spec: &EnvSpec) -> Result<(), WireError> {
    let (n, a) = (spec.num_envs, spec.num_agents);
    if !(1..=MAX_ENVS).contains(&n) {
        return Err(WireError::invalid(
            "spec.num_envs",
            format!("is {n}, must be in 1..={MAX_ENVS}"),
        ));
    }
    if !(1..=MAX_AGENTS).contains(&a) || spec.agent_sensors.len() != a {
        return Err(WireError::invalid(
            "spec.num_agents",
            format!(
                "is {a} with {} agent_sensors, must be in 1..={MAX_AGENTS} with one sensor set per agent",
                spec.agent_sensors.len()
            ),
        ));
    }
    let too_big = |what: &str| {
        WireError::invalid(
            what,
            format!(
                "the batch would hold over {MAX_BATCH_BYTES} bytes, must be at most that (the largest protobuf message)"
            ),
        )
    };
    // reward f32, terminated u8, truncated u8, collided u8 per agent, episode_id u32.
    let mut bytes = (n as u64) * (10 + a as u64);
    for (group, specs) in [("observations", &spec.observations), ("state", &spec.state)] {
        for (i, t) in specs.iter().enumerate() {
            let field = format!("spec.{group}[{i}].shape");
            if t.shape.first() != Some(&n) {
                return Err(WireError::invalid(
                    &field,
                    format!("is {:?}, must be [num_envs ({n}), ...]", t.shape),
                ));
            }
            if let Some(agents) = &t.agents {
                let ascending = agents.windows(2).all(|w| w[0] < w[1]);
                if t.shape.get(1) != Some(&agents.len())
                    || agents.is_empty()
                    || !ascending
                    || agents.iter().any(|&g| g >= a)
                {
                    return Err(WireError::invalid(
                        &field,
                        format!(
                            "is {:?} over agents {agents:?}, must be [num_envs, agents.len(), ...] over ascending agents below {a}",
                            t.shape
                        ),
                    ));
                }
            }
            let size = t
                .shape
                .iter()
                .try_fold(t.dtype.size() as u64, |acc, &d| acc.checked_mul(d as u64))
                .ok_or_else(|| too_big(&field))?;
            bytes = bytes.checked_add(size).ok_or_else(|| too_big(&field))?;
            if bytes > MAX_BATCH_BYTES {
                return Err(too_big(&field));
            }
        }
    }
    if bytes > MAX_BATCH_BYTES {
        return Err(too_big("spec.num_envs"));
    }
    Ok(())
}
