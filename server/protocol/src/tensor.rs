//! The tensor codec: dtypes, specs, and tensor data as little-endian row-major bytes.

use crona_sim::env::{DType, Tensor, TensorData, TensorSpec};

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
    if dtype_from_pb(t.dtype) != Some(dtype) {
        let got = pb::DType::try_from(t.dtype)
            .map(|d| d.as_str_name().to_string())
            .unwrap_or_else(|_| t.dtype.to_string());
        return Err(bad(format!("dtype is {got}, must be {}", dtype.name())));
    }
    if t.shape != want_shape {
        return Err(bad(format!(
            "shape is {:?}, must be {want_shape:?}",
            t.shape
        )));
    }
    let bytes = shape.iter().product::<usize>() * dtype.size();
    if t.data.len() != bytes {
        return Err(bad(format!(
            "data has {} bytes, shape × dtype size needs {bytes}",
            t.data.len()
        )));
    }
    Ok(())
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
