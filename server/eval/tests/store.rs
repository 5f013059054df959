//! The SQLite store: round trip, replace semantics, refusals, migrations.

#![cfg(feature = "store")]

mod common;

use std::path::PathBuf;

use crona_eval::store::SCHEMA_VERSION;
use crona_eval::{EvalFilter, PolicyMode, Store, StoreError, Submission, TrainBudget};
use crona_sim::task::METRIC_NAMES;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("crona-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn round_trip_returns_what_was_inserted() {
    let dir = temp_dir("roundtrip");
    let path = dir.join("nested/folder/results.sqlite");
    let mut store = Store::open(&path).expect("open creates folders");
    let sub = common::submission("crona", 3, 0.7, true);
    let rec = common::record("ranch", 0.7, 40, 3, PolicyMode::Sampled);
    let id = store.insert(&sub, &rec).expect("insert").id;
    // A run without seed, checkpoint or config also round-trips; u64 seeds beyond i64 too.
    let bare = Submission {
        method: "random".into(),
        source: "python".into(),
        ..Submission::default()
    };
    let rec2 = common::record("studio", 0.1, 7, 9, PolicyMode::Deterministic);
    store.insert(&bare, &rec2).expect("insert bare");
    let big = Submission {
        seed: Some(u64::MAX - 1),
        ..common::submission("big-seed", 0, 0.5, false)
    };
    store.insert(&big, &rec2).expect("insert big seed");

    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all.len(), 3);
    assert_eq!(all[0].id, id);
    assert_eq!(all[0].submission, sub);
    assert_eq!(all[0].record, rec);
    assert_eq!(all[1].submission, bare);
    assert_eq!(all[1].record, rec2);
    assert_eq!(all[2].submission, big);
    assert_eq!(store.curves(all[0].run).expect("curve"), sub.curve);
    assert!(store.curves(all[1].run).expect("curve").is_empty());
    // The aggregates written with the evaluation are its means.
    let agg = store.aggregates(id).expect("aggregates");
    let names: Vec<&str> = agg.iter().map(|(m, _)| m.as_str()).collect();
    assert_eq!(names, METRIC_NAMES);
    for ((_, mean), want) in agg.iter().zip(rec.means()) {
        assert!((mean - want).abs() < 1e-12);
    }
    // Filters.
    let f = |method: Option<&str>, scene: Option<&str>, mode| EvalFilter {
        method: method.map(String::from),
        scene: scene.map(String::from),
        policy_mode: mode,
    };
    assert_eq!(
        store
            .evaluations(&f(Some("crona"), None, None))
            .expect("r")
            .len(),
        1
    );
    assert_eq!(
        store
            .evaluations(&f(None, Some("studio"), None))
            .expect("r")
            .len(),
        2
    );
    assert_eq!(
        store
            .evaluations(&f(None, None, Some(PolicyMode::Sampled)))
            .expect("r")
            .len(),
        1
    );
    assert!(
        store
            .evaluations(&f(Some("nobody"), None, None))
            .expect("r")
            .is_empty()
    );
    drop(store);
    // Read back by a fresh open: the same.
    let again = Store::open(&path).expect("reopen");
    assert_eq!(
        again.evaluations(&EvalFilter::default()).expect("read"),
        all
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_same_run_on_the_same_episodes_replaces_its_evaluation() {
    let dir = temp_dir("replace");
    let mut store = Store::open(&dir.join("r.sqlite")).expect("open");
    let sub = common::submission("crona", 0, 0.5, true);
    let first = common::record("maze", 0.2, 30, 1, PolicyMode::Deterministic);
    let second = common::record("maze", 0.6, 30, 2, PolicyMode::Deterministic);
    assert_ne!(first, second);
    store.insert(&sub, &first).expect("insert");
    // Same run (method, seed, checkpoint hash), same scene, set and mode: replaced.
    let newer = Submission {
        checkpoint: Some("moved/final.ot".into()),
        curve: Vec::new(), // no curve: the stored one is kept
        ..sub.clone()
    };
    store.insert(&newer, &second).expect("insert again");
    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all.len(), 1);
    assert_eq!(all[0].record, second);
    assert_eq!(
        all[0].submission.checkpoint.as_deref(),
        Some("moved/final.ot")
    );
    assert_eq!(all[0].submission.curve, sub.curve);
    let run = all[0].run;
    // Another mode, another scene, another seed, another checkpoint: added.
    let sampled = common::record("maze", 0.6, 30, 3, PolicyMode::Sampled);
    store.insert(&sub, &sampled).expect("sampled");
    store
        .insert(
            &sub,
            &common::record("studio", 0.6, 30, 3, PolicyMode::Deterministic),
        )
        .expect("studio");
    store
        .insert(&common::submission("crona", 1, 0.5, false), &first)
        .expect("seed 1");
    let other_ckpt = Submission {
        checkpoint_hash: Some("another".into()),
        ..sub.clone()
    };
    store.insert(&other_ckpt, &first).expect("other checkpoint");
    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all.len(), 5);
    assert_eq!(all.iter().filter(|e| e.run == run).count(), 3);
    // A changed episode set is another evaluation, not a replacement.
    let mut moved = second.clone();
    moved.episode_set = "maze-set-v2".into();
    store.insert(&sub, &moved).expect("new set");
    assert_eq!(
        store
            .evaluations(&EvalFilter::default())
            .expect("read")
            .len(),
        6
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn files_that_are_not_stores_are_refused_by_name() {
    let dir = temp_dir("refuse");
    std::fs::create_dir_all(&dir).expect("dir");
    // Not SQLite at all.
    let text = dir.join("notes.txt");
    std::fs::write(
        &text,
        "these are not the results you are looking for\n".repeat(100),
    )
    .expect("write");
    let err = Store::open(&text).expect_err("a text file is no store");
    assert!(matches!(err, StoreError::NotAStore { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("notes.txt") && msg.contains("not a crona result store"),
        "{msg}"
    );
    // SQLite, but someone else's.
    let other = dir.join("other.sqlite");
    {
        let c = rusqlite::Connection::open(&other).expect("sqlite");
        c.execute_batch("CREATE TABLE t (x INTEGER); INSERT INTO t VALUES (1);")
            .expect("table");
    }
    let err = Store::open(&other).expect_err("someone else's database");
    assert!(err.to_string().contains("other.sqlite"), "{err}");
    assert!(matches!(err, StoreError::NotAStore { .. }), "{err:?}");
    // A crona store from a newer crona.
    let newer = dir.join("newer.sqlite");
    drop(Store::open(&newer).expect("create"));
    {
        let c = rusqlite::Connection::open(&newer).expect("sqlite");
        c.execute_batch(&format!("PRAGMA user_version = {};", SCHEMA_VERSION + 1))
            .expect("bump");
    }
    let err = Store::open(&newer).expect_err("newer schema");
    assert!(matches!(err, StoreError::TooNew { .. }), "{err:?}");
    assert!(err.to_string().contains("newer.sqlite") && err.to_string().contains("newer"));
    // The refused files are untouched.
    assert!(
        std::fs::read_to_string(&text)
            .expect("read")
            .starts_with("these are")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_second_open_runs_no_migration_again() {
    let dir = temp_dir("migrate");
    let path = dir.join("m.sqlite");
    let mut store = Store::open(&path).expect("open");
    assert_eq!(store.schema_version().expect("version"), SCHEMA_VERSION);
    let rec = common::record("studio", 0.5, 5, 0, PolicyMode::Deterministic);
    store
        .insert(&common::submission("a", 0, 0.5, false), &rec)
        .expect("insert");
    drop(store);
    // Re-running the first migration would fail (its tables exist) or lose data.
    for _ in 0..3 {
        let store = Store::open(&path).expect("reopen");
        assert_eq!(store.schema_version().expect("version"), SCHEMA_VERSION);
        assert_eq!(
            store.evaluations(&EvalFilter::default()).expect("r").len(),
            1
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn teams_and_protocol_versions_are_kept_apart_and_replacements_are_reported() {
    use crona_sim::sensors::TeamPreset;
    let dir = temp_dir("teams");
    let mut store = Store::open(&dir.join("t.sqlite")).expect("open");
    let sub = common::submission("crona", 0, 0.5, false);
    let rec = |skill, seed| common::record("studio", skill, 20, seed, PolicyMode::Deterministic);
    // The same run and seed with three teams: three evaluations, none replaced.
    let mut ids = Vec::new();
    for (k, preset) in [TeamPreset::Vla, TeamPreset::Crona, TeamPreset::Ala]
        .into_iter()
        .enumerate()
    {
        let stored = store
            .insert(
                &sub,
                &common::with_team(rec(0.5, k as u64), common::team(preset)),
            )
            .expect("insert");
        assert_eq!(stored.replaced, None, "{preset:?} replaced another team");
        ids.push(stored.id);
    }
    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all.len(), 3);
    let teams: Vec<String> = all
        .iter()
        .map(|e| crona_eval::leaderboard::team_name(&e.record.agent_sensors))
        .collect();
    assert_eq!(teams, ["vla", "crona", "ala"]);
    // vla again: replaces the first, and says which one, when and what it held.
    let first = &all[0];
    let again = common::with_team(rec(0.9, 7), common::team(TeamPreset::Vla));
    let stored = store.insert(&sub, &again).expect("insert again");
    let old = stored.replaced.expect("the vla evaluation was replaced");
    assert_eq!(old.id, ids[0]);
    assert_eq!(old.created, first.created);
    assert_eq!(old.episodes, 20);
    assert!((old.succ - first.record.means()[0]).abs() < 1e-12);
    assert_eq!(
        (old.method.as_str(), old.seed, old.scene.as_str()),
        ("crona", Some(0), "studio")
    );
    let msg = old.to_string();
    for want in [
        format!("replaced evaluation {}", ids[0]),
        "crona seed 0 on studio".into(),
        "team vla".into(),
        format!("protocol v{}", crona_eval::PROTOCOL_VERSION),
        first.created.clone(),
    ] {
        assert!(msg.contains(&want), "{want:?} not in {msg:?}");
    }
    assert_eq!(
        store.evaluations(&EvalFilter::default()).expect("r").len(),
        3
    );
    // The same evaluation under another protocol version sits beside it.
    let mut v1 = again.clone();
    v1.protocol_version = crona_eval::PROTOCOL_VERSION - 1;
    let stored = store.insert(&sub, &v1).expect("older protocol");
    assert_eq!(stored.replaced, None);
    let all = store.evaluations(&EvalFilter::default()).expect("r");
    assert_eq!(all.len(), 4);
    assert!(
        all.iter()
            .any(|e| e.record.protocol_version == crona_eval::PROTOCOL_VERSION - 1)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn budgets_and_model_sizes_round_trip_and_budgets_are_different_runs() {
    let dir = temp_dir("budget");
    let path = dir.join("b.sqlite");
    let mut store = Store::open(&path).expect("open");
    let budget = TrainBudget {
        env_steps: 500_000,
        updates: 417,
        optimizer_steps: 417 * 4 * 4,
    };
    let sub = Submission {
        budget: Some(budget),
        model_params: Some(7_103_898),
        ..common::submission("crona", 0, 0.5, false)
    };
    let rec = common::record("studio", 0.5, 10, 1, PolicyMode::Deterministic);
    store.insert(&sub, &rec).expect("insert");
    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all[0].submission, sub);
    // Another budget (same method, seed and checkpoint hash): another run, not a replacement.
    let longer = Submission {
        budget: Some(TrainBudget {
            updates: 8000,
            ..budget
        }),
        ..sub.clone()
    };
    assert_eq!(store.insert(&longer, &rec).expect("insert").replaced, None);
    // No budget at all: a third.
    let unknown = Submission {
        budget: None,
        model_params: None,
        ..sub.clone()
    };
    assert_eq!(store.insert(&unknown, &rec).expect("insert").replaced, None);
    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all.len(), 3);
    let runs: std::collections::BTreeSet<i64> = all.iter().map(|e| e.run).collect();
    assert_eq!(runs.len(), 3);
    assert_eq!(all[1].submission.budget.map(|b| b.updates), Some(8000));
    assert_eq!(all[2].submission.budget, None);
    assert_eq!(all[2].submission.model_params, None);
    // The same run again without a size keeps the size it had.
    let sizeless = Submission {
        model_params: None,
        ..sub.clone()
    };
    let stored = store.insert(&sizeless, &rec).expect("insert");
    assert!(stored.replaced.is_some());
    let again = Store::open(&path).expect("reopen");
    let all = again.evaluations(&EvalFilter::default()).expect("read");
    let mine = all
        .iter()
        .find(|e| e.id == stored.id)
        .expect("the new evaluation");
    assert_eq!(mine.submission.model_params, Some(7_103_898));
    assert_eq!(mine.submission.budget, Some(budget));
    // Past the store's integers: refused with the field's name.
    let huge = Submission {
        budget: Some(TrainBudget {
            env_steps: u64::MAX,
            ..budget
        }),
        ..sub.clone()
    };
    let mut store = again;
    let err = store.insert(&huge, &rec).expect_err("too large");
    assert!(err.to_string().contains("budget.env_steps"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The first schema, exactly as crona wrote it (store schema version 1).
const SCHEMA_V1: &str = "
    CREATE TABLE methods (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE);
    CREATE TABLE runs (
        id INTEGER PRIMARY KEY,
        method INTEGER NOT NULL REFERENCES methods(id) ON DELETE CASCADE,
        seed INTEGER, checkpoint TEXT, checkpoint_hash TEXT, config TEXT, source TEXT NOT NULL,
        created TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
    );
    CREATE INDEX runs_by_method ON runs(method, seed);
    CREATE TABLE curves (
        run INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        step INTEGER NOT NULL, succ REAL NOT NULL, ret REAL NOT NULL,
        PRIMARY KEY (run, step)
    );
    CREATE TABLE evaluations (
        id INTEGER PRIMARY KEY,
        run INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
        scene TEXT NOT NULL, scene_hash TEXT NOT NULL, episode_set TEXT NOT NULL,
        protocol_version INTEGER NOT NULL,
        policy_mode TEXT NOT NULL CHECK (policy_mode IN ('deterministic', 'sampled')),
        agent_sensors TEXT NOT NULL,
        created TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
        UNIQUE (run, scene, episode_set, policy_mode)
    );
    CREATE INDEX evaluations_by_scene ON evaluations(scene, policy_mode);
    CREATE TABLE episodes (
        evaluation INTEGER NOT NULL REFERENCES evaluations(id) ON DELETE CASCADE,
        idx INTEGER NOT NULL, episode_id INTEGER NOT NULL,
        succ REAL NOT NULL, detect REAL NOT NULL, dist REAL NOT NULL, steps REAL NOT NULL,
        timeout REAL NOT NULL, spl REAL NOT NULL, soft_spl REAL NOT NULL, early_stop REAL NOT NULL,
        PRIMARY KEY (evaluation, idx)
    ) WITHOUT ROWID;
    CREATE TABLE aggregates (
        evaluation INTEGER NOT NULL REFERENCES evaluations(id) ON DELETE CASCADE,
        metric TEXT NOT NULL, mean REAL NOT NULL,
        PRIMARY KEY (evaluation, metric)
    ) WITHOUT ROWID;
    PRAGMA user_version = 1;
    PRAGMA application_id = 1129467457;
";

#[test]
fn a_version_1_store_opens_migrates_and_keeps_its_results_apart() {
    use crona_sim::sensors::TeamPreset;
    let dir = temp_dir("v1");
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("v1.sqlite");
    let vla = common::team(TeamPreset::Vla);
    {
        let c = rusqlite::Connection::open(&path).expect("sqlite");
        c.execute_batch(SCHEMA_V1).expect("v1 schema");
        c.execute_batch(&format!(
            "INSERT INTO methods (id, name) VALUES (1, 'crona');
             INSERT INTO runs (id, method, seed, checkpoint_hash, source) VALUES (1, 1, 0, 'crona-0-hash', 'crona-train');
             INSERT INTO evaluations (id, run, scene, scene_hash, episode_set, protocol_version, policy_mode, agent_sensors, created)
               VALUES (5, 1, 'studio', 'studio-hash-0123', 'studio-set-abcd', 1, 'deterministic', '{}', '2024-01-02T03:04:05.000Z');
             INSERT INTO episodes VALUES (5, 0, 1000, 1, 1, 0.5, 40, 0, 0.8, 0.7, 1);
             INSERT INTO episodes VALUES (5, 1, 1003, 0, 0, 3.5, 500, 1, 0, 0, 0);
             INSERT INTO aggregates VALUES (5, 'succ', 0.5);",
            serde_json::to_string(&vla).expect("json")
        ))
        .expect("v1 rows");
        assert_eq!(
            c.query_row("PRAGMA application_id", [], |r| r.get::<_, i64>(0))
                .expect("id"),
            i64::from(crona_eval::store::APPLICATION_ID)
        );
    }
    let mut store = Store::open(&path).expect("a v1 store opens");
    assert_eq!(store.schema_version().expect("version"), SCHEMA_VERSION);
    let all = store.evaluations(&EvalFilter::default()).expect("read");
    assert_eq!(all.len(), 1);
    let old = &all[0];
    assert_eq!((old.id, old.record.protocol_version), (5, 1));
    assert_eq!(old.created, "2024-01-02T03:04:05.000Z");
    assert_eq!(old.record.agent_sensors, vla);
    assert_eq!(old.record.episodes.len(), 2);
    assert_eq!(old.submission.budget, None);
    assert_eq!(old.submission.model_params, None);
    // The same run, scene, set, mode and team under the current protocol: beside it.
    let sub = common::submission("crona", 0, 0.5, false);
    let now = common::with_team(
        common::record("studio", 0.5, 12, 3, PolicyMode::Deterministic),
        vla.clone(),
    );
    assert_eq!(store.insert(&sub, &now).expect("v2").replaced, None);
    // Another team under v1: beside it too (v1 stores replaced it).
    let mut ala = common::with_team(now.clone(), common::team(TeamPreset::Ala));
    ala.protocol_version = 1;
    assert_eq!(store.insert(&sub, &ala).expect("ala").replaced, None);
    assert_eq!(
        store.evaluations(&EvalFilter::default()).expect("r").len(),
        3
    );
    // The v1 vla evaluation again: replaces the migrated one, whose episodes go with it.
    let mut v1 = now.clone();
    v1.protocol_version = 1;
    let stored = store.insert(&sub, &v1).expect("v1 again");
    let replaced = stored.replaced.expect("replaced the migrated evaluation");
    assert_eq!(replaced.id, 5);
    assert_eq!(replaced.created, "2024-01-02T03:04:05.000Z");
    assert_eq!(replaced.episodes, 2);
    assert!((replaced.succ - 0.5).abs() < 1e-12);
    drop(store);
    let c = rusqlite::Connection::open(&path).expect("sqlite");
    let left: i64 = c
        .query_row(
            "SELECT count(*) FROM episodes WHERE evaluation = 5",
            [],
            |r| r.get(0),
        )
        .expect("count");
    assert_eq!(
        left, 0,
        "the replaced evaluation's episodes are deleted with it"
    );
    let fk: i64 = c
        .query_row("SELECT count(*) FROM pragma_foreign_key_check", [], |r| {
            r.get(0)
        })
        .expect("check");
    assert_eq!(fk, 0);
    drop(c);
    let _ = std::fs::remove_dir_all(&dir);
}
