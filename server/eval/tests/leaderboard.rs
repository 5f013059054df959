//! The leaderboard, the marl-eval export and the page, from synthetic stored results.

#![cfg(feature = "store")]

mod common;

use std::path::{Path, PathBuf};

use crona_eval::leaderboard::{self, LeaderboardError, render_scene, render_table};
use crona_eval::{
    EvalFilter, EvalInput, Leaderboard, LeaderboardOptions, PolicyMode, Store, Submission, export,
    page,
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
                let (model_params, budget) = common::paper_size_and_budget(method);
                let sub = Submission {
                    model_params,
                    budget,
                    ..common::submission(method, seed, skills[0], m < curves)
                };
                let rec = common::with_team(
                    common::record(
                        scene,
                        skill,
                        episodes,
                        seed * 101 + m as u64,
                        PolicyMode::Deterministic,
                    ),
                    common::paper_team(method),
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
    // The paper's layout, and a word that its values are not the paper's to compare with.
    assert!(table.contains(leaderboard::NOT_COMPARABLE), "{table}");
    for m in crona_sim::task::METRICS {
        assert!(
            table.contains(m.definition),
            "the footer defines {}",
            m.name
        );
    }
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
    let me = export::marl_eval_json(&evals, &LeaderboardOptions::default());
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
    assert!(
        html.contains("What cannot match"),
        "the page links the fidelity notes"
    );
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
    let me = export::marl_eval_json(&evals, &LeaderboardOptions::default());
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
        export::marl_eval_json(&[], &LeaderboardOptions::default()),
        serde_json::json!({"crona": {}})
    );
    assert_eq!(
        leaderboard::check_scene("STUDIO", None).expect("case-insensitive"),
        "studio"
    );
}

/// Writes a full synthetic store (the five paper methods × 3 seeds × 5 scenes, curves) to
/// `$CRONA_DEMO_STORE` for `tests/eval/page-check`:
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

fn lb_of(store: &Store, options: &LeaderboardOptions) -> Leaderboard {
    Leaderboard::compute(&inputs(store), options).expect("lb")
}

