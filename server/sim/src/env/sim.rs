//! The in-process vectorized env: N envs × A agents stepped in parallel with rayon, writing
//! straight into the batch's buffers (no allocation per step in steady state). Building it is
//! `build.rs`, one env's state `slot.rs`, one pass `parallel.rs`, how a pass is split
//! `schedule.rs`.

use std::sync::Arc;

use crona_lang::Targets;

use crate::scene::benchmark::benchmark_scene;
use crate::sensors::SensorSet;
use crate::sensors::audio::AudioWorld;
use crate::task::runner::{AgentPose, NUM_ACTIONS};
use crate::task::{EpisodeRunner, EpisodeSet, ResolvedEpisode, RewardConfig, benchmark_episodes};
use crate::world::World;
use crate::world::benchmark_world;

use super::build::{self, config_error};
use super::checks::{check_actions, check_buffers, check_hold};
use super::config::{EnvConfig, EpisodeOrder};
use super::error::EnvError;
use super::observe;
use super::parallel::{self, Outputs, Pass, Rows};
use super::schedule::Schedule;
use super::slot::{ResetContext, Slot};
use super::tensor::ObservationsMut;
use super::{Batch, EnvSpec, VecEnv};

/// The in-process [`VecEnv`].
pub struct SimVecEnv {
    spec: EnvSpec,
    world: Arc<World>,
    episodes: Arc<Vec<ResolvedEpisode>>,
    agents: Vec<SensorSet>,
    targets: Targets,
    slots: Vec<Slot>,
    batch: Batch,
    outputs: Outputs,
    pool: Option<rayon::ThreadPool>,
    /// `threads: Some(1)`: every pass runs on the calling thread, unsplit.
    single_threaded: bool,
    order: EpisodeOrder,
    /// Envs of the whole vectorized env this one is a shard of.
    total_envs: usize,
    started: bool,
    /// A pass wrote its tensors to the caller's buffers since the batch's own were last
    /// written: the batch's instruction rows may be behind (see `pass`).
    tensors_elsewhere: bool,
    schedule: Schedule,
}

impl SimVecEnv {
    /// Builds the envs of a benchmark scene with its frozen episodes.
    pub fn new(config: &EnvConfig) -> Result<SimVecEnv, EnvError> {
        let bench = benchmark_scene(&config.scene)?;
        let world = benchmark_world(bench.name)?;
        let episodes = benchmark_episodes(bench.name)?;
        SimVecEnv::with_world(config, world, &episodes, bench.horizon)
    }

    /// Builds envs over any world and episode set (`default_horizon` when the config has none).
    pub fn with_world(
        config: &EnvConfig,
        world: Arc<World>,
        episodes: &EpisodeSet,
        default_horizon: u32,
    ) -> Result<SimVecEnv, EnvError> {
        let total_envs = build::check_config(config)?;
        let split_episodes = build::split_episodes(config, &world, episodes)?;
        let horizon = config.horizon.unwrap_or(default_horizon);
        if horizon == 0 {
            return Err(config_error("horizon", "must be > 0".into()));
        }
        let targets = build::team_targets(config, &world)?;
        let scene = world.scene();
        let reward = config.reward.unwrap_or_else(|| {
            RewardConfig::paper_default(scene.name(), scene.file().targets.len())
        });
        let (n, num_agents) = (config.num_envs, config.agents.len());
        let observations = observe::observation_specs(n, &config.agents, &config.depth);
        let state = if config.state {
            observe::state_specs(n, num_agents)
        } else {
            Vec::new()
        };
        let outputs = build::outputs(config, &world, &split_episodes, &observations, &state)?;
        let batch = build::new_batch(&observations, &state, n, num_agents);
        let spec = EnvSpec {
            scene: scene.name().to_string(),
            scene_hash: scene.content_hash().to_string(),
            num_envs: n,
            num_agents,
            agent_sensors: config.agents.clone(),
            num_actions: NUM_ACTIONS,
            horizon,
            split: config.split,
            episodes: split_episodes.len(),
            max_targets: split_episodes
                .iter()
                .map(|e| e.targets.len())
                .max()
                .unwrap_or(1),
            reward,
            observations,
            state,
        };
        let slots = build::new_slots(config, &world, reward, horizon);
        let pool = build::thread_pool(config.threads)?;
        Ok(SimVecEnv {
            spec,
            world,
            episodes: Arc::new(split_episodes),
            agents: config.agents.clone(),
            targets,
            slots,
            batch,
            outputs,
            pool,
            single_threaded: config.threads == Some(1),
            order: config.order,
            total_envs,
            started: false,
            tensors_elsewhere: false,
            schedule: Schedule::default(),
        })
    }

    /// The world the envs run in.
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// The acoustics the envs hear (`None` when no agent hears).
    pub fn audio(&self) -> Option<&Arc<AudioWorld>> {
        self.outputs.audio.as_ref()
    }

    /// Current poses of env `i`'s agents.
    pub fn poses(&self, i: usize) -> &[AgentPose] {
        self.slots[i].runner.poses()
    }

