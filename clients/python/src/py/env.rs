//! The pyclass `NativeVecEnv`: a `SimVecEnv` (and, for an evaluation env, its `EvalTracker`)
//! stepped without the GIL, its batches converted to Python or written in place.

use std::panic::{AssertUnwindSafe, catch_unwind};

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crona_sim::env::{Batch, EnvError, ObservationsMut, SimVecEnv, VecEnv};

use crona_eval::{EvalPlan, EvalTracker, PolicyMode};

use super::args::{parse_team_arg, read_actions, read_hold};
use super::convert::{Cache, batch_dict, spec_dict};
use super::errors::{ConfigError, SimulationError, StateError, env_error, panic_error};
use super::in_place;
use crate::{Options, env_config};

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
            (Op::Step { hold: true }, None) => env.step_holding(actions, hold),
            (Op::Step { hold: true }, Some(out)) => env.step_into(actions, Some(hold), out),
            (Op::Step { hold: false }, None) => env.step(actions),
            (Op::Step { hold: false }, Some(out)) => env.step_into(actions, None, out),
        }
    }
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
            crona_eval::test_set::check_config(&config, &plan).map_err(|e| env_error(e.into()))?;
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
