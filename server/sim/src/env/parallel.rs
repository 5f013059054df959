//! One parallel pass per step: the envs and every output buffer are split in halves
//! recursively (`rayon::join`), and each leaf steps its envs, resets the finished ones and
//! writes all their rows. No allocation, one fork-join tree per step.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use crate::sensors::Sensor;
use crate::sensors::audio::AudioWorld;
use crate::sensors::depth::ImageCache;
use crate::task::EpisodeMetrics;

use super::observe::{self, Snapshot};
use super::slot::{ResetContext, Slot};
use super::tensor::{ObservationsMut, TensorData, TensorMut};
use super::{Batch, EnvSpec};

const SENSORS: usize = Sensor::ALL.len();
const STATE_KEYS: usize = 8;

/// What every pass writes, and from what (the same on every step): which agents carry which
/// sensor, row sizes, the camera caches and the soundscape.
pub struct Outputs {
    pub agents: usize,
    /// Per sensor (in [`Sensor::ALL`] order): the carrying agents, or `None` if no agent does.
    pub carriers: [Option<Vec<usize>>; SENSORS],
    /// Per sensor: elements per env.
    pub per_env: [usize; SENSORS],
    /// Per state key: elements per env (empty when the state group is off).
    pub state_per_env: Vec<usize>,
    pub depth: Option<Arc<ImageCache<f32>>>,
    pub rgb: Option<Arc<ImageCache<u8>>>,
    pub audio: Option<Arc<AudioWorld>>,
    /// Per agent: whether it hears (carries `audio` or `audio_wave`).
    pub hearing: Vec<bool>,
}

