//! The acting side of a team: observation processing, episode starts, EMA beliefs, the
//! per-agent history cache and the choice of actions. Training's rollout and an evaluation act
//! through the same [`Actor`].

use anyhow::Result;
use crona_sim::env::{Batch, EnvSpec};
use crona_sim::sensors::Sensor;
use tch::{Device, Kind, Tensor};

use crate::model::{self, AgentKind, AgentObs, KeysValues, NUM_ACTIONS, TeamNet};
use crate::obs::StepObs;

/// One agent's per-step rollout record.
pub(crate) struct AgentStep {
    pub(crate) depth: Option<Tensor>,
    pub(crate) audio: Option<Tensor>,
    pub(crate) instruction: Option<Tensor>,
    pub(crate) pose: Tensor,
    pub(crate) prev_action: Tensor,
    pub(crate) t: Tensor,
    pub(crate) belief: Option<Tensor>,
    pub(crate) action: Tensor,
    pub(crate) logp: Tensor,
}

/// Per-agent history cache, `[N, capacity, ·]`: the step-encoded tokens, and the keys and
/// values each attention of the history transformer reads of them — the encoder's and the
/// decoder's self-attention of the tokens, the decoder's cross-attention of the encoder's
/// outputs. A step projects only its own token; the rest is read back.
struct HistoryCache {
    tokens: Tensor,
    encoder_self: KeysValues,
    decoder_self: KeysValues,
    decoder_memory: KeysValues,
}

impl HistoryCache {
    fn new(net: &model::AgentNet, n: i64, cap: i64, e: i64, device: Device) -> HistoryCache {
        let kv = |width: i64| KeysValues {
            keys: Tensor::zeros([n, cap, width], (Kind::Float, device)),
            values: Tensor::zeros([n, cap, width], (Kind::Float, device)),
        };
        HistoryCache {
            tokens: Tensor::zeros([n, cap, e], (Kind::Float, device)),
            encoder_self: kv(net.encoder.self_attn.inner()),
            decoder_self: kv(net.decoder.self_attn.inner()),
            decoder_memory: kv(net.decoder.multihead_attn.inner()),
        }
    }

    /// Projects `tokens [N, L, E]` (step encoding added) and their encoder outputs `[N, L, E]`
    /// into the cache at positions `at..`.
    fn write(&self, net: &model::AgentNet, at: i64, tokens: &Tensor, encoded: &Tensor) {
        self.encoder_self
            .write(at, &net.encoder.self_attn.keys_values(tokens));
        self.decoder_self
            .write(at, &net.decoder.self_attn.keys_values(tokens));
        self.decoder_memory
            .write(at, &net.decoder.multihead_attn.keys_values(encoded));
    }
}

/// Team agent kinds from the env spec.
pub fn agent_kinds(spec: &EnvSpec) -> Vec<AgentKind> {
    spec.agent_sensors
        .iter()
        .map(|&s| AgentKind::of(s))
        .collect()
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
    caches: Vec<HistoryCache>,
    cache_ep: Tensor,
    cache_len: i64,
}

/// What one forward pass of the actor produced (per agent; no value).
pub(crate) struct ActorStep {
    pub(crate) agents: Vec<AgentStep>,
    pub(crate) zhs: Vec<Tensor>,
    pub(crate) beliefs: Vec<Option<Tensor>>,
}

/// What [`Actor::save_state`] keeps: the per-env episode state a look-ahead pass changes.
pub(crate) struct ActorState {
    beliefs: Vec<Option<Tensor>>,
    ep_counter: Tensor,
    start_pose: Tensor,
    cache_len: i64,
}

impl Actor {
    /// An actor of `net` for `n` envs of `agents` agents whose history cache holds `chunk`
    /// steps beyond the model's window (training: the rollout length).
    pub fn new(
        net: &TeamNet,
        n: usize,
        agents: usize,
        horizon: f64,
        chunk: usize,
        device: Device,
    ) -> Actor {
        let model = &net.config;
        let e = model.d_model;
        let cap = model.cache_len + chunk as i64 + 1;
        let caches = (0..agents)
            .map(|a| HistoryCache::new(net.agent(a), n as i64, cap, e, device))
            .collect();
        Actor {
            device,
            n,
            agents,
            horizon,
            window: model.cache_len,
            obs: StepObs::empty(),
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

    /// Whether it has seen a batch yet.
    pub(crate) fn has_observation(&self) -> bool {
        !self.obs.is_empty()
    }

    /// The current observation as tensors.
    pub(crate) fn obs(&self) -> &StepObs {
        &self.obs
    }

    /// The history a chunk starts from (after [`Actor::start_chunk`]): per agent the cached
    /// tokens `[N, P, E]`, and their episode ids `[N, P]`.
    pub(crate) fn history_prefix(&self) -> (Vec<Tensor>, Tensor) {
        let p = self.cache_len;
        let prefix = self
            .caches
            .iter()
            .map(|c| c.tokens.narrow(1, 0, p).copy())
            .collect();
        (prefix, self.cache_ep.narrow(1, 0, p).copy())
    }

    /// The per-env episode state, to look one step ahead and come back
    /// ([`Actor::restore_state`]; the tokens that pass writes are overwritten by the next).
    pub(crate) fn save_state(&self) -> ActorState {
        ActorState {
            beliefs: self
                .beliefs
                .iter()
                .map(|b| b.as_ref().map(|t| t.shallow_clone()))
                .collect(),
            ep_counter: self.ep_counter.copy(),
            start_pose: self.start_pose.copy(),
            cache_len: self.cache_len,
        }
    }

    pub(crate) fn restore_state(&mut self, state: ActorState) {
        self.beliefs = state.beliefs;
        self.ep_counter = state.ep_counter;
        self.start_pose = state.start_pose;
        self.cache_len = state.cache_len;
    }

    /// The episode id of every env's current step `[N]`.
    pub(crate) fn episode_ids(&self) -> Tensor {
        self.ep_counter.copy()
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
    /// tokens are the prefix, and recomputes the prefix's encoder outputs, keys and values with
    /// the current weights.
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
                for (a, c) in self.caches.iter().enumerate() {
                    let net = net.agent(a);
                    let tok = c.tokens.narrow(1, 0, keep);
                    let enc = net.encoder.forward(&tok, &tok, &mask);
                    c.write(net, 0, &tok, &enc);
                }
            });
        }
    }

    /// The policy on the current observation: every agent's action (chosen by `choice`), its
    /// log-probability and inputs, its history embedding and belief; writes the step's token
    /// into the caches.
    pub(crate) fn forward(&mut self, net: &TeamNet, choice: ActionChoice) -> ActorStep {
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
            // The step's token and its keys and values go into the cache; attention reads the
            // history's back.
            let c = &self.caches[a];
            c.tokens.narrow(1, q, 1).copy_(&x);
            c.encoder_self
                .write(q, &net.encoder.self_attn.keys_values(&x));
            c.decoder_self
                .write(q, &net.decoder.self_attn.keys_values(&x));
            let enc_q = net
                .encoder
                .forward_projected(&x, &c.encoder_self.prefix(q + 1), &mask);
            c.decoder_memory
                .write(q, &net.decoder.multihead_attn.keys_values(&enc_q));
            let zh = net
                .decoder
                .forward_projected(
                    &x,
                    &c.decoder_self.prefix(q + 1),
                    &c.decoder_memory.prefix(q + 1),
                    &mask,
                )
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
    pub(crate) fn take_actions(&mut self, agents: &[AgentStep]) -> Result<Vec<u8>> {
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
