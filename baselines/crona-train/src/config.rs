//! The training configuration: one TOML (or JSON) file per run. Every default is the paper's
//! (appendix "Hyperparameters" and "Architecture"); where the paper is ambiguous the choice is
//! documented in README.md and on the field.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// A whole run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Free-form name (the method / table cell).
    pub name: String,
    pub env: EnvSection,
    pub model: ModelConfig,
    pub ppo: PpoConfig,
    pub run: RunSection,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            name: "crona".into(),
            env: EnvSection::default(),
            model: ModelConfig::default(),
            ppo: PpoConfig::default(),
            run: RunSection::default(),
        }
    }
}

/// Which environments to train on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvSection {
    /// Benchmark scene.
    pub scene: String,
    /// A team preset (single, vla, ala, avla, crona) or per-agent sensors (`pose+depth,pose+audio`).
    pub team: String,
    /// Parallel environments. The paper does not say; 1 gives its 500 k env-step budget the
    /// most updates (README.md, "The training budget").
    pub num_envs: usize,
    /// Depth camera resolution (the paper's ablation: 4, 8, 16, 32).
    pub depth_resolution: usize,
    /// Episode horizon override (`None`: the scene's).
    pub horizon: Option<u32>,
    /// Memory for the IR-spectra cache of hearing agents, MB, in-process (a server sets its
    /// own: `crona serve --ir-cache-mb`). Speed only: what is heard does not depend on it.
    pub ir_cache_mb: usize,
    /// Remote endpoint for `--backend remote`.
    pub endpoint: Option<String>,
}

impl Default for EnvSection {
    fn default() -> Self {
        EnvSection {
            scene: "studio".into(),
            team: "crona".into(),
            num_envs: 1,
            depth_resolution: 16,
            horizon: None,
            ir_cache_mb: crona_sim::sensors::audio::DEFAULT_IR_CACHE_MB,
            endpoint: None,
        }
    }
}

/// The network.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// The paper's "embedding size" (Table 2a ablates 60/100/140/180; 100 is the pivot): the
    /// width of the attention projections — queries, keys and values map `d_model` to
    /// `heads × ⌈embed_size / heads⌉` and the output maps back. The one reading of the paper
    /// under which Table 2a's sizes grow as they do (linearly, +0.94 MiB per +40); README.md,
    /// "Model size", has the readings tried.
    pub embed_size: i64,
    /// Token and transformer width, the fusion MLP's width d_h and what the policy and critic
    /// read (the paper's "transformer hidden size" 256).
    pub d_model: i64,
    /// Attention heads (the paper: 8). Head width is ⌈embed_size / heads⌉.
    pub heads: i64,
    /// Transformer feed-forward width: PyTorch's default 2048 (the appendix says d_h, which
    /// leaves the model up to 40 % smaller than Table 2a says; README.md).
    pub transformer_ff: i64,
    /// Previous steps the history transformer attends to (the paper: 150).
    pub cache_len: i64,
    /// Depth images are resized to this square before the ResNet (the paper: 64).
    pub depth_input: i64,
    /// Depth ResNet output (the paper: Linear(128·8·8, 64)).
    pub depth_out: i64,
    /// Channels of the four ResNet stages (the paper: 16, 32, 64, 128; first conv has the first).
    pub resnet_channels: [i64; 4],
    /// GroupNorm groups in the ResNets (the paper does not say; 8).
    pub groupnorm_groups: i64,
    /// Channels of the audio CNN's three convolutions (the paper: 32, 64, 64).
    pub audio_channels: [i64; 3],
    /// Audio CNN projection after the flatten (the paper's "audio encoder hidden size" 128; 0: none).
    pub audio_hidden: i64,
    /// Instruction embedding projection (the paper: 384 → 24).
    pub instruction_out: i64,
    /// Relative-pose encoder width (the paper: Linear(5, 16)).
    pub pose_out: i64,
    /// Previous-action encoder width (the paper: Linear(|A|, 16)).
    pub action_out: i64,
    /// Belief predictor for audio agents: location belief.
    pub location_belief: bool,
    /// Belief predictor for audio agents: category belief.
    pub category_belief: bool,
    /// EMA coefficient α of the beliefs (the paper: 0.5).
    pub belief_alpha: f64,
    /// Weight of the belief loss in the total loss (the paper does not say; 1).
    pub belief_coef: f64,
    /// Critic sees the state group (ablation "critic without state": false).
    pub critic_state: bool,
    /// Critic MLP width; 0 (the paper's size): one Linear(·, 1) value head.
    pub critic_hidden: i64,
    /// Homogeneous teams: one set of weights for every agent (default: separate per agent).
    pub share_agents: bool,
    /// Positions in the state and pose features are divided by this (m).
    pub position_scale: f64,
    /// Policy head weights start uniform in ±scale/√fan_in (0.01: near-uniform first policy).
    pub policy_init_scale: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            embed_size: 100,
            d_model: 256,
            heads: 8,
            transformer_ff: 2048,
            cache_len: 150,
            depth_input: 64,
            depth_out: 64,
            resnet_channels: [16, 32, 64, 128],
            groupnorm_groups: 8,
            audio_channels: [32, 64, 64],
            audio_hidden: 128,
            instruction_out: 24,
            pose_out: 16,
            action_out: 16,
            location_belief: true,
            category_belief: true,
            belief_alpha: 0.5,
            belief_coef: 1.0,
            critic_state: true,
            critic_hidden: 0,
            share_agents: false,
            position_scale: 10.0,
            policy_init_scale: 0.01,
        }
    }
}

