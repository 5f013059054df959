//! The SQLite store: round trip, replace semantics, refusals, migrations.

#![cfg(feature = "store")]

mod common;

use std::path::PathBuf;

use crona_eval::store::SCHEMA_VERSION;
use crona_eval::{EvalFilter, PolicyMode, Store, StoreError, Submission};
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
    let id = store.insert(&sub, &rec).expect("insert");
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
