//! The structure-aware fuzzer of crona-protocol, on a stable toolchain: for each request type
//! and for the client's two reply paths it builds valid encodings from arbitrary field values
//! (prost), mutates them ([`mutate`]: field-level edits that keep the encoding well-formed,
//! byte-level edits that do not, splices, blown-up repeated fields, random bytes) under a
//! seeded RNG, and runs every input under `catch_unwind` through what a server (or a client)
//! does with it: decode, check, act on a real env or a real spec.
//!
//! A panic is a crash; an input that runs over the hang threshold is a hang; an input whose
//! heap peak passes [`MEM_LIMIT`] is a memory failure; a broken oracle (a decoded message that
//! does not re-encode stably, a valid reply a client refuses, a reply the server encoded that
//! the client cannot apply) is an oracle failure. Each prints its seed, index and input hex.
//! One allocation over [`ALLOC_ABORT`] and an input running over [`ABORT_AFTER`] abort the
//! process, after printing which input it was.
//!
//! Included by `tests/fuzz.rs` (the bounded run of the test suite) and `examples/fuzz.rs`
//! (the long run); the global allocator it declares counts every binary's heap.
#![allow(dead_code, clippy::unwrap_used)]
// The counting allocator needs `unsafe impl GlobalAlloc`; it only forwards to the system one.
#![allow(unsafe_code)]

