//! The leaderboard: stored evaluations → per method and scene estimates, aggregates across
//! scenes and a ranking, rendered as the paper's Table 1 in a terminal (or as JSON through
//! serde, or as a page: [`crate::page`]).
//!
//! **What counts.** One protocol version at a time: the current one ([`PROTOCOL_VERSION`])
//! unless [`LeaderboardOptions::protocol_version`] asks for another; evaluations under other
//! versions measured other things (see [`PROTOCOL_VERSION`]'s history) and are never ranked
//! with them, only counted in [`Leaderboard::notes`]. Per scene, the results on the episode
//! set of the scene's newest evaluation; evaluations on older sets are left out and listed in
//! the notes. Runs are grouped into rows by what must not be ranked as one: one row per
//! (method, team, training budget, policy mode), the team being the agents' sensors
//! ([`team_name`] names the paper's presets); a run is one training seed, and when one seed of
//! a row was evaluated from several checkpoints the newest evaluation counts (the others are
//! noted).
//!
//! **Estimates.** Per (row, scene) and metric: the uniform mean over every episode of every
//! run, with 90 % percentile bootstrap CIs over episodes and over seeds
//! ([`crate::stats::scene_estimate`]). Across scenes: the IQM and the optimality gap (γ = 1) of
//! the per-run per-scene success rates with stratified bootstrap CIs
//! ([`crate::stats::aggregate`]), over the scenes the method was evaluated on.
//!
//! **Ranking.** Rows evaluated on every scene of the leaderboard ([`Row::full_coverage`])
//! come first, ranked by mean success: the mean over the scenes of the per-scene success rate;
//! ties by IQM, then by label. Rows with fewer scenes come after all of them, by the number of
//! scenes, then the same keys: their means are over fewer (often easier) scenes and are not
//! comparable with full rows (the tables show the coverage, e.g. `2/5`).
//!
//! The work is split along its jobs: [`select`] picks the evaluations that count and groups them
//! into rows, `rank` estimates and ranks them ([`Leaderboard::compute`]), [`text`] renders the
//! terminal tables; this module holds the types they share and how metrics are shown.

mod rank;
pub mod select;
pub mod text;

use std::collections::BTreeMap;

use crona_sim::sensors::{SensorSet, TeamPreset};
use serde::{Deserialize, Serialize};

use crate::record::{CurvePoint, EvalRecord, PolicyMode, Submission, TrainBudget, params_mib};
use crate::stats::{Aggregate, BootstrapConfig, SceneEstimate, StatsError};
use crate::test_set::PROTOCOL_VERSION;

pub use select::{allowed_scenes, check_scene};
pub(crate) use select::{row_labels, select};
pub(crate) use text::{Column, overall_columns, table_columns};
pub use text::{NOT_COMPARABLE, render_scene, render_table};

/// How the ranking is made (stored with the leaderboard's JSON).
pub const RANKING: &str = "rows evaluated on every scene first, by the mean over the scenes of the per-scene success rate (uniform over episodes and seeds); then rows evaluated on fewer scenes, by their number of scenes, then the same mean over their scenes; ties by IQM of success, then by label";

/// The note under a table whose rows were trained with different budgets.
pub const BUDGET_NOTE: &str =
    "rows trained with different budgets (see Budget): compare them with care";

/// A team as people call it: the paper's preset whose agents carry exactly these sensors
/// (`crona`, `vla`, `ala`, `avla`, `single`), else the agents' sensors joined by ','
/// (`depth+pose,audio+pose`, as `--team` accepts them).
pub fn team_name(agent_sensors: &[String]) -> String {
    let parsed: Result<Vec<SensorSet>, String> =
        agent_sensors.iter().map(|a| SensorSet::parse(a)).collect();
    if let Ok(agents) = parsed
        && let Some(p) = TeamPreset::ALL.into_iter().find(|p| p.agents() == agents)
    {
        return p.name().to_string();
    }
    agent_sensors.join(",")
}

/// A budget as the tables show it: [`TrainBudget::label`], `—` when unknown.
pub fn budget_label(budget: Option<&TrainBudget>) -> String {
    budget.map_or_else(|| "—".to_string(), TrainBudget::label)
}

