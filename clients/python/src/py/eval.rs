//! The evaluation protocol's plan and the result store, for `crona.eval` (native evaluations
//! write their results as the server does).

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crona_eval::{EvalPlan, EvalRecord, Submission};

use super::errors::{ConfigError, StoreError, env_error};

/// Writes one evaluation (`submission` and `record` as JSON, the shapes of crona-eval's
/// `Submission` and `EvalRecord`) to the SQLite result store at `path`; returns its id there
/// and, when it replaced an earlier evaluation (same run, scene, episode set, mode, team and
/// protocol version), `{"id", "created", "episodes", "succ", "message"}` of that one, else None.
#[pyfunction]
pub(super) fn store_insert<'py>(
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
pub(super) fn eval_plan<'py>(py: Python<'py>, scene: &str) -> PyResult<Bound<'py, PyDict>> {
    let plan = EvalPlan::for_scene(scene).map_err(|e| env_error(e.into()))?;
    let d = PyDict::new(py);
    d.set_item("episode_ids", plan.episode_ids)?;
    d.set_item("episode_set", plan.episode_set)?;
    d.set_item("protocol_version", crona_eval::PROTOCOL_VERSION)?;
    Ok(d)
}

/// The default result store path ($CRONA_STORE, else ~/.local/share/crona/results.sqlite).
#[pyfunction]
pub(super) fn store_default_path() -> String {
    crona_eval::store::default_path().display().to_string()
}
