//! Evaluation sessions: a session made with an `EvalRequest` plays the scene's fixed test set
//! under crona-eval's protocol, refuses what the protocol forbids, and hands every complete
//! evaluation to the server's result sink (the SQLite store of `crona serve --store`).

use std::sync::Arc;

use crona_eval::test_set::{self, EvalError};
use crona_eval::{EvalPlan, EvalRecord, EvalTracker, PROTOCOL_VERSION, PolicyMode, Submission};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{WireError, clip_store_error, env_error};
use crona_sim::EnvConfig;
use crona_sim::env::SimVecEnv;
use crona_sim::{Batch, VecEnv};

/// Where complete evaluations go (the result store); returns the stored evaluation's id.
pub trait ResultSink: Send + Sync {
    fn record(&self, submission: &Submission, record: &EvalRecord) -> Result<i64, String>;
}

/// A shared sink.
pub type SharedSink = Arc<dyn ResultSink>;

/// The evaluation side of a session.
pub(crate) struct EvalState {
    pub tracker: EvalTracker,
    pub submission: Submission,
    pub mode: PolicyMode,
    /// Set once the evaluation is complete and handed to the sink.
    pub outcome: Option<Result<i64, String>>,
}

/// The wire error of an evaluation refusal.
pub(crate) fn eval_error(e: &EvalError) -> WireError {
    match e {
        EvalError::Forbidden(why) => WireError::new(ErrorCode::Forbidden, why.clone()),
        EvalError::Invalid { field, problem } => WireError::invalid(field, problem.clone()),
        EvalError::Env(e) => env_error(e),
    }
}

/// Fills the protocol's meaning of unset fields into an evaluation's wire config (split: val,
/// order: sequential); explicit other values are refused by `test_set::check_config`.
pub(crate) fn eval_wire_config(config: &mut pb::EnvConfig) {
    if config.split == pb::Split::Unspecified as i32 {
        config.split = pb::Split::Val as i32;
    }
    if config.order == pb::EpisodeOrder::Unspecified as i32 {
        config.order = pb::EpisodeOrder::Sequential as i32;
    }
}

/// Checks an evaluation request and its config; returns the plan and the submission.
pub(crate) fn check_request(
    request: &pb::EvalRequest,
    config: &EnvConfig,
) -> Result<(EvalPlan, Submission, PolicyMode), WireError> {
    let method = &request.method;
    let method_ok = !method.is_empty()
        && method.len() <= 64
        && method
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_.+-".contains(c));
    if !method_ok {
        return Err(WireError::invalid(
            "eval.method",
            format!("{method:?} must be 1-64 characters of [A-Za-z0-9_.+-]"),
        ));
    }
    let mode = match pb::PolicyMode::try_from(request.policy_mode) {
        Ok(pb::PolicyMode::Unspecified) | Ok(pb::PolicyMode::Deterministic) => {
            PolicyMode::Deterministic
        }
        Ok(pb::PolicyMode::Sampled) => PolicyMode::Sampled,
        Err(_) => {
            return Err(WireError::invalid(
                "eval.policy_mode",
                format!(
                    "{} is not a PolicyMode; allowed: 1 deterministic, 2 sampled",
                    request.policy_mode
                ),
            ));
        }
    };
    let config_json = if request.config_json.is_empty() {
        None
    } else {
        let v: serde_json::Value = serde_json::from_str(&request.config_json)
            .map_err(|e| WireError::invalid("eval.config_json", format!("not JSON: {e}")))?;
        if !v.is_object() {
            return Err(WireError::invalid(
                "eval.config_json",
                "must be a JSON object (or empty)",
            ));
        }
        Some(v)
    };
    let plan = EvalPlan::for_scene(&config.scene).map_err(|e| eval_error(&e))?;
    test_set::check_config(config, &plan).map_err(|e| eval_error(&e))?;
    let nonempty = |s: &str| (!s.is_empty()).then(|| s.to_string());
    let submission = Submission {
        method: method.clone(),
        seed: request.training_seed,
        checkpoint: nonempty(&request.checkpoint),
        checkpoint_hash: nonempty(&request.checkpoint_hash),
        config: config_json,
        source: nonempty(&request.source).unwrap_or_else(|| "remote".into()),
        curve: Vec::new(),
        budget: None,
        model_params: None,
    };
    Ok((plan, submission, mode))
}

/// The plan as the make reply carries it.
pub(crate) fn plan_to_pb(plan: &EvalPlan) -> pb::EvalPlan {
    pb::EvalPlan {
        protocol_version: PROTOCOL_VERSION,
        episode_set: plan.episode_set.clone(),
        episode_ids: plan.episode_ids.clone(),
    }
}

impl EvalState {
    pub fn new(
        plan: EvalPlan,
        env: &SimVecEnv,
        submission: Submission,
        mode: PolicyMode,
    ) -> Result<EvalState, WireError> {
        Ok(EvalState {
            tracker: EvalTracker::new(plan, env.spec()).map_err(|e| eval_error(&e))?,
            submission,
            mode,
            outcome: None,
        })
    }

    /// Notes a step's batch; on completion hands the record to the sink (once).
    pub fn on_step(&mut self, batch: &Batch, sink: Option<&SharedSink>) -> Result<(), WireError> {
        self.tracker.on_step(batch).map_err(|e| eval_error(&e))?;
        if self.outcome.is_none()
            && let Some(record) = self.tracker.record(self.mode)
        {
            let outcome = match sink {
                Some(sink) => sink.record(&self.submission, &record),
                None => Ok(0),
            };
            let means = record.means();
            eprintln!(
                "crona serve: evaluation of {} on {} complete: {} episodes, succ {:.1} %, spl {:.3}{}",
                self.submission.method,
                record.scene,
                record.episodes.len(),
                100.0 * means[0],
                means[5],
                match &outcome {
                    Ok(0) => String::new(),
                    Ok(id) => format!(", stored as evaluation {id}"),
                    Err(e) => format!(", NOT STORED: {e}"),
                }
            );
            self.outcome = Some(outcome);
        }
        Ok(())
    }

    /// The progress the batch carries.
    pub fn progress(&self) -> pb::EvalProgress {
        let p = self.tracker.progress();
        let (result_id, store_error) = match &self.outcome {
            Some(Ok(id)) => (*id, String::new()),
            // Bounded, as the reply size computed at make assumes (the log has it whole).
            Some(Err(e)) => (0, clip_store_error(e).to_string()),
            None => (0, String::new()),
        };
        pb::EvalProgress {
            episodes_done: p.done as u32,
            episodes_total: p.total as u32,
            complete: p.complete(),
            result_id,
            store_error,
        }
    }
}
