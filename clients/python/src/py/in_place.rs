//! The arrays of a `copy=False` env: allocated once and rewritten in place by every reset and
//! step. The simulator writes the observation tensors straight into them
//! (`SimVecEnv::step_into`), so a step allocates no array and copies nothing beyond what the
//! simulator writes anyway. As with Gymnasium's `copy=False`, the caller copies what it keeps
//! past the next call.
//!
//! Every output is a typed, shaped view of one numpy byte array (the arena), made once: a
//! step takes one numpy borrow for all of them, where one per array would cost more than
//! the writes themselves at small batch sizes.

use numpy::{PyArray1, PyArrayMethods, PyReadwriteArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PySlice, PyString, PyTuple};

use crona_sim::env::{Batch, DType, EnvSpec, ObservationsMut, TensorMut, TensorSpec};
use crona_sim::task::METRIC_NAMES;

use super::convert::Cache;
use super::errors::{SimulationError, StateError};

/// Arena regions start at multiples of this many bytes (aligned for every dtype).
const ALIGN: usize = 16;

/// One output's place in the arena.
struct Region {
    numpy_dtype: &'static str,
    shape: Vec<usize>,
    /// Bytes it holds, and bytes to the next region's start.
    bytes: usize,
    padded: usize,
}

impl Region {
    fn new(numpy_dtype: &'static str, element_bytes: usize, shape: Vec<usize>) -> Region {
        let bytes = element_bytes * shape.iter().product::<usize>();
        Region {
            numpy_dtype,
            shape,
            bytes,
            padded: bytes.div_ceil(ALIGN) * ALIGN,
        }
    }
}

/// Every output's region, in arena order: observations, final observations, state, reward,
/// terminated, truncated, collided, metrics (one row per metric), episode ids, final
/// episode ids.
pub(super) struct Layout {
    regions: Vec<Region>,
    /// Dtype of each observation key.
    dtypes: Vec<DType>,
    state_keys: usize,
    n: usize,
    a: usize,
}

impl Layout {
    fn of(spec: &EnvSpec) -> Layout {
        let (n, a) = (spec.num_envs, spec.num_agents);
        let tensor = |t: &TensorSpec| {
            Region::new(crate::numpy_dtype(t.dtype), t.dtype.size(), t.shape.clone())
        };
        let mut regions: Vec<Region> = spec.observations.iter().map(tensor).collect();
        regions.extend(spec.observations.iter().map(tensor));
        regions.extend(spec.state.iter().map(tensor));
        regions.extend([
            Region::new("float32", 4, vec![n]),
            Region::new("bool", 1, vec![n]),
            Region::new("bool", 1, vec![n]),
            Region::new("bool", 1, vec![n, a]),
            Region::new("float32", 4, vec![METRIC_NAMES.len(), n]),
            Region::new("uint32", 4, vec![n]),
            Region::new("uint32", 4, vec![n]),
        ]);
        Layout {
            regions,
            dtypes: spec.observations.iter().map(|t| t.dtype).collect(),
            state_keys: spec.state.len(),
            n,
            a,
        }
    }
}

/// Hands out the arena's regions in order.
struct Carver<'a, 'l> {
    rest: &'a mut [u8],
    regions: std::slice::Iter<'l, Region>,
}

impl<'a> Carver<'a, '_> {
    fn bytes(&mut self) -> PyResult<&'a mut [u8]> {
        let region = self
            .regions
            .next()
            .ok_or_else(|| SimulationError::new_err("internal error: arena layout"))?;
        let (head, tail) = std::mem::take(&mut self.rest).split_at_mut(region.padded);
        self.rest = tail;
        Ok(&mut head[..region.bytes])
    }

    fn f32s(&mut self) -> PyResult<&'a mut [f32]> {
        bytemuck::try_cast_slice_mut(self.bytes()?).map_err(internal("f32 region"))
    }

    fn u32s(&mut self) -> PyResult<&'a mut [u32]> {
        bytemuck::try_cast_slice_mut(self.bytes()?).map_err(internal("u32 region"))
    }

    fn tensor(&mut self, dtype: DType) -> PyResult<TensorMut<'a>> {
        Ok(match dtype {
            DType::F32 => TensorMut::F32(self.f32s()?),
            DType::U8 => TensorMut::U8(self.bytes()?),
            DType::U32 => TensorMut::U32(self.u32s()?),
        })
    }
}

