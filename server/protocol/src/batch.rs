//! Batches on the wire: the server encodes a step reply straight from the sim's batch, a
//! client applies the decoded reply onto its own batch.

use std::sync::Arc;

use bytes::BufMut;
use crona_sim::env::{Batch, DType, EnvSpec, Tensor};
use crona_sim::task::{EpisodeMetrics, METRIC_NAMES};
use prost::Message;
use prost::encoding::{WireType, encode_key, encode_varint, encoded_len_varint, key_len};

use crate::config::is_per_episode;
use crate::error::WireError;
use crate::pb::{self, ErrorCode};
use crate::tensor::{check, copy_bytes_at, copy_le, dtype_to_pb};

#[cfg(target_endian = "big")]
compile_error!("crona-protocol views tensors as little-endian bytes");

/// Where a wire tensor's bytes come from.
enum Data<'a> {
    /// One contiguous buffer.
    Whole(&'a [u8]),
    /// Rows `envs[k]` of `bytes`, `row` bytes each, gathered in order.
    Rows {
        bytes: &'a [u8],
        row: usize,
        envs: &'a [u32],
    },
}

impl Data<'_> {
    fn len(&self) -> usize {
        match self {
            Data::Whole(b) => b.len(),
            Data::Rows { row, envs, .. } => row * envs.len(),
        }
    }

    fn put(&self, buf: &mut Vec<u8>) {
        match self {
            Data::Whole(b) => buf.put_slice(b),
            Data::Rows { bytes, row, envs } => {
                for &e in *envs {
                    let at = e as usize * row;
                    buf.put_slice(&bytes[at..at + row]);
                }
            }
        }
    }
}

/// A tensor to write: name, dtype, shape and where its bytes are.
struct WireTensor<'a> {
    name: &'a str,
    dtype: DType,
    shape: Vec<u32>,
    data: Data<'a>,
}

fn len_field(tag: u32, len: usize) -> usize {
    key_len(tag) + encoded_len_varint(len as u64) + len
}

impl WireTensor<'_> {
    fn whole<'a>(t: &'a Tensor) -> WireTensor<'a> {
        WireTensor {
            name: &t.spec.name,
            dtype: t.spec.dtype,
            shape: t.spec.shape.iter().map(|&d| d as u32).collect(),
            data: Data::Whole(t.as_bytes()),
        }
    }

    fn body_len(&self) -> usize {
        let mut n = 0;
        if !self.name.is_empty() {
            n += len_field(1, self.name.len());
        }
        n += key_len(2) + encoded_len_varint(dtype_to_pb(self.dtype) as u64);
        if !self.shape.is_empty() {
            let packed: usize = self
                .shape
                .iter()
                .map(|&d| encoded_len_varint(d.into()))
                .sum();
            n += len_field(3, packed);
        }
        let data = self.data.len();
        if data > 0 {
            n += len_field(4, data);
        }
        n
    }

    fn len(&self, tag: u32) -> usize {
        len_field(tag, self.body_len())
    }

    fn write(&self, tag: u32, buf: &mut Vec<u8>) {
        encode_key(tag, WireType::LengthDelimited, buf);
        encode_varint(self.body_len() as u64, buf);
        if !self.name.is_empty() {
            encode_key(1, WireType::LengthDelimited, buf);
            encode_varint(self.name.len() as u64, buf);
            buf.put_slice(self.name.as_bytes());
        }
        encode_key(2, WireType::Varint, buf);
        encode_varint(dtype_to_pb(self.dtype) as u64, buf);
        if !self.shape.is_empty() {
            let packed: usize = self
                .shape
                .iter()
                .map(|&d| encoded_len_varint(d.into()))
                .sum();
            encode_key(3, WireType::LengthDelimited, buf);
            encode_varint(packed as u64, buf);
            for &d in &self.shape {
                encode_varint(d.into(), buf);
            }
        }
        let data = self.data.len();
        if data > 0 {
            encode_key(4, WireType::LengthDelimited, buf);
            encode_varint(data as u64, buf);
            self.data.put(buf);
        }
    }
}

fn bytes_of<T: bytemuck::Pod>(v: &[T]) -> &[u8] {
    bytemuck::cast_slice(v)
}

