//! Batched tensors: one contiguous buffer per key, laid out `[env, agent, ...]`, row-major,
//! with a spec (name, dtype, shape, bounds) that any client can read.

use serde::{Deserialize, Serialize};

/// Element type of a tensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DType {
    F32,
    U8,
    U32,
}

impl DType {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            DType::F32 | DType::U32 => 4,
            DType::U8 => 1,
        }
    }

    /// The dtype's name.
    pub fn name(self) -> &'static str {
        match self {
            DType::F32 => "f32",
            DType::U8 => "u8",
            DType::U32 => "u32",
        }
    }
}

/// What a tensor holds, without its data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TensorSpec {
    /// Key, e.g. `depth`.
    pub name: String,
    pub dtype: DType,
    /// Full shape including the leading env axis (and, for per-agent keys, the agent axis).
    pub shape: Vec<usize>,
    /// For per-agent keys: which agents the second axis runs over, in order.
    pub agents: Option<Vec<usize>>,
    /// Inclusive value bounds.
    pub low: f32,
    pub high: f32,
    /// One line: meaning and unit.
    pub description: String,
}

impl TensorSpec {
    /// Elements per env.
    pub fn per_env(&self) -> usize {
        self.shape.iter().skip(1).product()
    }

    /// Total elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the tensor has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Tensor data.
#[derive(Clone, Debug, PartialEq)]
pub enum TensorData {
    F32(Vec<f32>),
    U8(Vec<u8>),
    U32(Vec<u32>),
}

impl TensorData {
    /// The elements, borrowed mutably.
    pub fn as_mut(&mut self) -> TensorMut<'_> {
        match self {
            TensorData::F32(v) => TensorMut::F32(v),
            TensorData::U8(v) => TensorMut::U8(v),
            TensorData::U32(v) => TensorMut::U32(v),
        }
    }
}

/// A tensor's elements borrowed mutably: the buffer a step writes one key into, either the
/// batch's own or one the caller owns (see [`super::SimVecEnv::step_into`]).
#[derive(Debug)]
pub enum TensorMut<'a> {
    F32(&'a mut [f32]),
    U8(&'a mut [u8]),
    U32(&'a mut [u32]),
}

impl<'a> TensorMut<'a> {
    pub fn dtype(&self) -> DType {
        match self {
            TensorMut::F32(_) => DType::F32,
            TensorMut::U8(_) => DType::U8,
            TensorMut::U32(_) => DType::U32,
        }
    }

    /// Elements.
    pub fn len(&self) -> usize {
        match self {
            TensorMut::F32(v) => v.len(),
            TensorMut::U8(v) => v.len(),
            TensorMut::U32(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The first `at` elements and the rest.
    pub fn split_at(self, at: usize) -> (TensorMut<'a>, TensorMut<'a>) {
        match self {
            TensorMut::F32(v) => {
                let (a, b) = v.split_at_mut(at);
                (TensorMut::F32(a), TensorMut::F32(b))
            }
            TensorMut::U8(v) => {
                let (a, b) = v.split_at_mut(at);
                (TensorMut::U8(a), TensorMut::U8(b))
            }
            TensorMut::U32(v) => {
                let (a, b) = v.split_at_mut(at);
                (TensorMut::U32(a), TensorMut::U32(b))
            }
        }
    }
}

/// Buffers the caller owns for every tensor a step writes: one per observation key, one per
/// final-observation key and one per state key, each in spec order, of the spec's dtype and
/// length (see [`super::SimVecEnv::step_into`]).
#[derive(Debug, Default)]
pub struct ObservationsMut<'a> {
    /// Current observations: every element is written.
    pub observations: Vec<TensorMut<'a>>,
    /// Final observations: only the rows of envs whose episode ended are written; the others
    /// keep what they held.
    pub final_observations: Vec<TensorMut<'a>>,
    /// Centralized-training tensors (empty unless the env has the state group): every
    /// element is written.
    pub state: Vec<&'a mut [f32]>,
}

/// A batched tensor: spec and data.
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    pub spec: TensorSpec,
    pub data: TensorData,
}

impl Tensor {
    /// A zero-filled tensor for a spec.
    pub fn zeros(spec: TensorSpec) -> Tensor {
        let n = spec.len();
        let data = match spec.dtype {
            DType::F32 => TensorData::F32(vec![0.0; n]),
            DType::U8 => TensorData::U8(vec![0; n]),
            DType::U32 => TensorData::U32(vec![0; n]),
        };
        Tensor { spec, data }
    }

    /// Little-endian bytes of the data (a view on little-endian hosts).
    pub fn as_bytes(&self) -> &[u8] {
        match &self.data {
            TensorData::F32(v) => bytemuck::cast_slice(v),
            TensorData::U8(v) => v,
            TensorData::U32(v) => bytemuck::cast_slice(v),
        }
    }

    /// The f32 data, if that is the dtype.
    pub fn f32s(&self) -> Option<&[f32]> {
        match &self.data {
            TensorData::F32(v) => Some(v),
            _ => None,
        }
    }

    /// The u8 data, if that is the dtype.
    pub fn u8s(&self) -> Option<&[u8]> {
        match &self.data {
            TensorData::U8(v) => Some(v),
            _ => None,
        }
    }
}