/// The arena, the views the batch dict holds, and that dict's templates.
pub(super) struct InPlace {
    arena: Py<PyArray1<u8>>,
    layout: Layout,
    /// The batch dict and its nested dicts, with every view in place; each call returns
    /// fresh (shallow) copies.
    top: Py<PyDict>,
    nested: [(Py<PyString>, Py<PyDict>); 4],
    instruction: Py<PyList>,
}

/// The arena split into its regions, borrowed for one call.
pub(super) struct Borrowed<'py> {
    guard: PyReadwriteArray1<'py, u8>,
}

/// The arena's scalar regions, written after the pass.
pub(super) struct Scalars<'a> {
    reward: &'a mut [f32],
    terminated: &'a mut [u8],
    truncated: &'a mut [u8],
    collided: &'a mut [u8],
    metrics: &'a mut [f32],
    episode_id: &'a mut [u32],
    final_episode_id: &'a mut [u32],
}

fn internal(what: &str) -> impl Fn(bytemuck::PodCastError) -> PyErr + '_ {
    move |e| SimulationError::new_err(format!("internal error: arena {what}: {e:?}"))
}

impl<'py> Borrowed<'py> {
    /// The arena carved into its regions: the tensor buffers the simulator writes, and the
    /// scalar regions [`InPlace::finish`] writes.
    pub(super) fn regions<'a>(
        &'a mut self,
        layout: &Layout,
    ) -> PyResult<(ObservationsMut<'a>, Scalars<'a>)> {
        let rest = self
            .guard
            .as_slice_mut()
            .map_err(|e| SimulationError::new_err(format!("internal error: arena: {e}")))?;
        let mut c = Carver {
            rest,
            regions: layout.regions.iter(),
        };
        let observations = layout
            .dtypes
            .iter()
            .map(|&d| c.tensor(d))
            .collect::<PyResult<Vec<_>>>()?;
        let finals = layout
            .dtypes
            .iter()
            .map(|&d| c.tensor(d))
            .collect::<PyResult<Vec<_>>>()?;
        let state = (0..layout.state_keys)
            .map(|_| c.f32s())
            .collect::<PyResult<Vec<_>>>()?;
        let tensors = ObservationsMut {
            observations,
            final_observations: finals,
            state,
        };
        Ok((
            tensors,
            Scalars {
                reward: c.f32s()?,
                terminated: c.bytes()?,
                truncated: c.bytes()?,
                collided: c.bytes()?,
                metrics: c.f32s()?,
                episode_id: c.u32s()?,
                final_episode_id: c.u32s()?,
            },
        ))
    }
}

