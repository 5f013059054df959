//! The conformance rollout: a fixed, seeded action stream and one SHA-256 digest over the
//! canonical bytes of every batch it produces, so that a client in any language, on any
//! backend, can show that it sees exactly the batches the in-process env makes.
//!
//! The definition (generator, byte order, golden file) is `schemas/README.md`, section
//! "Conformance kit"; this module is its Rust implementation (the Python package has an
//! independent one, `crona.conformance`). The committed goldens,
//! `schemas/conformance/golden.json`, come from [`rollout`] over [`super::SimVecEnv`] and are
//! rewritten only by `crona rollout --write-golden`.
//!
//! In short: reset with the seed, then on step `s` (0 is the first step after the reset) agent
//! `a` of env `e` plays [`action`]`(seed, s, e, a)`; every batch (the reset's, then each
//! step's) adds its canonical bytes ([`batch_bytes`]) to one SHA-256.

use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use crate::sensors::parse_team;
use crate::task::METRIC_NAMES;

use super::config::EnvConfig;
use super::error::EnvError;
use super::tensor::TensorData;
use super::{Batch, EnvSpec, VecEnv};

/// Version of the kit's definition (generator and byte order), recorded in the golden file.
pub const KIT_VERSION: u32 = 1;

/// The action of each residue `h mod 8` of an action hash: STOP 1/8, MOVE_FORWARD 5/8,
/// TURN_LEFT 1/8, TURN_RIGHT 1/8 (so agents travel, collide, and teams sometimes all stop).
pub const ACTION_TABLE: [u8; 8] = [0, 1, 1, 1, 1, 1, 2, 3];

/// SplitMix64's output function (Steele, Lea and Flood 2014), arithmetic mod 2^64: add the
/// golden gamma, then two xor-shift-multiply rounds and a final xor-shift.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 64-bit hash behind an action: SplitMix64 chained over the four counters,
/// `h = sm(sm(sm(sm(seed) ^ step) ^ env) ^ agent)`.
pub fn action_hash(seed: u64, step: u64, env: u64, agent: u64) -> u64 {
    let h = splitmix64(seed);
    let h = splitmix64(h ^ step);
    let h = splitmix64(h ^ env);
    splitmix64(h ^ agent)
}

/// The action agent `agent` of env `env` (its index in the whole vectorized env, across
/// shards) plays on step `step` (0: the first step after the reset) of the rollout with seed
/// `seed`: [`ACTION_TABLE`]`[action_hash(..) mod 8]`.
pub fn action(seed: u64, step: u64, env: u64, agent: u64) -> u8 {
    ACTION_TABLE[(action_hash(seed, step, env, agent) % 8) as usize]
}

/// Every action of step `step`, `out[env * num_agents + agent]` (`out.len()` is
/// envs × agents).
pub fn actions_into(seed: u64, step: u64, num_agents: usize, out: &mut [u8]) {
    for (k, a) in out.iter_mut().enumerate() {
        *a = action(seed, step, (k / num_agents) as u64, (k % num_agents) as u64);
    }
}

fn f32s(v: &[f32], sink: &mut dyn FnMut(&[u8])) {
    if cfg!(target_endian = "little") {
        sink(bytemuck::cast_slice(v));
    } else {
        v.iter().for_each(|x| sink(&x.to_le_bytes()));
    }
}

fn u32s(v: &[u32], sink: &mut dyn FnMut(&[u8])) {
    if cfg!(target_endian = "little") {
        sink(bytemuck::cast_slice(v));
    } else {
        v.iter().for_each(|x| sink(&x.to_le_bytes()));
    }
}

/// Elements `range` of a tensor's data, little-endian.
fn elements(data: &TensorData, range: std::ops::Range<usize>, sink: &mut dyn FnMut(&[u8])) {
    match data {
        TensorData::F32(v) => f32s(&v[range], sink),
        TensorData::U8(v) => sink(&v[range]),
        TensorData::U32(v) => u32s(&v[range], sink),
    }
}

