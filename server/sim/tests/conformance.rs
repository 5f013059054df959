//! The conformance kit in process: every rollout of the committed golden file
//! (`schemas/conformance/golden.json`) gives its digest on `SimVecEnv`, and the golden set ends
//! episodes both ways. The same file is checked against the Rust remote client
//! (crona-server's `tests/conformance.rs`) and Python's backends (`clients/python/tests`).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use crona_sim::env::SimVecEnv;
use crona_sim::env::rollout::{GoldenFile, rollout};

fn golden() -> GoldenFile {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../schemas/conformance/golden.json");
    GoldenFile::parse(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[test]
fn every_golden_rollout_gives_its_digest_in_process() {
    let file = golden();
    assert!(!file.rollouts.is_empty());
    let mut wrong = Vec::new();
    for g in &file.rollouts {
        let mut env = SimVecEnv::new(&g.config().unwrap()).unwrap();
        let d = rollout(&mut env, g.seed, g.steps).unwrap();
        if d != g.digest {
            wrong.push(format!(
                "{}: expected {:?}, got {d:?} (scene {} now, golden made on {})",
                g.label(),
                g.digest,
                crona_sim::env::VecEnv::spec(&env).scene_hash,
                g.scene_hash
            ));
        }
    }
    assert!(
        wrong.is_empty(),
        "the in-process rollouts differ from the goldens; if the change is meant, regenerate them \
         (crona rollout --write-golden schemas/conformance/golden.json) and say why in the \
         commit:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_golden_set_covers_scenes_teams_seeds_and_both_ways_an_episode_ends() {
    let file = golden();
    let mut scenes: Vec<&str> = file.rollouts.iter().map(|g| g.scene.as_str()).collect();
    let mut teams: Vec<&str> = file.rollouts.iter().map(|g| g.team.as_str()).collect();
    scenes.dedup();
    teams.sort();
    teams.dedup();
    assert!(
        scenes.len() >= 2 && teams.len() >= 3,
        "{scenes:?} {teams:?}"
    );
    assert!(file.rollouts.iter().any(|g| g.state));
    for g in &file.rollouts {
        assert!(
            g.digest.terminated > 0 && g.digest.truncated > 0,
            "{} ends {} episodes by termination and {} by truncation; each golden needs both",
            g.label(),
            g.digest.terminated,
            g.digest.truncated
        );
        assert_eq!(g.digest.batches, g.steps + 1, "{}", g.label());
        assert_eq!(g.digest.sha256.len(), 64, "{}", g.label());
    }
}