/// The per-metric values of the finished envs, in [`METRIC_NAMES`] order.
fn final_metrics(metrics: &[EpisodeMetrics], envs: &[u32]) -> Vec<Vec<f32>> {
    (0..METRIC_NAMES.len())
        .map(|m| {
            envs.iter()
                .map(|&e| metrics[e as usize].values()[m])
                .collect()
        })
        .collect()
}

/// An instruction entry's body length.
fn instruction_len(env: u32, agent: u32, text: &str) -> usize {
    let mut n = 0;
    if env != 0 {
        n += key_len(1) + encoded_len_varint(env.into());
    }
    if agent != 0 {
        n += key_len(2) + encoded_len_varint(agent.into());
    }
    if !text.is_empty() {
        n += len_field(3, text.len());
    }
    n
}

fn write_instruction(env: u32, agent: u32, text: &str, buf: &mut Vec<u8>) {
    encode_key(9, WireType::LengthDelimited, buf);
    encode_varint(instruction_len(env, agent, text) as u64, buf);
    if env != 0 {
        encode_key(1, WireType::Varint, buf);
        encode_varint(env.into(), buf);
    }
    if agent != 0 {
        encode_key(2, WireType::Varint, buf);
        encode_varint(agent.into(), buf);
    }
    if !text.is_empty() {
        encode_key(3, WireType::LengthDelimited, buf);
        encode_varint(text.len() as u64, buf);
        buf.put_slice(text.as_bytes());
    }
}

/// `(envs, agents)` of a batch.
fn dims(batch: &Batch) -> (usize, usize) {
    let n = batch.reward.len();
    (n, batch.collided.len().checked_div(n).unwrap_or(0))
}

/// Envs whose episode ended on this step (none after a reset), ascending.
fn finished(batch: &Batch, reset: bool) -> Vec<u32> {
    if reset {
        return Vec::new();
    }
    (0..batch.reward.len())
        .filter(|&i| batch.done(i))
        .map(|i| i as u32)
        .collect()
}

/// Envs that started an episode in this reply: every env after a reset, else the finished
/// envs (each restarted on the step it finished; held envs finish nothing), ascending.
fn started(batch: &Batch, reset: bool, done: &[u32]) -> Vec<u32> {
    if reset {
        (0..batch.reward.len() as u32).collect()
    } else {
        done.to_vec()
    }
}

/// Rows `envs` of `t` as a `[K, ...]` wire tensor (the whole buffer when `envs` is every env).
fn rows_of<'a>(t: &'a Tensor, envs: &'a [u32]) -> WireTensor<'a> {
    let mut shape: Vec<u32> = t.spec.shape.iter().map(|&d| d as u32).collect();
    let data = if envs.len() == t.spec.shape[0] {
        Data::Whole(t.as_bytes())
    } else {
        Data::Rows {
            bytes: t.as_bytes(),
            row: t.spec.per_env() * t.spec.dtype.size(),
            envs,
        }
    };
    shape[0] = envs.len() as u32;
    WireTensor {
        name: &t.spec.name,
        dtype: t.spec.dtype,
        shape,
        data,
    }
}

/// The instructions to send: every env's after a reset, else the restarted envs'.
fn instructions<'a>(batch: &'a Batch, reset: bool, done: &'a [u32]) -> Vec<(u32, u32, &'a str)> {
    let (n, a) = dims(batch);
    let mut out = Vec::new();
    let mut add = |e: usize| {
        for agent in 0..a {
            let text: &str = &batch.instruction_text[e * a + agent];
            if !text.is_empty() {
                out.push((e as u32, agent as u32, text));
            }
        }
    };
    if reset {
        (0..n).for_each(&mut add);
    } else {
        done.iter().for_each(|&e| add(e as usize));
    }
    out
}

