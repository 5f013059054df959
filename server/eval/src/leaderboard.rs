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
//! **Ranking.** Rows evaluated on every scene of the leaderboard ([`Entry::full_coverage`])
//! come first, ranked by mean success: the mean over the scenes of the per-scene success rate;
//! ties by IQM, then by label. Rows with fewer scenes come after all of them, by the number of
//! scenes, then the same keys: their means are over fewer (often easier) scenes and are not
//! comparable with full rows (the tables show the coverage, e.g. `2/5`).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use crona_sim::scene::benchmark::scene_names;
use crona_sim::sensors::{SensorSet, TeamPreset};
use crona_sim::task::METRIC_NAMES;
use serde::{Deserialize, Serialize};

use crate::protocol::PROTOCOL_VERSION;
use crate::record::{CurvePoint, EvalRecord, PolicyMode, Submission, TrainBudget, params_mib};
use crate::stats::{self, Aggregate, BootstrapConfig, SceneEstimate, StatsError};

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
pub struct Entry {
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

impl Entry {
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
    pub entries: Vec<Entry>,
    /// Training curves of the runs that logged one.
    pub curves: Vec<RunCurve>,
    /// What was left out, and what to read with care, for people.
    pub notes: Vec<String>,
}

/// A policy mode as an ordered key (deterministic first).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) struct Mode(pub PolicyMode);

impl Ord for Mode {
    fn cmp(&self, other: &Mode) -> std::cmp::Ordering {
        let i = |m: PolicyMode| PolicyMode::ALL.iter().position(|x| *x == m);
        i(self.0).cmp(&i(other.0))
    }
}

impl PartialOrd for Mode {
    fn partial_cmp(&self, other: &Mode) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// What makes a leaderboard row: results that differ in any of these are never ranked as one.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct RowKey {
    pub method: String,
    /// `EvalRecord::agent_sensors`.
    pub team: Vec<String>,
    /// `(env_steps, updates, optimizer_steps)`.
    pub budget: Option<(u64, u64, u64)>,
    pub mode: Mode,
}

impl RowKey {
    fn of(e: &EvalInput) -> RowKey {
        RowKey {
            method: e.submission.method.clone(),
            team: e.record.agent_sensors.clone(),
            budget: e
                .submission
                .budget
                .map(|b| (b.env_steps, b.updates, b.optimizer_steps)),
            mode: Mode(e.record.policy_mode),
        }
    }

    pub fn budget(&self) -> Option<TrainBudget> {
        self.budget
            .map(|(env_steps, updates, optimizer_steps)| TrainBudget {
                env_steps,
                updates,
                optimizer_steps,
            })
    }
}

/// Rows of the evaluations that count: row → scene → runs.
pub(crate) type Rows<'a> = BTreeMap<RowKey, BTreeMap<String, Vec<&'a EvalInput>>>;

/// The evaluations that count, grouped.
pub(crate) struct Selection<'a> {
    pub scenes: Vec<SceneInfo>,
    pub rows: Rows<'a>,
    pub notes: Vec<String>,
}

/// The scenes `--scene` accepts: the benchmark's and any in `lb`.
pub fn allowed_scenes(lb: Option<&Leaderboard>) -> Vec<String> {
    let mut out: Vec<String> = scene_names().into_iter().map(String::from).collect();
    if let Some(lb) = lb {
        for s in &lb.scenes {
            if !out.contains(&s.name) {
                out.push(s.name.clone());
            }
        }
    }
    out
}

/// Checks a `--scene` argument (benchmark names, case-insensitive, or a scene in `lb`).
pub fn check_scene(scene: &str, lb: Option<&Leaderboard>) -> Result<String, LeaderboardError> {
    let allowed = allowed_scenes(lb);
    allowed
        .iter()
        .find(|a| a.eq_ignore_ascii_case(scene))
        .cloned()
        .ok_or_else(|| LeaderboardError::UnknownScene {
            scene: scene.to_string(),
            allowed,
        })
}

