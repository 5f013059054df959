//! Rollouts through any `VecEnv`, the PPO update of the paper, metrics, checkpoints, resume.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use crona_sim::env::{Batch, EnvSpec, TensorData, VecEnv};
use crona_sim::sensors::Sensor;
use serde::{Deserialize, Serialize};
use tch::nn::OptimizerConfig;
use tch::{Device, Kind, Tensor, nn};

use crate::config::{ModelConfig, TrainConfig};
use crate::model::{self, AgentKind, AgentObs, NUM_ACTIONS, TeamNet};
use crate::ppo;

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

/// Saved beside the weights for resume.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    pub update: usize,
    pub step: u64,
    pub episodes: u64,
    pub wall_s: f64,
    pub seed: u64,
}

/// One agent's per-step rollout record.
struct AgentStep {
    depth: Option<Tensor>,
    audio: Option<Tensor>,
    instruction: Option<Tensor>,
    pose: Tensor,
    prev_action: Tensor,
    t: Tensor,
    belief: Option<Tensor>,
    action: Tensor,
    logp: Tensor,
}

struct Forward {
    agents: Vec<AgentStep>,
    state: Tensor,
    value: Tensor,
}

struct StepRecord {
    agents: Vec<AgentStep>,
    state: Tensor,
    goal_label: Tensor,
    cat_label: Tensor,
    label_valid: Tensor,
    ep: Tensor,
    value: Tensor,
    reward: Vec<f32>,
    done: Vec<f32>,
}

/// Per-agent history cache: step-encoded tokens and encoder outputs.
struct Cache {
    tokens: Tensor,
    enc: Tensor,
}

/// The observation of one step as tensors on the device.
struct StepObs {
    keys: HashMap<String, (Tensor, Vec<usize>)>,
    state: HashMap<String, Tensor>,
}

fn tensor_of(t: &crona_sim::env::Tensor) -> Tensor {
    let shape: Vec<i64> = t.spec.shape.iter().map(|&s| s as i64).collect();
    match &t.data {
        TensorData::F32(v) => Tensor::from_slice(v).view(shape.as_slice()),
        TensorData::U8(v) => Tensor::from_slice(v)
            .view(shape.as_slice())
            .to_kind(Kind::Float),
        TensorData::U32(v) => {
            let w: Vec<i64> = v.iter().map(|&x| x as i64).collect();
            Tensor::from_slice(&w).view(shape.as_slice())
        }
    }
}

impl StepObs {
    fn new(batch: &Batch, device: Device) -> StepObs {
        let keys = batch
            .observations
            .iter()
            .map(|t| {
                let agents = t.spec.agents.clone().unwrap_or_default();
                (
                    t.spec.name.clone(),
                    (tensor_of(t).to_device(device), agents),
                )
            })
            .collect();
        let state = batch
            .state
            .iter()
            .map(|t| (t.spec.name.clone(), tensor_of(t).to_device(device)))
            .collect();
        StepObs { keys, state }
    }

    fn agent(&self, key: &str, agent: usize) -> Option<Tensor> {
        let (t, agents) = self.keys.get(key)?;
        let i = agents.iter().position(|&a| a == agent)?;
        Some(t.select(1, i as i64))
    }

    fn state(&self, key: &str) -> Result<&Tensor> {
        self.state
            .get(key)
            .with_context(|| format!("the env's state group lacks `{key}`"))
    }
}

/// How the policy picks its actions from the categorical over the four actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionChoice {
    /// Draw from the distribution with torch's (process-wide) RNG, as training's rollout does.
    Sample,
    /// The most likely action.
    Argmax,
}

/// The acting side of a team on `n` envs: observation processing, episode starts (an env whose
/// pose reads t = 0 starts a new episode: its start pose, previous action, beliefs and history
/// restart), EMA beliefs and the per-agent history cache. Training's rollout and an
/// evaluation (`crate::eval`) act through the same code.
pub struct Actor {
    device: Device,
    n: usize,
    agents: usize,
    /// Divides t in the pose features.
    horizon: f64,
    window: i64,
    obs: StepObs,
    start_pose: Tensor,
    prev_action: Tensor,
    beliefs: Vec<Option<Tensor>>,
    ep_counter: Tensor,
    caches: Vec<Cache>,
    cache_ep: Tensor,
    cache_len: i64,
}

/// What one forward pass of the actor produced (per agent; no value).
struct ActorStep {
    agents: Vec<AgentStep>,
    zhs: Vec<Tensor>,
    beliefs: Vec<Option<Tensor>>,
}

impl Actor {
    /// An actor for `n` envs of `agents` agents whose history cache holds `chunk` steps beyond
    /// the model's window (training: the rollout length).
    pub fn new(
        model: &ModelConfig,
        n: usize,
        agents: usize,
        horizon: f64,
        chunk: usize,
        device: Device,
    ) -> Actor {
        let e = model.d_model;
        let cap = model.cache_len + chunk as i64 + 1;
        let caches = (0..agents)
            .map(|_| Cache {
                tokens: Tensor::zeros([n as i64, cap, e], (Kind::Float, device)),
                enc: Tensor::zeros([n as i64, cap, e], (Kind::Float, device)),
            })
            .collect();
        Actor {
            device,
            n,
            agents,
            horizon,
            window: model.cache_len,
            obs: StepObs {
                keys: HashMap::new(),
                state: HashMap::new(),
            },
            start_pose: Tensor::zeros([n as i64, agents as i64, 3], (Kind::Float, device)),
            prev_action: Tensor::full(
                [n as i64, agents as i64],
                NUM_ACTIONS,
                (Kind::Int64, device),
            ),
            beliefs: (0..agents).map(|_| None).collect(),
            ep_counter: Tensor::zeros([n as i64], (Kind::Int64, device)),
            caches,
            cache_ep: Tensor::full([n as i64, cap], -1, (Kind::Int64, device)),
            cache_len: 0,
        }
    }