/// Encodes a `StepReply` holding `batch` (the output of a reset when `reset`, else of a step)
/// into a new buffer: every tensor's bytes are written straight from the sim's buffers, the
/// final rows of finished envs gathered in place; `eval` is an evaluation session's progress.
/// `compact` (a session made with `compact_batches`): the per-episode observations
/// ([`is_per_episode`]) go only for the envs that started an episode (`Batch.started`,
/// `Batch.per_episode`) and are left out of `observations`; final observations stay whole.
/// Decodes to exactly [`step_reply_message`].
pub fn encode_step_reply(
    batch: &Batch,
    reset: bool,
    eval: Option<&pb::EvalProgress>,
    compact: bool,
) -> Vec<u8> {
    let done = finished(batch, reset);
    let (n, a) = dims(batch);
    let (n, a) = (n as u32, a as u32);
    let begun = if compact {
        started(batch, reset, &done)
    } else {
        Vec::new()
    };
    let mut tensors: Vec<(u32, WireTensor<'_>)> = Vec::new();
    for t in &batch.observations {
        if !(compact && is_per_episode(&t.spec.name)) {
            tensors.push((1, WireTensor::whole(t)));
        }
    }
    let fixed = |name, dtype, shape: Vec<u32>, bytes| WireTensor {
        name,
        dtype,
        shape,
        data: Data::Whole(bytes),
    };
    tensors.push((
        2,
        fixed("reward", DType::F32, vec![n], bytes_of(&batch.reward)),
    ));
    tensors.push((
        3,
        fixed("terminated", DType::U8, vec![n], &batch.terminated),
    ));
    tensors.push((4, fixed("truncated", DType::U8, vec![n], &batch.truncated)));
    tensors.push((5, fixed("collided", DType::U8, vec![n, a], &batch.collided)));
    tensors.push((
        6,
        fixed(
            "episode_id",
            DType::U32,
            vec![n],
            bytes_of(&batch.episode_id),
        ),
    ));
    for t in &batch.state {
        tensors.push((7, WireTensor::whole(t)));
    }
    let metrics = final_metrics(&batch.metrics, &done);
    let k = done.len() as u32;
    let mut finals: Vec<(u32, WireTensor<'_>)> = Vec::new();
    if k > 0 {
        finals.push((1, fixed("envs", DType::U32, vec![k], bytes_of(&done))));
        for t in &batch.final_observations {
            let mut shape: Vec<u32> = t.spec.shape.iter().map(|&d| d as u32).collect();
            shape[0] = k;
            let row = t.spec.per_env() * t.spec.dtype.size();
            finals.push((
                2,
                WireTensor {
                    name: &t.spec.name,
                    dtype: t.spec.dtype,
                    shape,
                    data: Data::Rows {
                        bytes: t.as_bytes(),
                        row,
                        envs: &done,
                    },
                },
            ));
        }
        finals.push((
            3,
            WireTensor {
                name: "episode_id",
                dtype: DType::U32,
                shape: vec![k],
                data: Data::Rows {
                    bytes: bytes_of(&batch.final_episode_id),
                    row: 4,
                    envs: &done,
                },
            },
        ));
        for (m, values) in METRIC_NAMES.iter().zip(&metrics) {
            finals.push((4, fixed(m, DType::F32, vec![k], bytes_of(values))));
        }
    }
    let texts = instructions(batch, reset, &done);
    let finals_body: usize = finals.iter().map(|(tag, t)| t.len(*tag)).sum();
    let mut batch_body: usize = tensors.iter().map(|(tag, t)| t.len(*tag)).sum();
    if k > 0 {
        batch_body += len_field(8, finals_body);
    }
    batch_body += texts
        .iter()
        .map(|&(e, ag, s)| len_field(9, instruction_len(e, ag, s)))
        .sum::<usize>();
    if let Some(p) = eval {
        batch_body += len_field(10, p.encoded_len());
    }
    // Compact: the started envs (absent when none), then their per-episode rows.
    let mut fresh: Vec<(u32, WireTensor<'_>)> = Vec::new();
    if !begun.is_empty() {
        let k = begun.len() as u32;
        fresh.push((11, fixed("started", DType::U32, vec![k], bytes_of(&begun))));
        for t in &batch.observations {
            if is_per_episode(&t.spec.name) {
                fresh.push((12, rows_of(t, &begun)));
            }
        }
    }
    batch_body += fresh.iter().map(|(tag, t)| t.len(*tag)).sum::<usize>();
    let total = len_field(1, batch_body);
    let mut buf = Vec::with_capacity(total);
    encode_key(1, WireType::LengthDelimited, &mut buf);
    encode_varint(batch_body as u64, &mut buf);
    for (tag, t) in &tensors {
        t.write(*tag, &mut buf);
    }
    if k > 0 {
        encode_key(8, WireType::LengthDelimited, &mut buf);
        encode_varint(finals_body as u64, &mut buf);
        for (tag, t) in &finals {
            t.write(*tag, &mut buf);
        }
    }
    for &(e, ag, s) in &texts {
        write_instruction(e, ag, s, &mut buf);
    }
    if let Some(p) = eval {
        encode_key(10, WireType::LengthDelimited, &mut buf);
        encode_varint(p.encoded_len() as u64, &mut buf);
        // Writing into a Vec cannot run out of room.
        let _ = p.encode(&mut buf);
    }
    for (tag, t) in &fresh {
        t.write(*tag, &mut buf);
    }
    debug_assert_eq!(buf.len(), total);
    buf
}

fn pb_tensor(name: &str, dtype: DType, shape: Vec<u32>, data: Vec<u8>) -> pb::Tensor {
    pb::Tensor {
        name: name.to_string(),
        dtype: dtype_to_pb(dtype) as i32,
        shape,
        data: data.into(),
    }
}

/// The `StepReply` message of a batch, built field by field with owned copies: the
/// reference that [`encode_step_reply`] must match (and a convenience for tests).
pub fn step_reply_message(
    batch: &Batch,
    reset: bool,
    eval: Option<&pb::EvalProgress>,
    compact: bool,
) -> pb::StepReply {
    let done = finished(batch, reset);
    let begun = if compact {
        started(batch, reset, &done)
    } else {
        Vec::new()
    };
    let (n, a) = dims(batch);
    let (n, a) = (n as u32, a as u32);
    let k = done.len() as u32;
    let gather = |bytes: &[u8], row: usize| -> Vec<u8> {
        let mut out = Vec::new();
        Data::Rows {
            bytes,
            row,
            envs: &done,
        }
        .put(&mut out);
        out
    };
    let finals = (k > 0).then(|| pb::Finals {
        envs: Some(pb_tensor(
            "envs",
            DType::U32,
            vec![k],
            bytes_of(&done).to_vec(),
        )),
        observations: batch
            .final_observations
            .iter()
            .map(|t| {
                let mut shape: Vec<u32> = t.spec.shape.iter().map(|&d| d as u32).collect();
                shape[0] = k;
                let row = t.spec.per_env() * t.spec.dtype.size();
                pb_tensor(&t.spec.name, t.spec.dtype, shape, gather(t.as_bytes(), row))
            })
            .collect(),
        episode_id: Some(pb_tensor(
            "episode_id",
            DType::U32,
            vec![k],
            gather(bytes_of(&batch.final_episode_id), 4),
        )),
        metrics: METRIC_NAMES
            .iter()
            .zip(final_metrics(&batch.metrics, &done))
            .map(|(m, v)| pb_tensor(m, DType::F32, vec![k], bytes_of(&v).to_vec()))
            .collect(),
    });
    let whole = |t: &Tensor| {
        pb_tensor(
            &t.spec.name,
            t.spec.dtype,
            t.spec.shape.iter().map(|&d| d as u32).collect(),
            t.as_bytes().to_vec(),
        )
    };
    let per_episode = |t: &&Tensor| is_per_episode(&t.spec.name);
    let begun_rows = |t: &Tensor| {
        let mut shape: Vec<u32> = t.spec.shape.iter().map(|&d| d as u32).collect();
        shape[0] = begun.len() as u32;
        let mut out = Vec::new();
        Data::Rows {
            bytes: t.as_bytes(),
            row: t.spec.per_env() * t.spec.dtype.size(),
            envs: &begun,
        }
        .put(&mut out);
        pb_tensor(&t.spec.name, t.spec.dtype, shape, out)
    };
    pb::StepReply {
        result: Some(pb::step_reply::Result::Batch(pb::Batch {
            observations: batch
                .observations
                .iter()
                .filter(|t| !(compact && per_episode(t)))
                .map(whole)
                .collect(),
            reward: Some(pb_tensor(
                "reward",
                DType::F32,
                vec![n],
                bytes_of(&batch.reward).to_vec(),
            )),
            terminated: Some(pb_tensor(
                "terminated",
                DType::U8,
                vec![n],
                batch.terminated.clone(),
            )),
            truncated: Some(pb_tensor(
                "truncated",
                DType::U8,
                vec![n],
                batch.truncated.clone(),
            )),
            collided: Some(pb_tensor(
                "collided",
                DType::U8,
                vec![n, a],
                batch.collided.clone(),
            )),
            episode_id: Some(pb_tensor(
                "episode_id",
                DType::U32,
                vec![n],
                bytes_of(&batch.episode_id).to_vec(),
            )),
            state: batch.state.iter().map(whole).collect(),
            finals,
            instructions: instructions(batch, reset, &done)
                .into_iter()
                .map(|(env, agent, text)| pb::Instruction {
                    env,
                    agent,
                    text: text.to_string(),
                })
                .collect(),
            eval: eval.cloned(),
            started: (!begun.is_empty()).then(|| {
                pb_tensor(
                    "started",
                    DType::U32,
                    vec![begun.len() as u32],
                    bytes_of(&begun).to_vec(),
                )
            }),
            per_episode: if begun.is_empty() {
                Vec::new()
            } else {
                batch
                    .observations
                    .iter()
                    .filter(per_episode)
                    .map(begun_rows)
                    .collect()
            },
        })),
    }
}

/// The first part in which two batches differ (`"observations"`, `"reward"`, ...), or `None`
/// when they are the same bytes: what "a received batch is identical to the in-process one"
/// means, for the tests on both sides of the wire (crona-protocol's codec tests, the
/// cross-process tests in `tests/e2e`) to check one way.
pub fn batch_difference(a: &Batch, b: &Batch) -> Option<&'static str> {
    let parts = [
        ("observations", a.observations == b.observations),
        (
            "final observations",
            a.final_observations == b.final_observations,
        ),
        ("reward", a.reward == b.reward),
        ("terminated", a.terminated == b.terminated),
        ("truncated", a.truncated == b.truncated),
        ("collided", a.collided == b.collided),
        ("metrics", a.metrics == b.metrics),
        ("episode ids", a.episode_id == b.episode_id),
        (
            "final episode ids",
            a.final_episode_id == b.final_episode_id,
        ),
        ("instructions", a.instruction_text == b.instruction_text),
        ("state", a.state == b.state),
    ];
    parts
        .into_iter()
        .find(|(_, same)| !same)
        .map(|(part, _)| part)
}

/// A client's batch, kept up to date from decoded replies: it holds exactly what the
/// in-process env's batch would (final rows and metrics of envs that did not finish keep
/// their earlier values, as in-process; so do the per-episode rows of envs that did not start
/// an episode, in a compact session).
pub struct BatchReceiver {
    spec: EnvSpec,
    batch: Batch,
    /// `per_episode[i]`: observation `i` travels only for the envs that started an episode
    /// (a compact session; all false otherwise).
    per_episode: Vec<bool>,
}

fn reply_error(problem: String) -> WireError {
    WireError::new(ErrorCode::Internal, format!("server reply: {problem}"))
}

/// The env indices of a `u32 [K]` tensor (checked under the name `name`), ascending and
/// below `n`; `what` names it in the error.
fn env_indices(
    t: &pb::Tensor,
    name: &str,
    what: &str,
    n: usize,
    code: ErrorCode,
) -> Result<Vec<u32>, WireError> {
    let k = t.data.len() / 4;
    check(t, name, DType::U32, &[k], code)?;
    let mut envs = vec![0u32; k];
    copy_le(&t.data, &mut envs, u32::from_le_bytes);
    if envs.iter().any(|&e| e as usize >= n) || envs.windows(2).any(|w| w[0] >= w[1]) {
        return Err(reply_error(format!("{what} must be ascending env indices")));
    }
    Ok(envs)
}

/// Writes `src`, `[K, ...]` rows laid out as `dst`'s, into `dst`'s rows `envs[0..K]`.
fn scatter_rows(
    src: &pb::Tensor,
    dst: &mut Tensor,
    envs: &[u32],
    code: ErrorCode,
) -> Result<(), WireError> {
    let mut shape = dst.spec.shape.clone();
    shape[0] = envs.len();
    check(src, &dst.spec.name, dst.spec.dtype, &shape, code)?;
    let per = dst.spec.per_env();
    let row = per * dst.spec.dtype.size();
    for (j, &e) in envs.iter().enumerate() {
        copy_bytes_at(
            &src.data[j * row..(j + 1) * row],
            &mut dst.data,
            e as usize * per,
        );
    }
    Ok(())
}

fn want<'a>(t: &'a Option<pb::Tensor>, name: &str) -> Result<&'a pb::Tensor, WireError> {
    t.as_ref()
        .ok_or_else(|| reply_error(format!("the batch has no {name} tensor")))
}