/// PPO (the paper's table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub actor_lr: f64,
    pub critic_lr: f64,
    pub adam_eps: f64,
    pub epochs: usize,
    pub minibatches: usize,
    /// Steps per env per update.
    pub rollout_steps: usize,
    /// Policy ratio clip ε.
    pub clip: f64,
    /// Value clip ξ.
    pub value_clip: f64,
    /// Policy/value weight μ: loss = −μ Σ_i J_i + (1 − μ)/n · L_value.
    pub mu: f64,
    /// Entropy coefficient β.
    pub entropy: f64,
    pub gamma: f64,
    pub gae_lambda: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f64,
    pub normalize_advantage: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            actor_lr: 2.5e-4,
            critic_lr: 2e-4,
            adam_eps: 1e-5,
            epochs: 2,
            minibatches: 1,
            rollout_steps: 150,
            clip: 0.2,
            value_clip: 0.25,
            mu: 0.67,
            entropy: 0.05,
            gamma: 0.99,
            gae_lambda: 0.95,
            max_grad_norm: 0.2,
            normalize_advantage: false,
        }
    }
}

/// The paper's training budget: its results are at 500 k environment steps (tex 392, 2051).
pub const PAPER_ENV_STEPS: u64 = 500_000;

/// Length, logging, checkpoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// The budget in env steps, summed over envs (one env step moves every agent of one env),
    /// rounded up to whole updates. Unset with `updates` unset: [`PAPER_ENV_STEPS`]. The
    /// paper's readings of its budget are in README.md ("The training budget").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total_steps: Option<u64>,
    /// The budget in PPO updates (each: one rollout of `ppo.rollout_steps` per env, then
    /// `ppo.epochs` × `ppo.minibatches` optimizer steps). Set this or `total_steps`, not both.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub updates: Option<u64>,
    pub seed: u64,
    /// Updates between checkpoints (0: only at the end).
    pub checkpoint_every: usize,
    /// Torch intra-op threads (0: the CPUs this process may use, `crate::host::setup`).
    pub threads: usize,
    /// Torch inter-op threads (0: one; crona-train forks no tasks).
    pub interop_threads: usize,
    /// On a CPU, keep freed large blocks in the process for the next tensors instead of giving
    /// them back to the kernel at every free (`crate::host::setup`).
    pub reuse_freed_memory: bool,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            total_steps: None,
            updates: None,
            seed: 0,
            checkpoint_every: 20,
            threads: 0,
            interop_threads: 0,
            reuse_freed_memory: true,
        }
    }
}