pub(crate) fn select<'a>(evals: &'a [EvalInput], options: &LeaderboardOptions) -> Selection<'a> {
    let bench = scene_names();
    let mode = options.policy_mode;
    let version = options.shown_protocol_version();
    let mut other_versions: BTreeMap<u32, usize> = BTreeMap::new();
    let mut order: Vec<&EvalInput> = Vec::new();
    for e in evals
        .iter()
        .filter(|e| mode.is_none_or(|m| e.record.policy_mode == m))
    {
        if e.record.protocol_version == version {
            order.push(e);
        } else {
            *other_versions.entry(e.record.protocol_version).or_default() += 1;
        }
    }
    order.sort_by(|a, b| a.created.cmp(&b.created));
    // Per scene, the newest evaluation's (episode set, protocol).
    let mut reference: BTreeMap<&str, &EvalRecord> = BTreeMap::new();
    for e in &order {
        reference.insert(&e.record.scene, &e.record);
    }
    let mut notes = Vec::new();
    for (v, n) in &other_versions {
        notes.push(format!(
            "{n} evaluation(s) under protocol v{v} not shown: {} (show them with --protocol-version {v})",
            if *v < version {
                "older results measured early_stop and dist differently, so they are never ranked with these"
            } else {
                "results of another protocol version are never ranked with these"
            }
        ));
    }
    let mut rows: Rows<'a> = BTreeMap::new();
    let mut skipped: BTreeMap<(&str, &str), usize> = BTreeMap::new();
    let mut superseded: BTreeMap<(RowKey, String, Option<u64>), usize> = BTreeMap::new();
    for e in &order {
        let r = reference[e.record.scene.as_str()];
        if e.record.episode_set != r.episode_set {
            *skipped
                .entry((&e.record.scene, &e.record.episode_set))
                .or_default() += 1;
            continue;
        }
        let key = RowKey::of(e);
        let runs = rows
            .entry(key.clone())
            .or_default()
            .entry(e.record.scene.clone())
            .or_default();
        // One evaluation per seed: a newer one (another checkpoint) takes the seed's place.
        let before = runs.len();
        runs.retain(|o| o.submission.seed != e.submission.seed);
        if runs.len() < before {
            *superseded
                .entry((key, e.record.scene.clone(), e.submission.seed))
                .or_default() += before - runs.len();
        }
        runs.push(e);
    }
    for ((scene, set), n) in skipped {
        notes.push(format!(
            "{scene}: {n} evaluation(s) on episode set {set} left out: the scene's newest results are on {}",
            reference[scene].episode_set
        ));
    }
    for ((key, scene, seed), n) in superseded {
        notes.push(format!(
            "{} (team {}) on {scene}, seed {}: {n} older evaluation(s) of another checkpoint left out (the newest evaluation of each seed counts)",
            key.method,
            team_name(&key.team),
            seed.map_or_else(|| "-".to_string(), |s| s.to_string()),
        ));
    }
    let mut scenes: Vec<SceneInfo> = reference
        .values()
        .map(|r| SceneInfo {
            name: r.scene.clone(),
            scene_hash: r.scene_hash.clone(),
            episode_set: r.episode_set.clone(),
            protocol_version: r.protocol_version,
            episodes: r.episodes.len(),
            benchmark: bench.contains(&r.scene.as_str()),
        })
        .collect();
    scenes.sort_by_key(|s| {
        (
            bench
                .iter()
                .position(|b| *b == s.name)
                .unwrap_or(bench.len()),
            s.name.clone(),
        )
    });
    Selection {
        scenes,
        rows,
        notes,
    }
}

