//! Rust values → Python: fresh numpy arrays of tensors, the spec dict, the batch dict, and the
//! Python objects reused from batch to batch (`Cache`).

use std::sync::Arc;

use numpy::ndarray::{ArrayViewD, IxDyn};
use numpy::{Element, PyArray, PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crona_sim::env::{Batch, DType, EnvSpec, Tensor, TensorData, TensorSpec};
use crona_sim::task::METRIC_NAMES;

use super::errors::SimulationError;
use crate::numpy_dtype;

/// A fresh numpy array holding a copy of `data`, shaped `shape` (one Python object, its
/// memory numpy's own).
fn array<'py, T: Element + Copy>(
    py: Python<'py>,
    data: &[T],
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let view = ArrayViewD::from_shape(IxDyn(shape), data)
        .map_err(|e| SimulationError::new_err(format!("internal error: array shape: {e}")))?;
    Ok(PyArray::from_array(py, &view).into_any())
}

fn bools<'py>(py: Python<'py>, flags: &[u8], shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let a = PyArray::<bool, _>::zeros(py, IxDyn(shape), false);
    {
        let mut w = a.readwrite();
        let to = w
            .as_slice_mut()
            .map_err(|e| SimulationError::new_err(format!("internal error: {e}")))?;
        for (t, &f) in to.iter_mut().zip(flags) {
            *t = f != 0;
        }
    }
    Ok(a.into_any())
}

fn tensor_array<'py>(py: Python<'py>, t: &Tensor) -> PyResult<Bound<'py, PyAny>> {
    match &t.data {
        TensorData::F32(v) => array(py, v, &t.spec.shape),
        TensorData::U8(v) => array(py, v, &t.spec.shape),
        TensorData::U32(v) => array(py, v, &t.spec.shape),
    }
}

/// A zero-filled array with the rows `i` of `data` (`per` elements each) where `done[i]`.
fn rows_where<'py, T: Element + Copy>(
    py: Python<'py>,
    data: &[T],
    shape: &[usize],
    per: usize,
    done: &[bool],
) -> PyResult<Bound<'py, PyAny>> {
    let a = PyArray::<T, _>::zeros(py, IxDyn(shape), false);
    {
        let mut w = a.readwrite();
        let to = w
            .as_slice_mut()
            .map_err(|e| SimulationError::new_err(format!("internal error: {e}")))?;
        for (i, _) in done.iter().enumerate().filter(|(_, d)| **d) {
            to[i * per..(i + 1) * per].copy_from_slice(&data[i * per..(i + 1) * per]);
        }
    }
    Ok(a.into_any())
}

fn final_array<'py>(
    py: Python<'py>,
    t: &Tensor,
    done: &[bool],
    any_done: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let per = t.spec.per_env();
    let shape = &t.spec.shape;
    if !any_done {
        // Nothing ended: zeros, from calloc (pages the caller never reads are never touched).
        return Ok(match t.spec.dtype {
            DType::F32 => PyArray::<f32, _>::zeros(py, IxDyn(shape), false).into_any(),
            DType::U8 => PyArray::<u8, _>::zeros(py, IxDyn(shape), false).into_any(),
            DType::U32 => PyArray::<u32, _>::zeros(py, IxDyn(shape), false).into_any(),
        });
    }
    match &t.data {
        TensorData::F32(v) => rows_where(py, v, shape, per, done),
        TensorData::U8(v) => rows_where(py, v, shape, per, done),
        TensorData::U32(v) => rows_where(py, v, shape, per, done),
    }
}

fn spec_tensor<'py>(py: Python<'py>, t: &TensorSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &t.name)?;
    d.set_item("dtype", numpy_dtype(t.dtype))?;
    d.set_item("shape", t.shape.clone())?;
    d.set_item("agents", t.agents.clone())?;
    d.set_item("low", t.low)?;
    d.set_item("high", t.high)?;
    d.set_item("description", &t.description)?;
    Ok(d)
}

pub(super) fn spec_dict<'py>(py: Python<'py>, spec: &EnvSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("scene", &spec.scene)?;
    d.set_item("scene_hash", &spec.scene_hash)?;
    d.set_item("num_envs", spec.num_envs)?;
    d.set_item("num_agents", spec.num_agents)?;
    let sensors: Vec<Vec<&str>> = spec
        .agent_sensors
        .iter()
        .map(|s| s.iter().map(|x| x.name()).collect())
        .collect();
    d.set_item("agent_sensors", sensors)?;
    d.set_item("num_actions", spec.num_actions)?;
    d.set_item("horizon", spec.horizon)?;
    d.set_item("split", spec.split.name())?;
    d.set_item("episodes", spec.episodes)?;
    let r = &spec.reward;
    let reward = PyDict::new(py);
    reward.set_item(
        "design",
        match r.design {
            crona_sim::task::RewardDesign::SingleObject => "single_object",
            crona_sim::task::RewardDesign::MultiObject => "multi_object",
        },
    )?;
    reward.set_item("slack", r.slack)?;
    reward.set_item("success_reward", r.success_reward)?;
    reward.set_item("success_scale", r.success_scale)?;
    reward.set_item("distance_scale", r.distance_scale)?;
    reward.set_item("progressive_distance_scale", r.progressive_distance_scale)?;
    reward.set_item("stop_penalty", r.stop_penalty)?;
    d.set_item("reward", reward)?;
    let obs = PyList::empty(py);
    for t in &spec.observations {
        obs.append(spec_tensor(py, t)?)?;
    }
    d.set_item("observations", obs)?;
    let state = PyList::empty(py);
    for t in &spec.state {
        state.append(spec_tensor(py, t)?)?;
    }
    d.set_item("state", state)?;
    d.set_item("metrics", METRIC_NAMES.to_vec())?;
    Ok(d)
}

