//! Request handlers: decode, check (crona-protocol decodes and checks every request), act,
//! encode. Each returns the reply bytes; errors become
//! the reply type's typed error, and a panic becomes an INTERNAL error, never a crash.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::OnceLock;

use crona_protocol::keys::{self, SessionOp};
use crona_protocol::pb::{self, ErrorCode};
use crona_protocol::{
    SCHEMA_VERSION, WireError, check_version, decode_request, encode_step_reply,
    env_config_from_pb, env_error, env_spec_to_pb, envs_within, max_step_reply_bytes, step_actions,
    step_args,
};
use crona_render::{Overlay, Style};
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::scene::benchmark::BENCHMARK_SCENES;
use crona_sim::sensors::{Sensor, TeamPreset};
use crona_sim::task::benchmark_episodes;
use crona_sim::world::benchmark_world;
use prost::Message;
use zenoh::Wait;
use zenoh::query::Query;

use super::Job;
use super::eval::{self, EvalState};
use super::sessions::{Session, SessionEnv, Sessions};

/// A worker: takes jobs until told to stop.
pub(crate) fn work(jobs: &flume::Receiver<Job>, sessions: &Sessions) {
    while let Ok(job) = jobs.recv() {
        match job {
            Job::Stop => return,
            Job::LeaseStarted(client) => sessions.lease_started(&client),
            Job::LeaseEnded(client) => {
                let n = sessions.lease_ended(&client);
                if n > 0 {
                    eprintln!("crona serve: client {client} went away; reclaimed {n} session(s)");
                }
            }
            Job::Info(q) => answer(&q, sessions, Kind::Info),
            Job::Make(q) => answer(&q, sessions, Kind::Make),
            Job::Session(q) => answer(&q, sessions, Kind::Session),
        }
    }
}

#[derive(Clone, Copy)]
enum Kind {
    Info,
    Make,
    Session,
}

/// Handles one query and sends exactly one reply.
fn answer(query: &Query, sessions: &Sessions, kind: Kind) {
    let key = query.key_expr().as_str().to_string();
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let op = keys::parse_session(&key).map(|(_, op)| op);
    let reply = catch_unwind(AssertUnwindSafe(|| {
        if !matches!(kind, Kind::Info) && !keys::is_concrete(&key) {
            return Err(ambiguous(&key, kind, &sessions.server_id));
        }
        if payload.len() > sessions.limits.max_payload_bytes {
            return Err(WireError::new(
                ErrorCode::PayloadTooLarge,
                format!(
                    "the request has {} bytes; this server accepts at most {} (max_payload_bytes)",
                    payload.len(),
                    sessions.limits.max_payload_bytes
                ),
            )
            .detail("allowed", sessions.limits.max_payload_bytes.to_string())
            .detail("got", payload.len().to_string()));
        }
        match kind {
            Kind::Info => info(&payload, sessions),
            Kind::Make => make(&payload, sessions),
            Kind::Session => session(&key, &payload, sessions),
        }
    }))
    .unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        Err(WireError::new(
            ErrorCode::Internal,
            format!("internal error: {what}"),
        ))
    });
    let max = sessions.limits.max_reply_bytes;
    let bytes = match reply {
        Ok(bytes) if bytes.len() > max => {
            error_reply(kind, op, &oversized(&key, kind, op, bytes.len(), max))
        }
        Ok(bytes) => bytes,
        Err(e) => error_reply(kind, op, &e),
    };
    send(
        query,
        &reply_key(&key, &sessions.server_id, kind),
        bytes,
        kind,
        op,
    );
}

/// The key a reply goes out on: this server's own concrete key, never the query's wildcard.
/// Zenoh's default consolidation keeps one reply per key expression, so the replies of several
/// servers to `crona/v1/server/*/info` on that one wildcard key would be merged into one.
fn reply_key(key: &str, server: &str, kind: Kind) -> String {
    match kind {
        Kind::Info => keys::info(server),
        Kind::Make => keys::make(server),
        Kind::Session if keys::is_concrete(key) => key.to_string(),
        // AMBIGUOUS_KEY: this server's session keys (a query routed here intersects them).
        Kind::Session => keys::sessions_of(server),
    }
}

