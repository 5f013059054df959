//! crona's errors, raised from Rust: the classes are crona.errors' own (pure Python, so that
//! the parts of the package that need no extension raise the same ones), imported on first use.

use pyo3::prelude::*;

use crona_sim::env::EnvError;

pyo3::import_exception!(crona.errors, CronaError);
pyo3::import_exception!(crona.errors, ConfigError);
pyo3::import_exception!(crona.errors, ActionError);
pyo3::import_exception!(crona.errors, StateError);
pyo3::import_exception!(crona.errors, ForbiddenError);
pyo3::import_exception!(crona.errors, StoreError);
pyo3::import_exception!(crona.errors, SimulationError);

/// The crona error of an env error.
pub(super) fn env_error(e: EnvError) -> PyErr {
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

pub(super) fn panic_error(what: &str, payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    SimulationError::new_err(format!("internal error while {what}: {message}"))
}
