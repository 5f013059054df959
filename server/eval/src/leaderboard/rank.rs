//! The estimates of each row and scene, the aggregates across scenes and the ranking
//! ([`super::RANKING`]).

use std::collections::{BTreeMap, BTreeSet};

use crona_sim::task::METRIC_NAMES;

use super::select::{RowKey, row_labels, select};
use super::{
    BUDGET_NOTE, EvalInput, Leaderboard, LeaderboardError, LeaderboardOptions, RANKING, Row,
    RunCurve, SceneResult, has_mixed_budgets, size_label, team_name,
};
use crate::stats;
use crate::test_set::PROTOCOL_VERSION;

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
        let mut keyed: Vec<(Row, &RowKey)> = Vec::new();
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
                Row {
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
        let entries: Vec<Row> = keyed.into_iter().map(|(e, _)| e).collect();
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
}