/// Sends a reply. One that cannot be sent is logged and answered with INTERNAL instead (a
/// client that gave up gets no error here: Zenoh drops the reply quietly).
fn send(query: &Query, key: &str, bytes: Vec<u8>, kind: Kind, op: Option<SessionOp>) {
    let len = bytes.len();
    let Err(e) = query.reply(key, bytes).wait() else {
        return;
    };
    eprintln!(
        "crona serve: the {len}-byte reply to {} could not be sent on {key}: {e}; answering INTERNAL",
        query.key_expr()
    );
    let error = WireError::new(
        ErrorCode::Internal,
        format!("the server could not send its {len}-byte reply: {e}; the request may be retried"),
    );
    if let Err(e) = query
        .reply(query.key_expr().clone(), error_reply(kind, op, &error))
        .wait()
    {
        eprintln!(
            "crona serve: the INTERNAL reply to {} could not be sent either: {e}",
            query.key_expr()
        );
    }
}

/// AMBIGUOUS_KEY: a make or session operation on a key with a wildcard, which could reach
/// several servers (or sessions) at once.
fn ambiguous(key: &str, kind: Kind, server: &str) -> WireError {
    let one = match kind {
        Kind::Make => format!("make names one server, e.g. {}", keys::make(server)),
        _ => format!(
            "a session operation names one server and one session, e.g. crona/v1/server/{server}/session/{{session_id}}/step"
        ),
    };
    WireError::new(
        ErrorCode::AmbiguousKey,
        format!(
            "the key {key} holds a wildcard, so it may reach several servers or sessions: {one}; \
             only info may be asked of many servers at once ({})",
            keys::ALL_INFO
        ),
    )
    .detail("key", key)
}

/// A reply over `max_reply_bytes`, replaced by an error: a render's map is the client's choice
/// (LIMIT_EXCEEDED); any other reply was sized at make, so it is the server's fault (INTERNAL,
/// logged).
fn oversized(key: &str, kind: Kind, op: Option<SessionOp>, len: usize, max: usize) -> WireError {
    if matches!((kind, op), (Kind::Session, Some(SessionOp::Render))) {
        return WireError::new(
            ErrorCode::LimitExceeded,
            format!(
                "the map is {len} bytes, over this server's max_reply_bytes {max}; ask for fewer pixels_per_m"
            ),
        )
        .detail("limit", "max_reply_bytes")
        .detail("allowed", max.to_string())
        .detail("requested", len.to_string());
    }
    eprintln!(
        "crona serve: the reply to {key} is {len} bytes, over max_reply_bytes {max} that make \
         allowed for (a bug in the reply bound); answering INTERNAL"
    );
    WireError::new(
        ErrorCode::Internal,
        format!(
            "the reply is {len} bytes, over this server's max_reply_bytes {max}, which make should have refused; please report it"
        ),
    )
}

/// The reply message of `kind`/`op` holding `e`.
fn error_reply(kind: Kind, op: Option<SessionOp>, e: &WireError) -> Vec<u8> {
    let e = e.to_pb();
    match (kind, op) {
        (Kind::Info, _) => pb::InfoReply {
            result: Some(pb::info_reply::Result::Error(e)),
        }
        .encode_to_vec(),
        (Kind::Make, _) => pb::MakeReply {
            result: Some(pb::make_reply::Result::Error(e)),
        }
        .encode_to_vec(),
        (Kind::Session, Some(SessionOp::Close)) => pb::CloseReply {
            result: Some(pb::close_reply::Result::Error(e)),
        }
        .encode_to_vec(),
        (Kind::Session, Some(SessionOp::Render)) => pb::RenderReply {
            result: Some(pb::render_reply::Result::Error(e)),
        }
        .encode_to_vec(),
        (Kind::Session, _) => pb::StepReply {
            result: Some(pb::step_reply::Result::Error(e)),
        }
        .encode_to_vec(),
    }
}