    /// Takes the observations (and state group, if any) of a batch.
    pub fn observe(&mut self, batch: &Batch) {
        self.obs = StepObs::new(batch, self.device);
    }

    /// Forgets the history (every env restarts: after a reset).
    pub fn clear_history(&mut self) {
        self.cache_len = 0;
        let _ = self.cache_ep.fill_(-1);
    }

    fn has_observation(&self) -> bool {
        !self.obs.keys.is_empty()
    }

    fn pose(&self, agent: usize) -> Tensor {
        self.obs
            .agent(Sensor::Pose.name(), agent)
            .unwrap_or_else(|| Tensor::zeros([self.n as i64, 4], (Kind::Float, self.device)))
    }

    /// Relative pose features `[N, 5]` of `agent`, updating the episode start pose.
    fn pose_features(&mut self, agent: usize, scale: f64) -> (Tensor, Tensor) {
        let p = self.pose(agent); // [N, 4]
        let t = p.select(1, 3);
        let start = t.eq(0.0).unsqueeze(1);
        let cur = p.narrow(1, 0, 3);
        let sp = self.start_pose.select(1, agent as i64);
        let new_sp = cur.where_self(&start, &sp);
        self.start_pose.select(1, agent as i64).copy_(&new_sp);
        let d = cur.narrow(1, 0, 2) - new_sp.narrow(1, 0, 2);
        let th0 = new_sp.select(1, 2);
        let (c, s) = (th0.cos(), th0.sin());
        let (dx, dy) = (d.select(1, 0), d.select(1, 1));
        let rx = (&c * &dx + &s * &dy) / scale;
        let ry = (-&s * &dx + &c * &dy) / scale;
        let dth = cur.select(1, 2) - th0;
        let feats = Tensor::stack(&[rx, ry, dth.cos(), dth.sin(), &t / self.horizon], 1);
        (feats, t.to_kind(Kind::Int64))
    }

    /// Starts a chunk (training: a rollout): shifts the caches so that the last `window`
    /// tokens are the prefix, and recomputes the encoder outputs of the prefix with the
    /// current weights.
    pub fn start_chunk(&mut self, net: &TeamNet) {
        let keep = self.cache_len.min(self.window);
        let from = self.cache_len - keep;
        if keep > 0 && from > 0 {
            let ep = self.cache_ep.narrow(1, from, keep).copy();
            self.cache_ep.narrow(1, 0, keep).copy_(&ep);
            for c in &mut self.caches {
                let t = c.tokens.narrow(1, from, keep).copy();
                c.tokens.narrow(1, 0, keep).copy_(&t);
            }
        }
        self.cache_len = keep;
        if keep > 0 {
            tch::no_grad(|| {
                let pos = Tensor::arange(keep, (Kind::Int64, self.device));
                let ep = self.cache_ep.narrow(1, 0, keep);
                let mask = model::history_mask(&pos, &pos, &ep, &ep, self.window);
                for (a, c) in self.caches.iter_mut().enumerate() {
                    let net = net.agent(a);
                    let tok = c.tokens.narrow(1, 0, keep);
                    let enc = net.encoder.forward(&tok, &tok, &mask);
                    c.enc.narrow(1, 0, keep).copy_(&enc);
                }
            });
        }
    }