/// The canonical bytes of one batch, handed to `sink` in order (N envs, A agents, D the envs
/// whose episode ended on this batch, `terminated | truncated`, ascending; all numbers
/// little-endian):
///
/// 1. every observation tensor in spec order, whole (`[N, carriers, ...]`);
/// 2. every state tensor in spec order, whole (none unless the env has the state group);
/// 3. `reward` f32 \[N\], `terminated` u8 \[N\], `truncated` u8 \[N\] (0 or 1),
///    `collided` u8 \[N, A\], `episode_id` u32 \[N\];
/// 4. the finals: for every observation key in spec order, the final-observation rows of D
///    (row by row); then `final_episode_id` u32 of D; then for every metric in
///    [`METRIC_NAMES`] order, its f32 of D;
/// 5. the instruction texts: for every env, every agent, the text's UTF-8 byte length as u32
///    and its bytes (an agent without the instruction sensor has "", length 0).
///
/// Final rows, final ids and metrics of envs that did not finish are not part of it (backends
/// leave different things there: earlier values in process, zeros in Python).
pub fn batch_bytes(spec: &EnvSpec, batch: &Batch, sink: &mut dyn FnMut(&[u8])) {
    for t in batch.observations.iter().chain(&batch.state) {
        elements(&t.data, 0..t.spec.len(), sink);
    }
    f32s(&batch.reward, sink);
    sink(&batch.terminated);
    sink(&batch.truncated);
    sink(&batch.collided);
    u32s(&batch.episode_id, sink);
    let done: Vec<usize> = (0..batch.reward.len()).filter(|&i| batch.done(i)).collect();
    for t in &batch.final_observations {
        let row = t.spec.per_env();
        for &e in &done {
            elements(&t.data, e * row..(e + 1) * row, sink);
        }
    }
    for &e in &done {
        sink(&batch.final_episode_id[e].to_le_bytes());
    }
    for m in 0..METRIC_NAMES.len() {
        for &e in &done {
            sink(&batch.metrics[e].values()[m].to_le_bytes());
        }
    }
    let a = spec.num_agents;
    for text in &batch.instruction_text[..batch.reward.len() * a] {
        sink(&(text.len() as u32).to_le_bytes());
        sink(text.as_bytes());
    }
}

/// What a rollout digested.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Digest {
    /// SHA-256 of the canonical bytes of every batch in order, lowercase hex.
    pub sha256: String,
    /// Batches digested (the reset's and one per step).
    pub batches: usize,
    /// Canonical bytes digested.
    pub bytes: u64,
    /// Env-steps with `terminated` set (episodes that ended by success or all agents stopping).
    pub terminated: usize,
    /// Env-steps with `truncated` set (episodes that hit the horizon).
    pub truncated: usize,
    /// Per batch, the SHA-256 of its own bytes (only when traced): where two clients part.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub batch_sha256: Vec<String>,
}

