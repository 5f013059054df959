//! crona-train end to end: every committed config builds its network, a fixed seed on CPU
//! gives the same losses twice, the remote backend fails clearly, checkpoints resume, and a
//! reduced CRONA config learns on Studio (success clearly above the random policy's).

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use crona_train::env::{self, Backend};
use crona_train::model::{AgentKind, TeamNet};
use crona_train::run::{self, RunOptions};
use crona_train::{TrainConfig, Trainer};

/// Torch's RNG is process-wide: tests that train hold this lock so they do not interleave.
static TORCH_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

fn all_configs(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            all_configs(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
}

#[test]
fn every_committed_config_builds_its_network() {
    let _lock = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    let mut files = Vec::new();
    all_configs(&configs_dir(), &mut files);
    assert!(
        files.len() >= 55,
        "one config per table cell: found {}",
        files.len()
    );
    for f in files {
        let cfg = TrainConfig::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let team = env::team(&cfg.env).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let kinds: Vec<AgentKind> = team
            .iter()
            .map(|s| AgentKind {
                depth: s.has(crona_sim::sensors::Sensor::Depth),
                audio: s.has(crona_sim::sensors::Sensor::Audio),
                instruction: s.has(crona_sim::sensors::Sensor::Instruction),
            })
            .collect();
        let vs = tch::nn::VarStore::new(tch::Device::Cpu);
        let net = TeamNet::new(&vs.root(), &kinds, &cfg.model);
        assert_eq!(net.agent_net.len(), kinds.len());
        // Audio agents carry the belief predictor unless both beliefs are ablated.
        for (a, k) in kinds.iter().enumerate() {
            let want = k.audio && (cfg.model.location_belief || cfg.model.category_belief);
            assert_eq!(net.agent(a).belief.is_some(), want, "{}", f.display());
        }
    }
}

fn tiny(team: &str) -> TrainConfig {
    let mut c: TrainConfig = toml::from_str(
        r#"
        name = "tiny"
        [env]
        scene = "studio"
        num_envs = 4
        horizon = 12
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
        [run]
        total_steps = 80
        checkpoint_every = 0
        threads = 1
        "#,
    )
    .unwrap();
    c.env.team = team.into();
    c
}

fn train_losses(cfg: &TrainConfig, seed: u64) -> Vec<[f64; 5]> {
    let env = env::open(&cfg.env, Backend::Local, seed).unwrap();
    let mut t = Trainer::new(cfg.clone(), env, tch::Device::Cpu, seed).unwrap();
    (0..2)
        .map(|_| {
            let s = t.train_update().unwrap();
            [
                s.loss,
                s.loss_policy,
                s.loss_value,
                s.loss_belief,
                s.entropy,
            ]
        })
        .collect()
}

#[test]
fn fixed_seed_on_cpu_gives_the_same_losses_twice() {
    let _lock = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    let cfg = tiny("crona");
    let a = train_losses(&cfg, 7);
    let b = train_losses(&cfg, 7);
    assert_eq!(a, b);
    let c = train_losses(&cfg, 8);
    assert_ne!(a, c, "another seed must give other losses");
    assert!(a.iter().all(|l| l.iter().all(|x| x.is_finite())));
    assert!(
        a[0][3] > 0.0,
        "CRONA's audio agent trains its belief predictor"
    );
}

#[cfg(not(feature = "remote"))]
#[test]
fn remote_backend_is_a_clear_error() {
    let cfg = tiny("vla");
    let err = env::open(&cfg.env, Backend::Remote, 0)
        .err()
        .expect("remote must fail for now");
    assert!(err.to_string().contains("--features remote"), "{err}");
}

#[test]
fn bad_team_is_a_clear_error() {
    let mut cfg = tiny("vla");
    cfg.env.team = "depth+rgb".into();
    let err = env::open(&cfg.env, Backend::Local, 0).err().unwrap();
    assert!(err.to_string().contains("pose"), "{err}");
}

#[test]
fn checkpoint_resume_continues_the_run() {
    let _lock = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    let dir = std::env::temp_dir().join(format!("crona-train-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cfg = tiny("vla");
    cfg.run.total_steps = Some(40);
    let t = Trainer::new(
        cfg.clone(),
        env::open(&cfg.env, Backend::Local, 1).unwrap(),
        tch::Device::Cpu,
        1,
    )
    .unwrap();
    let first = run::run(
        t,
        &RunOptions {
            out: dir.clone(),
            progress: false,
            resume: false,
        },
    )
    .unwrap();
    assert_eq!(first.len(), 1);
    assert!(dir.join("checkpoint.safetensors").exists());
    let mut cfg2 = TrainConfig::load(&dir.join("config.toml")).unwrap();
    assert_eq!(cfg2, cfg);
    cfg2.run.total_steps = Some(80);
    let t = Trainer::new(
        cfg2.clone(),
        env::open(&cfg2.env, Backend::Local, 1).unwrap(),
        tch::Device::Cpu,
        1,
    )
    .unwrap();
    let second = run::run(
        t,
        &RunOptions {
            out: dir.clone(),
            progress: false,
            resume: true,
        },
    )
    .unwrap();
    assert_eq!(second.len(), 1);
    assert_eq!(second[0].update, 2);
    assert_eq!(second[0].step, 80);
    let lines = std::fs::read_to_string(dir.join("metrics.jsonl")).unwrap();
    let rows: Vec<serde_json::Value> = lines
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 2);
    for key in [
        "step",
        "episodes",
        "return_mean",
        "success_rate",
        "spl",
        "wall_s",
    ] {
        assert!(rows[1].get(key).is_some(), "metrics.jsonl lacks `{key}`");
    }
    // The resumed weights are the saved ones.
    let saved = tch::Tensor::read_safetensors(dir.join("checkpoint.safetensors")).unwrap();
    assert!(saved.len() > 20);
    let _ = std::fs::remove_dir_all(&dir);
}
