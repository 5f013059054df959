//! One real rollout, the weights, the losses and their gradients, written as safetensors for the
//! PyTorch reference (`tests/parity/train/reference.py`), and the time of a full train step
//! (the benchmark).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;
use tch::{Device, Kind, Tensor};

use crate::host;
use crate::rollout::RolloutTensors;
use crate::trainer::Trainer;

/// Writes `weights.safetensors`, `rollout.safetensors`, `grads.safetensors` and `step.json`
/// (config, losses, step times in ms over `iters` timed steps after `warmup`) into `dir`.
pub fn dump_step(
    trainer: &mut Trainer,
    dir: &Path,
    warmup: usize,
    iters: usize,
) -> Result<serde_json::Value> {
    std::fs::create_dir_all(dir)?;
    // A first rollout fills the history cache, so the dumped one has a prefix.
    trainer.collect_rollout()?;
    let t0 = Instant::now();
    let (ro, env_s) = trainer.collect_rollout()?;
    let rollout_s = t0.elapsed().as_secs_f64();
    trainer.vs.save(dir.join("weights.safetensors"))?;
    Tensor::write_safetensors(&ro.named(), dir.join("rollout.safetensors"))?;
    let n = ro.adv.size()[0];
    let idx = Tensor::arange(n, (Kind::Int64, trainer.device));
    let vars = trainer.vs.variables();
    for v in vars.values() {
        let mut g = v.grad();
        if g.defined() {
            let _ = g.zero_();
        }
    }
    let l = trainer.losses(&ro, &idx);
    l.total.backward();
    let mut grads: Vec<(String, Tensor)> = Vec::new();
    let mut names: Vec<&String> = vars.keys().collect();
    names.sort();
    for k in names {
        let g = vars[k].grad();
        if g.defined() {
            grads.push((k.clone(), g.to_device(Device::Cpu).contiguous()));
        }
    }
    Tensor::write_safetensors(&grads, dir.join("grads.safetensors"))?;
    let f = |t: &Tensor| f64::try_from(t.detach().to_device(Device::Cpu)).unwrap_or(f64::NAN);
    let losses = json!({
        "total": f(&l.total), "policy": f(&l.policy), "value": f(&l.value),
        "belief": f(&l.belief), "entropy": f(&l.entropy),
    });
    drop(l);
    let mut times = Vec::new();
    for i in 0..warmup + iters {
        let t = Instant::now();
        trainer.ppo_update_once(&ro)?;
        if trainer.device != Device::Cpu {
            tch::Cuda::synchronize(0);
        }
        if i >= warmup {
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(|a, b| a.total_cmp(b));
    let kinds: Vec<serde_json::Value> = trainer
        .net
        .agent_net
        .iter()
        .map(|&i| {
            let k = trainer.net.nets[i].kind;
            json!({"depth": k.depth, "audio": k.audio, "instruction": k.instruction, "net": i})
        })
        .collect();
    let out = json!({
        "model": trainer.config.model,
        "ppo": trainer.config.ppo,
        "agents": kinds,
        "num_envs": n,
        "losses": losses,
        "step_ms": times,
        "step_ms_median": times.get(times.len() / 2).copied(),
        "rollout_s": rollout_s,
        "rollout_env_s": env_s,
        "device": format!("{:?}", trainer.device),
        "threads": tch::get_num_threads(),
    });
    std::fs::write(dir.join("step.json"), serde_json::to_string_pretty(&out)?)?;
    Ok(out)
}

/// What [`time_steps`] measured: wall times, and the process's CPU time over the timed part,
/// split into user and kernel time.
#[derive(Debug, serde::Serialize)]
pub struct Timing {
    /// Full train steps (losses, backward, clip, Adam), in ms each.
    pub step_ms: Vec<f64>,
    /// CPU seconds (user, kernel) over the timed train steps.
    pub step_cpu_s: (f64, f64),
    /// Acting per env step of each timed rollout, in ms: the policy's forward for every agent,
    /// the value and the actions back on the host (what the PyTorch reference's
    /// `act_rollout` times).
    pub acting_step_ms: Vec<f64>,
    /// Per env step of each timed rollout, in ms: the rollout's wall time less the env's
    /// (acting, the observations as tensors, the records, the GAE).
    pub rollout_step_ms: Vec<f64>,
    /// The env's share of the timed rollouts' wall time.
    pub rollout_env_share: f64,
    /// CPU seconds (user, kernel) over the timed rollouts (the env's included).
    pub rollout_cpu_s: (f64, f64),
}

/// Times `iters` full train steps (after `warmup`) on a dump's weights and rollout (no env
/// stepping), then `rollouts` rollouts of the env with those weights (after one untimed one,
/// which fills the history cache): the Rust side of the interleaved benchmark.
pub fn time_steps(
    trainer: &mut Trainer,
    dir: &Path,
    warmup: usize,
    iters: usize,
    rollouts: usize,
) -> Result<Timing> {
    trainer.vs.load(dir.join("weights.safetensors"))?;
    let named = Tensor::read_safetensors(dir.join("rollout.safetensors"))?;
    let ro = RolloutTensors::from_named(named, trainer.net.agent_net.len(), trainer.device)?;
    let sync = |trainer: &Trainer| {
        if trainer.device != Device::Cpu {
            tch::Cuda::synchronize(0);
        }
    };
    for _ in 0..warmup {
        trainer.ppo_update_once(&ro)?;
    }
    sync(trainer);
    let mut step_ms = Vec::new();
    let cpu0 = host::cpu_times_s();
    for _ in 0..iters {
        let t = Instant::now();
        trainer.ppo_update_once(&ro)?;
        sync(trainer);
        step_ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let step_cpu_s = cpu_since(cpu0);
    // The rollouts act with the dump's weights (the updates above changed them).
    trainer.vs.load(dir.join("weights.safetensors"))?;
    let mut rollout_step_ms = Vec::new();
    let mut acting_step_ms = Vec::new();
    let (mut wall_s, mut env_s) = (0.0, 0.0);
    let mut rollout_cpu_s = (0.0, 0.0);
    if rollouts > 0 {
        trainer.collect_rollout()?;
        let steps = trainer.config.ppo.rollout_steps as f64;
        let cpu0 = host::cpu_times_s();
        for _ in 0..rollouts {
            trainer.take_acting_s();
            let t = Instant::now();
            let (_, env) = trainer.collect_rollout()?;
            sync(trainer);
            let wall = t.elapsed().as_secs_f64();
            rollout_step_ms.push((wall - env) * 1e3 / steps);
            acting_step_ms.push(trainer.take_acting_s() * 1e3 / steps);
            wall_s += wall;
            env_s += env;
        }
        rollout_cpu_s = cpu_since(cpu0);
    }
    Ok(Timing {
        step_ms,
        step_cpu_s,
        acting_step_ms,
        rollout_step_ms,
        rollout_env_share: if wall_s > 0.0 { env_s / wall_s } else { 0.0 },
        rollout_cpu_s,
    })
}

fn cpu_since((user0, sys0): (f64, f64)) -> (f64, f64) {
    let (user, sys) = host::cpu_times_s();
    (user - user0, sys - sys0)
}