/// The digest of a rollout, batch by batch.
pub struct RolloutDigest {
    whole: Sha256,
    batch: Option<Sha256>,
    digest: Digest,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl RolloutDigest {
    /// An empty digest; `trace`: also keep each batch's own SHA-256.
    pub fn new(trace: bool) -> RolloutDigest {
        RolloutDigest {
            whole: Sha256::new(),
            batch: trace.then(Sha256::new),
            digest: Digest::default(),
        }
    }

    /// Adds the next batch.
    pub fn push(&mut self, spec: &EnvSpec, batch: &Batch) {
        let (whole, one, bytes) = (&mut self.whole, &mut self.batch, &mut self.digest.bytes);
        batch_bytes(spec, batch, &mut |b| {
            whole.update(b);
            if let Some(h) = one.as_mut() {
                h.update(b);
            }
            *bytes += b.len() as u64;
        });
        if let Some(h) = self.batch.as_mut() {
            let d = std::mem::take(h).finalize();
            self.digest.batch_sha256.push(hex(&d));
        }
        self.digest.batches += 1;
        self.digest.terminated += batch.terminated.iter().filter(|&&f| f != 0).count();
        self.digest.truncated += batch.truncated.iter().filter(|&&f| f != 0).count();
    }

    /// The digest of every batch pushed.
    pub fn finish(self) -> Digest {
        let mut digest = self.digest;
        digest.sha256 = hex(&self.whole.finalize());
        digest
    }
}

/// Plays the conformance rollout on `env`: `reset(Some(seed))`, then `steps` steps of the
/// [`action`] stream, digesting the reset's batch and every step's.
pub fn rollout(env: &mut dyn VecEnv, seed: u64, steps: usize) -> Result<Digest, EnvError> {
    rollout_traced(env, seed, steps, false)
}

/// [`rollout`], keeping each batch's own SHA-256 when `trace` is set.
pub fn rollout_traced(
    env: &mut dyn VecEnv,
    seed: u64,
    steps: usize,
    trace: bool,
) -> Result<Digest, EnvError> {
    let spec = env.spec().clone();
    let mut digest = RolloutDigest::new(trace);
    digest.push(&spec, env.reset(Some(seed))?);
    let mut actions = vec![0u8; spec.num_envs * spec.num_agents];
    for step in 0..steps {
        actions_into(seed, step as u64, spec.num_agents, &mut actions);
        digest.push(&spec, env.step(&actions)?);
    }
    Ok(digest.finish())
}

/// One rollout of the golden file: its configuration and the digest it must give.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoldenRollout {
    pub scene: String,
    /// Team preset name.
    pub team: String,
    pub envs: usize,
    pub seed: u64,
    pub steps: usize,
    /// Episode horizon (`None`: the scene's).
    #[serde(default)]
    pub horizon: Option<u32>,
    /// Whether the env has the state group.
    #[serde(default)]
    pub state: bool,
    /// The scene version the digest was made on (informative: a new scene version changes
    /// every digest of the scene).
    #[serde(default)]
    pub scene_hash: String,
    #[serde(flatten)]
    pub digest: Digest,
}

impl GoldenRollout {
    /// The env configuration the rollout runs on: paper defaults with the entry's scene, team,
    /// envs, horizon and state (the env's own seed does not matter: the rollout reseeds).
    pub fn config(&self) -> Result<EnvConfig, EnvError> {
        let agents = parse_team(&self.team).map_err(|problem| EnvError::Config {
            field: "team",
            problem,
        })?;
        let mut config = EnvConfig::new(&self.scene, self.envs, agents);
        config.horizon = self.horizon;
        config.state = self.state;
        Ok(config)
    }

    /// A one-line name: scene, team, envs, seed, steps, horizon, state.
    pub fn label(&self) -> String {
        let horizon = self
            .horizon
            .map_or(String::new(), |h| format!(" horizon {h}"));
        let state = if self.state { " state" } else { "" };
        format!(
            "{} {} envs {} seed {} steps {}{horizon}{state}",
            self.scene, self.team, self.envs, self.seed, self.steps
        )
    }
}

/// The golden file, `schemas/conformance/golden.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoldenFile {
    /// What the file is and how it is made (for people).
    pub about: String,
    /// [`KIT_VERSION`] the digests follow.
    pub kit_version: u32,
    pub rollouts: Vec<GoldenRollout>,
}

impl GoldenFile {
    /// Parses a golden file.
    pub fn parse(text: &str) -> Result<GoldenFile, String> {
        let file: GoldenFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
        if file.kit_version != KIT_VERSION {
            return Err(format!(
                "kit_version is {}, this crona implements {KIT_VERSION}",
                file.kit_version
            ));
        }
        Ok(file)
    }

