//! `crona._native`: the in-process vectorized env for Python.
//!
//! By default every output is a fresh numpy array (never a view of a buffer the next step
//! rewrites); with `copy=False` the env returns its own arrays, rewritten in place
//! (`in_place`). The GIL is released while the envs step, and every failure is a subclass of
//! `crona.CronaError` (a panic inside the simulator too: it is caught and raised as
//! `SimulationError`).

mod in_place;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use numpy::ndarray::{ArrayViewD, IxDyn};
use numpy::{
    Element, PyArray, PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crona_sim::env::{
    Batch, DType, EnvError, EnvSpec, ObservationsMut, SimVecEnv, Tensor, TensorData, TensorSpec,
    VecEnv,
};
use crona_sim::task::runner::NUM_ACTIONS;
use crona_sim::task::{METRIC_NAMES, METRICS};

use crona_eval::{EvalPlan, EvalRecord, EvalTracker, PolicyMode, Submission};

use crate::{Options, Team, env_config, numpy_dtype};

/// What [`NativeVecEnv::run`] does.
#[derive(Clone, Copy)]
enum Op {
    Reset(Option<u64>),
    /// A step; `hold`: with the env's hold flags.
    Step {
        hold: bool,
    },
}

impl Op {
    /// Runs on the env, writing the tensors into `out` when given, else into the env's batch.
    fn apply<'e>(
        self,
        env: &'e mut SimVecEnv,
        actions: &[u8],
        hold: &[bool],
        out: Option<ObservationsMut<'_>>,
    ) -> Result<&'e Batch, EnvError> {
        match (self, out) {
            (Op::Reset(seed), None) => env.reset(seed),
            (Op::Reset(seed), Some(out)) => env.reset_into(seed, out),
            (Op::Step { hold: true }, out) => env.step_holding(actions, hold, out),
            (Op::Step { hold: false }, None) => env.step(actions),
            (Op::Step { hold: false }, Some(out)) => env.step_into(actions, out),
        }
    }
}

create_exception!(
    crona,
    CronaError,
    PyException,
    "Root of every error crona raises."
);
create_exception!(
    crona,
    ConfigError,
    CronaError,
    "The env could not be built from these options (scene, team, num_envs, split, horizon, ...)."
);
create_exception!(
    crona,
    ActionError,
    CronaError,
    "The actions passed to step have the wrong type, shape or values."
);
create_exception!(
    crona,
    StateError,
    CronaError,
    "The call does not fit the env's state: step before reset, a closed env, or an env in use by another thread."
);
create_exception!(
    crona,
    ForbiddenError,
    CronaError,
    "The call is not allowed on this env: an evaluation refuses reseeding, a second reset, stepping past its end and privileged options."
);
create_exception!(
    crona,
    StoreError,
    CronaError,
    "The result store could not be opened or written (the message names the file)."
);
create_exception!(
    crona,
    SimulationError,
    CronaError,
    "The simulator failed while resetting or stepping (an internal error: please report it)."
);

fn env_error(e: EnvError) -> PyErr {
    match e {
        EnvError::NotReset => StateError::new_err(e.to_string()),
        EnvError::Forbidden(_) => ForbiddenError::new_err(e.to_string()),
        EnvError::ActionCount { .. } | EnvError::ActionOutOfRange { .. } => {
            ActionError::new_err(e.to_string())
        }
        EnvError::Acoustics(_) | EnvError::Buffers(_) => SimulationError::new_err(e.to_string()),
        _ => ConfigError::new_err(e.to_string()),
    }
}

fn panic_error(what: &str, payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    SimulationError::new_err(format!("internal error while {what}: {message}"))
}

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

fn spec_dict<'py>(py: Python<'py>, spec: &EnvSpec) -> PyResult<Bound<'py, PyDict>> {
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

/// Parses `team`: a string (`"crona"`, `"depth+pose,audio+pose"`) or one entry per agent, each
/// a `"depth+pose"` string or a list of sensor names.
fn parse_team_arg(team: &Bound<'_, PyAny>) -> PyResult<Team> {
    if let Ok(s) = team.cast::<PyString>() {
        return Ok(Team::Text(s.to_str()?.to_string()));
    }
    let bad = || {
        ConfigError::new_err(
            "team: must be a preset name (single, vla, ala, avla, crona), a string like \
             'depth+pose,audio+pose', or one list of sensor names per agent",
        )
    };
    let mut agents = Vec::new();
    for item in team.try_iter().map_err(|_| bad())? {
        let item = item?;
        if let Ok(s) = item.cast::<PyString>() {
            agents.push(s.to_str()?.split('+').map(str::to_string).collect());
        } else {
            let mut names = Vec::new();
            for name in item.try_iter().map_err(|_| bad())? {
                names.push(name?.extract::<String>().map_err(|_| bad())?);
            }
            agents.push(names);
        }
    }
    Ok(Team::Agents(agents))
}

