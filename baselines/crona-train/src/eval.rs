//! `crona-train eval`: a trained checkpoint's policy on the benchmark's fixed evaluation
//! episodes (crona-eval's protocol: every val episode of a scene once, in file order, no state
//! group), acting through the same [`Actor`] as training's rollout — the same observation
//! processing, episode starts, beliefs and history cache (restarted per env where an episode
//! ends) — with the actions chosen by argmax (deterministic) or drawn from the policy's
//! categorical with torch's RNG seeded by the evaluation seed (sampled).

use std::time::Instant;

use anyhow::{Context, Result, bail};
use crona_eval::test_set::{self, EvalPlan};
use crona_eval::{EvalEnv, EvalRecord, PolicyMode, Submission};
use crona_sim::env::{Batch, EnvSpec, SimVecEnv, VecEnv};
use crona_sim::scene::benchmark::BENCHMARK_SCENES;
use tch::{Device, Kind, nn};

use crate::actor::{ActionChoice, Actor, agent_kinds};
use crate::checkpoint::Checkpoint;
use crate::config::TrainConfig;
use crate::model::TeamNet;

/// Default number of envs of an evaluation (fewer when a scene has fewer episodes).
pub const DEFAULT_ENVS: usize = 16;

/// What `crona-train eval` writes (crona-eval's type: `crona eval` reads it back).
pub use crona_eval::Evaluation;

/// The method name of a config: its name without the scene (`studio-crona` → `crona`,
/// `crona-studio-small` → `crona-small`).
pub fn method_name(config: &TrainConfig) -> String {
    let name = config.name.as_str();
    let scene = config.env.scene.as_str();
    if scene.is_empty() {
        return name.to_string();
    }
    let stripped = if let Some(rest) = name.strip_prefix(&format!("{scene}-")) {
        rest.to_string()
    } else if let Some(rest) = name.strip_suffix(&format!("-{scene}")) {
        rest.to_string()
    } else {
        name.replacen(&format!("-{scene}-"), "-", 1)
    };
    if stripped.is_empty() {
        name.to_string()
    } else {
        stripped
    }
}

/// `studio,ranch`, `all`, or nothing (the run config's scene).
pub fn parse_scenes(arg: Option<&str>, config: &TrainConfig) -> Result<Vec<String>> {
    let scenes: Vec<String> = match arg.map(str::trim) {
        None | Some("") => vec![config.env.scene.clone()],
        Some("all") => BENCHMARK_SCENES
            .iter()
            .map(|s| s.name.to_string())
            .collect(),
        Some(list) => list
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect(),
    };
    for s in &scenes {
        if !BENCHMARK_SCENES.iter().any(|b| b.name == s) {
            bail!(
                "--scenes: unknown benchmark scene {s:?}; allowed: {}, or all",
                BENCHMARK_SCENES.map(|b| b.name).join(", ")
            );
        }
    }
    Ok(scenes)
}

/// A checkpoint's policy acting on one env: the team net with the checkpoint's weights and
/// the acting state of training's rollout.
pub struct Policy {
    _vs: nn::VarStore,
    net: TeamNet,
    actor: Actor,
    choice: ActionChoice,
    /// Steps per history chunk: training's rollout length (the cache is cut to the window at
    /// the same points a rollout cuts it).
    chunk: usize,
    steps: usize,
}

impl Policy {
    /// The policy of `checkpoint` for an env with `spec` (whose team must be the config's).
    pub fn new(
        checkpoint: &Checkpoint,
        spec: &EnvSpec,
        device: Device,
        mode: PolicyMode,
    ) -> Result<Policy> {
        let cfg = &checkpoint.config;
        let kinds = agent_kinds(spec);
        let mut vs = nn::VarStore::new(device);
        let net = TeamNet::new(&vs.root(), &kinds, &cfg.model);
        vs.set_kind(Kind::Float);
        check_weights(&vs, checkpoint)?;
        vs.load(&checkpoint.weights)
            .with_context(|| format!("loading {}", checkpoint.weights.display()))?;
        let chunk = cfg.ppo.rollout_steps;
        let actor = Actor::new(
            &net,
            spec.num_envs,
            spec.num_agents,
            spec.horizon as f64,
            chunk,
            device,
        );
        Ok(Policy {
            _vs: vs,
            net,
            actor,
            choice: match mode {
                PolicyMode::Deterministic => ActionChoice::Argmax,
                PolicyMode::Sampled => ActionChoice::Sample,
            },
            chunk,
            steps: 0,
        })
    }