    /// The policy on the current observation: every agent's action (chosen by `choice`), its
    /// log-probability and inputs, its history embedding and belief; writes the step's token
    /// into the caches.
    fn forward(&mut self, net: &TeamNet, choice: ActionChoice) -> ActorStep {
        let _guard = tch::no_grad_guard();
        let m = &net.config;
        let n = self.n as i64;
        let e = m.d_model;
        let alpha = m.belief_alpha;
        let scale = m.position_scale;
        let q = self.cache_len;
        // Episode ids: a new episode starts where t == 0.
        let t_env = self.pose(0).select(1, 3);
        let starting = t_env.eq(0.0);
        self.ep_counter += starting.to_kind(Kind::Int64);
        self.cache_ep
            .narrow(1, q, 1)
            .copy_(&self.ep_counter.unsqueeze(1));
        let pos = Tensor::arange(q + 1, (Kind::Int64, self.device));
        let qpos = Tensor::from_slice(&[q]).to_device(self.device);
        let kep = self.cache_ep.narrow(1, 0, q + 1);
        let qep = self.cache_ep.narrow(1, q, 1);
        let mask = model::history_mask(&qpos, &pos, &qep, &kep, self.window);
        let mut agents = Vec::new();
        let mut zhs = Vec::new();
        let mut bs = Vec::new();
        let prev_all = self.prev_action.where_self(
            &starting.logical_not().unsqueeze(1),
            &Tensor::full(
                [n, self.agents as i64],
                NUM_ACTIONS,
                (Kind::Int64, self.device),
            ),
        );
        for a in 0..self.agents {
            let (pose, t) = self.pose_features(a, scale);
            let depth = self.obs.agent(Sensor::Depth.name(), a);
            let audio = self.obs.agent(Sensor::Audio.name(), a);
            let instruction = self.obs.agent(Sensor::Instruction.name(), a);
            let prev = prev_all.select(1, a as i64);
            let net = net.agent(a);
            let o = AgentObs {
                depth: depth.as_ref(),
                audio: audio.as_ref(),
                instruction: instruction.as_ref(),
                pose: &pose,
                prev_action: &prev,
            };
            let x = (net.embed_obs(&o) + model::step_encoding(&t, e)).unsqueeze(1);
            let c = &mut self.caches[a];
            c.tokens.narrow(1, q, 1).copy_(&x);
            let toks = c.tokens.narrow(1, 0, q + 1);
            let enc_q = net.encoder.forward(&x, &toks, &mask);
            c.enc.narrow(1, q, 1).copy_(&enc_q);
            let zh = net
                .decoder
                .forward(&x, &toks, &c.enc.narrow(1, 0, q + 1), &mask)
                .squeeze_dim(1);
            // Beliefs (audio agents): EMA of the instantaneous predictions, reset at episode start.
            let belief = match (&net.belief, audio.as_ref()) {
                (Some(bp), Some(au)) if net.belief_dim > 0 => {
                    let (goal, cat) = bp.forward(au);
                    let p = self.pose(a);
                    let mut parts = Vec::new();
                    if m.location_belief {
                        parts.push(model::to_agent_frame(
                            &goal,
                            &(p.narrow(1, 0, 2) / scale),
                            &p.select(1, 2),
                        ));
                    }
                    if m.category_belief {
                        parts.push(cat.sigmoid());
                    }
                    let inst = Tensor::cat(&parts, 1);
                    let b = match &self.beliefs[a] {
                        Some(prev) => {
                            let ema = &inst * alpha + prev * (1.0 - alpha);
                            inst.where_self(&starting.unsqueeze(1), &ema)
                        }
                        None => inst,
                    };
                    self.beliefs[a] = Some(b.shallow_clone());
                    Some(b)
                }
                _ => None,
            };
            let logits = net.logits(&zh, belief.as_ref());
            let logp_all = logits.log_softmax(-1, Kind::Float);
            let action = match choice {
                ActionChoice::Sample => logp_all.exp().multinomial(1, true).squeeze_dim(1),
                ActionChoice::Argmax => logp_all.argmax(1, false),
            };
            let logp = logp_all
                .gather(1, &action.unsqueeze(1), false)
                .squeeze_dim(1);
            zhs.push(zh);
            bs.push(belief.as_ref().map(|b| b.shallow_clone()));
            agents.push(AgentStep {
                depth,
                audio,
                instruction,
                pose,
                prev_action: prev,
                t,
                belief,
                action,
                logp,
            });
        }
        self.cache_len += 1;
        ActorStep {
            agents,
            zhs,
            beliefs: bs,
        }
    }

    /// The team's actions on the current observation, `[env, agent]` row-major as
    /// `VecEnv::step` takes them; remembers them as the previous actions.
    pub fn act(&mut self, net: &TeamNet, choice: ActionChoice) -> Result<Vec<u8>> {
        let step = self.forward(net, choice);
        self.take_actions(&step.agents)
    }

    /// Notes the chosen actions as the previous ones and returns them for the env.
    fn take_actions(&mut self, agents: &[AgentStep]) -> Result<Vec<u8>> {
        let actions = Tensor::stack(
            &agents
                .iter()
                .map(|s| s.action.shallow_clone())
                .collect::<Vec<_>>(),
            1,
        );
        self.prev_action = actions.shallow_clone();
        let acts: Vec<i64> = Vec::try_from(actions.flatten(0, -1).to_device(Device::Cpu))?;
        Ok(acts.into_iter().map(|a| a as u8).collect())
    }
}

/// The trainer: env, team net, optimizer, rollout state.
pub struct Trainer {
    pub config: TrainConfig,
    env: Box<dyn VecEnv>,
    pub device: Device,
    pub vs: nn::VarStore,
    pub net: TeamNet,
    opt: nn::Optimizer,
    n: usize,
    agents: usize,
    window: i64,
    actor: Actor,
    ep_return: Vec<f64>,
    pub update: usize,
    pub step: u64,
    pub episodes: u64,
    pub wall_s: f64,
    seed: u64,
    /// (return, success, spl, soft spl, detect, steps) of episodes finished since the last update.
    finished: Vec<[f64; 6]>,
    /// Which backend the env runs on (for the metrics).
    pub backend: String,
}

/// Team agent kinds from the env spec.
pub fn agent_kinds(spec: &EnvSpec) -> Vec<AgentKind> {
    spec.agent_sensors
        .iter()
        .map(|&s| AgentKind::of(s))
        .collect()
}