/// Copies an integer action array into `out` (checking dtype, shape and range).
fn read_actions(
    actions: &Bound<'_, PyAny>,
    num_envs: usize,
    num_agents: usize,
    out: &mut Vec<u8>,
) -> PyResult<()> {
    let array = actions.cast::<PyUntypedArray>().map_err(|_| {
        ActionError::new_err(format!(
            "actions: expected a numpy integer array shaped [{num_envs}, {num_agents}] or [{}], got {}",
            num_envs * num_agents,
            actions
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    let shape = array.shape();
    let expected = num_envs * num_agents;
    let ok = match shape {
        [n] => *n == expected,
        [n, a] => *n == num_envs && *a == num_agents,
        _ => false,
    };
    if !ok {
        return Err(ActionError::new_err(format!(
            "actions: shape {shape:?}, expected [{num_envs}, {num_agents}] (num_envs, num_agents) or [{expected}]"
        )));
    }
    let dtype = array.dtype();
    let kind = dtype.kind();
    if kind != b'i' && kind != b'u' {
        return Err(ActionError::new_err(format!(
            "actions: dtype {}, expected an integer dtype (values 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT)",
            dtype.str().map(|s| s.to_string()).unwrap_or_default()
        )));
    }
    out.clear();
    macro_rules! copy_as {
        ($($t:ty),*) => {
            $(
                if let Ok(a) = array.cast::<PyArrayDyn<$t>>() {
                    let r = a.readonly();
                    let mut push = |i: usize, v: $t| -> PyResult<()> {
                        #[allow(unused_comparisons)]
                        let in_range = v >= 0 && (v as u64) < NUM_ACTIONS as u64;
                        if !in_range {
                            return Err(ActionError::new_err(format!(
                                "actions[{i}] (env {}, agent {}) is {v}; allowed: 0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT",
                                i / num_agents, i % num_agents
                            )));
                        }
                        out.push(v as u8);
                        Ok(())
                    };
                    match r.as_slice() {
                        Ok(s) => for (i, &v) in s.iter().enumerate() { push(i, v)?; },
                        Err(_) => for (i, &v) in r.as_array().iter().enumerate() { push(i, v)?; },
                    }
                    return Ok(());
                }
            )*
        };
    }
    copy_as!(u8, i64, i32, u32, u64, i8, i16, u16);
    Err(ActionError::new_err(format!(
        "actions: unsupported integer dtype {}",
        dtype.str().map(|s| s.to_string()).unwrap_or_default()
    )))
}

/// Reads a hold mask: a numpy bool array shaped `[num_envs]`.
fn read_hold(hold: &Bound<'_, PyAny>, num_envs: usize) -> PyResult<Vec<bool>> {
    let bad = || {
        ActionError::new_err(format!(
            "hold: expected a numpy bool array shaped [{num_envs}] (True: the env does not move this step)"
        ))
    };
    let array = hold.cast::<PyArrayDyn<bool>>().map_err(|_| bad())?;
    if array.shape() != [num_envs] {
        return Err(bad());
    }
    Ok(array.readonly().as_array().iter().copied().collect())
}

/// Python objects reused across batches: interned keys, and each env's instruction tuple (the text
/// only changes at reset; tuples are immutable, so sharing one across batches is safe).
struct Cache {
    observation_keys: Vec<Py<PyString>>,
    state_keys: Vec<Py<PyString>>,
    metric_keys: Vec<Py<PyString>>,
    texts: Vec<Option<TextRow>>,
}

/// One env's instruction texts and the tuple holding them.
type TextRow = (Vec<Arc<str>>, Py<PyTuple>);

impl Cache {
    fn new(py: Python<'_>, spec: &EnvSpec) -> Cache {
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

    fn instruction<'py>(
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
fn batch_dict<'py>(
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

/// The in-process vectorized env: `num_envs` envs of a team of agents in one benchmark scene.
#[pyclass(module = "crona._native", name = "NativeVecEnv")]
pub struct NativeVecEnv {
    env: Option<SimVecEnv>,
    /// Set for an evaluation env (`evaluation=True`).
    eval: Option<EvalTracker>,
    num_envs: usize,
    num_agents: usize,
    actions: Vec<u8>,
    /// The hold flags of the latest step that had them.
    hold: Vec<bool>,
    cache: Cache,
    /// Set for a `copy=False` env: the arrays every call rewrites.
    in_place: Option<in_place::InPlace>,
}

impl NativeVecEnv {
    fn env(&mut self) -> PyResult<&mut SimVecEnv> {
        self.env
            .as_mut()
            .ok_or_else(|| StateError::new_err("the env is closed"))
    }

    /// Runs a reset or step on the env without the GIL (catching panics; an evaluation env
    /// checks and records it), then converts its batch.
    fn run<'py>(
        slf: &Bound<'py, Self>,
        op: Op,
        actions: Option<&Bound<'py, PyAny>>,
        hold: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let what = match op {
            Op::Reset(_) => "resetting",
            Op::Step { .. } => "stepping",
        };
        let py = slf.py();
        let mut this = slf
            .try_borrow_mut()
            .map_err(|_| StateError::new_err("the env is in use by another thread"))?;
        let this = &mut *this;
        let (n, a) = (this.num_envs, this.num_agents);
        if let Some(actions) = actions {
            read_actions(actions, n, a, &mut this.actions)?;
        }
        if let Some(hold) = hold {
            this.hold = read_hold(hold, n)?;
        }
        let env = this
            .env
            .as_mut()
            .ok_or_else(|| StateError::new_err("the env is closed"))?;
        if let Some(tracker) = &this.eval {
            match op {
                Op::Reset(seed) => tracker.check_reset(seed),
                Op::Step { .. } => tracker.check_step(),
            }
            .map_err(|e| env_error(e.into()))?;
        }
        let (acts, hold) = (&this.actions, &this.hold);
        // A copy=False env's arena stays borrowed (no other native code may touch it) until
        // every output is written.
        let mut borrowed = this.in_place.as_ref().map(|a| a.borrow(py)).transpose()?;
        let (out, scalars) = match (&mut borrowed, &this.in_place) {
            (Some(b), Some(arrays)) => {
                let (out, scalars) = b.regions(arrays.layout())?;
                (Some(out), Some(scalars))
            }
            _ => (None, None),
        };
        let batch = py
            .detach(|| {
                catch_unwind(AssertUnwindSafe(move || {
                    // Moved, not reborrowed: the batch borrows the env for the caller.
                    let env = env;
                    op.apply(env, acts, hold, out)
                }))
            })
            .map_err(|p| panic_error(what, p))?
            .map_err(env_error)?;
        if let Some(tracker) = &mut this.eval {
            match op {
                Op::Reset(_) => tracker.on_reset(),
                Op::Step { .. } => tracker.on_step(batch).map_err(|e| env_error(e.into()))?,
            }
        }
        match (&this.in_place, scalars) {
            (Some(arrays), Some(scalars)) => arrays.finish(
                py,
                batch,
                scalars,
                matches!(op, Op::Reset(_)),
                &mut this.cache,
            ),
            _ => batch_dict(py, batch, &mut this.cache, n, a),
        }
    }
}

#[pymethods]
impl NativeVecEnv {
    /// Builds `num_envs` envs of `team` in benchmark scene `scene` (see `crona.make_vec`).
    #[new]
    #[pyo3(signature = (
        scene, num_envs, team = None, *, split = "train", seed = 0, horizon = None,
        state = false, order = "random", depth_resolution = 16, threads = None,
        ir_cache_mb = None, evaluation = false, copy = true
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: &str,
        num_envs: i64,
        team: Option<&Bound<'_, PyAny>>,
        split: &str,
        seed: i64,
        horizon: Option<i64>,
        state: bool,
        order: &str,
        depth_resolution: i64,
        threads: Option<i64>,
        ir_cache_mb: Option<i64>,
        evaluation: bool,
        copy: bool,
    ) -> PyResult<NativeVecEnv> {
        let count = |field: &str, v: i64| -> PyResult<usize> {
            usize::try_from(v)
                .map_err(|_| ConfigError::new_err(format!("{field}: is {v}, must be >= 0")))
        };
        let mut options = Options::new(scene, count("num_envs", num_envs)?);
        if let Some(team) = team {
            options.team = parse_team_arg(team)?;
        }
        options.split = split.to_string();
        options.seed = u64::try_from(seed)
            .map_err(|_| ConfigError::new_err(format!("seed: is {seed}, must be >= 0")))?;
        options.horizon = match horizon {
            None => None,
            Some(h) => Some(u32::try_from(h).map_err(|_| {
                ConfigError::new_err(format!("horizon: is {h}, must be in 1..=4294967295"))
            })?),
        };
        options.state = state;
        options.order = order.to_string();
        options.depth_resolution = count("depth_resolution", depth_resolution)?;
        options.threads = threads.map(|t| count("threads", t)).transpose()?;
        options.ir_cache_mb = ir_cache_mb.map(|mb| count("ir_cache_mb", mb)).transpose()?;
        let config = env_config(&options).map_err(|e| ConfigError::new_err(e.to_string()))?;
        let plan = if evaluation {
            let plan = EvalPlan::for_scene(&config.scene).map_err(|e| env_error(e.into()))?;
            crona_eval::protocol::check_config(&config, &plan).map_err(|e| env_error(e.into()))?;
            Some(plan)
        } else {
            None
        };
        // Building may cast rays and load acoustics for seconds: without the GIL.
        let env = py
            .detach(|| catch_unwind(AssertUnwindSafe(|| SimVecEnv::new(&config))))
            .map_err(|p| panic_error("building the env", p))?
            .map_err(env_error)?;
        let spec = env.spec();
        let (n, a) = (spec.num_envs, spec.num_agents);
        let cache = Cache::new(py, spec);
        let in_place = (!copy)
            .then(|| in_place::InPlace::new(py, spec, &cache))
            .transpose()?;
        let eval = plan
            .map(|plan| EvalTracker::new(plan, spec))
            .transpose()
            .map_err(|e| env_error(e.into()))?;
        Ok(NativeVecEnv {
            eval,
            env: Some(env),
            num_envs: n,
            num_agents: a,
            actions: Vec::with_capacity(n * a),
            hold: Vec::with_capacity(n),
            cache,
            in_place,
        })
    }

    /// Static facts as a dict: scene, counts, sensors, horizon, reward, and the name, dtype,
    /// shape (with the env axis), agents, bounds and description of every tensor.
    #[getter]
    fn spec<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let spec = self.env()?.spec().clone();
        spec_dict(py, &spec)
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    #[getter]
    fn num_agents(&self) -> usize {
        self.num_agents
    }

    #[getter]
    fn closed(&self) -> bool {
        self.env.is_none()
    }

    /// Starts every env on a new episode; `seed` reseeds every env's episode stream from
    /// (seed, env index) first. Returns the batch dict (see the stubs).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(slf: &Bound<'py, Self>, seed: Option<i64>) -> PyResult<Bound<'py, PyDict>> {
        let seed = seed
            .map(|s| {
                u64::try_from(s)
                    .map_err(|_| ConfigError::new_err(format!("seed: is {s}, must be >= 0")))
            })
            .transpose()?;
        Self::run(slf, Op::Reset(seed), None, None)
    }

    /// Steps every env with one action per (env, agent): an integer array shaped
    /// `[num_envs, num_agents]` or flat. With `hold` (a bool array `[num_envs]`), the envs
    /// flagged do not move: they show what they showed, with reward 0 and no flags, and their
    /// actions are ignored (Gymnasium's NEXT_STEP autoreset). Returns the batch dict.
    #[pyo3(signature = (actions, hold = None))]
    fn step<'py>(
        slf: &Bound<'py, Self>,
        actions: &Bound<'py, PyAny>,
        hold: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let op = Op::Step {
            hold: hold.is_some(),
        };
        Self::run(slf, op, Some(actions), hold)
    }

    /// An evaluation env's plan: `{"episode_ids", "episode_set", "protocol_version"}`
    /// (`None` for an ordinary env).
    #[getter]
    fn eval_plan<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(tracker) = &self.eval else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("episode_ids", tracker.plan().episode_ids.clone())?;
        d.set_item("episode_set", tracker.plan().episode_set.clone())?;
        d.set_item("protocol_version", crona_eval::PROTOCOL_VERSION)?;
        Ok(Some(d))
    }

    /// An evaluation env's progress: `(episodes recorded, episodes in the plan)`.
    #[getter]
    fn eval_progress(&self) -> Option<(usize, usize)> {
        self.eval.as_ref().map(|t| {
            let p = t.progress();
            (p.done, p.total)
        })
    }

    /// An evaluation env's record as JSON, once complete (`None` before).
    #[pyo3(signature = (policy_mode = "deterministic"))]
    fn eval_record(&self, policy_mode: &str) -> PyResult<Option<String>> {
        let Some(tracker) = &self.eval else {
            return Err(StateError::new_err(
                "not an evaluation env (evaluation=False)",
            ));
        };
        let mode: PolicyMode = policy_mode.parse().map_err(ConfigError::new_err)?;
        tracker
            .record(mode)
            .map(|r| serde_json::to_string(&r))
            .transpose()
            .map_err(|e| SimulationError::new_err(e.to_string()))
    }

    /// Frees the envs; later calls raise `StateError`.
    fn close(&mut self) {
        self.env = None;
    }

    fn __repr__(&mut self) -> String {
        match &self.env {
            Some(env) => {
                let s = env.spec();
                format!(
                    "NativeVecEnv(scene={:?}, num_envs={}, num_agents={}, split={:?})",
                    s.scene,
                    s.num_envs,
                    s.num_agents,
                    s.split.name()
                )
            }
            None => "NativeVecEnv(closed)".into(),
        }
    }
}

/// Writes one evaluation (`submission` and `record` as JSON, the shapes of crona-eval's
/// `Submission` and `EvalRecord`) to the SQLite result store at `path`; returns its id there
/// and, when it replaced an earlier evaluation (same run, scene, episode set, mode, team and
/// protocol version), `{"id", "created", "episodes", "succ", "message"}` of that one, else None.
#[pyfunction]
fn store_insert<'py>(
    py: Python<'py>,
    path: &str,
    submission: &str,
    record: &str,
) -> PyResult<(i64, Option<Bound<'py, PyDict>>)> {
    let submission: Submission = serde_json::from_str(submission)
        .map_err(|e| ConfigError::new_err(format!("submission: {e}")))?;
    let record: EvalRecord =
        serde_json::from_str(record).map_err(|e| ConfigError::new_err(format!("record: {e}")))?;
    let path = std::path::PathBuf::from(path);
    let stored = py
        .detach(|| {
            let mut store = crona_eval::store::Store::open(&path)?;
            store.insert(&submission, &record)
        })
        .map_err(|e| StoreError::new_err(e.to_string()))?;
    let replaced = match &stored.replaced {
        Some(old) => {
            let d = PyDict::new(py);
            d.set_item("id", old.id)?;
            d.set_item("created", &old.created)?;
            d.set_item("episodes", old.episodes)?;
            d.set_item("succ", old.succ)?;
            d.set_item("message", old.to_string())?;
            Some(d)
        }
        None => None,
    };
    Ok((stored.id, replaced))
}

