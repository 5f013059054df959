//! `crona._native`: the in-process vectorized env for Python.
//!
//! By default every output is a fresh numpy array (never a view of a buffer the next step
//! rewrites); with `copy=False` the env returns its own arrays, rewritten in place
//! (`in_place`). The GIL is released while the envs step, and every failure is a subclass of
//! `crona.CronaError` (a panic inside the simulator too: it is caught and raised as
//! `SimulationError`).

//!
//! Modules: `env` (the pyclass), `args` (Python arguments → Rust), `convert` (Rust → Python:
//! arrays, spec and batch dicts), `in_place` (a `copy=False` env's arrays), `errors` (the
//! crona.errors classes raised from Rust), `eval` (evaluation plan and result store).

mod args;
mod convert;
mod env;
mod errors;
mod eval;
mod in_place;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crona_sim::task::runner::NUM_ACTIONS;
use crona_sim::task::{METRIC_NAMES, METRICS};

use env::NativeVecEnv;
use errors::{
    ActionError, ConfigError, CronaError, ForbiddenError, SimulationError, StateError, StoreError,
};
use eval::{eval_plan, store_default_path, store_insert};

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
