//! The in-process vectorized env: N envs × A agents stepped in parallel with rayon, writing
//! straight into the batch's buffers (no allocation per step in steady state).

use std::sync::Arc;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crona_lang::{Embedding, EmbeddingTable, Modality, Targets};

use crate::rng::{env_rng, episode_start_rng};
use crate::scene::benchmark::{benchmark_scene, benchmark_world};
use crate::sensors::audio::{AudioWorld, Listener, MAX_IR_CACHE_MB, audio_world};
use crate::sensors::depth::{depth_cache, rgb_cache};
use crate::sensors::{Sensor, SensorSet};
use crate::task::runner::{AgentPose, MAX_AGENTS, NUM_ACTIONS};
use crate::task::{
    EpisodeMetrics, EpisodeRunner, EpisodeSet, ResolvedEpisode, RewardConfig, benchmark_episodes,
};
use crate::world::World;

use super::config::{EnvConfig, EpisodeOrder, MAX_ENVS};
use super::error::EnvError;
use super::observe;
use super::parallel::{self, Layout, Out, Pass};
use super::tensor::{DType, ObservationsMut, Tensor, TensorMut};
use super::{Batch, EnvSpec, VecEnv};

/// One env's state beside its episode runner.
pub(super) struct Slot {
    pub(super) runner: EpisodeRunner,
    /// The env's global index (its position in the whole vectorized env, across shards).
    global: usize,
    rng: ChaCha8Rng,
    /// Next index into the split for sequential order.
    cursor: usize,
    pub(super) episode_id: u32,
    pub(super) instructions: [Option<&'static Embedding>; MAX_AGENTS],
    pub(super) texts: [Arc<str>; MAX_AGENTS],
    /// The finished episode's last poses (valid when it ended on the latest step).
    pub(super) final_poses: [AgentPose; MAX_AGENTS],
    /// Per agent: its ears (used by agents with the audio sensor).
    pub(super) listeners: Vec<Listener>,
}

impl Slot {
    /// Restarts the env's episode stream from base seed `seed`.
    pub(super) fn reseed(&mut self, seed: u64) {
        self.rng = env_rng(seed, self.global);
        self.cursor = self.global;
    }
}

/// The in-process [`VecEnv`].
pub struct SimVecEnv {
    spec: EnvSpec,
    world: Arc<World>,
    episodes: Arc<Vec<ResolvedEpisode>>,
    agents: Vec<SensorSet>,
    targets: Targets,
    slots: Vec<Slot>,
    batch: Batch,
    layout: Layout,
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
    /// Smoothed CPU time of one env's part of a pass, nanoseconds (see `pass`).
    ns_per_env: Option<f64>,
    /// Smoothed wall time of a whole pass, nanoseconds: run on the calling thread (`[0]`) and
    /// split over the pool (`[1]`); a pass splits only while that is measured faster.
    pass_ns: [Option<f64>; 2],
    /// Passes run (every RETRY_SPLIT-th tries the way not taken).
    passes: u64,
}

/// Envs per parallel task before a pass has been timed (see `pass`).
const MIN_ENVS_PER_TASK: usize = 128;
/// A pass tries the other way (split or not) every this many passes (see `pass`).
const RETRY_SPLIT: u64 = 64;
/// Work one parallel task should hold, nanoseconds (see `pass`).
const TASK_NS: f64 = 20_000.0;

fn config_error(field: &'static str, problem: String) -> EnvError {
    EnvError::Config { field, problem }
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
        if config.num_envs == 0 || config.num_envs > MAX_ENVS {
            return Err(config_error(
                "num_envs",
                format!("is {}, must be in 1..={MAX_ENVS}", config.num_envs),
            ));
        }
        let total_envs = config.total_envs.unwrap_or(config.num_envs);
        if config.first_env + config.num_envs > total_envs || total_envs > MAX_ENVS {
            return Err(config_error(
                "total_envs",
                format!(
                    "is {total_envs}, must be in first_env + num_envs ({})..={MAX_ENVS}",
                    config.first_env + config.num_envs
                ),
            ));
        }
        let num_agents = config.agents.len();
        if num_agents == 0 || num_agents > MAX_AGENTS {
            return Err(config_error(
                "agents",
                format!("has {num_agents} agents, must have 1..={MAX_AGENTS}"),
            ));
        }
        for (a, sensors) in config.agents.iter().enumerate() {
            if sensors.iter().next().is_none() {
                return Err(config_error("agents", format!("agent {a} has no sensor")));
            }
        }
        config.depth.validate()?;
        if config.audio.ir_cache_mb > MAX_IR_CACHE_MB {
            return Err(config_error(
                "audio.ir_cache_mb",
                format!(
                    "is {} MB, must be at most {MAX_IR_CACHE_MB} MB",
                    config.audio.ir_cache_mb
                ),
            ));
        }
        if episodes.file().scene_hash != world.scene().content_hash() {
            return Err(EnvError::Episodes(
                crate::task::EpisodeError::SceneVersion {
                    scene: episodes.file().scene.clone(),
                    file_hash: episodes.file().scene_hash.clone(),
                    scene_hash: format!(
                        "{} ({})",
                        world.scene().content_hash(),
                        world.scene().name()
                    ),
                },
            ));
        }
        let split_episodes: Vec<ResolvedEpisode> =
            episodes.split(config.split).into_iter().cloned().collect();
        if split_episodes.is_empty() {
            return Err(config_error(
                "split",
                format!("the episode set has no {} episodes", config.split.name()),
            ));
        }
        let starts = split_episodes
            .iter()
            .map(|e| e.starts.len())
            .min()
            .unwrap_or(0);
        if num_agents > starts {
            return Err(config_error(
                "agents",
                format!(
                    "{num_agents} agents, but the episodes have {starts} starts each; generate episodes with more agents"
                ),
            ));
        }
        let horizon = config.horizon.unwrap_or(default_horizon);
        if horizon == 0 {
            return Err(config_error("horizon", "must be > 0".into()));
        }
        let scene = world.scene();
        let names: Vec<&str> = scene.file().targets.iter().map(|c| c.name()).collect();
        let targets = Targets::parse(&names)?;
        // Every instruction the team can be given must be in the embedding table.
        for sensors in &config.agents {
            if sensors.has(Sensor::Instruction) {
                for instruction in crona_lang::enumerate(&targets, modality(*sensors)) {
                    EmbeddingTable::benchmark().lookup(&instruction.text)?;
                }
            }
        }
        let reward = config.reward.unwrap_or_else(|| {
            RewardConfig::paper_default(scene.name(), scene.file().targets.len())
        });
        let has = |s: Sensor| config.agents.iter().any(|a| a.has(s));
        let depth = has(Sensor::Depth).then(|| depth_cache(&world, &config.depth));
        let rgb = has(Sensor::Rgb).then(|| rgb_cache(&world, &config.depth));
        let audio = if config.agents.iter().any(|a| a.has_hearing()) {
            // Sources: every target object the split's episodes use.
            let objects = crate::task::episode::sounding_objects(&split_episodes, &world);
            Some(audio_world(&world, &objects, &config.audio)?)
        } else {
            None
        };
        let n = config.num_envs;
        let observations = observe::observation_specs(n, &config.agents, &config.depth);
        let mut carriers: [Option<Vec<usize>>; Sensor::ALL.len()] = std::array::from_fn(|_| None);
        let mut per_env = [0usize; Sensor::ALL.len()];
        for spec in &observations {
            if let Some(s) = Sensor::from_name(&spec.name) {
                carriers[s as usize] = spec.agents.clone();
                per_env[s as usize] = spec.per_env();
            }
        }
        let state = if config.state {
            observe::state_specs(n, num_agents)
        } else {
            Vec::new()
        };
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
            observations: observations.clone(),
            state: state.clone(),
        };
        let empty: Arc<str> = Arc::from("");
        let batch = Batch {
            observations: observations.iter().cloned().map(Tensor::zeros).collect(),
            final_observations: observations.into_iter().map(Tensor::zeros).collect(),
            reward: vec![0.0; n],
            terminated: vec![0; n],
            truncated: vec![0; n],
            collided: vec![0; n * num_agents],
            metrics: vec![EpisodeMetrics::default(); n],
            episode_id: vec![0; n],
            final_episode_id: vec![0; n],
            instruction_text: vec![empty.clone(); n * num_agents],
            state: state.into_iter().map(Tensor::zeros).collect(),
        };
        let layout = Layout {
            agents: num_agents,
            carriers,
            per_env,
            state_per_env: batch.state.iter().map(|t| t.spec.per_env()).collect(),
            depth,
            rgb,
            audio,
            hearing: config.agents.iter().map(|a| a.has_hearing()).collect(),
        };
        let slots = (0..n)
            .map(|i| Slot {
                runner: EpisodeRunner::new(world.clone(), reward, horizon, num_agents),
                global: config.first_env + i,
                rng: env_rng(config.seed, config.first_env + i),
                cursor: config.first_env + i,
                episode_id: 0,
                instructions: [None; MAX_AGENTS],
                texts: std::array::from_fn(|_| empty.clone()),
                final_poses: [AgentPose::default(); MAX_AGENTS],
                listeners: config.agents.iter().map(|_| Listener::default()).collect(),
            })
            .collect();
        let pool = match config.threads {
            None => None,
            Some(0) => {
                return Err(config_error(
                    "threads",
                    "must be > 0 (or unset for all cores)".into(),
                ));
            }
            // One thread: the calling one, with no pool to hand work to.
            Some(1) => None,
            Some(t) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(t)
                    .build()
                    .map_err(|e| config_error("threads", e.to_string()))?,
            ),
        };
        Ok(SimVecEnv {
            spec,
            world,
            episodes: Arc::new(split_episodes),
            agents: config.agents.clone(),
            targets,
            slots,
            batch,
            layout,
            pool,
            single_threaded: config.threads == Some(1),
            order: config.order,
            total_envs,
            started: false,
            tensors_elsewhere: false,
            ns_per_env: None,
            pass_ns: [None, None],
            passes: 0,
        })
    }

    /// The world the envs run in.
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    /// The acoustics the envs hear (`None` when no agent hears).
    pub fn audio(&self) -> Option<&Arc<AudioWorld>> {
        self.layout.audio.as_ref()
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

    /// Steps like [`VecEnv::step`], writing the observation, final-observation and state
    /// tensors into the caller's buffers `out` instead of the batch's own: a caller that
    /// keeps its own arrays (numpy, say) saves a copy per step. The returned batch holds
    /// the rest (rewards, flags, metrics, episode ids, instruction texts); its own tensors
    /// keep their earlier contents. Every element of `out`'s observations and state is
    /// written; of its final observations, the rows of envs whose episode ended.
    pub fn step_into(
        &mut self,
        actions: &[u8],
        out: ObservationsMut<'_>,
    ) -> Result<&Batch, EnvError> {
        self.checked_step(actions, None, Some(out))
    }

    /// Steps like [`VecEnv::step`], except that the envs with `hold[env]` set do not move:
    /// their episode, clock and audio streams stay where they are, their observation rows
    /// keep what they hold (the batch's own, or `out`'s when given), and their reward, flags
    /// and collisions read zero. Gymnasium's NEXT_STEP autoreset is this: one step after an
    /// episode ended, the env shows its next episode's first observation (made on the step
    /// the last one ended) while the others step. The action of a held env is checked and
    /// ignored.
    pub fn step_holding(
        &mut self,
        actions: &[u8],
        hold: &[bool],
        out: Option<ObservationsMut<'_>>,
    ) -> Result<&Batch, EnvError> {
        self.checked_step(actions, Some(hold), out)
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
            audio: self.layout.audio.as_deref(),
        };
        let threads = if self.single_threaded {
            1
        } else {
            rayon::current_num_threads().max(1)
        };
        let n = self.slots.len();
        // A step of one env with cached cameras costs well under a microsecond, while handing
        // work to another thread costs microseconds (measured with `crona bench env`: on 2
        // cores, 64 envs step 2.5× faster on the calling thread than split four ways); one
        // that computes its hearing costs a millisecond. So a task gets enough envs for
        // TASK_NS of work at the cost per env measured on earlier passes (until there is a
        // measurement, MIN_ENVS_PER_TASK), and at most a (2 × threads)th of the envs.
        let by_cost = match self.ns_per_env {
            Some(ns) => (TASK_NS / ns.max(1.0)).ceil() as usize,
            None => MIN_ENVS_PER_TASK,
        };
        let mut leaf = match threads {
            1 => n.max(1),
            _ => by_cost.max(n.div_ceil(threads * 2)).max(1),
        };
        // Handing work out also costs waking the pool's threads, which on a busy machine, or
        // from a thread outside the pool (a server's request workers), can cost more than the
        // split saves, and the woken threads then compete with whatever runs next (a server's
        // reply). So a pass splits only while split passes are measured faster than whole
        // ones (each way measured once first; then every RETRY_SPLIT passes one tries the
        // other way, and its time replaces that way's: costs change, e.g. hearing agents'
        // once their caches fill).
        let mut probe = false;
        if leaf < n {
            let split = match self.pass_ns {
                [None, _] => false,
                [Some(_), None] => true,
                [Some(whole), Some(split)] => {
                    probe = self.passes % RETRY_SPLIT == RETRY_SPLIT - 1;
                    (split < whole) != probe
                }
            };
            if !split {
                leaf = n;
            }
        }
        self.passes += 1;
        // Instruction rows change only at reset, so the batch's own are written only then;
        // other buffers get them on every step, and so does the batch on its first pass
        // after passes that wrote elsewhere.
        let elsewhere = buffers.is_some();
        let every_step = elsewhere || self.tensors_elsewhere;
        self.tensors_elsewhere = elsewhere;
        let out = Out::new(&mut self.batch, buffers, &self.spec, every_step);
        let spent = std::sync::atomic::AtomicU64::new(0);
        let start = std::time::Instant::now();
        parallel::run(
            pass,
            &mut self.slots,
            0,
            out,
            &self.layout,
            &ctx,
            leaf,
            &spent,
        );
        let wall = start.elapsed().as_nanos() as f64;
        if threads > 1 && n > 1 {
            // A pass the OS preempted for milliseconds moves the mean by at most 60 %.
            let way = &mut self.pass_ns[usize::from(leaf < n)];
            *way = Some(match *way {
                Some(old) if !probe => 0.8 * old + 0.2 * wall.min(4.0 * old),
                _ => wall,
            });
        }
        // Time per env: what the runs of envs took, summed over the tasks, without handing
        // them out (the wall time times the tasks side by side would count waking the pool's
        // threads as work: a pass split for no gain looked dear, so the next one split again,
        // for good, on a busy machine or when called from outside the pool, as a server's
        // workers do). Only the split depends on it; what the envs compute does not.
        let ns = spent.into_inner() as f64 / n.max(1) as f64;
        self.ns_per_env = Some(match self.ns_per_env {
            Some(old) => 0.8 * old + 0.2 * ns,
            None => ns,
        });
    }
}