impl InPlace {
    /// A zero-filled arena for `spec`, its views, and an instruction list of empty tuples.
    pub(super) fn new(py: Python<'_>, spec: &EnvSpec, cache: &Cache) -> PyResult<InPlace> {
        let n = spec.num_envs;
        let layout = Layout::of(spec);
        let total: usize = layout.regions.iter().map(|r| r.padded).sum();
        let arena = PyArray1::<u8>::zeros(py, total, false);
        // One typed, shaped view per region.
        let mut offset = 0;
        let mut views = Vec::with_capacity(layout.regions.len());
        for r in &layout.regions {
            let range = PySlice::new(py, offset as isize, (offset + r.bytes) as isize, 1);
            let view = arena
                .get_item(range)?
                .call_method1("view", (r.numpy_dtype,))?
                .call_method1("reshape", (PyTuple::new(py, &r.shape)?,))?;
            views.push(view);
            offset += r.padded;
        }
        let mut views = views.into_iter();
        let mut next = || {
            views
                .next()
                .ok_or_else(|| SimulationError::new_err("internal error: arena views"))
        };
        let obs = PyDict::new(py);
        for key in &cache.observation_keys {
            obs.set_item(key.bind(py), next()?)?;
        }
        let fin = PyDict::new(py);
        for key in &cache.observation_keys {
            fin.set_item(key.bind(py), next()?)?;
        }
        let state = PyDict::new(py);
        for key in &cache.state_keys {
            state.set_item(key.bind(py), next()?)?;
        }
        let top = PyDict::new(py);
        top.set_item("reward", next()?)?;
        top.set_item("terminated", next()?)?;
        top.set_item("truncated", next()?)?;
        top.set_item("collided", next()?)?;
        let metrics = PyDict::new(py);
        let rows = next()?;
        for (m, key) in cache.metric_keys.iter().enumerate() {
            metrics.set_item(key.bind(py), rows.get_item(m)?)?;
        }
        top.set_item("episode_id", next()?)?;
        top.set_item("final_episode_id", next()?)?;
        let empty = PyTuple::empty(py);
        let instruction = PyList::new(py, (0..n).map(|_| empty.clone()))?;
        top.set_item("instruction", &instruction)?;
        let key = |k: &str| PyString::intern(py, k).unbind();
        Ok(InPlace {
            arena: arena.unbind(),
            layout,
            top: top.unbind(),
            nested: [
                (key("observations"), obs.unbind()),
                (key("final_observations"), fin.unbind()),
                (key("metrics"), metrics.unbind()),
                (key("state"), state.unbind()),
            ],
            instruction: instruction.unbind(),
        })
    }

    /// Borrows the arena for a call.
    pub(super) fn borrow<'py>(&self, py: Python<'py>) -> PyResult<Borrowed<'py>> {
        let guard = self.arena.bind(py).try_readwrite().map_err(|e| {
            StateError::new_err(format!(
                "the arrays of this copy=False env cannot be written ({e}): they are borrowed \
                 by other native code; copy what you keep"
            ))
        })?;
        Ok(Borrowed { guard })
    }

    pub(super) fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Writes the batch's scalar outputs into the arena (metrics and final ids zero where the
    /// env is not done, as in fresh batches; final-observation rows of such envs keep what
    /// they held), updates the instruction list, and returns fresh dicts of the views.
    /// `reset`: every env started an episode (its instruction changed).
    pub(super) fn finish<'py>(
        &self,
        py: Python<'py>,
        batch: &Batch,
        out: Scalars<'_>,
        reset: bool,
        cache: &mut Cache,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (n, a) = (self.layout.n, self.layout.a);
        out.reward.copy_from_slice(&batch.reward);
        // The simulator's flags are 0 or 1: numpy's bool bytes.
        out.terminated.copy_from_slice(&batch.terminated);
        out.truncated.copy_from_slice(&batch.truncated);
        out.collided.copy_from_slice(&batch.collided);
        out.episode_id.copy_from_slice(&batch.episode_id);
        let list = self.instruction.bind(py);
        for i in 0..n {
            let done = batch.done(i);
            let values = if done {
                batch.metrics[i].values()
            } else {
                Default::default()
            };
            for (m, v) in values.into_iter().enumerate() {
                out.metrics[m * n + i] = v;
            }
            out.final_episode_id[i] = if done { batch.final_episode_id[i] } else { 0 };
            if done || reset {
                let texts = &batch.instruction_text[i * a..(i + 1) * a];
                list.set_item(i, cache.instruction(py, i, texts)?)?;
            }
        }
        let d = self.top.bind(py).copy()?;
        for (key, nested) in &self.nested {
            d.set_item(key.bind(py), nested.bind(py).copy()?)?;
        }
        Ok(d)
    }
}