/// Facts about the benchmark scenes, computed once.
fn scene_infos() -> &'static [pb::SceneInfo] {
    static INFOS: OnceLock<Vec<pb::SceneInfo>> = OnceLock::new();
    INFOS.get_or_init(|| {
        BENCHMARK_SCENES
            .iter()
            .filter_map(|s| {
                let world = benchmark_world(s.name).ok()?;
                let episodes = benchmark_episodes(s.name).ok()?;
                let count = |split| episodes.split(split).len() as u32;
                Some(pb::SceneInfo {
                    name: s.name.to_string(),
                    scene_hash: s.hash.to_string(),
                    nodes: world.grid().len() as u32,
                    horizon: s.horizon,
                    train_episodes: count(crona_sim::task::Split::Train),
                    val_episodes: count(crona_sim::task::Split::Val),
                })
            })
            .collect()
    })
}

fn info(payload: &[u8], sessions: &Sessions) -> Result<Vec<u8>, WireError> {
    let request: pb::InfoRequest = decode_request("InfoRequest", payload)?;
    check_version(request.schema_version)?;
    let (open, envs) = sessions.load();
    let l = sessions.limits;
    let info = pb::ServerInfo {
        server_id: sessions.server_id.clone(),
        crona_version: env!("CARGO_PKG_VERSION").to_string(),
        schema_versions: vec![SCHEMA_VERSION],
        scenes: scene_infos().to_vec(),
        teams: TeamPreset::ALL
            .iter()
            .map(|t| pb::TeamInfo {
                name: t.name().to_string(),
                agent_sensors: t.agents().iter().map(|a| a.to_string()).collect(),
            })
            .collect(),
        sensors: Sensor::ALL.iter().map(|s| s.name().to_string()).collect(),
        limits: Some(pb::Limits {
            max_sessions: l.max_sessions as u32,
            max_envs_per_session: l.max_envs_per_session as u32,
            max_total_envs: l.max_total_envs as u32,
            max_payload_bytes: l.max_payload_bytes as u64,
            max_reply_bytes: l.max_reply_bytes as u64,
        }),
        sessions: open as u32,
        envs: envs as u32,
    };
    Ok(pb::InfoReply {
        result: Some(pb::info_reply::Result::Info(info)),
    }
    .encode_to_vec())
}

fn make(payload: &[u8], sessions: &Sessions) -> Result<Vec<u8>, WireError> {
    let request: pb::MakeRequest = decode_request("MakeRequest", payload)?;
    check_version(request.schema_version)?;
    if !keys::valid_id(&request.client_id) {
        return Err(WireError::invalid(
            "client_id",
            format!(
                "{:?} must be 1–64 characters of [a-z0-9_-]",
                request.client_id
            ),
        ));
    }
    if !sessions.lease_alive(&request.client_id) {
        let key = keys::client_alive(&request.client_id);
        return Err(WireError::new(
            ErrorCode::NoLease,
            format!(
                "client {} has no lease: declare the liveliness token {key} first",
                request.client_id
            ),
        )
        .detail("lease_key", key));
    }
    let mut wire = request.config.ok_or_else(|| {
        WireError::invalid("config", "missing: a make request needs an EnvConfig")
    })?;
    if request.eval.is_some() {
        eval::eval_wire_config(&mut wire);
    }
    let mut config = env_config_from_pb(&wire)?;
    config.audio.ir_cache_mb = sessions.ir_cache_mb();
    let eval_request = request
        .eval
        .as_ref()
        .map(|r| eval::check_request(r, &config))
        .transpose()?;
    check_reply_size(
        &config,
        eval_request.is_some(),
        sessions.limits.max_reply_bytes,
    )?;
    let reservation = sessions.reserve(config.num_envs)?;
    let built = SimVecEnv::new(&config)
        .map_err(|e| env_error(&e))
        .and_then(|sim| {
            let eval = eval_request
                .clone()
                .map(|(plan, submission, mode)| EvalState::new(plan, &sim, submission, mode))
                .transpose()?;
            Ok(SessionEnv { sim, eval })
        });
    let env = match built {
        Ok(env) => env,
        Err(e) => {
            sessions.release(reservation);
            return Err(e);
        }
    };
    let total = config.total_envs.unwrap_or(config.num_envs);
    let spec = env_spec_to_pb(env.sim.spec(), config.first_env, total);
    let entry = Session {
        token: String::new(),
        client: request.client_id,
        num_envs: config.num_envs,
        first_env: config.first_env,
        total_envs: total,
        compact: request.compact_batches,
        env: std::sync::Mutex::new(env),
    };
    let (session_id, token) = sessions.insert(reservation, entry)?;
    Ok(pb::MakeReply {
        result: Some(pb::make_reply::Result::Session(pb::Session {
            server_id: sessions.server_id.clone(),
            session_id,
            token,
            spec: Some(spec),
            eval: eval_request.map(|(plan, _, _)| eval::plan_to_pb(&plan)),
        })),
    }
    .encode_to_vec())
}

