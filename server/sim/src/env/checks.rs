//! What every backend checks before touching any state: actions, hold flags, and (in
//! process) caller-owned buffers.

use super::EnvSpec;
use super::error::EnvError;
use super::tensor::{DType, ObservationsMut, TensorMut, TensorSpec};

/// Checks an action batch against a spec: one action per (env, agent), each below
/// `num_actions`. Every backend runs it before touching any state.
pub fn check_actions(actions: &[u8], spec: &EnvSpec) -> Result<(), EnvError> {
    let a = spec.num_agents;
    let expected = spec.num_envs * a;
    if actions.len() != expected {
        return Err(EnvError::ActionCount {
            expected,
            got: actions.len(),
        });
    }
    if let Some(index) = actions.iter().position(|&v| v >= spec.num_actions) {
        return Err(EnvError::ActionOutOfRange {
            index,
            env: index / a,
            agent: index % a,
            value: actions[index],
        });
    }
    Ok(())
}

/// Checks a hold mask against a spec: one flag per env. Every backend runs it before
/// touching any state.
pub fn check_hold(hold: &[bool], spec: &EnvSpec) -> Result<(), EnvError> {
    if hold.len() != spec.num_envs {
        return Err(EnvError::Config {
            field: "hold",
            problem: format!(
                "{} flags, expected one per env ({})",
                hold.len(),
                spec.num_envs
            ),
        });
    }
    Ok(())
}

/// Checks caller-owned buffers against a spec: one per tensor, in spec order, each of the
/// tensor's dtype and length.
pub(super) fn check_buffers(out: &ObservationsMut<'_>, spec: &EnvSpec) -> Result<(), EnvError> {
    let check = |group: &str,
                 buffers: &mut dyn ExactSizeIterator<Item = (DType, usize)>,
                 specs: &[TensorSpec]| {
        if buffers.len() != specs.len() {
            return Err(EnvError::Buffers(format!(
                "{group}: {} buffers, expected {} (one per tensor of the spec, in order)",
                buffers.len(),
                specs.len()
            )));
        }
        for ((dtype, len), t) in buffers.zip(specs) {
            if dtype != t.dtype || len != t.len() {
                return Err(EnvError::Buffers(format!(
                    "{group} `{}`: {len} {} elements, expected {} {} (shape {:?})",
                    t.name,
                    dtype.name(),
                    t.len(),
                    t.dtype.name(),
                    t.shape
                )));
            }
        }
        Ok(())
    };
    let of = |t: &TensorMut<'_>| (t.dtype(), t.len());
    check(
        "observations",
        &mut out.observations.iter().map(of),
        &spec.observations,
    )?;
    check(
        "final_observations",
        &mut out.final_observations.iter().map(of),
        &spec.observations,
    )?;
    check(
        "state",
        &mut out.state.iter().map(|s| (DType::F32, s.len())),
        &spec.state,
    )
}