/// Python objects reused across batches: interned keys, and each env's instruction tuple (the text
/// only changes at reset; tuples are immutable, so sharing one across batches is safe).
pub(super) struct Cache {
    pub(super) observation_keys: Vec<Py<PyString>>,
    pub(super) state_keys: Vec<Py<PyString>>,
    pub(super) metric_keys: Vec<Py<PyString>>,
    texts: Vec<Option<TextRow>>,
}

/// One env's instruction texts and the tuple holding them.
type TextRow = (Vec<Arc<str>>, Py<PyTuple>);

impl Cache {
    pub(super) fn new(py: Python<'_>, spec: &EnvSpec) -> Cache {
        let keys = |specs: &[TensorSpec]| {
            specs
                .iter()
                .map(|t| PyString::intern(py, &t.name).unbind())
                .collect()
        };
        Cache {
            observation_keys: keys(&spec.observations),
            state_keys: keys(&spec.state),
            metric_keys: METRIC_NAMES
                .iter()
                .map(|m| PyString::intern(py, m).unbind())
                .collect(),
            texts: (0..spec.num_envs).map(|_| None).collect(),
        }
    }

    pub(super) fn instruction<'py>(
        &mut self,
        py: Python<'py>,
        env: usize,
        texts: &[Arc<str>],
    ) -> PyResult<Bound<'py, PyTuple>> {
        let slot = &mut self.texts[env];
        let same = matches!(slot, Some((cached, _))
            if cached.len() == texts.len() && cached.iter().zip(texts).all(|(x, y)| Arc::ptr_eq(x, y)));
        if !same {
            let tuple = PyTuple::new(py, texts.iter().map(|t| t.as_ref()))?;
            *slot = Some((texts.to_vec(), tuple.unbind()));
        }
        match slot {
            Some((_, t)) => Ok(t.bind(py).clone()),
            None => Err(SimulationError::new_err(
                "internal error: instruction cache",
            )),
        }
    }
}

/// One batch as the dict every backend returns (see `_native.pyi`).
pub(super) fn batch_dict<'py>(
    py: Python<'py>,
    batch: &Batch,
    cache: &mut Cache,
    n: usize,
    a: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let done: Vec<bool> = (0..n).map(|i| batch.done(i)).collect();
    let any_done = done.iter().any(|&x| x);
    let obs = PyDict::new(py);
    for (t, key) in batch.observations.iter().zip(&cache.observation_keys) {
        obs.set_item(key.bind(py), tensor_array(py, t)?)?;
    }
    d.set_item(pyo3::intern!(py, "observations"), obs)?;
    let fin = PyDict::new(py);
    for (t, key) in batch.final_observations.iter().zip(&cache.observation_keys) {
        fin.set_item(key.bind(py), final_array(py, t, &done, any_done)?)?;
    }
    d.set_item(pyo3::intern!(py, "final_observations"), fin)?;
    d.set_item(pyo3::intern!(py, "reward"), array(py, &batch.reward, &[n])?)?;
    d.set_item(
        pyo3::intern!(py, "terminated"),
        bools(py, &batch.terminated, &[n])?,
    )?;
    d.set_item(
        pyo3::intern!(py, "truncated"),
        bools(py, &batch.truncated, &[n])?,
    )?;
    d.set_item(
        pyo3::intern!(py, "collided"),
        bools(py, &batch.collided, &[n, a])?,
    )?;
    let metrics = PyDict::new(py);
    let mut columns: Vec<Vec<f32>> = (0..METRIC_NAMES.len()).map(|_| vec![0.0; n]).collect();
    if any_done {
        for (i, m) in batch.metrics.iter().enumerate().filter(|(i, _)| done[*i]) {
            for (column, v) in columns.iter_mut().zip(m.values()) {
                column[i] = v;
            }
        }
    }
    for (column, key) in columns.into_iter().zip(&cache.metric_keys) {
        metrics.set_item(key.bind(py), PyArray1::from_vec(py, column))?;
    }
    d.set_item(pyo3::intern!(py, "metrics"), metrics)?;
    d.set_item(
        pyo3::intern!(py, "episode_id"),
        array(py, &batch.episode_id, &[n])?,
    )?;
    let mut final_ids = vec![0u32; n];
    if any_done {
        for (i, id) in final_ids.iter_mut().enumerate().filter(|(i, _)| done[*i]) {
            *id = batch.final_episode_id[i];
        }
    }
    d.set_item(
        pyo3::intern!(py, "final_episode_id"),
        PyArray1::from_vec(py, final_ids),
    )?;
    let rows = batch.instruction_text.chunks_exact(a).enumerate();
    let tuples = rows
        .map(|(i, row)| cache.instruction(py, i, row))
        .collect::<PyResult<Vec<_>>>()?;
    let texts = PyList::new(py, tuples)?;
    d.set_item(pyo3::intern!(py, "instruction"), texts)?;
    let state = PyDict::new(py);
    for (t, key) in batch.state.iter().zip(&cache.state_keys) {
        state.set_item(key.bind(py), tensor_array(py, t)?)?;
    }
    d.set_item(pyo3::intern!(py, "state"), state)?;
    Ok(d)
}
