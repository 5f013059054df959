//! `crona-train eval` end to end: a tiny CRONA team trained for two updates on Studio, its
//! checkpoint evaluated twice by the binary in each mode gives byte-identical JSON, every val
//! episode of Studio is recorded once in the plan's order, the submission describes the run,
//! and broken run directories are clear errors naming the file.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use crona_eval::{EvalPlan, PolicyMode};
use crona_train::checkpoint::Checkpoint;
use crona_train::env::{self, Backend};
use crona_train::eval::{Evaluation, method_name};
use crona_train::run::{self, RunOptions};
use crona_train::{TrainConfig, Trainer};

/// A tiny copy of `baselines/configs/test/studio-crona-small.toml`: two updates of 4 envs ×
/// 10 steps; the history window (6) is shorter than a rollout so the evaluation crosses
/// history chunks as training does.
const TINY: &str = r#"
name = "studio-crona-tiny"
[env]
scene = "studio"
team = "crona"
num_envs = 4
[model]
embed_size = 16
d_model = 16
transformer_ff = 16
cache_len = 6
depth_input = 8
resnet_channels = [8, 8, 8, 8]
audio_hidden = 16
critic_hidden = 16
[ppo]
rollout_steps = 10
actor_lr = 2e-3
critic_lr = 2e-3
[run]
total_steps = 80
seed = 3
checkpoint_every = 0
threads = 1
"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crona-train-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn train_tiny(dir: &Path) -> TrainConfig {
    tch::set_num_threads(1);
    let cfg: TrainConfig = toml::from_str(TINY).unwrap();
    let seed = cfg.run.seed;
    let t = Trainer::new(
        cfg.clone(),
        env::open(&cfg.env, Backend::Local, seed).unwrap(),
        tch::Device::Cpu,
        seed,
    )
    .unwrap();
    let stats = run::run(
        t,
        &RunOptions {
            out: dir.to_path_buf(),
            progress: false,
            resume: false,
        },
    )
    .unwrap();
    assert_eq!(stats.len(), 2);
    cfg
}

fn eval_cli(run: &Path, out: &Path, extra: &[&str]) -> Vec<u8> {
    let status = Command::new(env!("CARGO_BIN_EXE_crona-train"))
        .arg("eval")
        .arg("--checkpoint")
        .arg(run)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(extra)
        .status()
        .unwrap();
    assert!(status.success(), "crona-train eval failed: {status}");
    std::fs::read(out).unwrap()
}

#[test]
fn evaluating_a_checkpoint_twice_gives_identical_records() {
    let dir = scratch("twice");
    let run = dir.join("run");
    let cfg = train_tiny(&run);

    let a = eval_cli(&run, &dir.join("a.json"), &[]);
    let b = eval_cli(&run, &dir.join("b.json"), &[]);
    assert!(a == b, "two deterministic evaluations differ");
    let out: Evaluation = serde_json::from_slice(&a).unwrap();

    // Every val episode of Studio, once, in the plan's order.
    let plan = EvalPlan::for_scene("studio").unwrap();
    assert_eq!(out.records.len(), 1);
    let rec = &out.records[0];
    assert_eq!(rec.scene, "studio");
    assert_eq!(rec.policy_mode, PolicyMode::Deterministic);
    assert_eq!(rec.episode_set, plan.episode_set);
    let ids: Vec<u32> = rec.episodes.iter().map(|e| e.episode_id).collect();
    assert_eq!(ids, plan.episode_ids);
    let mut unique = ids.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), plan.episodes());
    assert_eq!(rec.agent_sensors.len(), 2);
    for e in &rec.episodes {
        let m = e.metrics;
        assert!((0.0..=1.0).contains(&m.succ) && (0.0..=1.0).contains(&m.spl));
        assert!(m.steps >= 1.0 && m.steps <= 70.0, "{m:?}");
    }

    // The submission describes the run.
    let s = &out.submission;
    assert_eq!(s.method, "crona-tiny");
    assert_eq!(s.seed, Some(3));
    assert_eq!(s.source, "crona-train");
    assert_eq!(
        s.checkpoint.as_deref(),
        Some(run.display().to_string().as_str())
    );
    let bytes = std::fs::read(run.join("checkpoint.safetensors")).unwrap();
    assert_eq!(
        s.checkpoint_hash.as_deref(),
        Some(blake3::hash(&bytes).to_hex().as_str())
    );
    let config: TrainConfig = serde_json::from_value(s.config.clone().unwrap()).unwrap();
    assert_eq!(config, cfg);
    // Curve steps are agent-steps: 40 env steps per update × 2 agents.
    assert!(s.curve.len() <= 2 && s.curve.iter().all(|p| p.step == 80 || p.step == 160));

    // Sampled: the same seed gives the same records, and they are marked sampled.
    let c = eval_cli(
        &run,
        &dir.join("c.json"),
        &["--mode", "sampled", "--seed", "5", "--envs", "7"],
    );
    let d = eval_cli(
        &run,
        &dir.join("d.json"),
        &["--mode", "sampled", "--seed", "5", "--envs", "7"],
    );
    assert!(c == d, "two sampled evaluations with one seed differ");
    let sampled: Evaluation = serde_json::from_slice(&c).unwrap();
    assert_eq!(sampled.records[0].policy_mode, PolicyMode::Sampled);
    let ids: Vec<u32> = sampled.records[0]
        .episodes
        .iter()
        .map(|e| e.episode_id)
        .collect();
    assert_eq!(ids, plan.episode_ids);

    // A config whose team is not the checkpoint's is an error naming both files.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::copy(
        run.join("checkpoint.safetensors"),
        other.join("checkpoint.safetensors"),
    )
    .unwrap();
    let mut vla = cfg.clone();
    vla.env.team = "vla".into();
    std::fs::write(other.join("config.toml"), vla.to_toml()).unwrap();
    let ckpt = Checkpoint::open(&other).unwrap();
    let opts = crona_train::eval::EvalOptions {
        scenes: vec!["studio".into()],
        mode: PolicyMode::Deterministic,
        envs: Some(2),
        seed: 0,
        device: tch::Device::Cpu,
        method: None,
        progress: false,
    };
    let err = format!(
        "{:#}",
        crona_train::eval::evaluate(&ckpt, &opts, |_| {}).unwrap_err()
    );
    assert!(
        err.contains("checkpoint.safetensors") && err.contains("does not fit"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn broken_run_directories_are_clear_errors() {
    let dir = scratch("broken");
    let err = Checkpoint::open(&dir.join("nope")).unwrap_err().to_string();
    assert!(err.contains("no such directory"), "{err}");
    let err = Checkpoint::open(&dir).unwrap_err().to_string();
    assert!(
        err.contains("config.toml") && err.contains("missing"),
        "{err}"
    );
    std::fs::write(dir.join("config.toml"), TINY).unwrap();
    let err = Checkpoint::open(&dir).unwrap_err().to_string();
    assert!(
        err.contains("checkpoint.safetensors") && err.contains("missing"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn method_names_drop_the_scene() {
    let mut c = TrainConfig::default();
    for (name, scene, want) in [
        ("crona", "studio", "crona"),
        ("vla-collab", "ranch", "vla-collab"),
        ("studio-crona", "studio", "crona"),
        ("crona-studio-small", "studio", "crona-small"),
        ("avla-collab-ranch", "ranch", "avla-collab"),
        ("crona-e60", "ranch", "crona-e60"),
    ] {
        c.name = name.into();
        c.env.scene = scene.into();
        assert_eq!(method_name(&c), want, "{name} on {scene}");
    }
}