/// Labels of the rows: the method, plus in parentheses what tells its rows apart (the team,
/// the budget, the mode: each only when the method has rows that differ in it), plus the
/// protocol version when `version` is not the current one.
pub(crate) fn row_labels<V>(rows: &BTreeMap<RowKey, V>, version: u32) -> BTreeMap<RowKey, String> {
    #[derive(Default)]
    struct Seen<'a> {
        teams: BTreeSet<&'a [String]>,
        budgets: BTreeSet<Option<(u64, u64, u64)>>,
        modes: BTreeSet<Mode>,
    }
    let mut per_method: BTreeMap<&str, Seen<'_>> = BTreeMap::new();
    for k in rows.keys() {
        let s = per_method.entry(&k.method).or_default();
        s.teams.insert(&k.team);
        s.budgets.insert(k.budget);
        s.modes.insert(k.mode);
    }
    // Budgets whose short labels collide are written out in full.
    let short = |b: &Option<(u64, u64, u64)>| {
        budget_label(
            b.map(|(env_steps, updates, optimizer_steps)| TrainBudget {
                env_steps,
                updates,
                optimizer_steps,
            })
            .as_ref(),
        )
    };
    let long_budgets: BTreeSet<&str> = per_method
        .iter()
        .filter(|(_, s)| {
            s.budgets.iter().map(short).collect::<BTreeSet<_>>().len() < s.budgets.len()
        })
        .map(|(m, _)| *m)
        .collect();
    let mut labels: BTreeMap<RowKey, String> = rows
        .keys()
        .map(|k| {
            let s = &per_method[k.method.as_str()];
            let mut quals = Vec::new();
            if s.teams.len() > 1 {
                quals.push(format!("team {}", team_name(&k.team)));
            }
            if s.budgets.len() > 1 {
                quals.push(match k.budget {
                    Some((e, u, o)) if long_budgets.contains(k.method.as_str()) => {
                        format!("{e} env steps / {u} updates / {o} optimizer steps")
                    }
                    _ => short(&k.budget),
                });
            }
            if s.modes.len() > 1 {
                quals.push(k.mode.0.name().to_string());
            }
            if version != PROTOCOL_VERSION {
                quals.push(format!("protocol v{version}"));
            }
            let label = if quals.is_empty() {
                k.method.clone()
            } else {
                format!("{} ({})", k.method, quals.join(", "))
            };
            (k.clone(), label)
        })
        .collect();
    // Labels name rows (tables, marl-eval's algorithms): never two rows under one.
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for label in labels.values_mut() {
        let n = seen.entry(label.clone()).or_default();
        *n += 1;
        if *n > 1 {
            label.push_str(&format!(" #{n}"));
        }
    }
    labels
}