/// What resetting a slot needs, shared across the parallel loop.
pub(super) struct ResetContext<'a> {
    episodes: &'a [ResolvedEpisode],
    agents: &'a [SensorSet],
    targets: &'a Targets,
    order: EpisodeOrder,
    /// Envs of the whole vectorized env (the sequential order's stride).
    num_envs: usize,
    world: &'a World,
    audio: Option<&'a AudioWorld>,
}

impl ResetContext<'_> {
    pub(super) fn reset(&self, slot: &mut Slot) {
        let index = match self.order {
            EpisodeOrder::Random => slot.rng.random_range(0..self.episodes.len()),
            EpisodeOrder::Sequential => {
                let i = slot.cursor % self.episodes.len();
                slot.cursor += self.num_envs;
                i
            }
        };
        let episode = &self.episodes[index];
        let n = self.agents.len();
        // Which of the episode's starts the agents take: all in order when the team has as many
        // agents as the episode has starts, else a seeded choice (the paper's Single-Agent
        // baseline starts at one of the collaborative episode's starts, chosen at random).
        // In the sequential (evaluation) order the choice follows from the episode's own seed,
        // so an episode starts the same whichever env plays it.
        let mut chosen: [(u32, u8); MAX_AGENTS] = [(0, 0); MAX_AGENTS];
        if n == episode.starts.len() {
            chosen[..n].copy_from_slice(&episode.starts);
        } else {
            let mut pool: [usize; 16] = std::array::from_fn(|i| i);
            let s = episode.starts.len().min(16);
            let mut fixed = match self.order {
                EpisodeOrder::Sequential => Some(episode_start_rng(episode.seed)),
                EpisodeOrder::Random => None,
            };
            for k in 0..n {
                let j = match fixed.as_mut() {
                    Some(rng) => rng.random_range(k..s),
                    None => slot.rng.random_range(k..s),
                };
                pool.swap(k, j);
                chosen[k] = episode.starts[pool[k]];
            }
        }
        slot.runner.reset(episode, &chosen[..n]);
        slot.episode_id = episode.id;
        if let Some(audio) = self.audio {
            let mut objects = [0usize; crate::task::runner::MAX_TARGETS];
            let count = episode.targets.len().min(objects.len());
            for (o, &t) in objects.iter_mut().zip(&episode.targets) {
                *o = self.world.target_objects()[t].object;
            }
            for (a, sensors) in self.agents.iter().enumerate() {
                if sensors.has_hearing() {
                    slot.listeners[a].reset(audio, &objects[..count], episode.seed);
                }
            }
        }
        for (a, sensors) in self.agents.iter().enumerate() {
            if sensors.has(Sensor::Instruction) {
                let instruction =
                    crona_lang::sample(self.targets, modality(*sensors), episode.seed, a);
                // Checked at construction: every instruction of the team is in the table.
                slot.instructions[a] = instruction.embedding().ok();
                slot.texts[a] = Arc::from(instruction.text.as_str());
            }
        }
    }
}