impl Trainer {
    /// A fresh trainer on `env`, seeded.
    pub fn new(
        config: TrainConfig,
        env: Box<dyn VecEnv>,
        device: Device,
        seed: u64,
    ) -> Result<Trainer> {
        config.validate()?;
        tch::manual_seed(seed as i64);
        let spec = env.spec().clone();
        if spec.state.is_empty() {
            bail!(
                "the env must expose the state group (EnvConfig::state = true): the critic and belief labels read it"
            );
        }
        let kinds = agent_kinds(&spec);
        let mut vs = nn::VarStore::new(device);
        let net = TeamNet::new(&vs.root(), &kinds, &config.model);
        let ppo = &config.ppo;
        let mut opt = nn::Adam {
            beta1: 0.9,
            beta2: 0.999,
            wd: 0.0,
            eps: ppo.adam_eps,
            amsgrad: false,
        }
        .build(&vs, ppo.actor_lr)?;
        opt.set_lr_group(0, ppo.actor_lr);
        opt.set_lr_group(1, ppo.critic_lr);
        vs.set_kind(Kind::Float);
        let n = spec.num_envs;
        let agents = spec.num_agents;
        let actor = Actor::new(
            &config.model,
            n,
            agents,
            spec.horizon as f64,
            ppo.rollout_steps,
            device,
        );
        Ok(Trainer {
            window: config.model.cache_len,
            config,
            env,
            device,
            vs,
            net,
            opt,
            n,
            agents,
            actor,
            ep_return: vec![0.0; n],
            update: 0,
            step: 0,
            episodes: 0,
            wall_s: 0.0,
            seed,
            finished: Vec::new(),
            backend: "local".into(),
        })
    }

    /// Resets the env (seeded) and the rollout state.
    pub fn reset(&mut self, seed: u64) -> Result<f64> {
        let t0 = Instant::now();
        let batch = self.env.reset(Some(seed))?;
        let env_s = t0.elapsed().as_secs_f64();
        self.actor.observe(batch);
        self.actor.clear_history();
        self.ep_return.iter_mut().for_each(|r| *r = 0.0);
        Ok(env_s)
    }

    /// State features for the critic `[N, S]`.
    fn state_features(&self) -> Result<Tensor> {
        let s = self.config.model.position_scale;
        let obs = &self.actor.obs;
        let ap = obs.state("agent_pose")?; // [N, A, 4]
        let th = ap.select(2, 2);
        let agents = Tensor::cat(
            &[
                ap.narrow(2, 0, 2) / s,
                th.cos().unsqueeze(2),
                th.sin().unsqueeze(2),
            ],
            2,
        )
        .flatten(1, -1);
        let tp = obs.state("target_position")? / s; // [N, 3, 2]
        let tc = obs.state("target_category")?; // [N, 3, 7]
        let tf = obs.state("target_found")?.unsqueeze(2);
        let tm = obs.state("target_mask")?.unsqueeze(2);
        let targets = Tensor::cat(&[tp, tc.shallow_clone(), tf, tm], 2).flatten(1, -1);
        let progress = obs.state("progress")?.shallow_clone();
        Ok(Tensor::cat(&[agents, targets, progress], 1))
    }

    /// The belief labels `(goal [N, A, 2] / scale, category [N, A, 7], valid [N, A])`.
    fn belief_labels(&self) -> Result<(Tensor, Tensor, Tensor)> {
        let s = self.config.model.position_scale;
        let obs = &self.actor.obs;
        let goal = obs.state("belief_goal")? / s;
        let cat = obs.state("belief_category")?.shallow_clone();
        let found = obs.state("target_found")?;
        let mask = obs.state("target_mask")?;
        // Valid while some target is unfound (the goal label is the closest unfound one).
        let unfound = (mask * (found.ones_like() - found))
            .sum_dim_intlist(1, false, Kind::Float)
            .gt(0.0);
        let valid = unfound
            .to_kind(Kind::Float)
            .unsqueeze(1)
            .expand([self.n as i64, self.agents as i64], false);
        Ok((goal, cat, valid))
    }

    /// The policy and value on the current observation; writes its token into the caches.
    fn forward_policy(&mut self) -> Result<Forward> {
        let _guard = tch::no_grad_guard();
        let ActorStep {
            agents,
            zhs,
            beliefs,
        } = self.actor.forward(&self.net, ActionChoice::Sample);
        let state = self.state_features()?;
        let value = self.net.value(&zhs, &beliefs, &state);
        Ok(Forward {
            agents,
            state,
            value,
        })
    }

    /// The value of the current observation without taking a step (the GAE bootstrap).
    fn bootstrap_value(&mut self) -> Result<Tensor> {
        let beliefs: Vec<Option<Tensor>> = self
            .actor
            .beliefs
            .iter()
            .map(|b| b.as_ref().map(|t| t.shallow_clone()))
            .collect();
        let ep = self.actor.ep_counter.copy();
        let sp = self.actor.start_pose.copy();
        let len = self.actor.cache_len;
        let f = self.forward_policy()?;
        self.actor.beliefs = beliefs;
        self.actor.ep_counter = ep;
        self.actor.start_pose = sp;
        self.actor.cache_len = len;
        Ok(f.value)
    }