    /// The file as committed: pretty JSON, one rollout per entry, a trailing newline.
    pub fn to_text(&self) -> String {
        let mut text = serde_json::to_string_pretty(self).unwrap_or_default();
        text.push('\n');
        text
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::env::{SimVecEnv, Tensor};
    use crate::sensors::TeamPreset;

    #[test]
    fn splitmix64_matches_the_reference_outputs() {
        // The first outputs of the reference generator seeded 0 (state advances by the gamma):
        // splitmix64(k · gamma) for k = 0, 1, 2 (gamma = 0x9E3779B97F4A7C15).
        let gamma = 0x9E37_79B9_7F4A_7C15u64;
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64(gamma), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(splitmix64(gamma.wrapping_mul(2)), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn the_worked_example_of_the_readme_holds() {
        // schemas/README.md, "Conformance kit": seed 7, step 3, env 1, agent 0.
        let h0 = splitmix64(7);
        let h1 = splitmix64(h0 ^ 3);
        let h2 = splitmix64(h1 ^ 1);
        let h3 = splitmix64(h2);
        assert_eq!(h3, action_hash(7, 3, 1, 0));
        let printed = format!("{h0:016x} {h1:016x} {h2:016x} {h3:016x} {}", h3 % 8);
        assert_eq!(
            printed, WORKED_EXAMPLE,
            "update the README's worked example"
        );
        assert_eq!(action(7, 3, 1, 0), ACTION_TABLE[(h3 % 8) as usize]);
        // The first step of seed 0 for 2 envs × 2 agents, as in the README.
        let mut out = [0u8; 4];
        actions_into(0, 0, 2, &mut out);
        assert_eq!(out, FIRST_ACTIONS_SEED_0);
    }

    /// The README's worked example: h0 h1 h2 h3, h3 mod 8.
    const WORKED_EXAMPLE: &str =
        "63cbe1e459320dd7 6baa78681a99f995 10490351134c1271 98d418404b511c72 2";
    const FIRST_ACTIONS_SEED_0: [u8; 4] = [0, 1, 1, 1];

    #[test]
    fn actions_follow_the_table_and_are_mostly_forward() {
        let mut counts = [0usize; 4];
        for step in 0..500 {
            for env in 0..8 {
                for agent in 0..2 {
                    counts[action(3, step, env, agent) as usize] += 1;
                }
            }
        }
        let total = 8000.0;
        let share = counts.map(|c| c as f64 / total);
        for (got, want) in share
            .iter()
            .zip([1.0 / 8.0, 5.0 / 8.0, 1.0 / 8.0, 1.0 / 8.0])
        {
            assert!((got - want).abs() < 0.02, "{share:?}");
        }
    }

    fn studio(team: TeamPreset, envs: usize) -> SimVecEnv {
        let mut config = EnvConfig::new("studio", envs, team.agents());
        config.horizon = Some(6);
        config.state = true;
        config.threads = Some(1);
        SimVecEnv::new(&config).unwrap()
    }

    fn bytes_of(spec: &EnvSpec, batch: &Batch) -> Vec<u8> {
        let mut out = Vec::new();
        batch_bytes(spec, batch, &mut |b| out.extend_from_slice(b));
        out
    }

    /// A batch where env 1 has finished, with the expected length of its canonical bytes.
    fn finished_batch() -> (EnvSpec, Batch) {
        let mut env = studio(TeamPreset::Vla, 3);
        let spec = crate::env::VecEnv::spec(&env).clone();
        let mut batch = crate::env::VecEnv::reset(&mut env, Some(1))
            .unwrap()
            .clone();
        batch.truncated[1] = 1;
        (spec, batch)
    }

    #[test]
    fn the_bytes_are_laid_out_as_documented() {
        let (spec, batch) = finished_batch();
        let (n, a) = (spec.num_envs, spec.num_agents);
        let tensors: usize = spec
            .observations
            .iter()
            .chain(&spec.state)
            .map(|t| t.len() * t.dtype.size())
            .sum();
        let finals: usize = spec
            .observations
            .iter()
            .map(|t| t.per_env() * t.dtype.size())
            .sum();
        let texts: usize = batch.instruction_text.iter().map(|t| 4 + t.len()).sum();
        let expected = tensors + 4 * n + n + n + n * a + 4 * n + finals + 4 + 4 * 8 + texts;
        let bytes = bytes_of(&spec, &batch);
        assert_eq!(bytes.len(), expected);
        // The reward comes right after the tensors, little-endian.
        let r = &bytes[tensors..tensors + 4];
        assert_eq!(r, batch.reward[0].to_le_bytes());
        // The last text is the last agent's, length-prefixed.
        let last = batch.instruction_text.last().unwrap();
        assert!(!last.is_empty());
        let tail = &bytes[bytes.len() - last.len() - 4..];
        assert_eq!(&tail[..4], (last.len() as u32).to_le_bytes());
        assert_eq!(&tail[4..], last.as_bytes());
    }

    #[test]
    fn every_part_of_a_batch_changes_the_bytes_but_unfinished_finals_do_not() {
        let (spec, batch) = finished_batch();
        let base = bytes_of(&spec, &batch);
        let mut changed: Vec<(&str, Batch)> = Vec::new();
        let flip = |t: &mut Tensor, at: usize| match &mut t.data {
            TensorData::F32(v) => v[at] += 1.0,
            TensorData::U8(v) => v[at] ^= 1,
            TensorData::U32(v) => v[at] ^= 1,
        };
        for k in 0..batch.observations.len() {
            let mut b = batch.clone();
            let last = b.observations[k].spec.len() - 1;
            flip(&mut b.observations[k], last);
            changed.push(("observation", b));
            let mut b = batch.clone();
            let row = b.final_observations[k].spec.per_env();
            flip(&mut b.final_observations[k], row); // env 1's first element
            changed.push(("final observation", b));
        }
        for k in 0..batch.state.len() {
            let mut b = batch.clone();
            flip(&mut b.state[k], 0);
            changed.push(("state", b));
        }
        let mut b = batch.clone();
        b.reward[2] = -0.5;
        changed.push(("reward", b));
        let mut b = batch.clone();
        b.terminated[0] = 1;
        changed.push(("terminated", b));
        let mut b = batch.clone();
        b.collided[5] = 1;
        changed.push(("collided", b));
        let mut b = batch.clone();
        b.episode_id[2] ^= 1;
        changed.push(("episode id", b));
        let mut b = batch.clone();
        b.final_episode_id[1] ^= 1;
        changed.push(("final episode id", b));
        for m in 0..8 {
            let mut b = batch.clone();
            let mut v = b.metrics[1].values();
            v[m] += 1.0;
            b.metrics[1] = crate::task::EpisodeMetrics::from_values(v);
            changed.push(("metric", b));
        }
        let mut b = batch.clone();
        b.instruction_text[3] = std::sync::Arc::from("find the sink");
        changed.push(("instruction text", b));
        for (what, b) in &changed {
            assert_ne!(bytes_of(&spec, b), base, "{what}");
        }
        // Rows of envs that did not finish are no part of it.
        let mut b = batch.clone();
        flip(&mut b.final_observations[0], 0); // env 0
        b.final_episode_id[0] ^= 7;
        b.metrics[2].spl = 0.25;
        assert_eq!(bytes_of(&spec, &b), base);
    }

    #[test]
    fn a_rollout_is_the_same_for_any_thread_count_and_differs_by_seed() {
        let mut one = studio(TeamPreset::Crona, 3);
        let mut config = EnvConfig::new("studio", 3, TeamPreset::Crona.agents());
        config.horizon = Some(6);
        config.state = true;
        config.threads = Some(2);
        let mut two = SimVecEnv::new(&config).unwrap();
        let a = rollout_traced(&mut one, 5, 12, true).unwrap();
        let b = rollout_traced(&mut two, 5, 12, true).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.batches, 13);
        assert_eq!(a.batch_sha256.len(), 13);
        assert!(a.truncated > 0, "{a:?}");
        let c = rollout(&mut one, 6, 12).unwrap();
        assert_ne!(c.sha256, a.sha256);
        // Untraced digests carry the same whole digest.
        let d = rollout(&mut two, 5, 12).unwrap();
        assert_eq!(d.sha256, a.sha256);
        assert!(d.batch_sha256.is_empty());
    }
}