    /// Starts on the first batch of a reset: every env's history restarts.
    pub fn start(&mut self, batch: &Batch) {
        self.actor.observe(batch);
        self.actor.clear_history();
        self.steps = 0;
    }

    /// Takes the batch the last step returned (per env, an episode that starts in it restarts
    /// that env's start pose, previous action, beliefs and history).
    pub fn observe(&mut self, batch: &Batch) {
        self.actor.observe(batch);
    }

    /// The team's actions for the batch last observed, `[env, agent]` row-major.
    pub fn act(&mut self) -> Result<Vec<u8>> {
        if self.steps.is_multiple_of(self.chunk) {
            self.actor.start_chunk(&self.net);
        }
        self.steps += 1;
        self.actor.act(&self.net, self.choice)
    }
}

/// Checks that the checkpoint's tensors are exactly the network's (names and shapes), so a
/// checkpoint of another team or model size is an error that says so.
fn check_weights(vs: &nn::VarStore, checkpoint: &Checkpoint) -> Result<()> {
    let file = tch::Tensor::read_safetensors(&checkpoint.weights)
        .with_context(|| format!("{}: not a safetensors file", checkpoint.weights.display()))?;
    let want = vs.variables();
    let have: std::collections::HashMap<String, Vec<i64>> =
        file.into_iter().map(|(k, t)| (k, t.size())).collect();
    let mut missing: Vec<&str> = want
        .keys()
        .filter(|k| !have.contains_key(*k))
        .map(String::as_str)
        .collect();
    let mut extra: Vec<&str> = have
        .keys()
        .filter(|k| !want.contains_key(*k))
        .map(String::as_str)
        .collect();
    let mut shapes: Vec<String> = want
        .iter()
        .filter_map(|(k, t)| {
            let h = have.get(k)?;
            (h != &t.size()).then(|| format!("{k}: file {h:?}, network {:?}", t.size()))
        })
        .collect();
    if missing.is_empty() && extra.is_empty() && shapes.is_empty() {
        return Ok(());
    }
    missing.sort();
    extra.sort();
    shapes.sort();
    let list = |v: &[&str]| {
        let mut s = v.iter().take(4).copied().collect::<Vec<_>>().join(", ");
        if v.len() > 4 {
            s.push_str(&format!(", … ({} in all)", v.len()));
        }
        s
    };
    let mut why = Vec::new();
    if !missing.is_empty() {
        why.push(format!("lacks {}", list(&missing)));
    }
    if !extra.is_empty() {
        why.push(format!(
            "has tensors the network does not: {}",
            list(&extra)
        ));
    }
    if !shapes.is_empty() {
        let s: Vec<&str> = shapes.iter().map(String::as_str).collect();
        why.push(format!("other shapes: {}", list(&s)));
    }
    bail!(
        "{} does not fit the network of {} (team {:?}, embed_size {}): it {}",
        checkpoint.weights.display(),
        checkpoint.dir.join("config.toml").display(),
        checkpoint.config.env.team,
        checkpoint.config.model.embed_size,
        why.join("; ")
    )
}

/// Options of an evaluation.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Scenes, in order (see [`parse_scenes`]).
    pub scenes: Vec<String>,
    pub mode: PolicyMode,
    /// Envs per scene (None: [`DEFAULT_ENVS`]; always at most the scene's episodes).
    pub envs: Option<usize>,
    /// Seed of torch's RNG for sampled actions (set before each scene).
    pub seed: u64,
    pub device: Device,
    /// The leaderboard name (None: [`method_name`] of the config).
    pub method: Option<String>,
    pub progress: bool,
}

