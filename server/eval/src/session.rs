//! Enforcing the protocol on a running env and recording every episode once.
//!
//! Env i of an evaluation with N envs plays the plan's episodes i, i + N, i + 2N, … (the sim's
//! sequential order). The tracker knows which episode each env's k-th episode is, records the
//! first play of every episode, ignores the replays that envs start once their share is done,
//! and is complete when every episode is recorded.

use crona_sim::sensors::SensorSet;
use crona_sim::task::EpisodeMetrics;
use crona_sim::{Batch, EnvError, EnvSpec, SimVecEnv, VecEnv};

use crate::record::{EpisodeRecord, EvalRecord, PolicyMode};
use crate::test_set::{self, EvalError, EvalPlan, PROTOCOL_VERSION};

/// How far an evaluation is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// Episodes recorded.
    pub done: usize,
    /// Episodes in the plan.
    pub total: usize,
}

impl Progress {
    pub fn complete(&self) -> bool {
        self.done == self.total
    }
}

/// The bookkeeping of one evaluation over an env that plays the plan (any backend): what may
/// be asked of it, and which episode each finished one was.
#[derive(Clone, Debug)]
pub struct EvalTracker {
    plan: EvalPlan,
    agent_sensors: Vec<String>,
    num_envs: usize,
    /// Per env: episodes it has finished.
    plays: Vec<usize>,
    records: Vec<Option<EpisodeMetrics>>,
    done: usize,
    started: bool,
}

impl EvalTracker {
    /// Tracks an evaluation of `plan` on an env with `spec` (which must play the plan's scene,
    /// on its val split, with at most one env per episode).
    pub fn new(plan: EvalPlan, spec: &EnvSpec) -> Result<EvalTracker, EvalError> {
        if spec.scene != plan.scene || spec.scene_hash != plan.scene_hash {
            return Err(EvalError::Invalid {
                field: "scene",
                problem: format!(
                    "the env plays {} ({}), the plan is for {} ({})",
                    spec.scene, spec.scene_hash, plan.scene, plan.scene_hash
                ),
            });
        }
        if spec.num_envs == 0 || spec.num_envs > plan.episodes() {
            return Err(EvalError::Invalid {
                field: "num_envs",
                problem: format!(
                    "{} envs for {} episodes; allowed: 1..={}",
                    spec.num_envs,
                    plan.episodes(),
                    plan.episodes()
                ),
            });
        }
        Ok(EvalTracker {
            agent_sensors: spec.agent_sensors.iter().map(|s| s.to_string()).collect(),
            num_envs: spec.num_envs,
            plays: vec![0; spec.num_envs],
            records: vec![None; plan.episodes()],
            done: 0,
            started: false,
            plan,
        })
    }

    pub fn plan(&self) -> &EvalPlan {
        &self.plan
    }

    pub fn progress(&self) -> Progress {
        Progress {
            done: self.done,
            total: self.plan.episodes(),
        }
    }