/// Copies a group of wire tensors (observations or state) into the batch's, checking each.
fn copy_group(srcs: &[pb::Tensor], dsts: &mut [Tensor], what: &str) -> Result<(), WireError> {
    if srcs.len() != dsts.len() {
        return Err(reply_error(format!(
            "{} {what} tensors, the spec has {}",
            srcs.len(),
            dsts.len()
        )));
    }
    for (src, dst) in srcs.iter().zip(dsts) {
        check(
            src,
            &dst.spec.name,
            dst.spec.dtype,
            &dst.spec.shape,
            ErrorCode::Internal,
        )?;
        copy_bytes_at(&src.data, &mut dst.data, 0);
    }
    Ok(())
}

impl BatchReceiver {
    /// A zeroed batch for `spec`, laid out as the in-process env lays out its own.
    pub fn new(spec: EnvSpec) -> BatchReceiver {
        let (n, a) = (spec.num_envs, spec.num_agents);
        let empty: Arc<str> = Arc::from("");
        let batch = Batch {
            observations: spec
                .observations
                .iter()
                .cloned()
                .map(Tensor::zeros)
                .collect(),
            final_observations: spec
                .observations
                .iter()
                .cloned()
                .map(Tensor::zeros)
                .collect(),
            reward: vec![0.0; n],
            terminated: vec![0; n],
            truncated: vec![0; n],
            collided: vec![0; n * a],
            metrics: vec![EpisodeMetrics::default(); n],
            episode_id: vec![0; n],
            final_episode_id: vec![0; n],
            instruction_text: vec![empty; n * a],
            state: spec.state.iter().cloned().map(Tensor::zeros).collect(),
        };
        let per_episode = vec![false; spec.observations.len()];
        BatchReceiver {
            spec,
            batch,
            per_episode,
        }
    }