/// One scene's evaluation with its wall time.
#[derive(Clone, Debug)]
pub struct SceneEvaluation {
    pub record: EvalRecord,
    pub wall_s: f64,
}

/// Evaluates `checkpoint` on one scene.
pub fn evaluate_scene(
    checkpoint: &Checkpoint,
    scene: &str,
    opts: &EvalOptions,
) -> Result<SceneEvaluation> {
    let t0 = Instant::now();
    let cfg = &checkpoint.config;
    let team = crate::env::team(&cfg.env).with_context(|| {
        format!(
            "{}: the team cannot be evaluated",
            checkpoint.dir.join("config.toml").display()
        )
    })?;
    let plan = EvalPlan::for_scene(scene)?;
    let n = opts
        .envs
        .unwrap_or(DEFAULT_ENVS)
        .clamp(1, plan.episodes().max(1));
    let mut config = test_set::env_config(scene, team, n);
    // The depth camera the run trained with (the resolution ablation); the protocol fixes
    // episodes, order, horizon and the absence of state, not the team's sensor parameters.
    config.depth.resolution = cfg.env.depth_resolution;
    config.audio.ir_cache_mb = cfg.env.ir_cache_mb;
    test_set::check_config(&config, &plan)?;
    let total = plan.episodes();
    let mut env = EvalEnv::wrap(SimVecEnv::new(&config)?, plan)?;
    let mut policy = Policy::new(checkpoint, env.spec(), opts.device, opts.mode)?;
    if opts.mode == PolicyMode::Sampled {
        tch::manual_seed(opts.seed as i64);
    }
    let bar = crate::progress_bar(
        opts.progress,
        total as u64,
        "{prefix:>10} [{bar:30}] {pos}/{len} episodes  {elapsed_precise}  {msg}",
    )?;
    bar.set_prefix(scene.to_string());
    policy.start(env.reset(None)?);
    while !env.progress().complete() {
        let actions = policy.act()?;
        let batch = env.step(&actions)?;
        policy.observe(batch);
        bar.set_position(env.progress().done as u64);
    }
    bar.finish();
    let record = env
        .record(opts.mode)
        .context("the evaluation ended without a record of every episode")?;
    Ok(SceneEvaluation {
        record,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The submission of `checkpoint` (method, training seed, path, hash, config, curve).
pub fn submission(checkpoint: &Checkpoint, method: Option<&str>) -> Result<Submission> {
    Ok(Submission {
        method: method.map_or_else(|| method_name(&checkpoint.config), str::to_string),
        seed: Some(checkpoint.seed()),
        checkpoint: Some(checkpoint.dir.display().to_string()),
        checkpoint_hash: Some(checkpoint.hash.clone()),
        config: Some(serde_json::to_value(&checkpoint.config)?),
        source: "crona-train".into(),
        curve: checkpoint.curve()?,
        budget: checkpoint.trained_budget(),
        model_params: Some(checkpoint.params),
    })
}

/// Evaluates `checkpoint` on every scene of `opts`; `on_scene` sees each scene's result as it
/// completes.
pub fn evaluate(
    checkpoint: &Checkpoint,
    opts: &EvalOptions,
    mut on_scene: impl FnMut(&SceneEvaluation),
) -> Result<Evaluation> {
    let submission = submission(checkpoint, opts.method.as_deref())?;
    let mut records = Vec::new();
    for scene in &opts.scenes {
        let r = evaluate_scene(checkpoint, scene, opts)
            .with_context(|| format!("evaluating {} on {scene}", checkpoint.dir.display()))?;
        on_scene(&r);
        records.push(r.record);
    }
    Ok(Evaluation {
        submission,
        records,
    })
}