/// A model size as the tables show it: fp32 MiB with 2 decimals, `—` when unknown.
pub fn size_label(model_params: Option<u64>) -> String {
    model_params.map_or_else(|| "—".to_string(), |p| format!("{:.2}", params_mib(p)))
}

/// One stored or freshly made evaluation, as the leaderboard reads it (the store's
/// `StoredEvaluation` converts into it).
#[derive(Clone, Debug, PartialEq)]
pub struct EvalInput {
    /// The run it belongs to (runs with the same id share a curve).
    pub run: i64,
    /// When it was stored (ordering: later is newer).
    pub created: String,
    pub submission: Submission,
    pub record: EvalRecord,
}

#[cfg(feature = "store")]
impl From<crate::store::StoredEvaluation> for EvalInput {
    fn from(s: crate::store::StoredEvaluation) -> EvalInput {
        EvalInput {
            run: s.run,
            created: s.created,
            submission: s.submission,
            record: s.record,
        }
    }
}

/// What to compute.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LeaderboardOptions {
    pub bootstrap: BootstrapConfig,
    /// Only this policy mode (default: both, one row each).
    pub policy_mode: Option<PolicyMode>,
    /// The protocol version to show (default: the current [`PROTOCOL_VERSION`]); evaluations
    /// under any other are left out and counted in the notes.
    pub protocol_version: Option<u32>,
}

impl LeaderboardOptions {
    /// The protocol version these options show.
    pub fn shown_protocol_version(&self) -> u32 {
        self.protocol_version.unwrap_or(PROTOCOL_VERSION)
    }
}

/// Why a leaderboard could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LeaderboardError {
    #[error("unknown scene {scene:?}; allowed: {}", allowed.join(", "))]
    UnknownScene { scene: String, allowed: Vec<String> },
    #[error("{method} on {scene}: {source}")]
    Stats {
        method: String,
        scene: String,
        source: StatsError,
    },
}

/// A scene as the leaderboard shows it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneInfo {
    pub name: String,
    pub scene_hash: String,
    pub episode_set: String,
    pub protocol_version: u32,
    /// Episodes in the set.
    pub episodes: usize,
    /// One of the five benchmark scenes.
    pub benchmark: bool,
}

/// One row's results on one scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneResult {
    pub scene: String,
    /// Runs (seeds) evaluated.
    pub runs: usize,
    pub episodes: usize,
    /// Per metric (names of `METRIC_NAMES`): estimate with CIs over episodes and seeds.
    pub metrics: BTreeMap<String, SceneEstimate>,
    /// Per run: its success rate (what the aggregates are made of), with its seed.
    pub run_success: Vec<(Option<u64>, f64)>,
}

impl SceneResult {
    pub fn metric(&self, name: &str) -> Option<&SceneEstimate> {
        self.metrics.get(name)
    }
}

/// One row of the leaderboard: a method with one team and training budget, in one policy mode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// 1-based, after [`RANKING`].
    pub rank: usize,
    pub method: String,
    /// The team, as [`team_name`] names it (`crona`, `vla`, … or the agents' sensors).
    pub team: String,
    /// Per agent, its sensors joined by '+' (the team exactly).
    pub agent_sensors: Vec<String>,
    /// The training budget of its runs (`None`: not recorded).
    pub budget: Option<TrainBudget>,
    /// Trainable parameters of its model (`None`: not recorded, or its runs differ: see the
    /// notes). fp32 MiB: [`params_mib`].
    pub model_params: Option<u64>,
    pub policy_mode: PolicyMode,
    /// The protocol version its evaluations ran under ([`Leaderboard::protocol_version`]).
    pub protocol_version: u32,
    /// What the tables call it: the method, with in parentheses what tells it apart from the
    /// method's other rows (team, budget, mode) and the protocol version when it is not the
    /// current one.
    pub label: String,
    /// Seeds of its runs (any scene), sorted; `None` for runs without one.
    pub seeds: Vec<Option<u64>>,
    /// Its results, in [`Leaderboard::scenes`] order, only the scenes it was evaluated on.
    pub scenes: Vec<SceneResult>,
    pub scenes_evaluated: usize,
    /// Whether it was evaluated on every scene of the leaderboard ([`Leaderboard::scenes`]):
    /// rows without full coverage rank after all rows with it.
    pub full_coverage: bool,
    /// The ranking key: mean over its scenes of the per-scene success rate.
    pub mean_succ: f64,
    /// Mean over its scenes of the per-scene SPL.
    pub mean_spl: f64,
    /// IQM and optimality gap of per-run per-scene success rates.
    pub success: Aggregate,
}