impl Leaderboard {
    /// Computes the leaderboard of `evals` (any order).
    pub fn compute(
        evals: &[EvalInput],
        options: &LeaderboardOptions,
    ) -> Result<Leaderboard, LeaderboardError> {
        let cfg = &options.bootstrap;
        let version = options.shown_protocol_version();
        let mut sel = select(evals, options);
        let labels = row_labels(&sel.rows, version);
        let mut keyed: Vec<(Entry, &RowKey)> = Vec::new();
        for (key, by_scene) in &sel.rows {
            let method = &key.method;
            let label = labels[key].clone();
            let mut scenes = Vec::new();
            let mut seeds = BTreeSet::new();
            for info in &sel.scenes {
                let Some(runs) = by_scene.get(&info.name) else {
                    continue;
                };
                let err = |source| LeaderboardError::Stats {
                    method: method.clone(),
                    scene: info.name.clone(),
                    source,
                };
                let mut metrics = BTreeMap::new();
                for name in METRIC_NAMES {
                    let scores: Vec<Vec<f64>> = runs
                        .iter()
                        .map(|r| r.record.metric(name).unwrap_or_default())
                        .collect();
                    metrics.insert(
                        name.to_string(),
                        stats::scene_estimate(&scores, cfg).map_err(err)?,
                    );
                }
                let run_success = runs
                    .iter()
                    .map(|r| {
                        seeds.insert(r.submission.seed);
                        (
                            r.submission.seed,
                            stats::mean(&r.record.metric("succ").unwrap_or_default()),
                        )
                    })
                    .collect();
                scenes.push(SceneResult {
                    scene: info.name.clone(),
                    runs: runs.len(),
                    episodes: runs.first().map_or(0, |r| r.record.episodes.len()),
                    metrics,
                    run_success,
                });
            }
            let per_scene = |m: &str| -> Vec<f64> {
                scenes
                    .iter()
                    .filter_map(|s| s.metric(m).map(|e| e.mean))
                    .collect()
            };
            let columns: Vec<Vec<f64>> = scenes
                .iter()
                .map(|s| s.run_success.iter().map(|(_, v)| *v).collect())
                .collect();
            let success =
                stats::aggregate(&columns, cfg).map_err(|source| LeaderboardError::Stats {
                    method: method.clone(),
                    scene: "all scenes".into(),
                    source,
                })?;
            // One model size per row, when its runs say and agree.
            let sizes: BTreeSet<u64> = by_scene
                .values()
                .flatten()
                .filter_map(|r| r.submission.model_params)
                .collect();
            let model_params = match sizes.len() {
                0 => None,
                1 => sizes.first().copied(),
                _ => {
                    sel.notes.push(format!(
                        "{label}: its runs' models differ in size ({} MiB), so no size is shown",
                        sizes
                            .iter()
                            .map(|&p| size_label(Some(p)))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ));
                    None
                }
            };
            keyed.push((
                Entry {
                    rank: 0,
                    method: method.clone(),
                    team: team_name(&key.team),
                    agent_sensors: key.team.clone(),
                    budget: key.budget(),
                    model_params,
                    policy_mode: key.mode.0,
                    protocol_version: version,
                    label,
                    seeds: seeds.into_iter().collect(),
                    scenes_evaluated: scenes.len(),
                    full_coverage: scenes.len() == sel.scenes.len(),
                    mean_succ: stats::mean(&per_scene("succ")),
                    mean_spl: stats::mean(&per_scene("spl")),
                    scenes,
                    success,
                },
                key,
            ));
        }
        keyed.sort_by(|(a, _), (b, _)| {
            b.full_coverage
                .cmp(&a.full_coverage)
                .then(b.scenes_evaluated.cmp(&a.scenes_evaluated))
                .then(b.mean_succ.total_cmp(&a.mean_succ))
                .then(b.success.iqm.mean.total_cmp(&a.success.iqm.mean))
                .then(a.label.cmp(&b.label))
        });
        for (i, (e, _)) in keyed.iter_mut().enumerate() {
            e.rank = i + 1;
        }
        // Curves: one per run that logged one, in row order.
        let mut curves = Vec::new();
        let mut seen = BTreeSet::new();
        for (e, key) in &keyed {
            for runs in sel.rows[*key].values() {
                for r in runs {
                    if !r.submission.curve.is_empty() && seen.insert(r.run) {
                        curves.push(RunCurve {
                            method: e.method.clone(),
                            label: e.label.clone(),
                            seed: r.submission.seed,
                            points: r.submission.curve.clone(),
                        });
                    }
                }
            }
        }
        let entries: Vec<Entry> = keyed.into_iter().map(|(e, _)| e).collect();
        if entries.iter().any(|e| !e.full_coverage) {
            let partial: Vec<String> = entries
                .iter()
                .filter(|e| !e.full_coverage)
                .map(|e| format!("{} {}/{}", e.label, e.scenes_evaluated, sel.scenes.len()))
                .collect();
            sel.notes.push(format!(
                "not evaluated on every scene, so ranked after the rows that were (their means are over fewer scenes): {}",
                partial.join(", ")
            ));
        }
        if has_mixed_budgets(&entries) {
            sel.notes.push(BUDGET_NOTE.to_string());
        }
        let protocol_versions = if entries.is_empty() {
            Vec::new()
        } else {
            vec![version]
        };
        Ok(Leaderboard {
            protocol_version: version,
            current_protocol_version: PROTOCOL_VERSION,
            protocol_versions,
            bootstrap: *cfg,
            policy_mode: options.policy_mode,
            ranking: RANKING.to_string(),
            scenes: sel.scenes,
            entries,
            curves,
            notes: sel.notes,
        })
    }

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

fn has_mixed_budgets(entries: &[Entry]) -> bool {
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

/// One column of a rendered table: a scene's metric (or an aggregate), per row its value.
pub(crate) struct Column {
    pub group: String,
    pub title: String,
    pub values: Vec<Option<f64>>,
    pub higher_is_better: bool,
}

impl Column {
    /// The index of the best row (ties: all of them).
    pub fn best(&self) -> Vec<usize> {
        let vals: Vec<f64> = self.values.iter().flatten().copied().collect();
        let best = if self.higher_is_better {
            vals.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        } else {
            vals.iter().copied().fold(f64::INFINITY, f64::min)
        };
        if vals.len() < 2 {
            return Vec::new(); // nothing to compare against
        }
        self.values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_some_and(|v| (v - best).abs() < 1e-9))
            .map(|(i, _)| i)
            .collect()
    }
}

fn scene_title(scene: &str) -> String {
    let mut c = scene.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

/// The columns of Table 1 (a) or (b) over the benchmark scenes with results.
pub(crate) fn table_columns(lb: &Leaderboard, part_b: bool) -> Vec<Column> {
    let mut cols = Vec::new();
    for info in lb.scenes.iter().filter(|s| s.benchmark) {
        let metrics: &[&str] = if part_b {
            &TABLE_B_METRICS
        } else {
            table_a_metrics(&info.name)
        };
        for m in metrics {
            let (factor, _) = display_unit(m);
            cols.push(Column {
                group: scene_title(&info.name),
                title: metric_title(m).to_string(),
                values: lb
                    .entries
                    .iter()
                    .map(|e| e.scene(&info.name)?.metric(m).map(|x| x.mean * factor))
                    .collect(),
                higher_is_better: higher_is_better(m),
            });
        }
    }
    cols
}

/// The overall columns: mean success, SPL, IQM and optimality gap (in %).
pub(crate) fn overall_columns(lb: &Leaderboard) -> Vec<Column> {
    let col = |title: &str, f: &dyn Fn(&Entry) -> f64, hib: bool| Column {
        group: "All scenes".into(),
        title: title.into(),
        values: lb.entries.iter().map(|e| Some(f(e) * 100.0)).collect(),
        higher_is_better: hib,
    };
    vec![
        col("Succ", &|e| e.mean_succ, true),
        col("SPL", &|e| e.mean_spl, true),
        col("IQM", &|e| e.success.iqm.mean, true),
        col("OptGap", &|e| e.success.optimality_gap.mean, false),
    ]
}

fn fmt_value(v: Option<f64>, best: bool) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v:.2}{}", if best { "*" } else { " " }),
        _ => "-  ".to_string(),
    }
}