#[test]
fn teams_are_separate_rows_and_shown_by_name() {
    use crona_sim::sensors::TeamPreset;
    let path = temp("teams");
    let mut store = Store::open(&path).expect("open");
    let custom = vec!["depth+pose".to_string(), "audio+pose".to_string()];
    for (k, (agents, skill)) in [
        (common::team(TeamPreset::Vla), 0.3),
        (common::team(TeamPreset::Crona), 0.9),
        (common::team(TeamPreset::Ala), 0.6),
        (custom.clone(), 0.1),
    ]
    .into_iter()
    .enumerate()
    {
        let rec = common::record("studio", skill, 40, k as u64, PolicyMode::Deterministic);
        store
            .insert(
                &common::submission("crona", 0, 0.5, false),
                &common::with_team(rec, agents),
            )
            .expect("insert");
    }
    // Another method with one team: no team in its label.
    store
        .insert(
            &common::submission("other", 0, 0.5, false),
            &common::with_team(
                common::record("studio", 0.5, 40, 9, PolicyMode::Deterministic),
                common::team(TeamPreset::Avla),
            ),
        )
        .expect("insert");
    let lb = lb_of(&store, &LeaderboardOptions::default());
    let rows: Vec<(&str, &str)> = lb
        .entries
        .iter()
        .map(|e| (e.label.as_str(), e.team.as_str()))
        .collect();
    assert_eq!(
        rows,
        [
            ("crona (team crona)", "crona"),
            ("crona (team ala)", "ala"),
            ("other", "avla"),
            ("crona (team vla)", "vla"),
            (
                "crona (team depth+pose,audio+pose)",
                "depth+pose,audio+pose"
            ),
        ]
    );
    assert_eq!(lb.entries[4].agent_sensors, custom);
    let table = render_table(&lb);
    assert!(table.contains("Team"), "{table}");
    for t in ["crona (team vla)", "  vla ", "  avla "] {
        assert!(table.contains(t), "{t:?} not in\n{table}");
    }
    let json = serde_json::to_value(&lb).expect("json");
    assert_eq!(json["entries"][0]["team"], "crona");
    assert_eq!(
        json["entries"][0]["agent_sensors"][0],
        "pose+audio+instruction"
    );
    let html = page::render_page(&lb, "crona leaderboard");
    assert!(html.contains("<th class=\"method\">Team</th>"));
    assert!(html.contains(">ala</td>") && html.contains(">crona (team ala)<"));
    // marl-eval keeps the rows apart under their labels.
    let me = export::marl_eval_json(&inputs(&store), &LeaderboardOptions::default());
    assert!(me["crona"]["studio"]["crona (team ala)"]["seed_0"].is_object());
    assert!(me["crona"]["studio"]["crona (team vla)"]["seed_0"].is_object());
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn a_seed_evaluated_from_two_checkpoints_is_noted() {
    let path = temp("superseded");
    let mut store = Store::open(&path).expect("open");
    let sub = common::submission("crona", 0, 0.5, false);
    let rec = common::record("studio", 0.5, 20, 1, PolicyMode::Deterministic);
    store.insert(&sub, &rec).expect("insert");
    let other = Submission {
        checkpoint_hash: Some("retrained".into()),
        ..sub
    };
    store.insert(&other, &rec).expect("insert");
    let lb = lb_of(&store, &LeaderboardOptions::default());
    assert_eq!(lb.entries.len(), 1);
    assert_eq!(lb.entries[0].scenes[0].runs, 1);
    assert!(
        lb.notes
            .iter()
            .any(|n| n.contains("seed 0") && n.contains("another checkpoint")),
        "{:?}",
        lb.notes
    );
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn rows_on_every_scene_rank_above_rows_on_fewer() {
    let path = temp("coverage");
    // "studio-only" is perfect on Studio alone; "full" is worse on Studio but has both scenes.
    let mut store = fill(
        &path,
        &[("full", [0.6, 0.0, 0.0, 0.0, 0.3])],
        2,
        &["studio", "maze"],
        40,
        0,
    );
    store
        .insert(
            &common::submission("studio-only", 0, 1.0, false),
            &common::record("studio", 1.0, 40, 5, PolicyMode::Deterministic),
        )
        .expect("insert");
    let lb = lb_of(&store, &LeaderboardOptions::default());
    let order: Vec<(&str, usize, bool)> = lb
        .entries
        .iter()
        .map(|e| (e.method.as_str(), e.rank, e.full_coverage))
        .collect();
    assert_eq!(order, [("full", 1, true), ("studio-only", 2, false)]);
    assert!(lb.entries[1].mean_succ > lb.entries[0].mean_succ);
    assert!(lb.ranking.contains("every scene first"));
    assert!(
        lb.notes
            .iter()
            .any(|n| n.contains("not evaluated on every scene") && n.contains("studio-only 1/2")),
        "{:?}",
        lb.notes
    );
    let table = render_table(&lb);
    assert!(table.contains("Scenes"), "{table}");
    assert!(
        table.contains(" 2/2 ") && table.contains(" 1/2 "),
        "{table}"
    );
    assert!(table.contains("evaluated on fewer scenes"), "{table}");
    let sep = table.find("evaluated on fewer scenes").expect("separator");
    assert!(table.find("\n1   full").expect("full") < sep);
    assert!(table[sep..].contains("2   studio-only"), "{table}");
    let html = page::render_page(&lb, "crona leaderboard");
    assert!(html.contains("partial-start") && html.contains("Evaluated on fewer scenes"));
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn protocol_versions_are_never_ranked_together() {
    let path = temp("versions");
    let mut store = Store::open(&path).expect("open");
    let current = crona_eval::PROTOCOL_VERSION;
    let mut old = common::record("studio", 0.9, 20, 1, PolicyMode::Deterministic);
    old.protocol_version = current - 1;
    store
        .insert(&common::submission("old", 0, 0.5, false), &old)
        .expect("insert");
    // Only older results: the current leaderboard is empty, and says where they are.
    let lb = lb_of(&store, &LeaderboardOptions::default());
    assert!(lb.is_empty());
    assert_eq!(lb.protocol_version, current);
    let text = render_table(&lb);
    assert!(
        text.contains(&format!("No results under protocol v{current}")),
        "{text}"
    );
    assert!(
        text.contains(&format!("--protocol-version {}", current - 1)),
        "{text}"
    );
    assert!(page::render_page(&lb, "x").contains("No results under protocol"));
    // A current result: ranked alone; the older one is counted in a note.
    store
        .insert(
            &common::submission("new", 0, 0.5, false),
            &common::record("studio", 0.2, 25, 2, PolicyMode::Deterministic),
        )
        .expect("insert");
    let lb = lb_of(&store, &LeaderboardOptions::default());
    let labels: Vec<&str> = lb.entries.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(labels, ["new"]);
    assert_eq!(lb.entries[0].protocol_version, current);
    assert_eq!(lb.protocol_versions, [current]);
    assert!(
        lb.notes
            .iter()
            .any(|n| n.contains(&format!("1 evaluation(s) under protocol v{}", current - 1))),
        "{:?}",
        lb.notes
    );
    // Asked for the older version: only it, labelled with its version everywhere.
    let older = LeaderboardOptions {
        protocol_version: Some(current - 1),
        ..LeaderboardOptions::default()
    };
    let lb = lb_of(&store, &older);
    let labels: Vec<&str> = lb.entries.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(labels, [format!("old (protocol v{})", current - 1)]);
    assert_eq!(lb.entries[0].protocol_version, current - 1);
    assert!(lb.is_older_protocol());
    let text = render_table(&lb);
    assert!(
        text.starts_with(&format!("Protocol v{} (older", current - 1)),
        "{text}"
    );
    let json = serde_json::to_value(&lb).expect("json");
    assert_eq!(json["protocol_version"], current - 1);
    assert_eq!(json["current_protocol_version"], current);
    assert_eq!(json["entries"][0]["protocol_version"], current - 1);
    let html = page::render_page(&lb, "x");
    assert!(html.contains("class=\"banner\"") && html.contains("older than the current"));
    // marl-eval follows the same version.
    let me = export::marl_eval_json(&inputs(&store), &older);
    assert!(me["crona"]["studio"].get("new").is_none());
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn budgets_are_separate_rows_with_a_size_and_a_note() {
    use crona_eval::TrainBudget;
    let path = temp("budgets");
    let mut store = Store::open(&path).expect("open");
    let short = TrainBudget {
        env_steps: 500_000,
        updates: 417,
        optimizer_steps: 6672,
    };
    let long = TrainBudget {
        env_steps: 9_600_000,
        updates: 8000,
        optimizer_steps: 128_000,
    };
    // 27.1 MiB, the paper's CRONA at embedding size 60.
    let params = (27.1 * f64::from(1u32 << 20) / 4.0).round() as u64;
    for (seed, budget, skill) in [(0, short, 0.4), (1, short, 0.5), (0, long, 0.8)] {
        let sub = Submission {
            budget: Some(budget),
            model_params: Some(params),
            ..common::submission("crona", seed, 0.5, false)
        };
        store
            .insert(
                &sub,
                &common::record("studio", skill, 30, seed + 10, PolicyMode::Deterministic),
            )
            .expect("insert");
    }
    store
        .insert(
            &common::submission("unknown", 0, 0.5, false),
            &common::record("studio", 0.3, 30, 3, PolicyMode::Deterministic),
        )
        .expect("insert");
    let lb = lb_of(&store, &LeaderboardOptions::default());
    let rows: Vec<(&str, usize)> = lb
        .entries
        .iter()
        .map(|e| (e.label.as_str(), e.seeds.len()))
        .collect();
    assert_eq!(
        rows,
        [
            ("crona (9.6M env steps / 8000 updates)", 1),
            ("crona (500k env steps / 417 updates)", 2),
            ("unknown", 1),
        ]
    );
    assert_eq!(lb.entries[1].budget, Some(short));
    assert_eq!(lb.entries[1].model_params, Some(params));
    assert_eq!(lb.entries[2].budget, None);
    assert!(lb.mixed_budgets());
    let table = render_table(&lb);
    for want in [
        "Budget",
        "Size MiB",
        "500k env steps / 417 updates",
        "27.10",
        "—",
        leaderboard::BUDGET_NOTE,
    ] {
        assert!(table.contains(want), "{want:?} not in\n{table}");
    }
    // The note is under each of the three tables.
    assert_eq!(
        table.matches(leaderboard::BUDGET_NOTE).count(),
        3,
        "{table}"
    );
    let json = serde_json::to_value(&lb).expect("json");
    assert_eq!(json["entries"][1]["budget"]["env_steps"], 500_000);
    assert_eq!(json["entries"][1]["budget"]["optimizer_steps"], 6672);
    assert_eq!(json["entries"][1]["model_params"], params);
    assert!(json["entries"][2]["budget"].is_null());
    let html = page::render_page(&lb, "x");
    assert!(
        html.contains("Size MiB") && html.contains(">27.10<") && html.contains("9.6M env steps")
    );
    assert!(html.contains(leaderboard::BUDGET_NOTE));
    // One budget for every row: no note.
    let same = Leaderboard::compute(
        &inputs(&store)
            .into_iter()
            .filter(|e| e.submission.budget == Some(short))
            .collect::<Vec<_>>(),
        &LeaderboardOptions::default(),
    )
    .expect("lb");
    assert!(!same.mixed_budgets());
    assert_eq!(same.entries[0].label, "crona");
    assert!(!render_table(&same).contains(leaderboard::BUDGET_NOTE));
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}

#[test]
fn budgets_with_the_same_short_label_stay_apart() {
    use crona_eval::TrainBudget;
    let path = temp("budget-labels");
    let mut store = Store::open(&path).expect("open");
    for optimizer_steps in [1000, 2000] {
        let sub = Submission {
            budget: Some(TrainBudget {
                env_steps: 500_000,
                updates: 417,
                optimizer_steps,
            }),
            ..common::submission("crona", 0, 0.5, false)
        };
        store
            .insert(
                &sub,
                &common::record(
                    "studio",
                    0.5,
                    20,
                    optimizer_steps,
                    PolicyMode::Deterministic,
                ),
            )
            .expect("insert");
    }
    let lb = lb_of(&store, &LeaderboardOptions::default());
    let mut labels: Vec<&str> = lb.entries.iter().map(|e| e.label.as_str()).collect();
    labels.sort_unstable();
    assert_eq!(
        labels,
        [
            "crona (500000 env steps / 417 updates / 1000 optimizer steps)",
            "crona (500000 env steps / 417 updates / 2000 optimizer steps)",
        ]
    );
    let me = export::marl_eval_json(&inputs(&store), &LeaderboardOptions::default());
    assert_eq!(me["crona"]["studio"].as_object().map(|o| o.len()), Some(2));
    let _ = std::fs::remove_dir_all(path.parent().expect("dir"));
}