impl Row {
    pub fn scene(&self, name: &str) -> Option<&SceneResult> {
        self.scenes.iter().find(|s| s.scene == name)
    }
}

/// A run's training curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunCurve {
    pub method: String,
    /// The label of its row.
    pub label: String,
    pub seed: Option<u64>,
    pub points: Vec<CurvePoint>,
}

/// The whole leaderboard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Leaderboard {
    /// The protocol version of every result shown (one version per leaderboard).
    pub protocol_version: u32,
    /// The version this crona evaluates under ([`PROTOCOL_VERSION`]).
    pub current_protocol_version: u32,
    /// `[protocol_version]` when there are results, else empty.
    pub protocol_versions: Vec<u32>,
    /// How the intervals were made (confidence, resamples, seed).
    pub bootstrap: BootstrapConfig,
    pub policy_mode: Option<PolicyMode>,
    pub ranking: String,
    /// Scenes with results: the benchmark's in its order, then any others by name.
    pub scenes: Vec<SceneInfo>,
    /// Ranked rows.
    pub entries: Vec<Row>,
    /// Training curves of the runs that logged one.
    pub curves: Vec<RunCurve>,
    /// What was left out, and what to read with care, for people.
    pub notes: Vec<String>,
}

impl Leaderboard {
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    pub fn scene(&self, name: &str) -> Option<&SceneInfo> {
        self.scenes.iter().find(|s| s.name == name)
    }

    /// Whether its rows were trained with different budgets (an unknown budget counts as one
    /// of its own): the tables then carry [`BUDGET_NOTE`].
    pub fn mixed_budgets(&self) -> bool {
        has_mixed_budgets(&self.entries)
    }

    /// Whether it shows an older protocol version than the current one.
    pub fn is_older_protocol(&self) -> bool {
        self.protocol_version < self.current_protocol_version
    }
}

pub(super) fn has_mixed_budgets(entries: &[Row]) -> bool {
    entries.iter().any(|e| e.budget != entries[0].budget)
}

/// Whether a larger value of a metric is better.
pub fn higher_is_better(metric: &str) -> bool {
    !matches!(metric, "dist" | "steps" | "timeout" | "early_stop")
}

/// How a metric is shown: the factor applied and its unit.
pub fn display_unit(metric: &str) -> (f64, &'static str) {
    match metric {
        "succ" | "timeout" | "spl" | "soft_spl" | "early_stop" => (100.0, "%"),
        "dist" => (1.0, "m"),
        "detect" => (1.0, "targets"),
        _ => (1.0, ""),
    }
}

/// A metric's column title, as in the paper.
pub fn metric_title(metric: &str) -> &'static str {
    match metric {
        "succ" => "Succ",
        "detect" => "Detect",
        "dist" => "Dist",
        "steps" => "Steps",
        "timeout" => "Timeout",
        "spl" => "SPL",
        "soft_spl" => "SoftSPL",
        "early_stop" => "EarlyStop",
        _ => "?",
    }
}

/// The metrics of Table 1 (a) per benchmark scene (the paper shows Detect only where there
/// is more than one target).
pub fn table_a_metrics(scene: &str) -> &'static [&'static str] {
    match scene {
        "studio" | "corridor" => &["dist", "succ"],
        _ => &["dist", "detect", "succ"],
    }
}

/// The metrics of Table 1 (b).
pub const TABLE_B_METRICS: [&str; 2] = ["steps", "timeout"];
