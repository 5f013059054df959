//! A `train` run: the update loop over the budget, `metrics.jsonl` (one [`UpdateStats`] line
//! per update), checkpoints every `run.checkpoint_every` updates, progress.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use crate::trainer::Trainer;

/// Statistics of one update (one JSONL line).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub trainer: String,
    pub scene: String,
    pub team: String,
    pub backend: String,
    pub seed: u64,
    /// Updates so far (the format's `iteration`).
    #[serde(rename = "iteration")]
    pub update: usize,
    /// Env steps so far (summed over envs).
    pub step: u64,
    /// Env steps × agents.
    pub agent_steps: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Episodes finished in this update (the window of the means below).
    pub window_episodes: u64,
    /// Mean return of the episodes finished in this update (None: none finished).
    pub return_mean: Option<f64>,
    pub success_rate: Option<f64>,
    pub spl: Option<f64>,
    pub soft_spl: Option<f64>,
    /// Mean targets found per episode (the `detect` metric: a count, not a rate); files written
    /// before the rename call it `detect_rate`.
    #[serde(alias = "detect_rate")]
    pub detect_mean: Option<f64>,
    pub episode_length_mean: Option<f64>,
    pub wall_s: f64,
    pub agent_steps_per_s: f64,
    /// Env steps per second of this update.
    pub fps: f64,
    /// Share of this update's wall time spent in `VecEnv::step`/`reset`.
    pub env_share: f64,
    pub loss: f64,
    pub loss_policy: f64,
    pub loss_value: f64,
    pub loss_belief: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub update_s: f64,
}

/// Options of a `train` run.
pub struct RunOptions {
    pub out: PathBuf,
    pub progress: bool,
    pub resume: bool,
}

/// Trains for `config.budget()` updates, writing `metrics.jsonl` and checkpoints into `out`.
/// Returns every update's statistics.
pub fn run(mut trainer: Trainer, opts: &RunOptions) -> Result<Vec<UpdateStats>> {
    std::fs::create_dir_all(&opts.out)?;
    if opts.resume {
        trainer.load(&opts.out)?;
    } else {
        std::fs::write(opts.out.join("config.toml"), trainer.config.to_toml())?;
        std::fs::write(
            opts.out.join("model.json"),
            serde_json::to_string_pretty(&crate::size::run_record(&trainer.config)?)? + "\n",
        )?;
    }
    let mut metrics = std::fs::OpenOptions::new()
        .create(true)
        .append(opts.resume)
        .write(true)
        .truncate(!opts.resume)
        .open(opts.out.join("metrics.jsonl"))?;
    let budget = trainer.config.budget();
    let bar = crate::progress_bar(
        opts.progress,
        budget.env_steps,
        "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} steps  {per_sec}  eta {eta}  {msg}",
    )?;
    bar.set_position(trainer.step);
    let every = trainer.config.run.checkpoint_every;
    let mut all = Vec::new();
    let (mut ret_ema, mut succ_ema): (Option<f64>, Option<f64>) = (None, None);
    while (trainer.update as u64) < budget.updates {
        let s = trainer.train_update()?;
        writeln!(metrics, "{}", serde_json::to_string(&s)?)?;
        metrics.flush()?;
        let ema = |e: Option<f64>, x: Option<f64>| match (e, x) {
            (Some(e), Some(x)) => Some(0.9 * e + 0.1 * x),
            (None, x) => x,
            (e, None) => e,
        };
        ret_ema = ema(ret_ema, s.return_mean);
        succ_ema = ema(succ_ema, s.success_rate);
        bar.set_position(s.step);
        bar.set_message(format!(
            "return {:.2}  success {:.0}%  env {:.0}%",
            ret_ema.unwrap_or(f64::NAN),
            100.0 * succ_ema.unwrap_or(f64::NAN),
            100.0 * s.env_share
        ));
        if every > 0 && trainer.update.is_multiple_of(every) {
            trainer.save(&opts.out)?;
        }
        all.push(s);
    }
    bar.finish();
    trainer.save(&opts.out)?;
    Ok(all)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::UpdateStats;

    #[test]
    fn metrics_lines_name_detect_a_mean_and_still_read_the_old_name() {
        let stats = UpdateStats {
            detect_mean: Some(1.5),
            ..Default::default()
        };
        let line = serde_json::to_value(&stats).unwrap();
        assert_eq!(line["detect_mean"], 1.5);
        assert!(line.get("detect_rate").is_none());
        // A line written before the rename.
        let mut old = line.clone();
        let o = old.as_object_mut().unwrap();
        let v = o.remove("detect_mean").unwrap();
        o.insert("detect_rate".into(), v);
        let back: UpdateStats = serde_json::from_value(old).unwrap();
        assert_eq!(back, stats);
    }
}
