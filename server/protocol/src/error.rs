//! The typed error every reply can carry, and how sim errors map onto its codes.

use std::collections::BTreeMap;

use crona_sim::env::EnvError;
use crona_sim::scene::SceneError;
use crona_sim::task::BenchmarkError;

use crate::pb::{self, ErrorCode};

/// An error as it travels: a stable code, a sentence for a person, machine-readable details.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{} ({}): {message}", code.as_str_name(), detail_list(details))]
pub struct WireError {
    pub code: ErrorCode,
    pub message: String,
    pub details: BTreeMap<String, String>,
}

fn detail_list(details: &BTreeMap<String, String>) -> String {
    details
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl WireError {
    /// An error with no details yet.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> WireError {
        WireError {
            code,
            message: message.into(),
            details: BTreeMap::new(),
        }
    }

    /// Adds one detail.
    pub fn detail(mut self, key: &str, value: impl Into<String>) -> WireError {
        self.details.insert(key.to_string(), value.into());
        self
    }

    /// `INVALID_ARGUMENT` for `field`, with the `allowed` detail read from the problem's
    /// "must be …" or "allowed: …" clause (every crona range error states one).
    pub fn invalid(field: &str, problem: impl Into<String>) -> WireError {
        let problem = problem.into();
        let allowed = allowed_clause(&problem);
        let e = WireError::new(ErrorCode::InvalidArgument, format!("{field}: {problem}"))
            .detail("field", field);
        match allowed {
            Some(a) => e.detail("allowed", a),
            None => e,
        }
    }

    /// The wire message.
    pub fn to_pb(&self) -> pb::Error {
        pb::Error {
            code: self.code as i32,
            message: self.message.clone(),
            details: self.details.clone().into_iter().collect(),
        }
    }

    /// From the wire message (an unknown code reads as `INTERNAL`, as the schema says).
    pub fn from_pb(e: pb::Error) -> WireError {
        WireError {
            code: ErrorCode::try_from(e.code).unwrap_or(ErrorCode::Internal),
            message: e.message,
            details: e.details.into_iter().collect(),
        }
    }
}

/// What a problem sentence says is allowed: the text after its last "allowed: ", else after
/// its first "must be " / "must have ", up to the end of that clause.
fn allowed_clause(problem: &str) -> Option<String> {
    let rest = if let Some(at) = problem.rfind("allowed: ") {
        &problem[at + "allowed: ".len()..]
    } else {
        let at = ["must be ", "must have "]
            .iter()
            .filter_map(|m| problem.find(m).map(|at| at + m.len()))
            .min()?;
        let rest = &problem[at..];
        // The clause ends at a sentence break ("1..=64" holds dots, so only ". " and "; ").
        let end = ["; ", ". "]
            .iter()
            .filter_map(|b| rest.find(b))
            .min()
            .unwrap_or(rest.len());
        &rest[..end]
    };
    let rest = rest.trim().trim_end_matches(['.', ';']);
    (!rest.is_empty()).then(|| rest.to_string())
}

/// The wire error of a sim error.
pub fn env_error(e: &EnvError) -> WireError {
    match e {
        EnvError::Config { field, problem } => WireError::invalid(field, problem.clone()),
        EnvError::Depth(d) => WireError::invalid(&format!("depth.{}", d.field), d.problem.clone()),
        EnvError::Scene(SceneError::UnknownScene { name, known })
        | EnvError::Benchmark(BenchmarkError::Scene(SceneError::UnknownScene { name, known })) => {
            WireError::new(
                ErrorCode::UnknownScene,
                format!("unknown scene {name:?}; allowed: {known}"),
            )
            .detail("allowed", known.clone())
        }
        EnvError::NotReset => WireError::new(ErrorCode::NotReset, e.to_string()),
        EnvError::Forbidden(why) => WireError::new(ErrorCode::Forbidden, why.clone()),
        EnvError::ActionCount { expected, .. } => {
            WireError::new(ErrorCode::ActionShape, e.to_string())
                .detail("expected", format!("{expected} actions"))
        }
        EnvError::ActionOutOfRange {
            env, agent, value, ..
        } => WireError::new(ErrorCode::ActionOutOfRange, e.to_string())
            .detail("env", env.to_string())
            .detail("agent", agent.to_string())
            .detail("value", value.to_string())
            .detail("allowed", "0..=3"),
        other => WireError::new(ErrorCode::Internal, other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_arguments_say_what_is_allowed() {
        let allowed = |problem: &str| {
            WireError::invalid("f", problem)
                .details
                .get("allowed")
                .cloned()
        };
        assert_eq!(
            allowed("is 300, must be in 1..=256 (paper: 4, 8, 16, 32)").as_deref(),
            Some("in 1..=256 (paper: 4, 8, 16, 32)")
        );
        assert_eq!(
            allowed("7 is not a split; allowed: SPLIT_TRAIN (1), SPLIT_VAL (2)").as_deref(),
            Some("SPLIT_TRAIN (1), SPLIT_VAL (2)")
        );
        assert_eq!(
            allowed("is 0, must be >= 1; ask for fewer").as_deref(),
            Some(">= 1")
        );
        assert_eq!(allowed("is broken"), None);
    }
}
