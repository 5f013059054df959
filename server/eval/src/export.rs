//! Results in marl-eval's raw experiment format (instadeepai/marl-eval, README "Data Structure
//! for Raw Experiment data"), so its aggregation and plots run on crona's results:
//!
//! ```text
//! {"crona": {                                   environment_name
//!   "<scene>": {                                task_name: the benchmark scene
//!     "<method>": {                             algorithm_name: the leaderboard row's label
//!       "seed_<N>": {                           one run (`run_<id>` for a run without a seed)
//!         "step_<k>": {"step_count": <int>,     k-th point of the training curve, k = 0, 1, …
//!                      "success_rate": [<succ>], "return": [<ret>]},
//!         "absolute_metrics": {                 the evaluation on the fixed episode set
//!           "<metric>": [<per-episode values>], every name of METRIC_NAMES, in episode order
//!           "success_rate": [<per-episode succ>]  (succ again, under the curve's name)
//!         }}}}}}
//! ```
//!
//! The mapping: environment `crona`; task = scene; algorithm = method (with the policy mode
//! when a method has results in both modes, as on the leaderboard); run = training seed.
//! `step_count` is the curve point's environment agent-steps; curve points carry one value per
//! metric (a window's rate), which marl-eval accepts. The same evaluations count as on the
//! leaderboard (the newest episode set per scene, one evaluation per seed). marl-eval needs
//! every algorithm to have the same runs and steps on every task; crona writes what it has
//! and leaves that check to marl-eval's `DiagnoseData`.

use serde_json::{Map, Value, json};

use crona_sim::task::METRIC_NAMES;

use crate::leaderboard::{EvalInput, Mode, label, methods_with_both_modes, select};
use crate::record::PolicyMode;

/// marl-eval's `environment_name` for crona.
pub const ENVIRONMENT: &str = "crona";

/// The run key of a seed (`seed_N`) or, without one, of the run id (`run_ID`).
pub fn run_key(seed: Option<u64>, run: i64) -> String {
    match seed {
        Some(s) => format!("seed_{s}"),
        None => format!("run_{run}"),
    }
}

/// Metric `k`'s per-episode values, as recorded (f32: JSON keeps them short).
fn per_episode(r: &EvalInput, k: usize) -> Vec<f32> {
    r.record
        .episodes
        .iter()
        .map(|e| e.metrics.values()[k])
        .collect()
}

/// The marl-eval raw JSON of `evals` (only `mode`'s, when given).
pub fn marl_eval_json(evals: &[EvalInput], mode: Option<PolicyMode>) -> Value {
    let sel = select(evals, mode);
    let both = methods_with_both_modes(&sel.rows);
    let mut tasks = Map::new();
    for info in &sel.scenes {
        let mut algos = Map::new();
        for ((method, Mode(mode)), by_scene) in &sel.rows {
            let Some(runs) = by_scene.get(&info.name) else {
                continue;
            };
            let mut out_runs = Map::new();
            for r in runs {
                let mut run = Map::new();
                for (k, p) in r.submission.curve.iter().enumerate() {
                    run.insert(
                        format!("step_{k}"),
                        json!({"step_count": p.step, "success_rate": [p.succ], "return": [p.ret]}),
                    );
                }
                let mut abs = Map::new();
                for (k, m) in METRIC_NAMES.iter().enumerate() {
                    abs.insert(m.to_string(), json!(per_episode(r, k)));
                }
                abs.insert("success_rate".into(), json!(per_episode(r, 0)));
                run.insert("absolute_metrics".into(), Value::Object(abs));
                out_runs.insert(run_key(r.submission.seed, r.run), Value::Object(run));
            }
            algos.insert(
                label(method, *mode, both.contains(method)),
                Value::Object(out_runs),
            );
        }
        tasks.insert(info.name.clone(), Value::Object(algos));
    }
    json!({ ENVIRONMENT: Value::Object(tasks) })
}
