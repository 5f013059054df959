//! The leaderboard, the marl-eval export and the page, from synthetic stored results.

#![cfg(feature = "store")]

mod common;

use std::path::{Path, PathBuf};

use crona_eval::leaderboard::{self, LeaderboardError, render_scene, render_table};
use crona_eval::{
    EvalFilter, EvalInput, Leaderboard, LeaderboardOptions, PolicyMode, Store, export, page,
};

/// Fills `path` with `methods` × `seeds` × `scenes` evaluations (episodes each), curves for
/// the first `curves` methods.
fn fill(
    path: &Path,
    methods: &[(&str, [f64; 5])],
    seeds: u64,
    scenes: &[&str],
    episodes: u32,
    curves: usize,
) -> Store {
    let mut store = Store::open(path).expect("open");
    for (m, (method, skills)) in methods.iter().enumerate() {
        for seed in 0..seeds {
            // Seeds differ a little in skill.
            let jitter = 0.04 * (seed as f64 - (seeds as f64 - 1.0) / 2.0);
            for scene in scenes {
                let k = common::SCENES
                    .iter()
                    .position(|s| s == scene)
                    .expect("scene");
                let skill = (skills[k] + jitter).clamp(0.0, 1.0);
                let sub = common::submission(method, seed, skills[0], m < curves);
                let rec = common::record(
                    scene,
                    skill,
                    episodes,
                    seed * 101 + m as u64,
                    PolicyMode::Deterministic,
                );
                store.insert(&sub, &rec).expect("insert");
            }
        }
    }
    store
}

