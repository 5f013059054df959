//! The leaderboard: stored evaluations → per method and scene estimates, aggregates across
//! scenes and a ranking, rendered as the paper's Table 1 in a terminal (or as JSON through
//! serde, or as a page: [`crate::page`]).
//!
//! **What counts.** Per scene, the results on the episode set (and protocol version) of the
//! scene's newest evaluation; evaluations on older sets are left out and listed in
//! [`Leaderboard::notes`]. Runs are grouped by method name, one row per (method, policy
//! mode); a run is one training seed, and when one seed of a method was evaluated from several
//! checkpoints the newest evaluation counts.
//!
//! **Estimates.** Per (row, scene) and metric: the uniform mean over every episode of every
//! run, with 90 % percentile bootstrap CIs over episodes and over seeds
//! ([`crate::stats::scene_estimate`]). Across scenes: the IQM and the optimality gap (γ = 1) of
//! the per-run per-scene success rates with stratified bootstrap CIs
//! ([`crate::stats::aggregate`]), over the scenes the method was evaluated on.
//!
//! **Ranking.** By mean success: the mean over the scenes the method was evaluated on of its
//! per-scene success rate; ties by IQM, then by name. A method evaluated on fewer scenes is
//! ranked on those (the tables show which scenes it has; the count is in
//! [`Entry::scenes_evaluated`]).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use crona_sim::scene::benchmark::scene_names;
use crona_sim::task::METRIC_NAMES;
use serde::{Deserialize, Serialize};

use crate::record::{CurvePoint, EvalRecord, PolicyMode, Submission};
use crate::stats::{self, Aggregate, BootstrapConfig, SceneEstimate, StatsError};

/// How the ranking is made (stored with the leaderboard's JSON).
pub const RANKING: &str = "mean over the scenes a method was evaluated on of its per-scene success rate (uniform over episodes and seeds); ties by IQM of success, then by name";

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

/// One row of the leaderboard: a method in one policy mode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// 1-based, after [`RANKING`].
    pub rank: usize,
    pub method: String,
    pub policy_mode: PolicyMode,
    /// What the tables call it: the method, with the mode when the method has rows in both.
    pub label: String,
    /// Seeds of its runs (any scene), sorted; `None` for runs without one.
    pub seeds: Vec<Option<u64>>,
    /// Its results, in [`Leaderboard::scenes`] order, only the scenes it was evaluated on.
    pub scenes: Vec<SceneResult>,
    pub scenes_evaluated: usize,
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
    pub seed: Option<u64>,
    pub points: Vec<CurvePoint>,
}

/// The whole leaderboard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Leaderboard {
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
    /// What was left out, for people.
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

/// Rows of the evaluations that count: `(method, mode) → scene → runs`.
pub(crate) type Rows<'a> = BTreeMap<(String, Mode), BTreeMap<String, Vec<&'a EvalInput>>>;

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

