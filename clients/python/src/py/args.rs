//! Python arguments → Rust: the team, the action array and the hold mask, each checked with an
//! error that says what is allowed.

use numpy::{
    PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crona_sim::task::runner::NUM_ACTIONS;

use super::errors::{ActionError, ConfigError};
use crate::Team;

/// Parses `team`: a string (`"crona"`, `"depth+pose,audio+pose"`) or one entry per agent, each
/// a `"depth+pose"` string or a list of sensor names.
pub(super) fn parse_team_arg(team: &Bound<'_, PyAny>) -> PyResult<Team> {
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
pub(super) fn read_actions(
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
pub(super) fn read_hold(hold: &Bound<'_, PyAny>, num_envs: usize) -> PyResult<Vec<bool>> {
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
