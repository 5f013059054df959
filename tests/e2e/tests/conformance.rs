//! The conformance kit against real servers: every rollout of the committed golden file
//! (`schemas/conformance/golden.json`) gives its digest through the Rust client, on one server
//! and spread over two; `crona rollout` and `crona client rollout` (against a `crona serve`
//! process) check the file, fail on a changed digest and rewrite goldens only when told.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::process::{Child, Output, Stdio};
use std::time::Duration;

use crona_client::RemoteVecEnv;
use crona_e2e::{connect, connect_when_up, free_endpoint, server};
use crona_server::Limits;
use crona_sim::env::rollout::{GoldenFile, rollout};

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../schemas/conformance/golden.json")
}

fn golden() -> GoldenFile {
    GoldenFile::parse(&std::fs::read_to_string(golden_path()).unwrap()).unwrap()
}

/// Plays every golden rollout on envs spread over `servers`; the rollouts that differ.
fn wrong_rollouts(endpoints: &[&str], servers: &[String]) -> Vec<String> {
    let conn = connect(endpoints, Duration::from_secs(60));
    let live = conn
        .wait_for_servers(servers.len(), Duration::from_secs(10))
        .unwrap();
    assert!(servers.iter().all(|s| live.contains(s)), "{live:?}");
    let mut wrong = Vec::new();
    for g in &golden().rollouts {
        let mut env = RemoteVecEnv::make_spread(&conn, servers, &g.config().unwrap()).unwrap();
        let d = rollout(&mut env, g.seed, g.steps).unwrap();
        if d != g.digest {
            wrong.push(format!("{}: expected {:?}, got {d:?}", g.label(), g.digest));
        }
    }
    wrong
}

#[test]
fn every_golden_rollout_gives_its_digest_through_the_rust_client() {
    let (_server, endpoint) = server("kit-one", Limits::default());
    let wrong = wrong_rollouts(&[&endpoint], &["kit-one".to_string()]);
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn spread_over_two_servers_the_digests_are_the_same() {
    let (_a, ea) = server("kit-a", Limits::default());
    let (_b, eb) = server("kit-b", Limits::default());
    let wrong = wrong_rollouts(&[&ea, &eb], &["kit-a".to_string(), "kit-b".to_string()]);
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A child process killed when dropped.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn crona(args: &[&str]) -> Output {
    crona_e2e::crona().args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn the_commands_check_goldens_fail_on_a_changed_digest_and_rewrite_only_when_told() {
    let file = golden();
    let path = golden_path();
    let golden = path.to_str().unwrap();
    let n = file.rollouts.len();

    // In process: every rollout matches.
    let out = crona(&["rollout", "--golden", golden]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains(&format!("all {n} rollouts match")));

    // Against a `crona serve` process.
    let endpoint = free_endpoint();
    let store = std::env::temp_dir().join(format!("crona-kit-{}.sqlite", std::process::id()));
    let _serve = Proc(
        crona_e2e::crona()
            .args(["serve", "--listen", &endpoint, "--id", "kit-cli"])
            .arg("--store")
            .arg(&store)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    drop(connect_when_up(&endpoint, Duration::from_secs(30)));
    let out = crona(&[
        "client",
        "rollout",
        "--connect",
        &endpoint,
        "--golden",
        golden,
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains(&format!("all {n} rollouts match (remote")));

    // One rollout with --json: the digest, the counts and the spec, as in process.
    let g = &file.rollouts[0];
    let (seed, steps, envs) = (g.seed.to_string(), g.steps.to_string(), g.envs.to_string());
    let horizon = g.horizon.unwrap().to_string();
    let flags = [
        "--scene",
        &g.scene,
        "--team",
        &g.team,
        "--envs",
        &envs,
        "--seed",
        &seed,
        "--steps",
        &steps,
        "--horizon",
        &horizon,
        "--json",
    ];
    let remote = crona(&[&["client", "rollout", "--connect", &endpoint][..], &flags].concat());
    let local = crona(&[&["rollout"][..], &flags].concat());
    let parse = |out: &Output| -> serde_json::Value {
        assert!(out.status.success(), "{}", text(out));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let (remote, local) = (parse(&remote), parse(&local));
    assert_eq!(remote["sha256"], g.digest.sha256.as_str());
    assert_eq!(local["sha256"], g.digest.sha256.as_str());
    assert_eq!(remote["spec"], local["spec"]);
    assert_eq!(local["terminated"], g.digest.terminated);
    assert_eq!(local["truncated"], g.digest.truncated);
    assert!(local["spec"]["observations"].as_array().unwrap().len() >= 3);

    // A golden file with one changed digest: both commands fail and name the rollout.
    let dir = std::env::temp_dir().join(format!("crona-kit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // (Two rollouts, the first as committed and the last changed, to keep it short.)
    let mut two = file.clone();
    two.rollouts = vec![file.rollouts[0].clone(), file.rollouts[n - 1].clone()];
    let mut changed = two.clone();
    let last = 1;
    let h = &mut changed.rollouts[last].digest.sha256;
    let flipped = if h.starts_with('0') { "1" } else { "0" };
    h.replace_range(0..1, flipped);
    let bad = dir.join("bad.json");
    std::fs::write(&bad, changed.to_text()).unwrap();
    let bad = bad.to_str().unwrap();
    for args in [
        vec!["rollout", "--golden", bad],
        vec!["client", "rollout", "--connect", &endpoint, "--golden", bad],
    ] {
        let out = crona(&args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", text(&out));
        let t = text(&out);
        assert!(
            t.contains("FAIL") && t.contains(&changed.rollouts[last].label()),
            "{t}"
        );
        assert!(t.contains("1 of 2 rollouts differ"), "{t}");
    }

    // --write-golden rewrites the digests (and only it does), as committed.
    let out = crona(&["rollout", "--write-golden", bad]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(std::fs::read_to_string(bad).unwrap(), two.to_text());
    assert_eq!(
        std::fs::read_to_string(golden_path()).unwrap(),
        file.to_text(),
        "the committed golden file is exactly what --write-golden writes"
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_file(&store);
}
