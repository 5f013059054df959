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
//! The mapping: environment `crona`; task = scene; algorithm = the leaderboard row's label (the
//! method, with the team, budget or policy mode when the method has rows that differ in them);
//! run = training seed.
//! `step_count` is the curve point's environment agent-steps; curve points carry one value per
//! metric (a window's rate), which marl-eval accepts. The same evaluations count as on the
//! leaderboard (one protocol version, the newest episode set per scene, one evaluation per
//! seed). marl-eval needs
//! every algorithm to have the same runs and steps on every task; crona writes what it has
//! and leaves that check to marl-eval's `DiagnoseData`.

use serde_json::{Map, Value, json};

use crona_sim::task::METRIC_NAMES;

use crate::leaderboard::{EvalInput, LeaderboardOptions, row_labels, select};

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

/// The marl-eval raw JSON of the evaluations of `evals` that the leaderboard with `options`
/// counts (its policy mode and protocol version; the bootstrap is not used).
pub fn marl_eval_json(evals: &[EvalInput], options: &LeaderboardOptions) -> Value {
    let sel = select(evals, options);
    let labels = row_labels(&sel.rows, options.shown_protocol_version());
    let mut tasks = Map::new();
    for info in &sel.scenes {
        let mut algos = Map::new();
        for (key, by_scene) in &sel.rows {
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
            algos.insert(labels[key].clone(), Value::Object(out_runs));
        }
        tasks.insert(info.name.clone(), Value::Object(algos));
    }
    json!({ ENVIRONMENT: Value::Object(tasks) })
}