/// Text columns of the ranking, after the method: team, scenes covered, budget, model size.
fn info_columns(lb: &Leaderboard) -> Vec<(&'static str, Vec<String>)> {
    let n = lb.scenes.len();
    vec![
        ("Team", lb.entries.iter().map(|e| e.team.clone()).collect()),
        (
            "Scenes",
            lb.entries
                .iter()
                .map(|e| format!("{}/{n}", e.scenes_evaluated))
                .collect(),
        ),
        (
            "Budget",
            lb.entries
                .iter()
                .map(|e| budget_label(e.budget.as_ref()))
                .collect(),
        ),
        (
            "Size MiB",
            lb.entries
                .iter()
                .map(|e| size_label(e.model_params))
                .collect(),
        ),
    ]
}

/// Lays out a text table: a method column, then `info` text columns, then column groups. With
/// `rank`, a line separates the rows without full scene coverage.
fn text_table(
    out: &mut String,
    title: &str,
    lb: &Leaderboard,
    cols: &[Column],
    rank: bool,
    info: &[(&str, Vec<String>)],
) {
    let _ = writeln!(out, "{title}");
    let method_w = lb
        .entries
        .iter()
        .map(|e| e.label.chars().count())
        .max()
        .unwrap_or(6)
        .max(6);
    let info_w: Vec<usize> = info
        .iter()
        .map(|(t, v)| {
            v.iter()
                .map(|s| s.chars().count())
                .chain([t.chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let info_total: usize = info_w.iter().map(|w| w + 2).sum();
    let cells: Vec<Vec<String>> = cols
        .iter()
        .map(|c| {
            let best = c.best();
            c.values
                .iter()
                .enumerate()
                .map(|(i, v)| fmt_value(*v, best.contains(&i)))
                .collect()
        })
        .collect();
    let widths: Vec<usize> = cols
        .iter()
        .zip(&cells)
        .map(|(c, cs)| {
            cs.iter()
                .map(|s| s.chars().count())
                .chain([c.title.len() + 1])
                .max()
                .unwrap_or(6)
        })
        .collect();
    let lead = if rank { 4 } else { 0 };
    // Group header: each group centred over its columns.
    let mut header1 = format!("{:lead$}{:method_w$}{:info_total$}", "", "", "");
    let mut header2 = format!(
        "{:lead$}{:method_w$}",
        if rank { "#" } else { "" },
        "Method"
    );
    for ((t, _), w) in info.iter().zip(&info_w) {
        let _ = write!(header2, "  {t:<w$}");
    }
    let mut i = 0;
    while i < cols.len() {
        let mut j = i;
        while j < cols.len() && cols[j].group == cols[i].group {
            j += 1;
        }
        let w: usize = widths[i..j].iter().map(|w| w + 2).sum();
        let _ = write!(header1, "  {:^w$}", cols[i].group, w = w - 2);
        i = j;
    }
    for (c, w) in cols.iter().zip(&widths) {
        let _ = write!(header2, "  {:>w$}", format!("{} ", c.title));
    }
    let rule = "-".repeat(header2.chars().count());
    let _ = writeln!(out, "{}", header1.trim_end());
    let _ = writeln!(out, "{header2}");
    let _ = writeln!(out, "{rule}");
    for (r, e) in lb.entries.iter().enumerate() {
        if rank && r > 0 && !e.full_coverage && lb.entries[r - 1].full_coverage {
            let _ = writeln!(
                out,
                "{}",
                "- - evaluated on fewer scenes (means over those only, not comparable with the rows above) "
                    .chars()
                    .chain(std::iter::repeat('-'))
                    .take(rule.chars().count())
                    .collect::<String>()
            );
        }
        let mut line = if rank {
            format!("{:<lead$}{:method_w$}", e.rank, e.label)
        } else {
            format!("{:method_w$}", e.label)
        };
        for ((_, v), w) in info.iter().zip(&info_w) {
            let _ = write!(line, "  {:<w$}", v[r]);
        }
        for (c, w) in cells.iter().zip(&widths) {
            let _ = write!(line, "  {:>w$}", c[r]);
        }
        let _ = writeln!(out, "{}", line.trim_end());
    }
    if lb.mixed_budgets() {
        let _ = writeln!(out, "Note: {BUDGET_NOTE}.");
    }
    let _ = writeln!(out);
}

/// What the paper's Table 1 layout means here, said under every table (text and page): the
/// layout and definitions are the paper's, the values are not comparable with its figures.
pub const NOT_COMPARABLE: &str = "The paper's Table 1 layout and metric definitions, not its values: crona's scenes, room responses and sounds are procedural stand-ins for licensed scans and recordings, so compare patterns, not figures (docs/paper-fidelity.md, \"What cannot match\")";

/// The terminal leaderboard: the ranking with aggregates, then Table 1 (a) task performance
/// and (b) navigation efficiency, in the paper's layout. Succ, Timeout, SPL, IQM and OptGap
/// in %, Dist in m, Detect in targets found; `*` marks the best value of each column.
pub fn render_table(lb: &Leaderboard) -> String {
    let mut out = String::new();
    if lb.is_empty() {
        if lb.notes.is_empty() {
            return "No results in the store yet: evaluate a policy to add some.\n".into();
        }
        let _ = writeln!(
            out,
            "No results under protocol v{} yet.",
            lb.protocol_version
        );
        for n in &lb.notes {
            let _ = writeln!(out, "Note: {n}");
        }
        return out;
    }
    if lb.is_older_protocol() {
        let _ = writeln!(
            out,
            "Protocol v{} (older than the current v{}): its metrics are defined differently; these rows are never ranked with current ones.\n",
            lb.protocol_version, lb.current_protocol_version
        );
    }
    text_table(
        &mut out,
        "Ranking (rows on every scene first; mean success over their scenes; IQM and optimality gap of per-run success, γ = 1)",
        lb,
        &overall_columns(lb),
        true,
        &info_columns(lb),
    );
    text_table(
        &mut out,
        "(a) Task performance: Dist (m), Detect (targets), Succ (%)",
        lb,
        &table_columns(lb, false),
        false,
        &[],
    );
    text_table(
        &mut out,
        "(b) Navigation efficiency: Steps, Timeout (%)",
        lb,
        &table_columns(lb, true),
        false,
        &[],
    );
    let _ = writeln!(out, "Runs per method and scene:");
    for e in &lb.entries {
        let per: Vec<String> = e
            .scenes
            .iter()
            .map(|s| format!("{} {}×{}", s.scene, s.runs, s.episodes))
            .collect();
        let _ = writeln!(
            out,
            "  {}: {} (runs × episodes); IQM {:.2} % [{:.2}, {:.2}], optimality gap {:.2} % [{:.2}, {:.2}]",
            e.label,
            per.join(", "),
            e.success.iqm.mean * 100.0,
            e.success.iqm.ci.lo * 100.0,
            e.success.iqm.ci.hi * 100.0,
            e.success.optimality_gap.mean * 100.0,
            e.success.optimality_gap.ci.lo * 100.0,
            e.success.optimality_gap.ci.hi * 100.0,
        );
    }
    footer(&mut out, lb);
    out
}

fn footer(out: &mut String, lb: &Leaderboard) {
    let _ = writeln!(
        out,
        "{:.0} % CIs: percentile bootstrap, {} resamples (seed {}); `*` best per column.",
        lb.bootstrap.confidence * 100.0,
        lb.bootstrap.resamples,
        lb.bootstrap.seed
    );
    let sets: Vec<String> = lb
        .scenes
        .iter()
        .map(|s| format!("{} {}", s.name, s.episode_set))
        .collect();
    let _ = writeln!(
        out,
        "Protocol v{}{}; episode sets: {}.",
        lb.protocol_version,
        if lb.is_older_protocol() {
            format!(" (older: the current is v{})", lb.current_protocol_version)
        } else {
            String::new()
        },
        sets.join(", ")
    );
    // The budget note is printed under each table.
    for n in lb.notes.iter().filter(|n| *n != BUDGET_NOTE) {
        let _ = writeln!(out, "Note: {n}");
    }
    let _ = writeln!(out, "{NOT_COMPARABLE}.");
    let _ = writeln!(out, "Metrics, as the paper defines them:");
    out.push_str(&crona_sim::task::metric_definitions());
}

/// One scene's full metrics with both CIs, per row of the leaderboard that has the scene.
pub fn render_scene(lb: &Leaderboard, scene: &str) -> Result<String, LeaderboardError> {
    let scene = check_scene(scene, Some(lb))?;
    let mut out = String::new();
    let Some(info) = lb.scene(&scene) else {
        return Ok(format!("No results on {scene} yet.\n"));
    };
    let _ = writeln!(
        out,
        "{}: {} episodes (episode set {}, scene {}, protocol v{}); {:.0} % CIs over episodes and over seeds",
        scene_title(&info.name),
        info.episodes,
        info.episode_set,
        info.scene_hash,
        info.protocol_version,
        lb.bootstrap.confidence * 100.0
    );
    let mut rows: Vec<(&Entry, &SceneResult)> = lb
        .entries
        .iter()
        .filter_map(|e| Some((e, e.scene(&scene)?)))
        .collect();
    rows.sort_by(|a, b| {
        let s = |r: &SceneResult| r.metric("succ").map_or(0.0, |e| e.mean);
        s(b.1).total_cmp(&s(a.1)).then(a.0.label.cmp(&b.0.label))
    });
    for (i, (e, r)) in rows.iter().enumerate() {
        let seeds: Vec<String> = r
            .run_success
            .iter()
            .map(|(s, _)| s.map_or("-".to_string(), |s| s.to_string()))
            .collect();
        let _ = writeln!(
            out,
            "\n{}. {}  (team {}, budget {}, size {} MiB; {} run(s), seeds {}; {} episodes each)",
            i + 1,
            e.label,
            e.team,
            budget_label(e.budget.as_ref()),
            size_label(e.model_params),
            r.runs,
            seeds.join(" "),
            r.episodes
        );
        let _ = writeln!(
            out,
            "   {:<18} {:>9}  {:>20}  {:>20}",
            "metric", "mean", "CI over episodes", "CI over seeds"
        );
        for m in METRIC_NAMES {
            let Some(x) = r.metric(m) else { continue };
            let (f, unit) = display_unit(m);
            let name = if unit.is_empty() {
                metric_title(m).to_string()
            } else {
                format!("{} ({unit})", metric_title(m))
            };
            let iv = |iv: stats::Interval| format!("[{:.2}, {:.2}]", iv.lo * f, iv.hi * f);
            let _ = writeln!(
                out,
                "   {:<18} {:>9.2}  {:>20}  {:>20}",
                name,
                x.mean * f,
                iv(x.ci_episodes),
                if r.runs > 1 {
                    iv(x.ci_seeds)
                } else {
                    "(one seed)".into()
                }
            );
        }
    }
    let _ = writeln!(out);
    if lb.mixed_budgets() {
        let _ = writeln!(out, "Note: {BUDGET_NOTE}.");
    }
    footer(&mut out, lb);
    Ok(out)
}