/// Refuses a session whose largest reply could exceed `max_reply_bytes` (before anything is
/// built): the transport would drop it, and the request would go unanswered.
fn check_reply_size(
    config: &EnvConfig,
    eval: bool,
    max_reply_bytes: usize,
) -> Result<(), WireError> {
    let needed = max_step_reply_bytes(config, eval);
    let allowed = max_reply_bytes as u64;
    if needed <= allowed {
        return Ok(());
    }
    let fit = envs_within(config, eval, allowed);
    let advice = if fit > 0 {
        format!(
            "at most {fit} envs of this team and config fit in one session; spread the rest over more sessions or servers, or use smaller observations"
        )
    } else {
        "not even one env of this team and config fits; use smaller observations (a lower depth resolution, fewer sensors) or a server with a larger --max-reply-bytes".to_string()
    };
    Err(WireError::new(
        ErrorCode::LimitExceeded,
        format!(
            "a reply of this session ({} envs) could take {needed} bytes, over this server's max_reply_bytes {allowed}: {advice}",
            config.num_envs
        ),
    )
    .detail("limit", "max_reply_bytes")
    .detail("allowed", allowed.to_string())
    .detail("requested", needed.to_string()))
}

fn session(key: &str, payload: &[u8], sessions: &Sessions) -> Result<Vec<u8>, WireError> {
    let Some((id, op)) = keys::parse_session(key) else {
        return Err(WireError::invalid(
            "key",
            format!("{key}: the last chunk must be one of reset, step, close, render"),
        ));
    };
    match op {
        SessionOp::Reset => {
            let r: pb::ResetRequest = decode_request("ResetRequest", payload)?;
            check_version(r.schema_version)?;
            let entry = sessions.get_owned(id, &r.token, &r.client_id)?;
            let mut env = entry.lock()?;
            let SessionEnv { sim, eval } = &mut *env;
            if let Some(eval) = eval.as_ref() {
                eval.tracker
                    .check_reset(r.seed)
                    .map_err(|e| eval::eval_error(&e))?;
            }
            let batch = sim.reset(r.seed).map_err(|e| env_error(&e))?;
            let progress = eval.as_mut().map(|eval| {
                eval.tracker.on_reset();
                eval.progress()
            });
            Ok(encode_step_reply(
                batch,
                true,
                progress.as_ref(),
                entry.compact,
            ))
        }
        SessionOp::Step => {
            let r: pb::StepRequest = decode_request("StepRequest", payload)?;
            check_version(r.schema_version)?;
            let entry = sessions.get_owned(id, &r.token, &r.client_id)?;
            let mut env = entry.lock()?;
            let SessionEnv { sim, eval } = &mut *env;
            let (n, a) = (sim.spec().num_envs, sim.spec().num_agents);
            let actions = step_actions(&r, n, a)?;
            if let Some(eval) = eval.as_ref() {
                eval.tracker
                    .check_step()
                    .map_err(|e| eval::eval_error(&e))?;
            }
            let args = step_args(actions, r.hold.as_ref(), n, a)?;
            let batch = match &args.hold {
                Some(hold) => sim.step_holding(args.actions, hold),
                None => sim.step(args.actions),
            }
            .map_err(|e| env_error(&e))?;
            let progress = match eval.as_mut() {
                Some(eval) => {
                    eval.on_step(batch, sessions.sink.as_ref())?;
                    Some(eval.progress())
                }
                None => None,
            };
            Ok(encode_step_reply(
                batch,
                false,
                progress.as_ref(),
                entry.compact,
            ))
        }
        SessionOp::Close => {
            let r: pb::CloseRequest = decode_request("CloseRequest", payload)?;
            check_version(r.schema_version)?;
            let envs = sessions.close(id, &r.token, &r.client_id)?;
            Ok(pb::CloseReply {
                result: Some(pb::close_reply::Result::Closed(pb::Closed {
                    envs: envs as u32,
                })),
            }
            .encode_to_vec())
        }
        SessionOp::Render => {
            let r: pb::RenderRequest = decode_request("RenderRequest", payload)?;
            check_version(r.schema_version)?;
            let entry = sessions.get_owned(id, &r.token, &r.client_id)?;
            render_env(&entry, &r)
        }
    }
}

