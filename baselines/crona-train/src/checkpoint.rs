//! The run directory: the run state saved beside the weights for resume, and a saved run read
//! back as a checkpoint (config, weights, hash, parameter count, run state, training curve).
//! [`crate::Trainer::save`] writes one, [`crate::Trainer::load`] resumes from one.

use std::collections::HashMap;
use std::io::BufRead;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use crona_eval::record::CurvePoint;
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;

/// Saved beside the weights for resume.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    pub update: usize,
    pub step: u64,
    pub episodes: u64,
    pub wall_s: f64,
    pub seed: u64,
}

/// A run directory's checkpoint: its config, weights file and run state.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub dir: PathBuf,
    pub config: TrainConfig,
    /// `DIR/checkpoint.safetensors`.
    pub weights: PathBuf,
    /// blake3 of the weights file, hex.
    pub hash: String,
    /// Elements of every tensor in the weights file: the model's parameter count.
    pub params: u64,
    /// `DIR/state.json`, when there is one.
    pub state: Option<RunState>,
}

impl Checkpoint {
    /// Reads `dir/config.toml`, hashes `dir/checkpoint.safetensors` and reads `dir/state.json`
    /// (optional). Errors name the file and what is wrong.
    pub fn open(dir: &Path) -> Result<Checkpoint> {
        if !dir.is_dir() {
            bail!(
                "checkpoint {}: no such directory (expected a crona-train run directory with config.toml and checkpoint.safetensors)",
                dir.display()
            );
        }
        let config_path = dir.join("config.toml");
        if !config_path.is_file() {
            bail!(
                "{}: missing — {} is not a crona-train run directory",
                config_path.display(),
                dir.display()
            );
        }
        let config = TrainConfig::load(&config_path)?;
        let weights = dir.join("checkpoint.safetensors");
        let bytes = std::fs::read(&weights).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                anyhow::anyhow!(
                    "{}: missing — the run has not saved a checkpoint yet",
                    weights.display()
                )
            } else {
                anyhow::anyhow!("{}: cannot read: {e}", weights.display())
            }
        })?;
        let hash = blake3::hash(&bytes).to_hex().to_string();
        let params = safetensors_elements(&bytes)
            .with_context(|| format!("{}: not a safetensors file", weights.display()))?;
        let state_path = dir.join("state.json");
        let state = match std::fs::read_to_string(&state_path) {
            Ok(text) => Some(
                serde_json::from_str::<RunState>(&text)
                    .with_context(|| format!("{}: not a run state", state_path.display()))?,
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => bail!("{}: cannot read: {e}", state_path.display()),
        };
        Ok(Checkpoint {
            dir: dir.to_path_buf(),
            config,
            weights,
            hash,
            params,
            state,
        })
    }

    /// The budget the run has trained so far (state.json's counters; None without one).
    pub fn trained_budget(&self) -> Option<crate::config::Budget> {
        let s = self.state.as_ref()?;
        let per_update = (self.config.ppo.epochs * self.config.ppo.minibatches) as u64;
        Some(crate::config::Budget {
            env_steps: s.step,
            updates: s.update as u64,
            optimizer_steps: s.update as u64 * per_update,
        })
    }

    /// The run's training seed: state.json's, else the config's.
    pub fn seed(&self) -> u64 {
        self.state.as_ref().map_or(self.config.run.seed, |s| s.seed)
    }

    /// The training curve from `dir/metrics.jsonl` (updates in which episodes finished; none
    /// when the file is absent).
    pub fn curve(&self) -> Result<Vec<CurvePoint>> {
        read_curve(&self.dir.join("metrics.jsonl"))
    }
}

/// Elements of every tensor in a safetensors file (its 8-byte header length, then a JSON
/// header of shapes): a checkpoint's parameter count.
fn safetensors_elements(bytes: &[u8]) -> Result<u64> {
    let len = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()) as usize)
        .context("shorter than its header length")?;
    let header = bytes
        .get(8..8usize.saturating_add(len))
        .context("shorter than its header")?;
    let header: HashMap<String, serde_json::Value> = serde_json::from_slice(header)?;
    let mut total = 0u64;
    for (name, t) in header.iter().filter(|(k, _)| k.as_str() != "__metadata__") {
        let shape = t["shape"]
            .as_array()
            .with_context(|| format!("tensor {name} has no shape"))?;
        total += shape
            .iter()
            .map(|d| d.as_u64().unwrap_or(0))
            .product::<u64>();
    }
    Ok(total)
}

/// One line of `metrics.jsonl`, the keys the curve reads.
#[derive(Deserialize)]
struct MetricsLine {
    agent_steps: u64,
    success_rate: Option<f64>,
    return_mean: Option<f64>,
}

/// Reads a `metrics.jsonl` into curve points (step = agent-steps, as every trainer's curve on
/// the leaderboard; updates without a finished
/// episode have no point). An absent file is an empty curve.
pub fn read_curve(path: &Path) -> Result<Vec<CurvePoint>> {
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => bail!("{}: cannot read: {e}", path.display()),
    };
    let mut curve = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.with_context(|| format!("{}: cannot read", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let m: MetricsLine = serde_json::from_str(&line)
            .with_context(|| format!("{} line {}: not a metrics line", path.display(), i + 1))?;
        if let (Some(succ), Some(ret)) = (m.success_rate, m.return_mean) {
            curve.push(CurvePoint {
                step: m.agent_steps,
                succ,
                ret,
            });
        }
    }
    Ok(curve)
}