    /// A receiver of a compact session's replies (`MakeRequest.compact_batches`): the
    /// observations named in `per_episode` (the session spec's `EnvSpec.per_episode`) come in
    /// `Batch.per_episode`, for the envs in `Batch.started` only; the other envs keep their
    /// rows. A name that is not one of the spec's observations is an error.
    pub fn compact(spec: EnvSpec, per_episode: &[String]) -> Result<BatchReceiver, WireError> {
        if let Some(bad) = per_episode
            .iter()
            .find(|p| !spec.observations.iter().any(|t| &t.name == *p))
        {
            return Err(reply_error(format!(
                "spec.per_episode names {bad:?}, which is not an observation of the spec"
            )));
        }
        let mut rx = BatchReceiver::new(spec);
        for (flag, t) in rx.per_episode.iter_mut().zip(&rx.spec.observations) {
            *flag = per_episode.contains(&t.name);
        }
        Ok(rx)
    }

    /// The spec the batch follows.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// The batch as of the last applied reply.
    pub fn batch(&self) -> &Batch {
        &self.batch
    }

    /// Applies a decoded reply's batch, checking every tensor against the spec.
    pub fn apply(&mut self, b: &pb::Batch) -> Result<&Batch, WireError> {
        let code = ErrorCode::Internal;
        let (n, a) = (self.spec.num_envs, self.spec.num_agents);
        if self.per_episode.contains(&true) {
            self.apply_compact_observations(b)?;
        } else {
            copy_group(&b.observations, &mut self.batch.observations, "observation")?;
        }
        let reward = want(&b.reward, "reward")?;
        check(reward, "reward", DType::F32, &[n], code)?;
        copy_le(&reward.data, &mut self.batch.reward, f32::from_le_bytes);
        for (t, name, dst) in [
            (&b.terminated, "terminated", &mut self.batch.terminated),
            (&b.truncated, "truncated", &mut self.batch.truncated),
        ] {
            let t = want(t, name)?;
            check(t, name, DType::U8, &[n], code)?;
            dst.copy_from_slice(&t.data);
        }
        let collided = want(&b.collided, "collided")?;
        check(collided, "collided", DType::U8, &[n, a], code)?;
        self.batch.collided.copy_from_slice(&collided.data);
        let ids = want(&b.episode_id, "episode_id")?;
        check(ids, "episode_id", DType::U32, &[n], code)?;
        copy_le(&ids.data, &mut self.batch.episode_id, u32::from_le_bytes);
        copy_group(&b.state, &mut self.batch.state, "state")?;
        if let Some(f) = &b.finals {
            self.apply_finals(f)?;
        }
        for i in &b.instructions {
            let (e, ag) = (i.env as usize, i.agent as usize);
            if e >= n || ag >= a {
                return Err(reply_error(format!(
                    "instruction for env {e}, agent {ag}: out of range"
                )));
            }
            self.batch.instruction_text[e * a + ag] = Arc::from(i.text.as_str());
        }
        Ok(&self.batch)
    }