/// A training budget in the three units the paper's numbers are read in (the leaderboard's
/// `crona_eval::TrainBudget`).
pub type Budget = crona_eval::TrainBudget;

/// A config error: the file, and what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("config {path}: {message}")]
    Parse { path: String, message: String },
    #[error("config: {0}")]
    Invalid(String),
}

impl TrainConfig {
    /// Reads a `.toml` or `.json` file.
    pub fn load(path: &Path) -> Result<TrainConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let config: TrainConfig = if path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&text).map_err(|e| ConfigError::Parse {
                path: path.display().to_string(),
                message: e.to_string(),
            })?
        } else {
            toml::from_str(&text).map_err(|e| ConfigError::Parse {
                path: path.display().to_string(),
                message: e.to_string(),
            })?
        };
        config.validate()?;
        Ok(config)
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::Invalid(m.to_string()));
        let m = &self.model;
        if m.embed_size < 1 || m.d_model < 1 || m.heads < 1 || m.transformer_ff < 1 {
            return bad("model.embed_size, d_model, heads and transformer_ff must be ≥ 1");
        }
        if m.audio_channels.iter().any(|&c| c < 1) || m.critic_hidden < 0 {
            return bad("model.audio_channels must be ≥ 1 and model.critic_hidden ≥ 0");
        }
        if m.cache_len < 0 {
            return bad("model.cache_len must be ≥ 0");
        }
        if m.depth_input < 8 || m.depth_input % 8 != 0 {
            return bad("model.depth_input must be a positive multiple of 8");
        }
        if m.resnet_channels
            .iter()
            .any(|&c| c < 1 || c % m.groupnorm_groups != 0)
        {
            return bad("model.resnet_channels must be positive multiples of groupnorm_groups");
        }
        if !(0.0..=1.0).contains(&m.belief_alpha) {
            return bad("model.belief_alpha must be in [0, 1]");
        }
        let p = &self.ppo;
        if p.epochs < 1 || p.minibatches < 1 || p.rollout_steps < 1 {
            return bad("ppo.epochs, minibatches and rollout_steps must be ≥ 1");
        }
        if !self.env.num_envs.is_multiple_of(p.minibatches) {
            return bad(
                "env.num_envs must be divisible by ppo.minibatches (mini-batches split envs)",
            );
        }
        if !(0.0..=1.0).contains(&p.mu) {
            return bad("ppo.mu must be in [0, 1]");
        }
        if self.env.num_envs < 1 {
            return bad("env.num_envs must be ≥ 1");
        }
        match (self.run.total_steps, self.run.updates) {
            (Some(_), Some(_)) => {
                return bad(
                    "set run.total_steps (env steps) or run.updates (PPO updates), not both: \
                     each fixes the other through env.num_envs × ppo.rollout_steps",
                );
            }
            (Some(0), _) | (_, Some(0)) => {
                return bad("run.total_steps and run.updates must be ≥ 1");
            }
            _ => {}
        }
        Ok(())
    }

    /// Env steps one update collects: `env.num_envs × ppo.rollout_steps`.
    pub fn steps_per_update(&self) -> u64 {
        (self.env.num_envs * self.ppo.rollout_steps) as u64
    }

    /// The run's budget in env steps, updates and optimizer steps: `run.updates` if set,
    /// else `run.total_steps` (default [`PAPER_ENV_STEPS`]) rounded up to whole updates.
    pub fn budget(&self) -> Budget {
        let per_update = self.steps_per_update().max(1);
        let updates = self.run.updates.unwrap_or_else(|| {
            self.run
                .total_steps
                .unwrap_or(PAPER_ENV_STEPS)
                .div_ceil(per_update)
        });
        Budget {
            env_steps: updates * per_update,
            updates,
            optimizer_steps: updates * (self.ppo.epochs * self.ppo.minibatches) as u64,
        }
    }

    /// The config as TOML (written beside checkpoints).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}