    /// One env step with the current policy; returns the record and the env time.
    fn act(&mut self) -> Result<(StepRecord, f64)> {
        let (goal_label, cat_label, label_valid) = self.belief_labels()?;
        let Forward {
            agents,
            state,
            value,
        } = self.forward_policy()?;
        let acts = self.actor.take_actions(&agents)?;
        let t0 = Instant::now();
        let batch = self.env.step(&acts)?;
        let env_s = t0.elapsed().as_secs_f64();
        let reward = batch.reward.clone();
        let done: Vec<f32> = (0..self.n).map(|i| batch.done(i) as u8 as f32).collect();
        let finished: Vec<(usize, [f64; 5])> = (0..self.n)
            .filter(|&i| batch.done(i))
            .map(|i| {
                let m = &batch.metrics[i];
                (
                    i,
                    [m.succ, m.spl, m.soft_spl, m.detect, m.steps].map(|x| x as f64),
                )
            })
            .collect();
        self.actor.observe(batch);
        let rec = StepRecord {
            agents,
            state,
            goal_label,
            cat_label,
            label_valid,
            ep: self.actor.ep_counter.copy(),
            value,
            reward,
            done,
        };
        for i in 0..self.n {
            self.ep_return[i] += rec.reward[i] as f64;
        }
        for (i, m) in finished {
            self.finished
                .push([self.ep_return[i], m[0], m[1], m[2], m[3], m[4]]);
            self.ep_return[i] = 0.0;
        }
        Ok((rec, env_s))
    }
}

fn stack_t(xs: Vec<Tensor>) -> Tensor {
    // [T][N, ...] → [N, T, ...]
    Tensor::stack(&xs, 0).transpose(0, 1).contiguous()
}

fn flat2(x: &Tensor) -> Tensor {
    x.flatten(0, 1)
}

/// A rollout ready for the update, `[N, T, ...]`.
pub struct Rollout {
    pub t: i64,
    /// Per agent: (depth, audio, instruction, pose, prev_action, t, belief, action, logp).
    pub depth: Vec<Option<Tensor>>,
    pub audio: Vec<Option<Tensor>>,
    pub instruction: Vec<Option<Tensor>>,
    pub pose: Vec<Tensor>,
    pub prev_action: Vec<Tensor>,
    pub steps: Vec<Tensor>,
    pub belief: Vec<Option<Tensor>>,
    pub action: Vec<Tensor>,
    pub logp: Vec<Tensor>,
    pub state: Tensor,
    pub goal_label: Tensor,
    pub cat_label: Tensor,
    pub label_valid: Tensor,
    pub ep: Tensor,
    pub value: Tensor,
    pub adv: Tensor,
    pub ret: Tensor,
    pub prefix: Vec<Tensor>,
    pub prefix_ep: Tensor,
}

impl Rollout {
    #[allow(clippy::too_many_arguments)]
    fn new(
        mut recs: Vec<StepRecord>,
        last_value: &Tensor,
        prefix: Vec<Tensor>,
        prefix_ep: Tensor,
        n: usize,
        gamma: f64,
        lambda: f64,
        device: Device,
    ) -> Result<Rollout> {
        let t = recs.len() as i64;
        let agents = recs[0].agents.len();
        let mut rewards = Vec::new();
        let mut dones = Vec::new();
        let mut values = Vec::new();
        for r in &recs {
            rewards.extend_from_slice(&r.reward);
            dones.extend_from_slice(&r.done);
            let v: Vec<f32> = Vec::try_from(r.value.to_device(Device::Cpu))?;
            values.extend(v);
        }
        let last: Vec<f32> = Vec::try_from(last_value.to_device(Device::Cpu))?;
        let (adv, ret) = ppo::gae(
            &rewards,
            &dones,
            &values,
            &last,
            n,
            gamma as f32,
            lambda as f32,
        );
        let tn = |v: Vec<f32>| {
            Tensor::from_slice(&v)
                .view([t, n as i64])
                .transpose(0, 1)
                .contiguous()
                .to_device(device)
        };
        let mut per_agent: Vec<Vec<AgentStep>> = (0..agents).map(|_| Vec::new()).collect();
        let mut state = Vec::new();
        let mut goal = Vec::new();
        let mut cat = Vec::new();
        let mut valid = Vec::new();
        let mut ep = Vec::new();
        let mut value = Vec::new();
        for r in recs.drain(..) {
            for (a, s) in r.agents.into_iter().enumerate() {
                per_agent[a].push(s);
            }
            state.push(r.state);
            goal.push(r.goal_label);
            cat.push(r.cat_label);
            valid.push(r.label_valid);
            ep.push(r.ep);
            value.push(r.value);
        }
        let opt = |xs: Vec<Option<Tensor>>| -> Option<Tensor> {
            if xs.iter().all(|x| x.is_some()) && !xs.is_empty() {
                Some(stack_t(xs.into_iter().flatten().collect()))
            } else {
                None
            }
        };
        let mut ro = Rollout {
            t,
            depth: vec![],
            audio: vec![],
            instruction: vec![],
            pose: vec![],
            prev_action: vec![],
            steps: vec![],
            belief: vec![],
            action: vec![],
            logp: vec![],
            state: stack_t(state),
            goal_label: stack_t(goal),
            cat_label: stack_t(cat),
            label_valid: stack_t(valid),
            ep: stack_t(ep),
            value: stack_t(value),
            adv: tn(adv),
            ret: tn(ret),
            prefix,
            prefix_ep,
        };
        for steps in per_agent {
            let mut d = vec![];
            let mut au = vec![];
            let mut ins = vec![];
            let mut po = vec![];
            let mut pa = vec![];
            let mut ts = vec![];
            let mut b = vec![];
            let mut ac = vec![];
            let mut lp = vec![];
            for s in steps {
                d.push(s.depth);
                au.push(s.audio);
                ins.push(s.instruction);
                po.push(s.pose);
                pa.push(s.prev_action);
                ts.push(s.t);
                b.push(s.belief);
                ac.push(s.action);
                lp.push(s.logp);
            }
            ro.depth.push(opt(d));
            ro.audio.push(opt(au));
            ro.instruction.push(opt(ins));
            ro.pose.push(stack_t(po));
            ro.prev_action.push(stack_t(pa));
            ro.steps.push(stack_t(ts));
            ro.belief.push(opt(b));
            ro.action.push(stack_t(ac));
            ro.logp.push(stack_t(lp));
        }
        Ok(ro)
    }
}