/// The evaluation plan of benchmark scene `scene`: `{"episode_ids", "episode_set",
/// "protocol_version"}`.
#[pyfunction]
fn eval_plan<'py>(py: Python<'py>, scene: &str) -> PyResult<Bound<'py, PyDict>> {
    let plan = EvalPlan::for_scene(scene).map_err(|e| env_error(e.into()))?;
    let d = PyDict::new(py);
    d.set_item("episode_ids", plan.episode_ids)?;
    d.set_item("episode_set", plan.episode_set)?;
    d.set_item("protocol_version", crona_eval::PROTOCOL_VERSION)?;
    Ok(d)
}

/// The default result store path ($CRONA_STORE, else ~/.local/share/crona/results.sqlite).
#[pyfunction]
fn store_default_path() -> String {
    crona_eval::store::default_path().display().to_string()
}

/// The native module.
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<NativeVecEnv>()?;
    m.add_function(wrap_pyfunction!(store_insert, m)?)?;
    m.add_function(wrap_pyfunction!(store_default_path, m)?)?;
    m.add_function(wrap_pyfunction!(eval_plan, m)?)?;
    m.add("ForbiddenError", py.get_type::<ForbiddenError>())?;
    m.add("StoreError", py.get_type::<StoreError>())?;
    m.add("CronaError", py.get_type::<CronaError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("ActionError", py.get_type::<ActionError>())?;
    m.add("StateError", py.get_type::<StateError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("NUM_ACTIONS", NUM_ACTIONS)?;
    m.add("METRIC_NAMES", METRIC_NAMES.to_vec())?;
    // The metrics' definitions, from their one source (`crona_sim::task::METRICS`).
    let metrics = PyDict::new(py);
    for d in &METRICS {
        let def = PyDict::new(py);
        def.set_item("paper", d.paper)?;
        def.set_item("unit", d.unit)?;
        def.set_item("definition", d.definition)?;
        metrics.set_item(d.name, def)?;
    }
    m.add("METRICS", metrics)?;
    let scenes: Vec<&str> = crona_sim::scene::benchmark::scene_names();
    m.add("SCENES", scenes)?;
    Ok(())
}