fn inputs(store: &Store) -> Vec<EvalInput> {
    store
        .evaluations(&EvalFilter::default())
        .expect("read")
        .into_iter()
        .map(EvalInput::from)
        .collect()
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("crona-lb-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d.join("results.sqlite")
}

#[test]
fn two_methods_two_seeds_two_scenes() {
    let path = temp("small");
    let methods = [
        ("good", [0.9, 0.0, 0.0, 0.0, 0.6]),
        ("weak", [0.3, 0.0, 0.0, 0.0, 0.1]),
    ];
    let store = fill(&path, &methods, 2, &["studio", "maze"], 60, 1);
    let evals = inputs(&store);
    assert_eq!(evals.len(), 8);
    let lb = Leaderboard::compute(&evals, &LeaderboardOptions::default()).expect("lb");
    assert_eq!(lb.entries.len(), 2);
    assert_eq!(lb.entries[0].method, "good");
    assert_eq!(lb.entries[0].rank, 1);
    assert_eq!(lb.entries[1].method, "weak");
    let names: Vec<&str> = lb.scenes.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["studio", "maze"], "benchmark order");
    let good = &lb.entries[0];
    assert_eq!(good.seeds, [Some(0), Some(1)]);
    assert_eq!(good.scenes_evaluated, 2);
    // The point estimates are the uniform means over the stored episodes of both seeds.
    for scene in ["studio", "maze"] {
        let res = good.scene(scene).expect("scene");
        assert_eq!((res.runs, res.episodes), (2, 60));
        let mine: Vec<&EvalInput> = evals
            .iter()
            .filter(|e| e.submission.method == "good" && e.record.scene == scene)
            .collect();
        for (k, m) in crona_sim::task::METRIC_NAMES.iter().enumerate() {
            let want = mine.iter().map(|e| e.record.means()[k]).sum::<f64>() / 2.0;
            let est = res.metric(m).expect("metric");
            assert!((est.mean - want).abs() < 1e-12, "{scene} {m}");
            assert!(est.ci_episodes.contains(est.mean), "{scene} {m} {est:?}");
            assert!(est.ci_seeds.contains(est.mean), "{scene} {m} {est:?}");
        }
        let succ = res.metric("succ").expect("succ");
        assert!(succ.ci_episodes.width() > 0.0);
    }
    // Ranking key: mean over scenes of per-scene success.
    let want = (good
        .scene("studio")
        .expect("s")
        .metric("succ")
        .expect("m")
        .mean
        + good
            .scene("maze")
            .expect("s")
            .metric("succ")
            .expect("m")
            .mean)
        / 2.0;
    assert!((good.mean_succ - want).abs() < 1e-12);
    // Aggregates over the 2 × 2 per-run per-scene success rates.
    let runs: Vec<f64> = good
        .scenes
        .iter()
        .flat_map(|s| s.run_success.iter().map(|(_, v)| *v))
        .collect();
    assert_eq!(runs.len(), 4);
    assert!((good.success.iqm.mean - crona_eval::stats::iqm(&runs)).abs() < 1e-12);
    assert!(good.success.iqm.ci.contains(good.success.iqm.mean));
    assert!(
        good.success
            .optimality_gap
            .ci
            .contains(good.success.optimality_gap.mean)
    );
    // Deterministic: the same store gives the same leaderboard.
    let again = Leaderboard::compute(&evals, &LeaderboardOptions::default()).expect("lb");
    assert_eq!(again, lb);
    // Curves: only the first method logged them.
    assert_eq!(lb.curves.len(), 2);
    assert!(lb.curves.iter().all(|c| c.method == "good"));

    // The table: both methods, the paper's columns, best marks.
    let table = render_table(&lb);
    assert!(table.contains("good") && table.contains("weak"), "{table}");
    assert!(
        table.contains("Studio") && table.contains("Maze"),
        "{table}"
    );
    assert!(table.contains("Detect") && table.contains("Timeout") && table.contains("IQM"));
    assert!(table.contains('*'));
    let studio_succ = good
        .scene("studio")
        .expect("s")
        .metric("succ")
        .expect("m")
        .mean;
    assert!(
        table.contains(&format!("{:.2}*", studio_succ * 100.0)),
        "{table}"
    );
    // One scene in full.
    let scene = render_scene(&lb, "Maze").expect("scene");
    assert!(
        scene.contains("CI over seeds") && scene.contains("SoftSPL"),
        "{scene}"
    );
    assert!(scene.contains("good") && scene.contains("weak"));
    // A benchmark scene without results is a friendly message; an unknown one an error.
    assert!(
        render_scene(&lb, "ranch")
            .expect("ranch")
            .contains("No results")
    );
    let err = render_scene(&lb, "kitchen").expect_err("unknown");
    assert!(matches!(err, LeaderboardError::UnknownScene { .. }));
    let msg = err.to_string();
    for s in common::SCENES {
        assert!(msg.contains(s), "{msg}");
    }
    // JSON round trip.
    let json = serde_json::to_string(&lb).expect("json");
    let back: Leaderboard = serde_json::from_str(&json).expect("parse");
    assert_eq!(back.entries.len(), 2);
    assert_eq!(back.entries[0].label, "good");

    // marl-eval: crona → scene → method → seed_N → absolute_metrics / step_k.
    let me = export::marl_eval_json(&evals, None);
    let run = &me["crona"]["maze"]["good"]["seed_1"];
    let succ = run["absolute_metrics"]["succ"].as_array().expect("succ");
    assert_eq!(succ.len(), 60);
    assert_eq!(
        run["absolute_metrics"]["success_rate"],
        run["absolute_metrics"]["succ"]
    );
    for m in crona_sim::task::METRIC_NAMES {
        assert!(run["absolute_metrics"][m].is_array(), "{m}");
    }
    assert_eq!(run["step_0"]["step_count"], 0);
    assert_eq!(run["step_20"]["step_count"], 5_000_000);
    assert_eq!(
        run["step_3"]["success_rate"].as_array().map(Vec::len),
        Some(1)
    );
    assert!(run["step_3"]["return"].is_array());
    let weak = &me["crona"]["studio"]["weak"]["seed_0"];
    assert!(weak["absolute_metrics"].is_object());
    assert!(weak.get("step_0").is_none(), "no curve, no steps");

    // The page: self-contained, every method as text.
    let html = page::render_page(&lb, "crona leaderboard");
    assert!(html.starts_with("<!DOCTYPE html>"));
    for m in ["good", "weak"] {
        assert!(html.contains(&format!(">{m}<")), "{m}");
    }
    assert!(html.contains("<svg") && html.contains("Training curves"));
    for external in [
        "<script src",
        "<link",
        "url(",
        "@import",
        "http://",
        "https://",
    ] {
        assert!(!html.contains(external), "{external}");
    }
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn both_policy_modes_are_separate_rows() {
    let path = temp("modes");
    let mut store = Store::open(&path).expect("open");
    let sub = common::submission("crona", 0, 0.5, false);
    for (mode, skill) in [(PolicyMode::Deterministic, 0.8), (PolicyMode::Sampled, 0.4)] {
        store
            .insert(&sub, &common::record("studio", skill, 50, 7, mode))
            .expect("insert");
    }
    store
        .insert(
            &common::submission("other", 0, 0.5, false),
            &common::record("studio", 0.5, 50, 8, PolicyMode::Sampled),
        )
        .expect("insert");
    let evals = inputs(&store);
    let lb = Leaderboard::compute(&evals, &LeaderboardOptions::default()).expect("lb");
    let labels: Vec<&str> = lb.entries.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(
        labels,
        ["crona (deterministic)", "other", "crona (sampled)"]
    );
    let only = Leaderboard::compute(
        &evals,
        &LeaderboardOptions {
            policy_mode: Some(PolicyMode::Sampled),
            ..LeaderboardOptions::default()
        },
    )
    .expect("lb");
    let labels: Vec<&str> = only.entries.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(labels, ["other", "crona"]);
    let me = export::marl_eval_json(&evals, None);
    assert!(me["crona"]["studio"]["crona (sampled)"]["seed_0"].is_object());
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn newest_episode_set_counts_and_older_ones_are_noted() {
    let path = temp("sets");
    let mut store = Store::open(&path).expect("open");
    let old = common::record("studio", 0.9, 20, 1, PolicyMode::Deterministic);
    store
        .insert(&common::submission("old", 0, 0.5, false), &old)
        .expect("insert");
    let mut new = common::record("studio", 0.2, 25, 2, PolicyMode::Deterministic);
    new.episode_set = "studio-set-v2".into();
    store
        .insert(&common::submission("new", 0, 0.5, false), &new)
        .expect("insert");
    let lb = Leaderboard::compute(&inputs(&store), &LeaderboardOptions::default()).expect("lb");
    assert_eq!(lb.entries.len(), 1);
    assert_eq!(lb.entries[0].method, "new");
    assert_eq!(lb.scenes[0].episode_set, "studio-set-v2");
    assert_eq!(lb.scenes[0].episodes, 25);
    assert_eq!(lb.notes.len(), 1);
    assert!(lb.notes[0].contains("studio-set-abcd"), "{:?}", lb.notes);
    assert!(render_table(&lb).contains("Note: studio"));
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn an_empty_store_gives_an_empty_leaderboard() {
    let lb = Leaderboard::compute(&[], &LeaderboardOptions::default()).expect("lb");
    assert!(lb.is_empty());
    assert!(render_table(&lb).contains("No results"));
    let html = page::render_page(&lb, "crona leaderboard");
    assert!(html.contains("No results in the store yet"));
    assert_eq!(
        export::marl_eval_json(&[], None),
        serde_json::json!({"crona": {}})
    );
    assert_eq!(
        leaderboard::check_scene("STUDIO", None).expect("case-insensitive"),
        "studio"
    );
}

/// Writes a full synthetic store (the five paper methods × 3 seeds × 5 scenes, curves) to
/// `$CRONA_DEMO_STORE` for `scripts/page-check`:
/// `CRONA_DEMO_STORE=/tmp/demo.sqlite cargo test -p crona-eval --test leaderboard -- --ignored`.
#[test]
#[ignore = "writes a demo store to $CRONA_DEMO_STORE"]
fn write_demo_store() {
    let Some(path) = std::env::var_os("CRONA_DEMO_STORE") else {
        panic!("set CRONA_DEMO_STORE to the file to write");
    };
    let path = PathBuf::from(path);
    let _ = std::fs::remove_file(&path);
    for ext in ["-wal", "-shm"] {
        let mut p = path.clone().into_os_string();
        p.push(ext);
        let _ = std::fs::remove_file(p);
    }
    let store = fill(&path, &common::METHODS, 3, &common::SCENES, 67, 5);
    let n = store
        .evaluations(&EvalFilter::default())
        .expect("read")
        .len();
    assert_eq!(n, 5 * 3 * 5);
    eprintln!("wrote {n} evaluations to {}", path.display());
    let lb = Leaderboard::compute(&inputs(&store), &LeaderboardOptions::default()).expect("lb");
    eprintln!("{}", render_table(&lb));
    eprintln!("{}", render_scene(&lb, "ranch").expect("ranch"));
}