/// Checks an action batch against a spec: one action per (env, agent), each below
/// `num_actions`. Every backend runs it before touching any state.
pub fn check_actions(actions: &[u8], spec: &EnvSpec) -> Result<(), EnvError> {
    let a = spec.num_agents;
    let expected = spec.num_envs * a;
    if actions.len() != expected {
        return Err(EnvError::ActionCount {
            expected,
            got: actions.len(),
        });
    }
    if let Some(index) = actions.iter().position(|&v| v >= spec.num_actions) {
        return Err(EnvError::ActionOutOfRange {
            index,
            env: index / a,
            agent: index % a,
            value: actions[index],
        });
    }
    Ok(())
}

/// Checks a hold mask against a spec: one flag per env. Every backend runs it before
/// touching any state.
pub fn check_hold(hold: &[bool], spec: &EnvSpec) -> Result<(), EnvError> {
    if hold.len() != spec.num_envs {
        return Err(EnvError::Config {
            field: "hold",
            problem: format!(
                "{} flags, expected one per env ({})",
                hold.len(),
                spec.num_envs
            ),
        });
    }
    Ok(())
}

/// Checks caller-owned buffers against a spec: one per tensor, in spec order, each of the
/// tensor's dtype and length.
fn check_buffers(out: &ObservationsMut<'_>, spec: &EnvSpec) -> Result<(), EnvError> {
    let check = |group: &str,
                 buffers: &mut dyn ExactSizeIterator<Item = (DType, usize)>,
                 specs: &[super::TensorSpec]| {
        if buffers.len() != specs.len() {
            return Err(EnvError::Buffers(format!(
                "{group}: {} buffers, expected {} (one per tensor of the spec, in order)",
                buffers.len(),
                specs.len()
            )));
        }
        for ((dtype, len), t) in buffers.zip(specs) {
            if dtype != t.dtype || len != t.len() {
                return Err(EnvError::Buffers(format!(
                    "{group} `{}`: {len} {} elements, expected {} {} (shape {:?})",
                    t.name,
                    dtype.name(),
                    t.len(),
                    t.dtype.name(),
                    t.shape
                )));
            }
        }
        Ok(())
    };
    let of = |t: &TensorMut<'_>| (t.dtype(), t.len());
    check(
        "observations",
        &mut out.observations.iter().map(of),
        &spec.observations,
    )?;
    check(
        "final_observations",
        &mut out.final_observations.iter().map(of),
        &spec.observations,
    )?;
    check(
        "state",
        &mut out.state.iter().map(|s| (DType::F32, s.len())),
        &spec.state,
    )
}

/// The language modality of an agent: its instruction family follows its senses.
fn modality(sensors: SensorSet) -> Modality {
    match (sensors.has_hearing(), sensors.has_vision()) {
        (true, false) => Modality::Audio,
        (false, true) => Modality::Vision,
        // Both senses, or neither: every family.
        _ => Modality::AudioVision,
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
}