impl Rollout {
    /// The inverse of [`Rollout::named`]: a rollout read back from its tensors.
    pub fn from_named(
        named: Vec<(String, Tensor)>,
        agents: usize,
        device: Device,
    ) -> Result<Rollout> {
        let mut map: HashMap<String, Tensor> = named
            .into_iter()
            .map(|(k, v)| (k, v.to_device(device)))
            .collect();
        let mut take = |k: &str| {
            map.remove(k)
                .with_context(|| format!("rollout lacks `{k}`"))
        };
        let mut ro = Rollout {
            t: 0,
            depth: vec![],
            audio: vec![],
            instruction: vec![],
            pose: vec![],
            prev_action: vec![],
            steps: vec![],
            belief: vec![],
            action: vec![],
            logp: vec![],
            state: take("state")?,
            goal_label: take("goal_label")?,
            cat_label: take("cat_label")?,
            label_valid: take("label_valid")?,
            ep: take("ep")?,
            value: take("value")?,
            adv: take("adv")?,
            ret: take("ret")?,
            prefix: vec![],
            prefix_ep: take("prefix_ep")?,
        };
        ro.t = ro.adv.size()[1];
        for a in 0..agents {
            ro.depth.push(take(&format!("a{a}.depth")).ok());
            ro.audio.push(take(&format!("a{a}.audio")).ok());
            ro.instruction.push(take(&format!("a{a}.instruction")).ok());
            ro.belief.push(take(&format!("a{a}.belief")).ok());
            ro.pose.push(take(&format!("a{a}.pose"))?);
            ro.prev_action.push(take(&format!("a{a}.prev_action"))?);
            ro.steps.push(take(&format!("a{a}.steps"))?);
            ro.action.push(take(&format!("a{a}.action"))?);
            ro.logp.push(take(&format!("a{a}.logp"))?);
            ro.prefix.push(take(&format!("a{a}.prefix"))?);
        }
        Ok(ro)
    }

    /// The rollout's tensors by name (for the PyTorch reference and benchmark).
    pub fn named(&self) -> Vec<(String, Tensor)> {
        let mut out: Vec<(String, Tensor)> = Vec::new();
        let mut put = |k: String, t: &Tensor| out.push((k, t.to_device(Device::Cpu).contiguous()));
        for a in 0..self.pose.len() {
            for (name, t) in [
                ("depth", &self.depth[a]),
                ("audio", &self.audio[a]),
                ("instruction", &self.instruction[a]),
                ("belief", &self.belief[a]),
            ] {
                if let Some(t) = t {
                    put(format!("a{a}.{name}"), t);
                }
            }
            put(format!("a{a}.pose"), &self.pose[a]);
            put(format!("a{a}.prev_action"), &self.prev_action[a]);
            put(format!("a{a}.steps"), &self.steps[a]);
            put(format!("a{a}.action"), &self.action[a]);
            put(format!("a{a}.logp"), &self.logp[a]);
            put(format!("a{a}.prefix"), &self.prefix[a]);
        }
        for (name, t) in [
            ("state", &self.state),
            ("goal_label", &self.goal_label),
            ("cat_label", &self.cat_label),
            ("label_valid", &self.label_valid),
            ("ep", &self.ep),
            ("value", &self.value),
            ("adv", &self.adv),
            ("ret", &self.ret),
            ("prefix_ep", &self.prefix_ep),
        ] {
            put(name.to_string(), t);
        }
        out
    }
}

/// Losses of one mini-batch.
pub struct Losses {
    pub total: Tensor,
    pub policy: Tensor,
    pub value: Tensor,
    pub belief: Tensor,
    pub entropy: Tensor,
    pub approx_kl: Tensor,
}