    /// A compact reply's observations: the others whole, the per-episode ones as rows of the
    /// started envs.
    fn apply_compact_observations(&mut self, b: &pb::Batch) -> Result<(), WireError> {
        let code = ErrorCode::Internal;
        let n = self.spec.num_envs;
        let every = self.batch.observations.len();
        let fresh = self.per_episode.iter().filter(|&&p| p).count();
        if b.observations.len() != every - fresh {
            return Err(reply_error(format!(
                "{} observation tensors, a compact batch of this spec has {}",
                b.observations.len(),
                every - fresh
            )));
        }
        let (whole, rows): (Vec<_>, Vec<_>) = self
            .batch
            .observations
            .iter_mut()
            .zip(&self.per_episode)
            .partition(|(_, p)| !**p);
        for (src, (dst, _)) in b.observations.iter().zip(whole) {
            check(src, &dst.spec.name, dst.spec.dtype, &dst.spec.shape, code)?;
            copy_bytes_at(&src.data, &mut dst.data, 0);
        }
        let envs = match &b.started {
            None => Vec::new(),
            Some(t) => env_indices(t, "started", "started", n, code)?,
        };
        let expected = if envs.is_empty() { 0 } else { fresh };
        if b.per_episode.len() != expected {
            return Err(reply_error(format!(
                "{} per-episode tensors for {} started envs, expected {expected}",
                b.per_episode.len(),
                envs.len()
            )));
        }
        for (src, (dst, _)) in b.per_episode.iter().zip(rows) {
            scatter_rows(src, dst, &envs, code)?;
        }
        Ok(())
    }

