//! The trainer: env, team net, optimizer and rollout state; collects rollouts through any
//! `VecEnv` and runs the paper's PPO update (the loss is in [`crate::loss`]); saves and
//! resumes runs.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use crona_sim::env::VecEnv;
use tch::nn::OptimizerConfig;
use tch::{Device, Kind, Tensor, nn};

use crate::actor::{ActionChoice, Actor, ActorStep, AgentStep, agent_kinds};
use crate::checkpoint::RunState;
use crate::config::TrainConfig;
use crate::loss::{self, Losses};
use crate::model::TeamNet;
use crate::rollout::{RolloutTensors, StepRecord};
use crate::run::UpdateStats;

struct Forward {
    agents: Vec<AgentStep>,
    state: Tensor,
    value: Tensor,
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
    /// Seconds spent choosing actions (the policy's forward, the value, the actions back on the
    /// host) since [`Trainer::take_acting_s`] was last called.
    acting_s: f64,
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
            &net,
            n,
            agents,
            spec.horizon as f64,
            ppo.rollout_steps,
            device,
        );
        Ok(Trainer {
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
            acting_s: 0.0,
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

    /// The policy and value on the current observation; writes its token into the caches.
    fn forward_policy(&mut self) -> Result<Forward> {
        let _guard = tch::no_grad_guard();
        let ActorStep {
            agents,
            zhs,
            beliefs,
        } = self.actor.forward(&self.net, ActionChoice::Sample);
        let state = self
            .actor
            .obs()
            .state_features(self.config.model.position_scale)?;
        let value = self.net.value(&zhs, &beliefs, &state);
        Ok(Forward {
            agents,
            state,
            value,
        })
    }

    /// The value of the current observation without taking a step (the GAE bootstrap).
    fn bootstrap_value(&mut self) -> Result<Tensor> {
        let saved = self.actor.save_state();
        let f = self.forward_policy()?;
        self.actor.restore_state(saved);
        Ok(f.value)
    }

    /// One env step with the current policy; returns the record and the env time.
    fn act(&mut self) -> Result<(StepRecord, f64)> {
        let (goal_label, cat_label, label_valid) = self.actor.obs().belief_labels(
            self.config.model.position_scale,
            self.n,
            self.agents,
        )?;
        let acting = Instant::now();
        let Forward {
            agents,
            state,
            value,
        } = self.forward_policy()?;
        let acts = self.actor.take_actions(&agents)?;
        self.acting_s += acting.elapsed().as_secs_f64();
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
            ep: self.actor.episode_ids(),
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

    /// The seconds spent choosing actions since the last call (and restarts the count).
    pub fn take_acting_s(&mut self) -> f64 {
        std::mem::take(&mut self.acting_s)
    }

    /// Losses on envs `idx` of the rollout with the current weights.
    pub fn losses(&self, ro: &RolloutTensors, idx: &Tensor) -> Losses {
        loss::losses(&self.net, &self.config, ro, idx)
    }

    /// PPO epochs × mini-batches (mini-batches split the envs).
    pub fn ppo_update(&mut self, ro: &RolloutTensors) -> Result<[f64; 6]> {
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
    pub fn collect_rollout(&mut self) -> Result<(RolloutTensors, f64)> {
        if !self.actor.has_observation() {
            let s = self.seed;
            self.reset(s)?;
        }
        self.actor.start_chunk(&self.net);
        let (prefix, prefix_ep) = self.actor.history_prefix();
        let mut recs = Vec::with_capacity(self.config.ppo.rollout_steps);
        let mut env_s = 0.0;
        for _ in 0..self.config.ppo.rollout_steps {
            let (rec, s) = self.act()?;
            env_s += s;
            recs.push(rec);
        }
        let last = self.bootstrap_value()?;
        let ro = RolloutTensors::new(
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
    pub fn ppo_update_once(&mut self, ro: &RolloutTensors) -> Result<()> {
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
