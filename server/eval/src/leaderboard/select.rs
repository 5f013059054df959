//! Which evaluations count and how they group into rows: one protocol version, per scene the
//! newest episode set, per (row, scene, seed) the newest evaluation; rows keyed by what must
//! not be ranked as one, and the labels that tell a method's rows apart.

use std::collections::{BTreeMap, BTreeSet};

use crona_sim::scene::benchmark::scene_names;

use super::{
    EvalInput, Leaderboard, LeaderboardError, LeaderboardOptions, SceneInfo, budget_label,
    team_name,
};
use crate::record::{EvalRecord, PolicyMode, TrainBudget};
use crate::test_set::PROTOCOL_VERSION;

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

/// RowRuns of the evaluations that count: row → scene → runs.
pub(crate) type RowRuns<'a> = BTreeMap<RowKey, BTreeMap<String, Vec<&'a EvalInput>>>;

/// The evaluations that count, grouped.
pub(crate) struct Selection<'a> {
    pub scenes: Vec<SceneInfo>,
    pub rows: RowRuns<'a>,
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
    let mut rows: RowRuns<'a> = BTreeMap::new();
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