    fn apply_finals(&mut self, f: &pb::Finals) -> Result<(), WireError> {
        let code = ErrorCode::Internal;
        let n = self.spec.num_envs;
        let envs = env_indices(
            want(&f.envs, "finals.envs")?,
            "envs",
            "finals.envs",
            n,
            code,
        )?;
        let k = envs.len();
        if f.observations.len() != self.batch.final_observations.len() {
            return Err(reply_error(
                "finals: wrong number of observation tensors".into(),
            ));
        }
        for (src, dst) in f
            .observations
            .iter()
            .zip(&mut self.batch.final_observations)
        {
            scatter_rows(src, dst, &envs, code)?;
        }
        let ids_t = want(&f.episode_id, "finals.episode_id")?;
        check(ids_t, "episode_id", DType::U32, &[k], code)?;
        let mut ids = vec![0u32; k];
        copy_le(&ids_t.data, &mut ids, u32::from_le_bytes);
        if f.metrics.len() != METRIC_NAMES.len() {
            return Err(reply_error(format!(
                "finals: {} metric tensors, expected {}",
                f.metrics.len(),
                METRIC_NAMES.len()
            )));
        }
        let mut values = vec![[0f32; 8]; k];
        for (m, (t, name)) in f.metrics.iter().zip(METRIC_NAMES).enumerate() {
            check(t, name, DType::F32, &[k], code)?;
            for (j, s) in t.data.chunks_exact(4).enumerate() {
                values[j][m] = f32::from_le_bytes([s[0], s[1], s[2], s[3]]);
            }
        }
        for (j, &e) in envs.iter().enumerate() {
            let v = values[j];
            self.batch.final_episode_id[e as usize] = ids[j];
            self.batch.metrics[e as usize] = EpisodeMetrics::from_values(v);
        }
        Ok(())
    }
}