pub mod mutate;

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{
    BatchReceiver, METRIC_NAMES, SCHEMA_VERSION, WireError, batch_difference, check_version,
    decode_request, dtype_to_pb, encode_step_reply, env_config_from_pb, env_config_to_pb,
    env_spec_from_pb, env_spec_to_pb, keys,
};
use crona_sim::env::{Batch, DType, EnvConfig, EnvSpec, SimVecEnv, TensorSpec, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::scene::benchmark::scene_names;
use crona_sim::sensors::{TeamPreset, parse_team};
use prost::Message;

use mutate::{Class, Donor, Mutant, Rng, hex, input_seed, mutate};

// ---- memory ---------------------------------------------------------------------------------

/// One allocation larger than this aborts the run (a decoder asked for memory no input of its
/// size should need): 3 GiB, above the largest batch a spec may describe (2 GiB) .
pub const ALLOC_ABORT: usize = 3 << 30;
/// An input whose heap peak passes this is a memory failure. A client's receiver for the
/// largest spec that `env_spec_from_pb` accepts holds two batches of at most 2 GiB each (as
/// zeroed pages, which the kernel only backs when written).
pub const MEM_LIMIT: usize = (4 << 30) + (256 << 20);
/// An input still running after this long aborts the run (a true hang never returns).
pub const ABORT_AFTER: Duration = Duration::from_secs(60);

static HEAP: AtomicUsize = AtomicUsize::new(0);
static HEAP_PEAK: AtomicUsize = AtomicUsize::new(0);

/// The input in flight: (run seed, kind, index, start in µs since the run's epoch + 1; 0: none).
static IN_FLIGHT: [AtomicU64; 4] = [const { AtomicU64::new(0) }; 4];

/// Counts the heap in use and its peak, and refuses (and reports) absurd allocations.
pub struct Counting;

fn grew(by: usize) {
    let now = HEAP.fetch_add(by, Ordering::Relaxed) + by;
    HEAP_PEAK.fetch_max(now, Ordering::Relaxed);
}

fn too_big(size: usize) -> bool {
    if size <= ALLOC_ABORT {
        return false;
    }
    eprintln!(
        "fuzz: an allocation of {size} bytes (over {ALLOC_ABORT}) during {}; aborting",
        in_flight()
    );
    true
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if too_big(layout.size()) {
            return std::ptr::null_mut();
        }
        // SAFETY: forwards to the system allocator with the caller's layout.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if too_big(layout.size()) {
            return std::ptr::null_mut();
        }
        // SAFETY: as above; zeroed pages stay lazily backed, as without this allocator.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        HEAP.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from this allocator (the system one) with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if too_big(new_size) {
            return std::ptr::null_mut();
        }
        // SAFETY: `ptr` came from this allocator with `layout`; the caller upholds the rest.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            HEAP.fetch_sub(layout.size(), Ordering::Relaxed);
            grew(new_size);
        }
        p
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` and returns what it returned and how far the heap grew above where it started
/// (the other threads of the process count too: call it where nothing else allocates much).
pub fn heap_growth<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let before = HEAP.load(Ordering::Relaxed);
    HEAP_PEAK.store(before, Ordering::Relaxed);
    let r = f();
    (r, HEAP_PEAK.load(Ordering::Relaxed).saturating_sub(before))
}

/// The process's peak resident set (VmHWM), KiB.
pub fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Resets the peak resident set to the current one (Linux: `5` into clear_refs); whether it
/// could.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

// ---- what is fuzzed -------------------------------------------------------------------------

/// A message type and what is done with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    /// `InfoRequest`: decode, version.
    Info,
    /// `MakeRequest`: decode, version, client id, `env_config_from_pb` (and its round trip).
    Make,
    /// `ResetRequest`: decode, version, client id, token, reset of a real env.
    Reset,
    /// `StepRequest`: decode, version, owner, actions and hold checked, a real env stepped,
    /// its reply encoded in place and applied by a client's receiver.
    Step,
    /// `CloseRequest`: decode, version, owner.
    Close,
    /// `RenderRequest`: decode, version, owner, env index and scale.
    Render,
    /// `StepReply` on the client: decode, `BatchReceiver::apply` against the real spec.
    StepReply,
    /// `MakeReply` on the client: decode, `env_spec_from_pb`, `BatchReceiver::new` from the
    /// spec it accepted, and a real batch applied.
    MakeReply,
}

impl Kind {
    pub const ALL: [Kind; 8] = [
        Kind::Info,
        Kind::Make,
        Kind::Reset,
        Kind::Step,
        Kind::Close,
        Kind::Render,
        Kind::StepReply,
        Kind::MakeReply,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Info => "info",
            Kind::Make => "make",
            Kind::Reset => "reset",
            Kind::Step => "step",
            Kind::Close => "close",
            Kind::Render => "render",
            Kind::StepReply => "step_reply",
            Kind::MakeReply => "make_reply",
        }
    }

    pub fn message(self) -> &'static str {
        match self {
            Kind::Info => "InfoRequest",
            Kind::Make => "MakeRequest",
            Kind::Reset => "ResetRequest",
            Kind::Step => "StepRequest",
            Kind::Close => "CloseRequest",
            Kind::Render => "RenderRequest",
            Kind::StepReply => "StepReply",
            Kind::MakeReply => "MakeReply",
        }
    }

    pub fn from_name(s: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == s)
    }

    fn stream(self) -> u64 {
        self as u64 + 1
    }
}

fn in_flight() -> String {
    let [seed, kind, index, start] = &IN_FLIGHT;
    if start.load(Ordering::Relaxed) == 0 {
        return "no input".into();
    }
    let kind = Kind::ALL[kind.load(Ordering::Relaxed) as usize % Kind::ALL.len()];
    let (seed, index) = (seed.load(Ordering::Relaxed), index.load(Ordering::Relaxed));
    format!(
        "kind {} seed {seed} index {index} (reproduce: cargo run --release -p crona-protocol --example fuzz -- --kind {} --seed {seed} --index {index})",
        kind.name(),
        kind.name()
    )
}

/// What a run is given: two specs' envs, their real replies, a session's token and owner.
pub struct Fixture {
    /// The env the request targets act on (Studio, 3 envs, VLA team, with the state group).
    env: SimVecEnv,
    spec: EnvSpec,
    /// A client's receivers (of a full and of a compact session), kept across step-reply
    /// inputs as a client keeps its own.
    rx: [BatchReceiver; 2],
    /// The receivers the reset and step targets apply the server's replies with (full and
    /// compact): each must then hold exactly the env's batch.
    mirror: [BatchReceiver; 2],
    /// Real encoded step replies of `env`'s config (reset, steps with and without finals,
    /// with evaluation progress), and whether each is a compact session's.
    replies: Vec<(Vec<u8>, bool)>,
    /// Wire specs a server would send, each with a real batch of its spec.
    specs: Vec<(pb::EnvSpec, EnvSpec, pb::Batch)>,
    token: String,
    client_id: String,
}

fn config_a() -> EnvConfig {
    let mut c = EnvConfig::new("studio", 3, TeamPreset::Vla.agents());
    c.state = true;
    c.seed = 11;
    c.threads = Some(1);
    c
}

fn config_b() -> EnvConfig {
    let mut c = EnvConfig::new("studio", 2, parse_team("rgb+pose,depth").unwrap());
    c.seed = 5;
    c.threads = Some(1);
    c
}

/// A full and a compact session's receivers of `spec`.
fn receivers(spec: &EnvSpec) -> [BatchReceiver; 2] {
    let per_episode = env_spec_to_pb(spec, 0, spec.num_envs).per_episode;
    [
        BatchReceiver::new(spec.clone()),
        BatchReceiver::compact(spec.clone(), &per_episode).unwrap(),
    ]
}

/// Where a client's batch differs from the env's.
fn same_batch(a: &Batch, b: &Batch) -> Result<(), String> {
    match batch_difference(a, b) {
        Some(what) => Err(format!("the client's batch differs from the env's: {what}")),
        None => Ok(()),
    }
}

/// Encodes the env's batch as a full and as a compact reply, applies each with its receiver
/// and checks that both then hold exactly the env's batch.
fn mirror(batch: &Batch, reset: bool, rx: &mut [BatchReceiver; 2]) -> Result<(), String> {
    for (compact, rx) in [false, true].into_iter().zip(rx) {
        let reply = encode_step_reply(batch, reset, None, compact);
        let got = rx.apply(&batch_of(&reply)).map_err(|e| {
            format!("the client refused the server's reply (compact {compact}): {e}")
        })?;
        same_batch(got, batch).map_err(|e| format!("{e} (compact {compact})"))?;
    }
    Ok(())
}

fn batch_of(bytes: &[u8]) -> pb::Batch {
    match pb::StepReply::decode(bytes).unwrap().result {
        Some(pb::step_reply::Result::Batch(b)) => b,
        _ => unreachable!("a real reply holds a batch"),
    }
}

impl Fixture {
    pub fn new() -> Fixture {
        let config = config_a();
        let mut env = SimVecEnv::new(&config).unwrap();
        let spec = env.spec().clone();
        let (n, a) = (spec.num_envs, spec.num_agents);
        let mut policy = RandomPolicy::new(9);
        let mut actions = vec![0u8; n * a];
        let batch = env.reset(None).unwrap();
        let mut replies = vec![
            (encode_step_reply(batch, true, None, false), false),
            (encode_step_reply(batch, true, None, true), true),
        ];
        let (mut with_finals, mut t) = (0, 0);
        while with_finals < 6 || replies.len() < 48 {
            policy.act(&mut actions);
            let batch = env.step(&actions).unwrap();
            let done = (0..n).any(|i| batch.done(i));
            t += 1;
            if done || t % 9 == 0 {
                let eval = (t % 2 == 0).then(|| pb::EvalProgress {
                    episodes_done: t,
                    episodes_total: 60,
                    complete: false,
                    result_id: 0,
                    store_error: String::new(),
                });
                for compact in [false, true] {
                    replies.push((
                        encode_step_reply(batch, false, eval.as_ref(), compact),
                        compact,
                    ));
                }
                with_finals += usize::from(done);
            }
        }
        let mut specs = vec![(
            env_spec_to_pb(&spec, 0, n),
            spec.clone(),
            batch_of(&replies[0].0),
        )];
        let mut b = SimVecEnv::new(&config_b()).unwrap();
        let b_spec = b.spec().clone();
        let b_reply = encode_step_reply(b.reset(None).unwrap(), true, None, false);
        specs.push((env_spec_to_pb(&b_spec, 4, 9), b_spec, batch_of(&b_reply)));
        // The targets' env starts fresh, as the receivers that mirror it do.
        let mut env = SimVecEnv::new(&config).unwrap();
        env.reset(Some(1)).unwrap();
        let mut mirror = receivers(&spec);
        for (compact, rx) in [false, true].into_iter().zip(&mut mirror) {
            rx.apply(&batch_of(&encode_step_reply(
                env.reset(Some(1)).unwrap(),
                true,
                None,
                compact,
            )))
            .unwrap();
        }
        Fixture {
            env,
            rx: receivers(&spec),
            mirror,
            spec,
            replies,
            specs,
            token: "0123456789abcdef0123456789abcdef".into(),
            client_id: "c5eed0000000000000000000000000042".into(),
        }
    }

    /// Puts the env back in a known state after an input panicked in it.
    fn recover(&mut self) {
        let fresh = Fixture::new();
        self.env = fresh.env;
        self.rx = fresh.rx;
        self.mirror = fresh.mirror;
    }

    /// The session's token.
    pub fn token(&self) -> &str {
        &self.token
    }

    /// The session owner's client id.
    pub fn client_id(&self) -> &str {
        &self.client_id
    }
}

impl Default for Fixture {
    fn default() -> Self {
        Fixture::new()
    }
}

// ---- generators: valid encodings from arbitrary field values --------------------------------

fn version(rng: &mut Rng) -> u32 {
    if rng.chance(0.9) {
        SCHEMA_VERSION
    } else {
        rng.interesting_u32()
    }
}

fn owner(rng: &mut Rng, fx: &Fixture) -> String {
    let good = [fx.client_id.as_str()];
    if rng.chance(0.85) {
        fx.client_id.clone()
    } else {
        rng.string_from(&good)
    }
}

fn token(rng: &mut Rng, fx: &Fixture) -> String {
    if rng.chance(0.85) {
        fx.token.clone()
    } else {
        rng.string_from(&[fx.token.as_str()])
    }
}

fn dtype(rng: &mut Rng, want: pb::DType) -> i32 {
    match rng.below(10) {
        0 => rng.below(5) as i32,
        1 => rng.interesting_u32() as i32,
        _ => want as i32,
    }
}

/// A tensor that is right most of the time: name, dtype, shape and byte count each wrong now
/// and then; values drawn from `0..values` (or any byte).
fn tensor(rng: &mut Rng, name: &str, want: pb::DType, shape: &[u32], values: u8) -> pb::Tensor {
    let mut shape = shape.to_vec();
    if rng.chance(0.12) {
        match rng.below(4) {
            0 => shape.push(rng.small_or_edge(4) as u32),
            1 => {
                shape.pop();
            }
            2 if !shape.is_empty() => {
                let i = rng.index(shape.len());
                shape[i] = rng.interesting_u32();
            }
            _ => shape.reverse(),
        }
    }
    let elements = shape
        .iter()
        .fold(1usize, |acc, &d| acc.saturating_mul(d as usize))
        .min(1 << 16);
    let size = if want == pb::DType::DtypeU8 { 1 } else { 4 };
    let mut len = elements * size;
    if rng.chance(0.1) {
        len = rng.small_or_edge(len as u64 + 8).min(1 << 16) as usize;
    }
    let data: Vec<u8> = (0..len)
        .map(|_| {
            if values > 0 && rng.chance(0.97) {
                rng.below(u64::from(values)) as u8
            } else {
                rng.next_u64() as u8
            }
        })
        .collect();
    pb::Tensor {
        name: if rng.chance(0.9) {
            name.to_string()
        } else {
            rng.string_from(&[name, "action", "hold", ""])
        },
        dtype: dtype(rng, want),
        shape,
        data: data.into(),
    }
}

fn env_config(rng: &mut Rng) -> pb::EnvConfig {
    let scenes = scene_names();
    let mut teams: Vec<&str> = TeamPreset::ALL.iter().map(|t| t.name()).collect();
    teams.extend([
        "",
        "depth",
        "rgb+pose,depth",
        "pose+instruction",
        "depth+smell",
        "+,",
    ]);
    let reward = rng.chance(0.3).then(|| pb::RewardConfig {
        design: rng.small_or_edge(3) as i32,
        slack: rng.interesting_f32(),
        success_reward: rng.interesting_f32(),
        success_scale: rng.interesting_f32(),
        distance_scale: rng.interesting_f32(),
        progressive_distance_scale: rng.interesting_f32(),
        stop_penalty: rng.interesting_f32(),
    });
    let opt_f32 = |rng: &mut Rng, good: f32| {
        rng.chance(0.5).then(|| {
            if rng.chance(0.6) {
                good
            } else {
                rng.interesting_f32()
            }
        })
    };
    let depth = rng.chance(0.5).then(|| pb::DepthConfig {
        resolution: rng.chance(0.6).then(|| rng.small_or_edge(300) as u32),
        hfov_deg: opt_f32(rng, 90.0),
        max_depth_m: opt_f32(rng, 10.0),
        camera_height_m: opt_f32(rng, 1.25),
    });
    pb::EnvConfig {
        scene: rng.string_from(&scenes),
        num_envs: rng.small_or_edge(8) as u32,
        team: rng.string_from(&teams),
        split: rng.small_or_edge(3) as i32,
        order: rng.small_or_edge(3) as i32,
        seed: rng.next_u64(),
        first_env: rng.small_or_edge(8) as u32,
        total_envs: rng.chance(0.3).then(|| rng.small_or_edge(16) as u32),
        state: rng.chance(0.5),
        horizon: rng.chance(0.3).then(|| rng.small_or_edge(2000) as u32),
        reward,
        depth,
    }
}

fn eval_request(rng: &mut Rng) -> pb::EvalRequest {
    pb::EvalRequest {
        method: rng.string_from(&["crona", "random-1.0", "A_b.c+d"]),
        training_seed: rng.chance(0.5).then(|| rng.next_u64()),
        policy_mode: rng.small_or_edge(3) as i32,
        checkpoint: rng.string_from(&["runs/a.pt", ""]),
        checkpoint_hash: rng.string_from(&["ab12", ""]),
        config_json: rng.string_from(&["{}", "{\"lr\": 1e-3}", "[1]", ""]),
        source: rng.string_from(&["python", "crona-train"]),
    }
}

/// A message-level edit of a real batch: a tensor dropped, renamed, reshaped, retyped or cut,
/// finals, instructions or compact-batch fields made up.
fn perturb_batch(rng: &mut Rng, b: &mut pb::Batch, n: u32, a: u32) {
    match rng.below(8) {
        0 => {
            let _ = b.observations.pop();
            b.reward = None;
        }
        1 => {
            let envs: Vec<u32> = (0..rng.range(1, 4))
                .map(|_| rng.small_or_edge(u64::from(n)) as u32)
                .collect();
            let k = envs.len() as u32;
            let envs_data: Vec<u8> = envs.iter().flat_map(|e| e.to_le_bytes()).collect();
            let f = b.finals.get_or_insert_with(Default::default);
            f.envs = Some(pb::Tensor {
                name: "envs".into(),
                dtype: pb::DType::DtypeU32 as i32,
                shape: vec![k],
                data: envs_data.into(),
            });
        }
        2 => b.instructions.push(pb::Instruction {
            env: rng.small_or_edge(u64::from(n)) as u32,
            agent: rng.small_or_edge(u64::from(a)) as u32,
            text: rng.string_from(&["find the sofa", ""]),
        }),
        3 => {
            let k = rng.small_or_edge(u64::from(n)) as u32;
            b.started = Some(tensor(rng, "started", pb::DType::DtypeU32, &[k], n as u8));
            if rng.chance(0.5) && !b.observations.is_empty() {
                let t = b.observations.remove(rng.index(b.observations.len()));
                b.per_episode.push(t);
            }
        }
        _ => {
            let mut all: Vec<&mut pb::Tensor> = b.observations.iter_mut().collect();
            all.extend(
                [
                    &mut b.reward,
                    &mut b.terminated,
                    &mut b.truncated,
                    &mut b.collided,
                    &mut b.episode_id,
                ]
                .into_iter()
                .flatten(),
            );
            all.extend(b.state.iter_mut());
            if let Some(f) = &mut b.finals {
                all.extend(f.observations.iter_mut());
                all.extend(f.metrics.iter_mut());
                all.extend([&mut f.envs, &mut f.episode_id].into_iter().flatten());
            }
            if all.is_empty() {
                return;
            }
            let i = rng.index(all.len());
            let t = all.swap_remove(i);
            match rng.below(5) {
                0 => t.name = rng.string_from(&["reward", "depth", "envs"]),
                1 => t.dtype = rng.below(5) as i32,
                2 => {
                    if !t.shape.is_empty() {
                        let i = rng.index(t.shape.len());
                        t.shape[i] = rng.interesting_u32();
                    }
                }
                3 => {
                    let cut = rng.index(t.data.len() + 1);
                    t.data.truncate(cut);
                }
                _ => t.shape.insert(0, rng.small_or_edge(4) as u32),
            }
        }
    }
}

/// A message-level edit of a real wire spec.
fn perturb_spec(rng: &mut Rng, s: &mut pb::EnvSpec) {
    let edit_spec = |rng: &mut Rng, t: &mut pb::TensorSpec| match rng.below(6) {
        0 => t.shape.clear(),
        1 if !t.shape.is_empty() => {
            let i = rng.index(t.shape.len());
            t.shape[i] = rng.interesting_u32();
        }
        2 => t.shape.push(rng.interesting_u32()),
        3 => t.dtype = rng.small_or_edge(4) as i32,
        4 => {
            t.agents = (0..rng.below(6))
                .map(|_| rng.small_or_edge(5) as u32)
                .collect()
        }
        _ => t.name = rng.string_from(&["depth", "rgb", "pose", ""]),
    };
    for _ in 0..rng.range(1, 3) {
        match rng.below(9) {
            0 => s.num_envs = rng.interesting_u32(),
            1 => s.num_agents = rng.small_or_edge(6) as u32,
            2 => {
                let _ = s.agent_sensors.pop();
            }
            3 => s
                .agent_sensors
                .push(rng.string_from(&["depth+pose", "smell", ""])),
            4 => s.num_actions = rng.interesting_u32(),
            5 => {
                for m in s.metrics.iter_mut().filter(|m| m.name == "detect") {
                    m.high = rng.interesting_f32();
                }
            }
            6 if !s.state.is_empty() => {
                let i = rng.index(s.state.len());
                edit_spec(rng, &mut s.state[i]);
            }
            _ if !s.observations.is_empty() => {
                let i = rng.index(s.observations.len());
                edit_spec(rng, &mut s.observations[i]);
            }
            _ => s.observations.clear(),
        }
    }
}

fn error_pb(rng: &mut Rng) -> pb::Error {
    pb::Error {
        code: rng.small_or_edge(20) as i32,
        message: rng.string_from(&["session not found", ""]),
        details: [("field".to_string(), rng.string_from(&["token"]))]
            .into_iter()
            .collect(),
    }
}

/// A valid encoding of `kind` from arbitrary field values (mostly right ones); whether it is
/// exactly a real server's reply (which a client must accept); whether it is (a reply of) a
/// compact session.
fn generate(kind: Kind, rng: &mut Rng, fx: &Fixture) -> (Vec<u8>, bool, bool) {
    let (n, a) = (fx.spec.num_envs as u32, fx.spec.num_agents as u32);
    let bytes = match kind {
        Kind::Info => pb::InfoRequest {
            schema_version: version(rng),
        }
        .encode_to_vec(),
        Kind::Make => pb::MakeRequest {
            schema_version: version(rng),
            client_id: owner(rng, fx),
            config: rng.chance(0.95).then(|| env_config(rng)),
            eval: rng.chance(0.2).then(|| eval_request(rng)),
            compact_batches: rng.chance(0.3),
        }
        .encode_to_vec(),
        Kind::Reset => pb::ResetRequest {
            schema_version: version(rng),
            token: token(rng, fx),
            client_id: owner(rng, fx),
            seed: rng.chance(0.5).then(|| rng.next_u64()),
        }
        .encode_to_vec(),
        Kind::Step => pb::StepRequest {
            schema_version: version(rng),
            token: token(rng, fx),
            client_id: owner(rng, fx),
            actions: rng
                .chance(0.95)
                .then(|| tensor(rng, "actions", pb::DType::DtypeU8, &[n, a], 4)),
            hold: rng
                .chance(0.3)
                .then(|| tensor(rng, "hold", pb::DType::DtypeU8, &[n], 2)),
        }
        .encode_to_vec(),
        Kind::Close => pb::CloseRequest {
            schema_version: version(rng),
            token: token(rng, fx),
            client_id: owner(rng, fx),
        }
        .encode_to_vec(),
        Kind::Render => pb::RenderRequest {
            schema_version: version(rng),
            token: token(rng, fx),
            client_id: owner(rng, fx),
            env: rng.small_or_edge(u64::from(n)) as u32,
            pixels_per_m: rng.chance(0.6).then(|| {
                if rng.chance(0.8) {
                    rng.range(8, 256) as u32
                } else {
                    rng.interesting_u32()
                }
            }),
        }
        .encode_to_vec(),
        Kind::StepReply => {
            let (real, compact) = rng.pick(&fx.replies).clone();
            let bytes = match rng.below(10) {
                0..=5 => return (real, true, compact),
                6 => pb::StepReply {
                    result: Some(pb::step_reply::Result::Error(error_pb(rng))),
                }
                .encode_to_vec(),
                _ => {
                    let mut b = batch_of(&real);
                    for _ in 0..rng.range(1, 3) {
                        perturb_batch(rng, &mut b, n, a);
                    }
                    pb::StepReply {
                        result: Some(pb::step_reply::Result::Batch(b)),
                    }
                    .encode_to_vec()
                }
            };
            return (bytes, false, compact);
        }
        Kind::MakeReply => {
            let (wire, _, _) = rng.pick(&fx.specs);
            let mut spec = wire.clone();
            let real = rng.chance(0.5);
            if !real {
                perturb_spec(rng, &mut spec);
            }
            let reply = match rng.below(10) {
                0 => pb::make_reply::Result::Error(error_pb(rng)),
                _ => pb::make_reply::Result::Session(pb::Session {
                    server_id: "fuzz".into(),
                    session_id: "s1".into(),
                    token: fx.token.clone(),
                    spec: rng.chance(0.97).then_some(spec),
                    eval: None,
                }),
            };
            let exact =
                real && matches!(&reply, pb::make_reply::Result::Session(s) if s.spec.is_some());
            return (
                pb::MakeReply {
                    result: Some(reply),
                }
                .encode_to_vec(),
                exact,
                rng.chance(0.5),
            );
        }
    };
    (bytes, false, false)
}

/// One input of `kind`: the index-th of run `seed`.
pub struct Input {
    pub mutant: Mutant,
    /// The valid encoding it came from was a real reply (a client must accept it unchanged).
    pub exact: bool,
    /// A compact session's (step replies), or a client asking for one (make replies).
    pub compact: bool,
}

pub fn make_input(kind: Kind, seed: u64, index: u64, fx: &Fixture, max_len: usize) -> Input {
    let mut rng = Rng::new(input_seed(seed, kind.stream(), index));
    let (valid, exact, compact) = generate(kind, &mut rng, fx);
    // Donors: mostly the same type, sometimes another one.
    let mut make_donor = |rng: &mut Rng| {
        let donor_kind = if rng.chance(0.8) {
            kind
        } else {
            *rng.pick(&Kind::ALL)
        };
        generate(donor_kind, rng, fx).0
    };
    let mutant = mutate(&mut rng, &valid, &mut Donor::new(&mut make_donor), max_len);
    let exact = exact && mutant.class == Class::Valid;
    Input {
        mutant,
        exact,
        compact,
    }
}

// ---- targets --------------------------------------------------------------------------------

/// An outcome's name: `ok`, `decode`, or an error code with the field or the part it is about.
fn label(e: &WireError) -> String {
    let code = e.code.as_str_name().trim_start_matches("ERROR_CODE_");
    if let Some(f) = e.details.get("field") {
        // Indices and tensor names left out: `spec.observations[2].shape` and
        // `spec depth.dtype` read `spec.observations.shape` and `spec *.dtype`.
        let mut f = f.clone();
        while let (Some(a), Some(b)) = (f.find('['), f.find(']')) {
            if b < a {
                break;
            }
            f.replace_range(a..=b, "");
        }
        if let Some(rest) = f.strip_prefix("spec ")
            && let Some(dot) = rest.find('.')
        {
            f = format!("spec *{}", &rest[dot..]);
        }
        let top = if f.starts_with("spec") {
            f.as_str()
        } else {
            f.split('.').next().unwrap_or(&f)
        };
        return format!("{code}/{top}");
    }
    if e.code != ErrorCode::Internal {
        return code.to_string();
    }
    let m = e.message.as_str();
    let part = [
        ("has no", "missing"),
        ("got a tensor named", "name"),
        ("dtype is", "dtype"),
        ("shape is", "shape"),
        ("data has", "data_len"),
        ("finals", "finals"),
        ("instruction", "instruction"),
        ("tensors, the spec has", "count"),
        ("started", "started"),
        ("per_episode", "per_episode"),
        ("out of range", "range"),
    ]
    .iter()
    .find(|(needle, _)| m.contains(needle))
    .map(|(_, p)| *p);
    match part {
        Some(p) => format!("{code}/{p}"),
        None => code.to_string(),
    }
}

/// A decoded message must decode again from its own encoding to the same message (equal,
/// or encoding to the same bytes: a float may be NaN; a map's entries have no fixed order).
fn stable<M: Message + Default + PartialEq>(m: &M) -> Result<(), String> {
    let once = m.encode_to_vec();
    let back = M::decode(once.as_slice())
        .map_err(|e| format!("a decoded message does not decode after re-encoding: {e}"))?;
    if back != *m && back.encode_to_vec() != once {
        return Err("a decoded message re-encodes to another message".into());
    }
    Ok(())
}

fn decode<M: Message + Default + PartialEq>(
    kind: Kind,
    bytes: &[u8],
) -> Result<Result<M, String>, String> {
    match decode_request::<M>(kind.message(), bytes) {
        Ok(m) => {
            stable(&m)?;
            Ok(Ok(m))
        }
        Err(e) => {
            if e.code != ErrorCode::MalformedRequest || e.message.is_empty() {
                return Err(format!("a bad payload got {e}"));
            }
            Ok(Err("decode".into()))
        }
    }
}

/// What a server checks first on every session request (the owner and the token; the
/// service's own handlers are fuzzed against a real server in `tests/e2e`).
fn owner_and_token(fx: &Fixture, version: u32, client: &str, token: &str) -> Result<(), String> {
    check_version(version).map_err(|e| label(&e))?;
    if !keys::valid_id(client) {
        return Err("INVALID_ARGUMENT/client_id".into());
    }
    if client != fx.client_id {
        return Err("NOT_OWNER".into());
    }
    if token != fx.token {
        return Err("WRONG_TOKEN".into());
    }
    Ok(())
}

/// Runs one input: `Ok(outcome)`, or `Err` for a broken oracle.
fn run_input(kind: Kind, input: &Input, fx: &mut Fixture) -> Result<String, String> {
    let bytes = input.mutant.bytes.as_slice();
    macro_rules! decoded {
        ($t:ty) => {
            match decode::<$t>(kind, bytes)? {
                Ok(m) => m,
                Err(outcome) => return Ok(outcome),
            }
        };
    }
    let outcome = |r: Result<(), String>| Ok(r.err().unwrap_or_else(|| "ok".into()));
    match kind {
        Kind::Info => {
            let r = decoded!(pb::InfoRequest);
            outcome(check_version(r.schema_version).map_err(|e| label(&e)))
        }
        Kind::Make => {
            let r = decoded!(pb::MakeRequest);
            if let Err(e) = check_version(r.schema_version) {
                return Ok(label(&e));
            }
            if !keys::valid_id(&r.client_id) {
                return Ok("INVALID_ARGUMENT/client_id".into());
            }
            let Some(wire) = r.config else {
                return Ok("INVALID_ARGUMENT/config".into());
            };
            match env_config_from_pb(&wire) {
                Ok(c) => {
                    // What a client sends for the accepted config is accepted as the same.
                    let back = env_config_from_pb(&env_config_to_pb(&c))
                        .map_err(|e| format!("an accepted config does not round-trip: {e}"))?;
                    if back != c {
                        return Err(format!(
                            "an accepted config round-trips to another: {c:?} vs {back:?}"
                        ));
                    }
                    Ok(if r.eval.is_some() { "ok (eval)" } else { "ok" }.into())
                }
                Err(e) => {
                    if e.message.is_empty() || e.code == ErrorCode::Internal {
                        return Err(format!("a bad config got {e}"));
                    }
                    Ok(label(&e))
                }
            }
        }
        Kind::Reset => {
            let r = decoded!(pb::ResetRequest);
            if let Err(o) = owner_and_token(fx, r.schema_version, &r.client_id, &r.token) {
                return Ok(o);
            }
            let batch = fx
                .env
                .reset(r.seed)
                .map_err(|e| format!("a reset failed: {e}"))?;
            mirror(batch, true, &mut fx.mirror)?;
            Ok(if r.seed.is_some() {
                "ok (seeded)"
            } else {
                "ok"
            }
            .into())
        }
        Kind::Step => {
            let r = decoded!(pb::StepRequest);
            if let Err(o) = owner_and_token(fx, r.schema_version, &r.client_id, &r.token) {
                return Ok(o);
            }
            let Some(actions) = r.actions else {
                return Ok("ACTION_SHAPE/missing".into());
            };
            let (n, a) = (fx.spec.num_envs, fx.spec.num_agents);
            if actions.dtype != pb::DType::DtypeU8 as i32 {
                return Ok("ACTION_SHAPE/dtype".into());
            }
            if actions.shape != [n as u32, a as u32] {
                return Ok("ACTION_SHAPE/shape".into());
            }
            if actions.data.len() != n * a {
                return Ok("ACTION_SHAPE/data_len".into());
            }
            let hold = match &r.hold {
                None => None,
                Some(h) => {
                    if h.dtype != pb::DType::DtypeU8 as i32
                        || h.shape != [n as u32]
                        || h.data.len() != n
                        || h.data.iter().any(|&v| v > 1)
                    {
                        return Ok("ACTION_SHAPE/hold".into());
                    }
                    Some(h.data.iter().map(|&v| v == 1).collect::<Vec<bool>>())
                }
            };
            let stepped = match &hold {
                Some(h) => fx.env.step_holding(&actions.data, h),
                None => fx.env.step(&actions.data),
            };
            let batch = match stepped {
                Ok(b) => b,
                Err(e) => return Ok(label(&crona_protocol::env_error(&e))),
            };
            mirror(batch, false, &mut fx.mirror)?;
            Ok(if hold.is_some() { "ok (hold)" } else { "ok" }.into())
        }
        Kind::Close => {
            let r = decoded!(pb::CloseRequest);
            outcome(owner_and_token(
                fx,
                r.schema_version,
                &r.client_id,
                &r.token,
            ))
        }
        Kind::Render => {
            let r = decoded!(pb::RenderRequest);
            if let Err(o) = owner_and_token(fx, r.schema_version, &r.client_id, &r.token) {
                return Ok(o);
            }
            if r.env as usize >= fx.spec.num_envs {
                return Ok("INVALID_ARGUMENT/env".into());
            }
            if !(8..=256).contains(&r.pixels_per_m.unwrap_or(48)) {
                return Ok("INVALID_ARGUMENT/pixels_per_m".into());
            }
            Ok("ok".into())
        }
        Kind::StepReply => {
            let reply = decoded!(pb::StepReply);
            match reply.result {
                Some(pb::step_reply::Result::Batch(b)) => {
                    match fx.rx[usize::from(input.compact)].apply(&b) {
                        Ok(_) => Ok("ok".into()),
                        Err(e) if input.exact => {
                            Err(format!("the client refused a real server reply: {e}"))
                        }
                        Err(e) => Ok(label(&e)),
                    }
                }
                Some(pb::step_reply::Result::Error(e)) => {
                    let e = WireError::from_pb(e);
                    Ok(format!(
                        "error reply ({})",
                        if e.code == ErrorCode::Internal {
                            "INTERNAL"
                        } else {
                            "typed"
                        }
                    ))
                }
                None => Ok("empty reply".into()),
            }
        }
        Kind::MakeReply => {
            let reply = decoded!(pb::MakeReply);
            let session = match reply.result {
                Some(pb::make_reply::Result::Session(s)) => s,
                Some(pb::make_reply::Result::Error(_)) => return Ok("error reply".into()),
                None => return Ok("empty reply".into()),
            };
            let Some(wire) = session.spec else {
                return Ok("no spec".into());
            };
            let spec = match env_spec_from_pb(&wire) {
                Ok(s) => s,
                Err(e) if input.exact => {
                    return Err(format!("the client refused a real server's spec: {e}"));
                }
                Err(e) => return Ok(format!("spec {}", label(&e))),
            };
            // A client builds its batch from the spec it accepted and applies replies on it.
            let family = fx
                .specs
                .iter()
                .find(|(_, s, _)| {
                    s.scene == spec.scene && s.observations.len() == spec.observations.len()
                })
                .or(fx.specs.first());
            let mut rx = if input.compact {
                match BatchReceiver::compact(spec.clone(), &wire.per_episode) {
                    Ok(rx) => rx,
                    Err(e) => return Ok(format!("compact {}", label(&e))),
                }
            } else {
                BatchReceiver::new(spec.clone())
            };
            // A batch laid out as the accepted spec says (one env finished, one started) must
            // apply: whatever the receiver indexes, the spec check has made sure exists.
            let per_episode: Vec<bool> = spec
                .observations
                .iter()
                .map(|t| input.compact && wire.per_episode.contains(&t.name))
                .collect();
            if let Some(own) = batch_for(&spec, &per_episode) {
                rx.apply(&own).map_err(|e| {
                    format!("a batch laid out as the accepted spec says is refused: {e}")
                })?;
            }
            let Some((_, real, batch)) = family else {
                return Ok("ok".into());
            };
            if input.compact {
                // The real batches are a full session's: a compact receiver must refuse them
                // when the spec has per-episode observations, and may take them otherwise.
                return Ok(match rx.apply(batch) {
                    Ok(_) => "ok (compact, applied)".into(),
                    Err(e) => format!("ok (compact, batch {})", label(&e)),
                });
            }
            match rx.apply(batch) {
                Ok(_) => Ok("ok (applied)".into()),
                Err(e) if *real == spec => Err(format!(
                    "a real batch does not apply on the spec it was made for: {e}"
                )),
                Err(e) => Ok(format!("ok (batch {})", label(&e))),
            }
        }
    }
}

/// A zero batch laid out as `spec` says, with env 0 finished and (where `per_episode` flags an
/// observation, a compact session's) started; `None` when it would exceed 16 MiB.
fn batch_for(spec: &EnvSpec, per_episode: &[bool]) -> Option<pb::Batch> {
    let bytes: usize = spec
        .observations
        .iter()
        .chain(&spec.state)
        .map(|t| t.len() * t.dtype.size())
        .sum();
    if bytes > 16 << 20 {
        return None;
    }
    let tensor = |name: &str, dtype: DType, shape: Vec<usize>| pb::Tensor {
        name: name.to_string(),
        dtype: dtype_to_pb(dtype) as i32,
        data: vec![0u8; shape.iter().product::<usize>() * dtype.size()].into(),
        shape: shape.iter().map(|&d| d as u32).collect(),
    };
    let whole = |t: &TensorSpec| tensor(&t.name, t.dtype, t.shape.clone());
    let row = |t: &TensorSpec| {
        let mut shape = t.shape.clone();
        shape[0] = 1;
        tensor(&t.name, t.dtype, shape)
    };
    let (n, a) = (spec.num_envs, spec.num_agents);
    let started = per_episode.contains(&true);
    Some(pb::Batch {
        observations: spec
            .observations
            .iter()
            .zip(per_episode)
            .filter(|(_, p)| !**p)
            .map(|(t, _)| whole(t))
            .collect(),
        reward: Some(tensor("reward", DType::F32, vec![n])),
        terminated: Some(tensor("terminated", DType::U8, vec![n])),
        truncated: Some(tensor("truncated", DType::U8, vec![n])),
        collided: Some(tensor("collided", DType::U8, vec![n, a])),
        episode_id: Some(tensor("episode_id", DType::U32, vec![n])),
        state: spec.state.iter().map(whole).collect(),
        finals: Some(pb::Finals {
            envs: Some(tensor("envs", DType::U32, vec![1])),
            observations: spec.observations.iter().map(row).collect(),
            episode_id: Some(tensor("episode_id", DType::U32, vec![1])),
            metrics: METRIC_NAMES
                .iter()
                .map(|m| tensor(m, DType::F32, vec![1]))
                .collect(),
        }),
        instructions: Vec::new(),
        eval: None,
        started: started.then(|| tensor("started", DType::U32, vec![1])),
        per_episode: spec
            .observations
            .iter()
            .zip(per_episode)
            .filter(|(_, p)| **p)
            .map(|(t, _)| row(t))
            .collect(),
    })
}

// ---- the run --------------------------------------------------------------------------------

/// How a run goes.
#[derive(Clone, Debug)]
pub struct Options {
    pub seed: u64,
    /// Inputs per kind.
    pub inputs: u64,
    pub kinds: Vec<Kind>,
    /// An input that takes longer is a hang.
    pub hang: Duration,
    /// Print a progress line this often (stderr).
    pub progress: Option<Duration>,
    /// Inputs stay at most about this long.
    pub max_len: usize,
    /// Failures kept (with their input) per kind.
    pub keep: usize,
    /// Run only this input index of each kind (to reproduce one).
    pub only: Option<u64>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            seed: 1,
            inputs: 10_000,
            kinds: Kind::ALL.to_vec(),
            hang: Duration::from_secs(1),
            progress: None,
            max_len: 256 << 10,
            keep: 5,
            only: None,
        }
    }
}

/// One failing input, with what it takes to reproduce it.
#[derive(Clone, Debug)]
pub struct Failure {
    pub kind: Kind,
    /// crash, oracle, hang, memory.
    pub what: &'static str,
    pub seed: u64,
    pub index: u64,
    pub message: String,
    pub class: Class,
    pub ops: Vec<&'static str>,
    pub hex: String,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} {}: seed {} index {} ({}, {:?}): {}",
            self.kind.name(),
            self.what,
            self.seed,
            self.index,
            self.class.name(),
            self.ops,
            self.message
        )?;
        writeln!(
            f,
            "  reproduce: cargo run --release -p crona-protocol --example fuzz -- --kind {} --seed {} --index {}",
            self.kind.name(),
            self.seed,
            self.index
        )?;
        write!(f, "  input ({} bytes): {}", self.hex.len() / 2, self.hex)
    }
}

/// What one kind's run found.
#[derive(Clone, Debug)]
pub struct KindReport {
    pub kind: Kind,
    pub inputs: u64,
    /// Inputs per [`Class`], in [`Class::ALL`] order.
    pub classes: [u64; 5],
    pub outcomes: BTreeMap<String, u64>,
    pub crashes: u64,
    pub oracle: u64,
    pub hangs: u64,
    pub memory: u64,
    pub failures: Vec<Failure>,
    pub max_time: Duration,
    pub max_time_index: u64,
    /// Largest heap growth of one input, bytes.
    pub max_heap: usize,
    pub max_heap_index: u64,
    /// Peak resident set while this kind ran (since a reset where the kernel allows one,
    /// else of the process so far), KiB.
    pub peak_rss_kb: Option<u64>,
    pub rss_reset: bool,
    pub wall: Duration,
    pub bytes: u64,
    pub max_len: usize,
}

impl KindReport {
    pub fn failed(&self) -> u64 {
        self.crashes + self.oracle + self.hangs + self.memory
    }

    pub fn ok(&self) -> u64 {
        self.outcomes
            .iter()
            .filter(|(k, _)| k.starts_with("ok"))
            .map(|(_, v)| v)
            .sum()
    }
}

impl std::fmt::Display for KindReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mib = |b: f64| b / (1024.0 * 1024.0);
        writeln!(
            f,
            "{} ({}): {} inputs in {:.1} s, {} crashes, {} hangs (> threshold), {} oracle failures, {} memory failures",
            self.kind.name(),
            self.kind.message(),
            self.inputs,
            self.wall.as_secs_f64(),
            self.crashes,
            self.hangs,
            self.oracle,
            self.memory
        )?;
        writeln!(
            f,
            "  max per-input time {:.3} ms (index {}); max per-input heap growth {:.2} MiB (index {}); peak RSS {}{}",
            self.max_time.as_secs_f64() * 1e3,
            self.max_time_index,
            mib(self.max_heap as f64),
            self.max_heap_index,
            self.peak_rss_kb
                .map(|k| format!("{:.1} MiB", k as f64 / 1024.0))
                .unwrap_or_else(|| "n/a".into()),
            if self.rss_reset {
                ""
            } else {
                " (process so far)"
            }
        )?;
        let classes: Vec<String> = Class::ALL
            .iter()
            .zip(self.classes)
            .map(|(c, n)| format!("{} {n}", c.name()))
            .collect();
        writeln!(
            f,
            "  inputs: {}; mean {:.0} bytes, max {}",
            classes.join(", "),
            self.bytes as f64 / self.inputs.max(1) as f64,
            self.max_len
        )?;
        let mut outcomes: Vec<(&String, &u64)> = self.outcomes.iter().collect();
        outcomes.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        let shown: Vec<String> = outcomes
            .iter()
            .map(|(k, v)| format!("{k} {:.1}%", **v as f64 * 100.0 / self.inputs.max(1) as f64))
            .collect();
        write!(
            f,
            "  {} distinct outcomes: {}",
            outcomes.len(),
            shown.join(", ")
        )?;
        for failure in &self.failures {
            write!(f, "\n  {failure}")?;
        }
        Ok(())
    }
}

static LAST_PANIC: Mutex<String> = Mutex::new(String::new());

/// Runs the fuzzer; one report per kind.
pub fn run(opts: &Options) -> Vec<KindReport> {
    run_with(opts, &mut |_| {})
}

/// [`run`], handing each kind's report to `done` as soon as the kind is through.
pub fn run_with(opts: &Options, done: &mut dyn FnMut(&KindReport)) -> Vec<KindReport> {
    let mut fx = Fixture::new();
    let epoch = Instant::now();
    let watching = std::sync::Arc::new(AtomicBool::new(true));
    let watchdog = {
        let watching = watching.clone();
        std::thread::spawn(move || {
            while watching.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let start = IN_FLIGHT[3].load(Ordering::Relaxed);
                let now = epoch.elapsed().as_micros() as u64 + 1;
                if start != 0 && now.saturating_sub(start) > ABORT_AFTER.as_micros() as u64 {
                    eprintln!(
                        "fuzz: {} has run for over {ABORT_AFTER:?}; aborting",
                        in_flight()
                    );
                    std::process::abort();
                }
            }
        })
    };
    let previous_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|info| {
        if let Ok(mut last) = LAST_PANIC.lock() {
            *last = info.to_string();
        }
    }));
    let mut reports = Vec::new();
    for &kind in &opts.kinds {
        let report = run_kind(kind, opts, &mut fx, epoch);
        done(&report);
        reports.push(report);
    }
    std::panic::set_hook(previous_hook);
    watching.store(false, Ordering::Relaxed);
    let _ = watchdog.join();
    reports
}

fn run_kind(kind: Kind, opts: &Options, fx: &mut Fixture, epoch: Instant) -> KindReport {
    let rss_reset = reset_peak_rss();
    let mut report = KindReport {
        kind,
        inputs: 0,
        classes: [0; 5],
        outcomes: BTreeMap::new(),
        crashes: 0,
        oracle: 0,
        hangs: 0,
        memory: 0,
        failures: Vec::new(),
        max_time: Duration::ZERO,
        max_time_index: 0,
        max_heap: 0,
        max_heap_index: 0,
        peak_rss_kb: None,
        rss_reset,
        wall: Duration::ZERO,
        bytes: 0,
        max_len: 0,
    };
    let start = Instant::now();
    let mut last_progress = Instant::now();
    let indices = match opts.only {
        Some(i) => i..i + 1,
        None => 0..opts.inputs,
    };
    for index in indices {
        let made = catch_unwind(AssertUnwindSafe(|| {
            make_input(kind, opts.seed, index, fx, opts.max_len)
        }));
        let Ok(input) = made else {
            // The harness itself failed to make the input: as bad as a crash.
            report.inputs += 1;
            report.crashes += 1;
            let message = LAST_PANIC.lock().map(|m| m.clone()).unwrap_or_default();
            if report.failures.len() < opts.keep {
                report.failures.push(Failure {
                    kind,
                    what: "harness crash",
                    seed: opts.seed,
                    index,
                    message,
                    class: Class::Noise,
                    ops: Vec::new(),
                    hex: String::new(),
                });
            }
            continue;
        };
        report.inputs += 1;
        report.classes[Class::ALL
            .iter()
            .position(|&c| c == input.mutant.class)
            .unwrap_or(0)] += 1;
        report.bytes += input.mutant.bytes.len() as u64;
        report.max_len = report.max_len.max(input.mutant.bytes.len());
        IN_FLIGHT[0].store(opts.seed, Ordering::Relaxed);
        IN_FLIGHT[1].store(kind as u64, Ordering::Relaxed);
        IN_FLIGHT[2].store(index, Ordering::Relaxed);
        IN_FLIGHT[3].store(epoch.elapsed().as_micros() as u64 + 1, Ordering::Relaxed);
        let heap_before = HEAP.load(Ordering::Relaxed);
        HEAP_PEAK.store(heap_before, Ordering::Relaxed);
        let t0 = Instant::now();
        let result = catch_unwind(AssertUnwindSafe(|| run_input(kind, &input, fx)));
        let dt = t0.elapsed();
        IN_FLIGHT[3].store(0, Ordering::Relaxed);
        let heap = HEAP_PEAK
            .load(Ordering::Relaxed)
            .saturating_sub(heap_before);
        let fail = |what: &'static str, message: String, report: &mut KindReport| {
            if report.failures.len() < opts.keep {
                report.failures.push(Failure {
                    kind,
                    what,
                    seed: opts.seed,
                    index,
                    message,
                    class: input.mutant.class,
                    ops: input.mutant.ops.clone(),
                    hex: hex(&input.mutant.bytes),
                });
            }
        };
        match result {
            Ok(Ok(outcome)) => *report.outcomes.entry(outcome).or_default() += 1,
            Ok(Err(broken)) => {
                report.oracle += 1;
                *report.outcomes.entry("ORACLE FAILURE".into()).or_default() += 1;
                fail("oracle", broken, &mut report);
            }
            Err(_) => {
                report.crashes += 1;
                *report.outcomes.entry("CRASH".into()).or_default() += 1;
                let message = LAST_PANIC.lock().map(|m| m.clone()).unwrap_or_default();
                fail("crash", message, &mut report);
                fx.recover();
            }
        }
        if dt > opts.hang {
            report.hangs += 1;
            fail("hang", format!("took {dt:?}"), &mut report);
        }
        if heap > MEM_LIMIT {
            report.memory += 1;
            fail("memory", format!("heap grew by {heap} bytes"), &mut report);
        }
        if dt > report.max_time {
            report.max_time = dt;
            report.max_time_index = index;
        }
        if heap > report.max_heap {
            report.max_heap = heap;
            report.max_heap_index = index;
        }
        if let Some(every) = opts.progress
            && last_progress.elapsed() >= every
        {
            last_progress = Instant::now();
            eprintln!(
                "[{}] {}/{} inputs, {:.1} s, {} crashes, {} hangs, {} oracle, peak RSS {} KiB",
                kind.name(),
                report.inputs,
                opts.inputs,
                start.elapsed().as_secs_f64(),
                report.crashes,
                report.hangs,
                report.oracle,
                peak_rss_kb().unwrap_or(0)
            );
        }
    }
    report.wall = start.elapsed();
    report.peak_rss_kb = peak_rss_kb();
    report
}