impl Trainer {
    /// Losses on envs `idx` of the rollout with the current weights.
    // `a = a + b` keeps the loss sums out-of-place (autograd graph as written).
    #[allow(clippy::assign_op_pattern)]
    pub fn losses(&self, ro: &Rollout, idx: &Tensor) -> Losses {
        let m = &self.config.model;
        let p = &self.config.ppo;
        let sel = |x: &Tensor| x.index_select(0, idx);
        let nb = idx.size()[0];
        let t = ro.t;
        let adv = sel(&ro.adv);
        let adv = if p.normalize_advantage {
            (&adv - adv.mean(Kind::Float)) / (adv.std(true) + 1e-8)
        } else {
            adv
        };
        let mut zhs = Vec::new();
        let mut bs = Vec::new();
        let mut j_sum = Tensor::zeros([], (Kind::Float, self.device));
        let mut ent_sum = Tensor::zeros([], (Kind::Float, self.device));
        let mut kl_sum = Tensor::zeros([], (Kind::Float, self.device));
        let mut bel_sum = Tensor::zeros([], (Kind::Float, self.device));
        for a in 0..self.agents {
            let net = self.net.agent(a);
            let depth = ro.depth[a].as_ref().map(|x| flat2(&sel(x)));
            let audio = ro.audio[a].as_ref().map(|x| flat2(&sel(x)));
            let instruction = ro.instruction[a].as_ref().map(|x| flat2(&sel(x)));
            let pose = flat2(&sel(&ro.pose[a]));
            let prev = flat2(&sel(&ro.prev_action[a]));
            let steps = flat2(&sel(&ro.steps[a]));
            let o = AgentObs {
                depth: depth.as_ref(),
                audio: audio.as_ref(),
                instruction: instruction.as_ref(),
                pose: &pose,
                prev_action: &prev,
            };
            let tok = (net.embed_obs(&o) + model::step_encoding(&steps, m.d_model))
                .view([nb, t, m.d_model]);
            let prefix = sel(&ro.prefix[a]);
            let seq = Tensor::cat(&[prefix, tok], 1);
            let ep = Tensor::cat(&[sel(&ro.prefix_ep), sel(&ro.ep)], 1);
            let zh = model::history_sequence(net, &seq, &ep, t, self.window);
            let belief = ro.belief[a].as_ref().map(&sel);
            let logits = net.logits(&zh, belief.as_ref());
            let logp_all = logits.log_softmax(-1, Kind::Float);
            let action = sel(&ro.action[a]);
            let logp = logp_all
                .gather(-1, &action.unsqueeze(-1), false)
                .squeeze_dim(-1);
            let old = sel(&ro.logp[a]);
            let ent = ppo::entropy(&logits).mean(Kind::Float);
            j_sum = j_sum + ppo::surrogate(&logp, &old, &adv, p.clip) + &ent * p.entropy;
            ent_sum = ent_sum + ent;
            kl_sum = kl_sum + (&old - &logp).mean(Kind::Float).detach();
            if let (Some(bp), Some(au)) = (&net.belief, audio.as_ref()) {
                let (goal, cat) = bp.forward(au);
                let gl = flat2(&sel(&ro.goal_label)).select(1, a as i64);
                let cl = flat2(&sel(&ro.cat_label)).select(1, a as i64);
                let valid = flat2(&sel(&ro.label_valid)).select(1, a as i64);
                let l = ppo::belief_loss(
                    m.location_belief.then_some((&goal, &gl)),
                    m.category_belief.then_some((&cat, &cl)),
                    &valid,
                );
                bel_sum = bel_sum + l;
            }
            zhs.push(zh);
            bs.push(belief);
        }
        let value = self.net.value(&zhs, &bs, &sel(&ro.state));
        let lv = ppo::value_loss(&value, &sel(&ro.value), &sel(&ro.ret), p.value_clip);
        let n_agents = self.agents as f64;
        let total = -(&j_sum * p.mu) + &lv * ((1.0 - p.mu) / n_agents) + &bel_sum * m.belief_coef;
        Losses {
            total,
            policy: -j_sum.detach(),
            value: lv.detach(),
            belief: bel_sum.detach(),
            entropy: ent_sum.detach() / n_agents,
            approx_kl: kl_sum / n_agents,
        }
    }

    /// PPO epochs × mini-batches (mini-batches split the envs).
    pub fn ppo_update(&mut self, ro: &Rollout) -> Result<[f64; 6]> {
        let p = self.config.ppo.clone();
        let mut acc = [0.0f64; 6];
        let mut count = 0.0;
        let per = (self.n / p.minibatches) as i64;
        for _ in 0..p.epochs {
            let perm = if p.minibatches > 1 {
                Tensor::randperm(self.n as i64, (Kind::Int64, self.device))
            } else {
                Tensor::arange(self.n as i64, (Kind::Int64, self.device))
            };
            for mb in 0..p.minibatches as i64 {
                let idx = perm.narrow(0, mb * per, per);
                let l = self.losses(ro, &idx);
                self.opt.zero_grad();
                l.total.backward();
                self.opt.clip_grad_norm(p.max_grad_norm);
                self.opt.step();
                for (k, x) in [
                    &l.total,
                    &l.policy,
                    &l.value,
                    &l.belief,
                    &l.entropy,
                    &l.approx_kl,
                ]
                .iter()
                .enumerate()
                {
                    acc[k] += f64::try_from(x.detach().to_device(Device::Cpu))?;
                }
                count += 1.0;
            }
        }
        Ok(acc.map(|x| x / count))
    }

    /// Collects one rollout with the current policy; returns it and the time spent in the env.
    pub fn collect_rollout(&mut self) -> Result<(Rollout, f64)> {
        if !self.actor.has_observation() {
            let s = self.seed;
            self.reset(s)?;
        }
        self.actor.start_chunk(&self.net);
        let p = self.actor.cache_len;
        let prefix: Vec<Tensor> = self
            .actor
            .caches
            .iter()
            .map(|c| c.tokens.narrow(1, 0, p).copy())
            .collect();
        let prefix_ep = self.actor.cache_ep.narrow(1, 0, p).copy();
        let mut recs = Vec::with_capacity(self.config.ppo.rollout_steps);
        let mut env_s = 0.0;
        for _ in 0..self.config.ppo.rollout_steps {
            let (rec, s) = self.act()?;
            env_s += s;
            recs.push(rec);
        }
        let last = self.bootstrap_value()?;
        let ro = Rollout::new(
            recs,
            &last,
            prefix,
            prefix_ep,
            self.n,
            self.config.ppo.gamma,
            self.config.ppo.gae_lambda,
            self.device,
        )?;
        Ok((ro, env_s))
    }