fn render_env(entry: &Session, r: &pb::RenderRequest) -> Result<Vec<u8>, WireError> {
    let env_index = r.env as usize;
    if env_index >= entry.num_envs {
        return Err(WireError::invalid(
            "env",
            format!("is {env_index}, must be in 0..{}", entry.num_envs),
        ));
    }
    let px = r.pixels_per_m.unwrap_or(48);
    if !(8..=256).contains(&px) {
        return Err(WireError::invalid(
            "pixels_per_m",
            format!("is {px}, must be in 8..=256"),
        ));
    }
    let guard = entry.lock()?;
    if guard.eval.is_some() {
        return Err(WireError::new(
            ErrorCode::Forbidden,
            "evaluation sessions do not render: the map shows the targets, which a policy under evaluation may not see",
        ));
    }
    let env = &guard.sim;
    let world = env.world().clone();
    // Keep images bounded: the map's longer side at most MAX_RENDER_SIDE_PX.
    let file = world.scene().file();
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for r in &file.rooms {
        for k in 0..2 {
            lo[k] = lo[k].min(r.min_m[k]);
            hi[k] = hi[k].max(r.max_m[k]);
        }
    }
    let extent_m = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let most = (MAX_RENDER_SIDE_PX / extent_m).floor().max(8.0) as u32;
    if px > most {
        return Err(WireError::invalid(
            "pixels_per_m",
            format!("is {px}; this scene ({extent_m:.0} m across) allows at most {most}"),
        ));
    }
    let runner = env.runner(env_index);
    let overlay = Overlay {
        title: Some(format!(
            "{} | env {} (global {}) | episode {} | t = {}",
            env.spec().scene,
            env_index,
            entry.first_env + env_index,
            env.episode_id(env_index),
            runner.t()
        )),
        subtitle: Some(format!("{} of {} envs", entry.num_envs, entry.total_envs)),
        agent_starts: env
            .poses(env_index)
            .iter()
            .map(|p| (p.node, p.heading))
            .collect(),
        targets: runner
            .targets()
            .filter(|(_, found)| !found)
            .map(|(t, _)| world.target_objects()[t].object)
            .collect(),
        trajectories: Vec::new(),
    };
    drop(guard);
    let style = Style {
        px_per_m: Some(px as f32),
        ..Style::default()
    };
    let png = crona_render::birds_eye(&world, &overlay, &style)
        .map_err(|e| WireError::new(ErrorCode::Internal, format!("render: {e}")))?;
    let (width, height) = png_size(&png);
    Ok(pb::RenderReply {
        result: Some(pb::render_reply::Result::Image(pb::Image {
            png: png.into(),
            width,
            height,
        })),
    }
    .encode_to_vec())
}

/// Longest side of a rendered map, pixels.
const MAX_RENDER_SIDE_PX: f32 = 4096.0;

/// Width and height from a PNG's IHDR chunk.
fn png_size(png: &[u8]) -> (u32, u32) {
    let be = |at: usize| {
        png.get(at..at + 4)
            .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
            .unwrap_or(0)
    };
    (be(16), be(20))
}
