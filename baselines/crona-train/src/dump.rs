//! One real rollout, the weights, the losses and their gradients, written as safetensors for the
//! PyTorch reference (`tests/parity/train/reference.py`), and the time of a full train step
//! (the benchmark).

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;
use tch::{Device, Kind, Tensor};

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

/// Times `iters` full train steps on a dump's weights and rollout (no env stepping), printing
/// the step times in ms: the Rust side of the interleaved benchmark.
pub fn time_steps(
    trainer: &mut Trainer,
    dir: &Path,
    warmup: usize,
    iters: usize,
) -> Result<Vec<f64>> {
    trainer.vs.load(dir.join("weights.safetensors"))?;
    let named = Tensor::read_safetensors(dir.join("rollout.safetensors"))?;
    let ro = RolloutTensors::from_named(named, trainer.net.agent_net.len(), trainer.device)?;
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
    Ok(times)
}