    /// Refuses what an evaluation may not do before a reset: reseed, or start over (which
    /// would skip the episodes in play).
    pub fn check_reset(&self, seed: Option<u64>) -> Result<(), EvalError> {
        if seed.is_some() {
            return Err(EvalError::Forbidden(
                "evaluations cannot be reseeded: every episode plays with its own fixed seed; reset without a seed"
                    .into(),
            ));
        }
        if self.started {
            return Err(EvalError::Forbidden(
                "an evaluation is reset once: resetting again would skip the episodes in play; step until it is complete"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Refuses a step once every episode is recorded.
    pub fn check_step(&self) -> Result<(), EvalError> {
        if !self.started {
            return Err(EvalError::Env(EnvError::NotReset));
        }
        if self.progress().complete() {
            return Err(EvalError::Forbidden(format!(
                "the evaluation is complete ({} episodes recorded); close the session",
                self.done
            )));
        }
        Ok(())
    }

    /// Notes the reply of the first reset.
    pub fn on_reset(&mut self) {
        self.started = true;
    }

    /// Records the episodes that ended in this step's batch (first plays only). An episode id
    /// other than the plan's means the env does not play the plan: an error, never a silent
    /// wrong record.
    pub fn on_step(&mut self, batch: &Batch) -> Result<(), EvalError> {
        for env in 0..self.num_envs {
            if !batch.done(env) {
                continue;
            }
            let index = env + self.plays[env] * self.num_envs;
            self.plays[env] += 1;
            if index >= self.records.len() {
                continue; // a replay after this env's share
            }
            let expected = self.plan.episode_ids[index];
            let got = batch.final_episode_id[env];
            if got != expected {
                return Err(EvalError::Invalid {
                    field: "episode_id",
                    problem: format!(
                        "env {env} finished episode {got}, the plan's episode there is {expected}: the env does not play the evaluation's fixed order"
                    ),
                });
            }
            if self.records[index].replace(batch.metrics[env]).is_none() {
                self.done += 1;
            }
        }
        Ok(())
    }

    /// The record, once every episode is in.
    pub fn record(&self, policy_mode: PolicyMode) -> Option<EvalRecord> {
        let episodes = self
            .records
            .iter()
            .zip(&self.plan.episode_ids)
            .map(|(m, &id)| {
                m.map(|metrics| EpisodeRecord {
                    episode_id: id,
                    metrics,
                })
            })
            .collect::<Option<Vec<_>>>()?;
        Some(EvalRecord {
            protocol_version: PROTOCOL_VERSION,
            scene: self.plan.scene.clone(),
            scene_hash: self.plan.scene_hash.clone(),
            episode_set: self.plan.episode_set.clone(),
            agent_sensors: self.agent_sensors.clone(),
            policy_mode,
            episodes,
        })
    }
}

/// A `VecEnv` that is an evaluation: it plays the plan exactly once per episode, refuses
/// reseeding, a second reset and stepping past the end, and records every episode.
pub struct EvalEnv<E: VecEnv> {
    env: E,
    tracker: EvalTracker,
}

impl EvalEnv<SimVecEnv> {
    /// An in-process evaluation of benchmark `scene` by a team, on `num_envs` envs (clamped to
    /// the number of episodes).
    pub fn open(
        scene: &str,
        agents: Vec<SensorSet>,
        num_envs: usize,
    ) -> Result<EvalEnv<SimVecEnv>, EvalError> {
        let plan = EvalPlan::for_scene(scene)?;
        let n = num_envs.clamp(1, plan.episodes().max(1));
        let config = test_set::env_config(scene, agents, n);
        test_set::check_config(&config, &plan)?;
        EvalEnv::wrap(SimVecEnv::new(&config)?, plan)
    }
}

impl<E: VecEnv> EvalEnv<E> {
    /// Wraps an env that plays `plan` in the sequential order on its val split.
    pub fn wrap(env: E, plan: EvalPlan) -> Result<EvalEnv<E>, EvalError> {
        let tracker = EvalTracker::new(plan, env.spec())?;
        Ok(EvalEnv { env, tracker })
    }

    pub fn tracker(&self) -> &EvalTracker {
        &self.tracker
    }

    pub fn progress(&self) -> Progress {
        self.tracker.progress()
    }

    pub fn record(&self, policy_mode: PolicyMode) -> Option<EvalRecord> {
        self.tracker.record(policy_mode)
    }

    pub fn into_inner(self) -> E {
        self.env
    }
}

impl<E: VecEnv> VecEnv for EvalEnv<E> {
    fn spec(&self) -> &EnvSpec {
        self.env.spec()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&Batch, EnvError> {
        self.tracker.check_reset(seed)?;
        let batch = self.env.reset(None)?;
        self.tracker.on_reset();
        Ok(batch)
    }

    fn step(&mut self, actions: &[u8]) -> Result<&Batch, EnvError> {
        self.tracker.check_step()?;
        let batch = self.env.step(actions)?;
        self.tracker.on_step(batch)?;
        Ok(batch)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use crona_sim::sensors::TeamPreset;

    use super::*;

    /// A deterministic policy that depends only on what each agent sees: an episode then plays
    /// the same whichever env plays it.
    fn act_on_observations(batch: &Batch, spec: &EnvSpec, actions: &mut [u8]) {
        let a = spec.num_agents;
        for (env, chunk) in actions.chunks_mut(a).enumerate() {
            for (agent, action) in chunk.iter_mut().enumerate() {
                let mut h = blake3::Hasher::new();
                for t in &batch.observations {
                    let row = t.spec.per_env() * t.spec.dtype.size();
                    h.update(&t.as_bytes()[env * row..(env + 1) * row]);
                }
                h.update(&[agent as u8]);
                // Mostly forward and turns, STOP rarely, so episodes run a while.
                *action = match h.finalize().as_bytes()[0] % 16 {
                    0 => 0,
                    1..=9 => 1,
                    10..=12 => 2,
                    _ => 3,
                };
            }
        }
    }

    fn evaluate(num_envs: usize) -> (EvalRecord, usize) {
        let mut env = EvalEnv::open("studio", TeamPreset::Vla.agents(), num_envs).unwrap();
        let spec = env.spec().clone();
        let mut actions = vec![0u8; spec.num_envs * spec.num_agents];
        let mut batch = env.reset(None).unwrap().clone();
        let mut steps = 0;
        while !env.progress().complete() {
            act_on_observations(&batch, &spec, &mut actions);
            batch = env.step(&actions).unwrap().clone();
            steps += 1;
        }
        (env.record(PolicyMode::Deterministic).unwrap(), steps)
    }

    #[test]
    fn every_episode_once_in_order_whatever_the_number_of_envs() {
        let plan = EvalPlan::for_scene("studio").unwrap();
        let (one, steps_one) = evaluate(1);
        let (seven, steps_seven) = evaluate(7);
        let ids: Vec<u32> = one.episodes.iter().map(|e| e.episode_id).collect();
        assert_eq!(ids, plan.episode_ids);
        assert_eq!(one, seven, "the record depends on how many envs played it");
        assert!(steps_seven < steps_one);
        let total: f32 = one.episodes.iter().map(|e| e.metrics.steps).sum();
        assert_eq!(
            steps_one as f32, total,
            "one env plays the episodes back to back"
        );
        assert!(one.episodes.iter().any(|e| e.metrics.steps > 1.0));
    }

    #[test]
    fn refuses_reseed_second_reset_and_steps_past_the_end() {
        let mut env = EvalEnv::open("studio", TeamPreset::Vla.agents(), 73).unwrap();
        let n = env.spec().num_envs * env.spec().num_agents;
        assert!(matches!(env.step(&vec![0; n]), Err(EnvError::NotReset)));
        assert!(matches!(env.reset(Some(1)), Err(EnvError::Forbidden(_))));
        env.reset(None).unwrap();
        assert!(matches!(env.reset(None), Err(EnvError::Forbidden(_))));
        // All agents STOP: every episode ends on the first step.
        env.step(&vec![0; n]).unwrap();
        assert!(env.progress().complete());
        let Err(EnvError::Forbidden(why)) = env.step(&vec![0; n]) else {
            panic!("a step after the end must be refused")
        };
        assert!(why.contains("complete"), "{why}");
        assert!(env.spec().state.is_empty());
    }

    #[test]
    fn config_checks_name_what_is_forbidden() {
        let plan = EvalPlan::for_scene("studio").unwrap();
        let good = test_set::env_config("studio", TeamPreset::Vla.agents(), 4);
        test_set::check_config(&good, &plan).unwrap();
        type Change = fn(&mut crona_sim::EnvConfig);
        let cases: [(&str, Change); 6] = [
            ("val split", |c| c.split = crona_sim::task::Split::Train),
            ("fixed order", |c| {
                c.order = crona_sim::env::EpisodeOrder::Random
            }),
            ("seed", |c| c.seed = 5),
            ("state group", |c| c.state = true),
            ("horizon", |c| c.horizon = Some(10)),
            ("sharded", |c| c.first_env = 2),
        ];
        for (what, change) in cases {
            let mut c = good.clone();
            change(&mut c);
            let Err(EvalError::Forbidden(why)) = test_set::check_config(&c, &plan) else {
                panic!("{what} must be forbidden")
            };
            assert!(why.contains(what), "{what}: {why}");
        }
        let mut c = good.clone();
        c.num_envs = plan.episodes() + 1;
        assert!(matches!(
            test_set::check_config(&c, &plan),
            Err(EvalError::Invalid {
                field: "num_envs",
                ..
            })
        ));
    }
}