pub(crate) fn select<'a>(evals: &'a [EvalInput], mode: Option<PolicyMode>) -> Selection<'a> {
    let bench = scene_names();
    let mut order: Vec<&EvalInput> = evals
        .iter()
        .filter(|e| mode.is_none_or(|m| e.record.policy_mode == m))
        .collect();
    order.sort_by(|a, b| a.created.cmp(&b.created));
    // Per scene, the newest evaluation's (episode set, protocol).
    let mut reference: BTreeMap<&str, &EvalRecord> = BTreeMap::new();
    for e in &order {
        reference.insert(&e.record.scene, &e.record);
    }
    let mut notes = Vec::new();
    let mut rows: Rows<'a> = BTreeMap::new();
    let mut skipped: BTreeMap<(&str, &str, u32), usize> = BTreeMap::new();
    for e in &order {
        let r = reference[e.record.scene.as_str()];
        if e.record.episode_set != r.episode_set || e.record.protocol_version != r.protocol_version
        {
            *skipped
                .entry((
                    &e.record.scene,
                    &e.record.episode_set,
                    e.record.protocol_version,
                ))
                .or_default() += 1;
            continue;
        }
        let runs = rows
            .entry((e.submission.method.clone(), Mode(e.record.policy_mode)))
            .or_default()
            .entry(e.record.scene.clone())
            .or_default();
        // One evaluation per seed: a newer one (another checkpoint) takes the seed's place.
        runs.retain(|o| o.submission.seed != e.submission.seed);
        runs.push(e);
    }
    for ((scene, set, protocol), n) in skipped {
        notes.push(format!(
            "{scene}: {n} evaluation(s) on episode set {set} (protocol v{protocol}) left out: the scene's newest results are on {} (protocol v{})",
            reference[scene].episode_set, reference[scene].protocol_version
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

/// Labels of the rows: the method, plus the mode when the method has rows in both modes.
pub(crate) fn label(method: &str, mode: PolicyMode, both: bool) -> String {
    if both {
        format!("{method} ({mode})")
    } else {
        method.to_string()
    }
}

pub(crate) fn methods_with_both_modes<V>(rows: &BTreeMap<(String, Mode), V>) -> BTreeSet<String> {
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for (m, _) in rows.keys() {
        *seen.entry(m).or_default() += 1;
    }
    seen.into_iter()
        .filter(|(_, n)| *n > 1)
        .map(|(m, _)| m.to_string())
        .collect()
}

impl Leaderboard {
    /// Computes the leaderboard of `evals` (any order).
    pub fn compute(
        evals: &[EvalInput],
        options: &LeaderboardOptions,
    ) -> Result<Leaderboard, LeaderboardError> {
        let cfg = &options.bootstrap;
        let sel = select(evals, options.policy_mode);
        let both = methods_with_both_modes(&sel.rows);
        let mut entries = Vec::new();
        for ((method, Mode(mode)), by_scene) in &sel.rows {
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
            entries.push(Entry {
                rank: 0,
                method: method.clone(),
                policy_mode: *mode,
                label: label(method, *mode, both.contains(method)),
                seeds: seeds.into_iter().collect(),
                scenes_evaluated: scenes.len(),
                mean_succ: stats::mean(&per_scene("succ")),
                mean_spl: stats::mean(&per_scene("spl")),
                scenes,
                success,
            });
        }
        entries.sort_by(|a, b| {
            b.mean_succ
                .total_cmp(&a.mean_succ)
                .then(b.success.iqm.mean.total_cmp(&a.success.iqm.mean))
                .then(a.label.cmp(&b.label))
        });
        for (i, e) in entries.iter_mut().enumerate() {
            e.rank = i + 1;
        }
        // Curves: one per run that logged one, in row order.
        let mut curves = Vec::new();
        let mut seen = BTreeSet::new();
        for e in &entries {
            for runs in sel.rows[&(e.method.clone(), Mode(e.policy_mode))].values() {
                for r in runs {
                    if !r.submission.curve.is_empty() && seen.insert(r.run) {
                        curves.push(RunCurve {
                            method: e.method.clone(),
                            seed: r.submission.seed,
                            points: r.submission.curve.clone(),
                        });
                    }
                }
            }
        }
        let protocol_versions = sel
            .scenes
            .iter()
            .map(|s| s.protocol_version)
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        Ok(Leaderboard {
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

/// Lays out a text table: a method column, then column groups.
fn text_table(out: &mut String, title: &str, lb: &Leaderboard, cols: &[Column], rank: bool) {
    let _ = writeln!(out, "{title}");
    let method_w = lb
        .entries
        .iter()
        .map(|e| e.label.chars().count())
        .max()
        .unwrap_or(6)
        .max(6);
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
    let mut header1 = format!("{:lead$}{:method_w$}", "", "");
    let mut header2 = format!(
        "{:lead$}{:method_w$}",
        if rank { "#" } else { "" },
        "Method"
    );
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
        let mut line = if rank {
            format!("{:<lead$}{:method_w$}", e.rank, e.label)
        } else {
            format!("{:method_w$}", e.label)
        };
        for (c, w) in cells.iter().zip(&widths) {
            let _ = write!(line, "  {:>w$}", c[r]);
        }
        let _ = writeln!(out, "{}", line.trim_end());
    }
    let _ = writeln!(out);
}

/// The terminal leaderboard: the ranking with aggregates, then Table 1 (a) task performance
/// and (b) navigation efficiency, in the paper's layout. Succ, Timeout, SPL, IQM and OptGap
/// in %, Dist in m, Detect in targets found; `*` marks the best value of each column.
pub fn render_table(lb: &Leaderboard) -> String {
    let mut out = String::new();
    if lb.is_empty() {
        return "No results in the store yet: evaluate a policy to add some.\n".into();
    }
    text_table(
        &mut out,
        "Ranking (mean success over evaluated scenes; IQM and optimality gap of per-run success, γ = 1)",
        lb,
        &overall_columns(lb),
        true,
    );
    text_table(
        &mut out,
        "(a) Task performance: Dist (m), Detect (targets), Succ (%)",
        lb,
        &table_columns(lb, false),
        false,
    );
    text_table(
        &mut out,
        "(b) Navigation efficiency: Steps, Timeout (%)",
        lb,
        &table_columns(lb, true),
        false,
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
        "Protocol v{}; episode sets: {}.",
        lb.protocol_versions
            .iter()
            .map(u32::to_string)
            .collect::<Vec<_>>()
            .join(", v"),
        sets.join(", ")
    );
    for n in &lb.notes {
        let _ = writeln!(out, "Note: {n}");
    }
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
            "\n{}. {}  ({} run(s), seeds {}; {} episodes each)",
            i + 1,
            e.label,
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
    footer(&mut out, lb);
    Ok(out)
}