/// Every output buffer's rows for a run of envs.
pub struct Rows<'a> {
    obs: [Option<TensorMut<'a>>; SENSORS],
    finals: [Option<TensorMut<'a>>; SENSORS],
    state: [Option<&'a mut [f32]>; STATE_KEYS],
    reward: &'a mut [f32],
    terminated: &'a mut [u8],
    truncated: &'a mut [u8],
    collided: &'a mut [u8],
    metrics: &'a mut [EpisodeMetrics],
    episode_id: &'a mut [u32],
    final_episode_id: &'a mut [u32],
    texts: &'a mut [Arc<str>],
    /// Write instruction rows on every step, not only at reset (the rows are not known to
    /// hold the episode's instruction already).
    instructions_every_step: bool,
}

impl<'a> Rows<'a> {
    /// The batch's scalar buffers, and for the tensors `buffers` when given, else the
    /// batch's own. `instructions_every_step`: see the field.
    pub fn new(
        batch: &'a mut Batch,
        buffers: Option<ObservationsMut<'a>>,
        spec: &EnvSpec,
        instructions_every_step: bool,
    ) -> Rows<'a> {
        let Batch {
            observations,
            final_observations,
            reward,
            terminated,
            truncated,
            collided,
            metrics,
            episode_id,
            final_episode_id,
            instruction_text,
            state,
        } = batch;
        let mut obs: [Option<TensorMut<'a>>; SENSORS] = std::array::from_fn(|_| None);
        let mut finals: [Option<TensorMut<'a>>; SENSORS] = std::array::from_fn(|_| None);
        let mut state_rows: [Option<&'a mut [f32]>; STATE_KEYS] = std::array::from_fn(|_| None);
        // Tensors come in spec order; the pass looks them up by sensor.
        let place = |rows: &mut [Option<TensorMut<'a>>; SENSORS],
                     tensors: &mut dyn Iterator<Item = TensorMut<'a>>| {
            for (t, s) in tensors.zip(&spec.observations) {
                if let Some(sensor) = Sensor::from_name(&s.name) {
                    rows[sensor as usize] = Some(t);
                }
            }
        };
        match buffers {
            Some(b) => {
                place(&mut obs, &mut b.observations.into_iter());
                place(&mut finals, &mut b.final_observations.into_iter());
                for (slot, rows) in state_rows.iter_mut().zip(b.state) {
                    *slot = Some(rows);
                }
            }
            None => {
                place(
                    &mut obs,
                    &mut observations.iter_mut().map(|t| t.data.as_mut()),
                );
                place(
                    &mut finals,
                    &mut final_observations.iter_mut().map(|t| t.data.as_mut()),
                );
                let f32_rows = state.iter_mut().filter_map(|t| match &mut t.data {
                    TensorData::F32(v) => Some(v.as_mut_slice()),
                    _ => None,
                });
                for (slot, rows) in state_rows.iter_mut().zip(f32_rows) {
                    *slot = Some(rows);
                }
            }
        }
        Rows {
            obs,
            finals,
            state: state_rows,
            reward,
            terminated,
            truncated,
            collided,
            metrics,
            episode_id,
            final_episode_id,
            texts: instruction_text,
            instructions_every_step,
        }
    }

    /// Env `k` (of `a` agents) did not step: no reward, no flags, no collisions.
    fn no_step(&mut self, k: usize, a: usize) {
        self.reward[k] = 0.0;
        self.terminated[k] = 0;
        self.truncated[k] = 0;
        self.collided[k * a..(k + 1) * a].fill(0);
    }

    /// Splits after `k` envs.
    fn split_at(self, k: usize, outputs: &Outputs) -> (Rows<'a>, Rows<'a>) {
        let a = outputs.agents;
        let mut left_obs: [Option<TensorMut<'a>>; SENSORS] = std::array::from_fn(|_| None);
        let mut right_obs: [Option<TensorMut<'a>>; SENSORS] = std::array::from_fn(|_| None);
        let mut left_finals: [Option<TensorMut<'a>>; SENSORS] = std::array::from_fn(|_| None);
        let mut right_finals: [Option<TensorMut<'a>>; SENSORS] = std::array::from_fn(|_| None);
        for (s, (rows, finals)) in self.obs.into_iter().zip(self.finals).enumerate() {
            if let Some(rows) = rows {
                let (l, r) = rows.split_at(k * outputs.per_env[s]);
                left_obs[s] = Some(l);
                right_obs[s] = Some(r);
            }
            if let Some(rows) = finals {
                let (l, r) = rows.split_at(k * outputs.per_env[s]);
                left_finals[s] = Some(l);
                right_finals[s] = Some(r);
            }
        }
        let mut left_state: [Option<&'a mut [f32]>; STATE_KEYS] = std::array::from_fn(|_| None);
        let mut right_state: [Option<&'a mut [f32]>; STATE_KEYS] = std::array::from_fn(|_| None);
        for (i, rows) in self.state.into_iter().enumerate() {
            if let Some(rows) = rows {
                let (l, r) = rows.split_at_mut(k * outputs.state_per_env[i]);
                left_state[i] = Some(l);
                right_state[i] = Some(r);
            }
        }
        let (r0, r1) = self.reward.split_at_mut(k);
        let (te0, te1) = self.terminated.split_at_mut(k);
        let (tr0, tr1) = self.truncated.split_at_mut(k);
        let (c0, c1) = self.collided.split_at_mut(k * a);
        let (m0, m1) = self.metrics.split_at_mut(k);
        let (e0, e1) = self.episode_id.split_at_mut(k);
        let (f0, f1) = self.final_episode_id.split_at_mut(k);
        let (x0, x1) = self.texts.split_at_mut(k * a);
        (
            Rows {
                obs: left_obs,
                finals: left_finals,
                state: left_state,
                reward: r0,
                terminated: te0,
                truncated: tr0,
                collided: c0,
                metrics: m0,
                episode_id: e0,
                final_episode_id: f0,
                texts: x0,
                instructions_every_step: self.instructions_every_step,
            },
            Rows {
                obs: right_obs,
                finals: right_finals,
                state: right_state,
                reward: r1,
                terminated: te1,
                truncated: tr1,
                collided: c1,
                metrics: m1,
                episode_id: e1,
                final_episode_id: f1,
                texts: x1,
                instructions_every_step: self.instructions_every_step,
            },
        )
    }
}

/// What a pass does to each env.
#[derive(Clone, Copy)]
pub enum Pass<'a> {
    /// Step with these actions (`[env, agent]`, validated), resetting finished envs; envs
    /// whose `hold` flag is set do not move (see `VecEnv::step_holding`).
    Step {
        actions: &'a [u8],
        hold: Option<&'a [bool]>,
    },
    /// Start a new episode in every env, reseeding first when `Some`.
    Reset(Option<u64>),
}

/// Runs a pass over `slots` (env indices starting at `first`), splitting down to `leaf` envs;
/// adds to `spent` the nanoseconds the runs of envs took (the work, without the hand-offs).
#[allow(clippy::too_many_arguments)]
pub fn run(
    pass: Pass<'_>,
    slots: &mut [Slot],
    first: usize,
    out: Rows<'_>,
    outputs: &Outputs,
    ctx: &ResetContext<'_>,
    leaf: usize,
    spent: &AtomicU64,
) {
    if slots.len() > leaf {
        let mid = slots.len() / 2;
        let (left, right) = out.split_at(mid, outputs);
        let (sl, sr) = slots.split_at_mut(mid);
        rayon::join(
            || run(pass, sl, first, left, outputs, ctx, leaf, spent),
            || run(pass, sr, first + mid, right, outputs, ctx, leaf, spent),
        );
        return;
    }
    let start = Instant::now();
    let mut out = out;
    for (k, slot) in slots.iter_mut().enumerate() {
        process(pass, slot, first + k, k, &mut out, outputs, ctx);
    }
    spent.fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
}

fn process(
    pass: Pass<'_>,
    slot: &mut Slot,
    env: usize,
    k: usize,
    out: &mut Rows<'_>,
    outputs: &Outputs,
    ctx: &ResetContext<'_>,
) {
    let a = outputs.agents;
    let ended = match pass {
        Pass::Step {
            hold: Some(hold), ..
        } if hold[env] => {
            // Held: nothing moves, and its rows keep what they hold.
            out.no_step(k, a);
            out.episode_id[k] = slot.episode_id;
            return;
        }
        Pass::Step { actions, .. } => {
            let collided = &mut out.collided[k * a..(k + 1) * a];
            let result = slot.runner.step(&actions[env * a..(env + 1) * a], collided);
            out.reward[k] = result.reward;
            out.terminated[k] = result.terminated as u8;
            out.truncated[k] = result.truncated as u8;
            if result.done() {
                out.metrics[k] = slot.runner.metrics();
                out.final_episode_id[k] = slot.episode_id;
                write_rows(&mut out.finals, k, slot, outputs, true);
                let poses = slot.runner.poses();
                slot.final_poses[..poses.len()].copy_from_slice(poses);
                ctx.reset(slot);
            }
            result.done()
        }
        Pass::Reset(seed) => {
            if let Some(seed) = seed {
                slot.reseed(seed);
            }
            ctx.reset(slot);
            out.no_step(k, a);
            true
        }
    };
    if ended {
        out.texts[k * a..(k + 1) * a].clone_from_slice(&slot.texts[..a]);
    }
    out.episode_id[k] = slot.episode_id;
    write_rows(
        &mut out.obs,
        k,
        slot,
        outputs,
        ended || out.instructions_every_step,
    );
    if !outputs.state_per_env.is_empty() {
        let mut rows: [&mut [f32]; STATE_KEYS] = std::array::from_fn(|_| &mut [][..]);
        for (i, (row, buf)) in rows.iter_mut().zip(out.state.iter_mut()).enumerate() {
            if let Some(buf) = buf {
                let per = outputs.state_per_env[i];
                *row = &mut buf[k * per..(k + 1) * per];
            }
        }
        observe::write_state(&slot.runner, &mut rows);
    }
}

/// Writes env `k`'s observation rows; instruction rows only when `fresh` (they change only
/// at reset). Audio rows advance each audio agent's streams by one second: call once per step.
fn write_rows(
    tensors: &mut [Option<TensorMut<'_>>; SENSORS],
    k: usize,
    slot: &mut Slot,
    outputs: &Outputs,
    fresh: bool,
) {
    let Slot {
        runner,
        instructions,
        listeners,
        ..
    } = slot;
    let now = Snapshot {
        poses: runner.poses(),
        t: runner.t(),
        instructions,
    };
    // Hearing first: once per step and hearing agent, feeding both audio keys.
    if let Some(audio) = &outputs.audio {
        let mut found = [false; crate::task::runner::MAX_TARGETS];
        for (f, (_, done)) in found.iter_mut().zip(runner.targets()) {
            *f = done;
        }
        let wave_agents = outputs.carriers[Sensor::AudioWave as usize]
            .as_deref()
            .unwrap_or(&[]);
        for (a, listener) in listeners.iter_mut().enumerate() {
            if outputs.hearing[a] {
                listener.step(audio, now.poses[a], now.t, &found, wave_agents.contains(&a));
            }
        }
    }
    for (s, rows) in tensors.iter_mut().enumerate() {
        let (Some(rows), Some(carriers)) = (rows.as_mut(), outputs.carriers[s].as_deref()) else {
            continue;
        };
        let per = outputs.per_env[s];
        let range = k * per..(k + 1) * per;
        match (Sensor::ALL[s], rows) {
            (Sensor::Pose, TensorMut::F32(v)) => {
                observe::write_pose(runner, &now, carriers, &mut v[range])
            }
            (Sensor::Depth, TensorMut::F32(v)) => {
                if let Some(cache) = &outputs.depth {
                    observe::write_images(cache, &now, carriers, &mut v[range]);
                }
            }
            (Sensor::Rgb, TensorMut::U8(v)) => {
                if let Some(cache) = &outputs.rgb {
                    observe::write_images(cache, &now, carriers, &mut v[range]);
                }
            }
            (Sensor::Audio, TensorMut::F32(v)) => {
                let rows = v[range].chunks_exact_mut(crate::sensors::audio::AUDIO_LEN);
                for (row, &a) in rows.zip(carriers) {
                    row.copy_from_slice(listeners[a].spectrogram());
                }
            }
            (Sensor::AudioWave, TensorMut::F32(v)) => {
                let rows = v[range].chunks_exact_mut(2 * crona_acoustics::BLOCK_LEN);
                for (row, &a) in rows.zip(carriers) {
                    row.copy_from_slice(listeners[a].waveform());
                }
            }
            (Sensor::Instruction, TensorMut::F32(v)) if fresh => {
                observe::write_instructions(&now, carriers, &mut v[range]);
            }
            _ => {}
        }
    }
}