    /// One optimizer step on the whole rollout (the benchmark's train step).
    pub fn ppo_update_once(&mut self, ro: &Rollout) -> Result<()> {
        let idx = Tensor::arange(self.n as i64, (Kind::Int64, self.device));
        let l = self.losses(ro, &idx);
        self.opt.zero_grad();
        l.total.backward();
        self.opt.clip_grad_norm(self.config.ppo.max_grad_norm);
        self.opt.step();
        Ok(())
    }

    /// Collects one rollout and updates; returns the update's statistics.
    pub fn train_update(&mut self) -> Result<UpdateStats> {
        let t_start = Instant::now();
        let (ro, env_s) = self.collect_rollout()?;
        let t_update = Instant::now();
        let l = self.ppo_update(&ro)?;
        let update_s = t_update.elapsed().as_secs_f64();
        let steps = (self.n * self.config.ppo.rollout_steps) as u64;
        self.step += steps;
        self.update += 1;
        let finished = std::mem::take(&mut self.finished);
        self.episodes += finished.len() as u64;
        let mean = |k: usize| -> Option<f64> {
            (!finished.is_empty())
                .then(|| finished.iter().map(|f| f[k]).sum::<f64>() / finished.len() as f64)
        };
        let dt = t_start.elapsed().as_secs_f64();
        self.wall_s += dt;
        let spec = self.env.spec();
        Ok(UpdateStats {
            trainer: "crona-train".into(),
            scene: spec.scene.clone(),
            team: self.config.env.team.clone(),
            backend: self.backend.clone(),
            seed: self.seed,
            update: self.update,
            step: self.step,
            agent_steps: self.step * self.agents as u64,
            episodes: self.episodes,
            window_episodes: finished.len() as u64,
            return_mean: mean(0),
            success_rate: mean(1),
            spl: mean(2),
            soft_spl: mean(3),
            detect_mean: mean(4),
            episode_length_mean: mean(5),
            wall_s: self.wall_s,
            agent_steps_per_s: (steps * self.agents as u64) as f64 / dt,
            fps: steps as f64 / dt,
            env_share: env_s / dt,
            loss: l[0],
            loss_policy: l[1],
            loss_value: l[2],
            loss_belief: l[3],
            entropy: l[4],
            approx_kl: l[5],
            update_s,
        })
    }

    /// Writes weights, config and run state into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir)?;
        self.vs.save(dir.join("checkpoint.safetensors"))?;
        std::fs::write(dir.join("config.toml"), self.config.to_toml())?;
        let state = RunState {
            update: self.update,
            step: self.step,
            episodes: self.episodes,
            wall_s: self.wall_s,
            seed: self.seed,
        };
        std::fs::write(
            dir.join("state.json"),
            serde_json::to_string_pretty(&state)?,
        )?;
        Ok(())
    }

    /// Loads weights and run state from `dir` (Adam moments restart; see README).
    pub fn load(&mut self, dir: &Path) -> Result<()> {
        self.vs
            .load(dir.join("checkpoint.safetensors"))
            .with_context(|| format!("loading {}", dir.join("checkpoint.safetensors").display()))?;
        let state: RunState =
            serde_json::from_str(&std::fs::read_to_string(dir.join("state.json"))?)?;
        self.update = state.update;
        self.step = state.step;
        self.episodes = state.episodes;
        self.wall_s = state.wall_s;
        // A resumed run continues on fresh episode streams derived from (seed, update).
        let s = state.seed.wrapping_add(state.update as u64);
        tch::manual_seed(s as i64);
        self.reset(s)?;
        Ok(())
    }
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

/// What the uniform random policy achieves on a config's env.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RandomResult {
    pub episodes: usize,
    pub return_mean: f64,
    pub success_rate: f64,
    pub spl: f64,
}

/// Runs the uniform random policy for `episodes` episodes (the learning test's reference).
pub fn random_policy(config: &TrainConfig, episodes: usize, seed: u64) -> Result<RandomResult> {
    use rand::{Rng, SeedableRng};
    let mut env = crate::env::open(&config.env, crate::env::Backend::Local, seed)?;
    let n = env.spec().num_envs;
    let a = env.spec().num_agents;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    env.reset(Some(seed))?;
    let mut ret = vec![0.0f64; n];
    let (mut count, mut r_sum, mut s_sum, mut spl_sum) = (0usize, 0.0, 0.0, 0.0);
    while count < episodes {
        let actions: Vec<u8> = (0..n * a)
            .map(|_| rng.random_range(0..NUM_ACTIONS as u8))
            .collect();
        let b = env.step(&actions)?;
        for (i, r) in ret.iter_mut().enumerate() {
            *r += b.reward[i] as f64;
            if b.done(i) {
                count += 1;
                r_sum += *r;
                s_sum += b.metrics[i].succ as f64;
                spl_sum += b.metrics[i].spl as f64;
                *r = 0.0;
            }
        }
    }
    let c = count as f64;
    Ok(RandomResult {
        episodes: count,
        return_mean: r_sum / c,
        success_rate: s_sum / c,
        spl: spl_sum / c,
    })
}

#[cfg(test)]
mod tests {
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