    /// Last poses of the episode env `i` finished on the latest step (valid where that
    /// step's batch says done).
    pub fn final_poses(&self, i: usize) -> &[AgentPose] {
        &self.slots[i].final_poses[..self.spec.num_agents]
    }

    /// Id of the episode env `i` is playing.
    pub fn episode_id(&self, i: usize) -> u32 {
        self.slots[i].episode_id
    }

    /// The episode runner of env `i` (read-only: targets, found flags, time).
    pub fn runner(&self, i: usize) -> &EpisodeRunner {
        &self.slots[i].runner
    }

    fn run<R: Send>(&mut self, f: impl FnOnce(&mut Self) -> R + Send) -> R {
        match self.pool.take() {
            Some(pool) => {
                let out = pool.install(|| f(self));
                self.pool = Some(pool);
                out
            }
            None => f(self),
        }
    }

    /// Resets like [`VecEnv::reset`], writing the tensors into `out` instead of the batch
    /// (see [`SimVecEnv::step_into`]).
    pub fn reset_into(
        &mut self,
        seed: Option<u64>,
        out: ObservationsMut<'_>,
    ) -> Result<&Batch, EnvError> {
        self.checked_reset(seed, Some(out))
    }

    /// Steps like [`VecEnv::step`] (or, with `hold`, [`VecEnv::step_holding`]), writing the
    /// observation, final-observation and state tensors into the caller's buffers `out`
    /// instead of the batch's own: a caller that keeps its own arrays (numpy, say) saves a copy
    /// per step. The returned batch holds the rest (rewards, flags, metrics, episode ids,
    /// instruction texts); its own tensors keep their earlier contents. Every element of
    /// `out`'s observations and state is written (a held env's keep what they hold); of its
    /// final observations, the rows of envs whose episode ended.
    pub fn step_into(
        &mut self,
        actions: &[u8],
        hold: Option<&[bool]>,
        out: ObservationsMut<'_>,
    ) -> Result<&Batch, EnvError> {
        self.checked_step(actions, hold, Some(out))
    }

    /// Every reset: the buffers checked before anything moves, then one pass.
    fn checked_reset(
        &mut self,
        seed: Option<u64>,
        out: Option<ObservationsMut<'_>>,
    ) -> Result<&Batch, EnvError> {
        if let Some(out) = &out {
            check_buffers(out, &self.spec)?;
        }
        // The first reset starts every env's stream from the configured seed (set at
        // construction); later resets continue the streams unless reseeded.
        self.run(|env| env.pass(Pass::Reset(seed), out));
        self.started = true;
        Ok(&self.batch)
    }

    /// Every step: actions, hold flags and buffers checked before anything moves, then one
    /// pass.
    fn checked_step(
        &mut self,
        actions: &[u8],
        hold: Option<&[bool]>,
        out: Option<ObservationsMut<'_>>,
    ) -> Result<&Batch, EnvError> {
        if !self.started {
            return Err(EnvError::NotReset);
        }
        check_actions(actions, &self.spec)?;
        if let Some(hold) = hold {
            check_hold(hold, &self.spec)?;
        }
        if let Some(out) = &out {
            check_buffers(out, &self.spec)?;
        }
        self.run(|env| env.pass(Pass::Step { actions, hold }, out));
        Ok(&self.batch)
    }

    fn pass(&mut self, pass: Pass<'_>, buffers: Option<ObservationsMut<'_>>) {
        let ctx = ResetContext {
            episodes: &self.episodes,
            agents: &self.agents,
            targets: &self.targets,
            order: self.order,
            num_envs: self.total_envs,
            world: &self.world,
            audio: self.outputs.audio.as_deref(),
        };
        let threads = if self.single_threaded {
            1
        } else {
            rayon::current_num_threads().max(1)
        };
        let n = self.slots.len();
        let plan = self.schedule.plan(n, threads);
        // Instruction rows change only at reset, so the batch's own are written only then;
        // other buffers get them on every step, and so does the batch on its first pass
        // after passes that wrote elsewhere.
        let elsewhere = buffers.is_some();
        let every_step = elsewhere || self.tensors_elsewhere;
        self.tensors_elsewhere = elsewhere;
        let rows = Rows::new(&mut self.batch, buffers, &self.spec, every_step);
        let spent = std::sync::atomic::AtomicU64::new(0);
        let start = std::time::Instant::now();
        parallel::run(
            pass,
            &mut self.slots,
            0,
            rows,
            &self.outputs,
            &ctx,
            plan.leaf,
            &spent,
        );
        let wall = start.elapsed().as_nanos() as f64;
        self.schedule
            .record(plan, n, threads, wall, spent.into_inner() as f64);
    }
}

impl VecEnv for SimVecEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&Batch, EnvError> {
        self.checked_reset(seed, None)
    }

    fn step(&mut self, actions: &[u8]) -> Result<&Batch, EnvError> {
        self.checked_step(actions, None, None)
    }

    fn step_holding(&mut self, actions: &[u8], hold: &[bool]) -> Result<&Batch, EnvError> {
        self.checked_step(actions, Some(hold), None)
    }
}
