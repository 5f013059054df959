//! [`RemoteVecEnv`]: a vectorized env whose envs live on one or more crona servers.

use std::sync::Arc;
use std::time::Duration;

use crona_protocol::keys::{self, SessionOp};
use crona_protocol::{
    BatchReceiver, close_request, env_spec_from_pb, make_request, pb, render_request,
    reset_request, step_request,
};
use crona_sim::env::{
    Batch, EnvConfig, EnvError, EnvSpec, TensorData, VecEnv, check_actions, check_hold,
};
use prost::Message;

use crate::conn::{Connection, Pending, empty_reply, server_error};
use crate::error::ClientError;

/// One session on one server: a contiguous run of the env's envs.
struct Shard {
    server: String,
    session: String,
    token: String,
    /// Index of the shard's first env within this vectorized env.
    offset: usize,
    num_envs: usize,
    rx: BatchReceiver,
    closed: bool,
}

impl Shard {
    fn key(&self, op: SessionOp) -> String {
        keys::session(&self.server, &self.session, op)
    }
}

/// A vectorized env served remotely; implements the same [`VecEnv`] as the in-process env,
/// and for the same config gives bit-identical batches. Its envs may be spread over several
/// servers ([`RemoteVecEnv::make_spread`]): each holds a shard, stepped in parallel, and the
/// shards together play exactly the episodes one env of the whole size would.
pub struct RemoteVecEnv {
    conn: Arc<Connection>,
    shards: Vec<Shard>,
    spec: EnvSpec,
    /// The whole batch when there are several shards (one shard's batch is used as is).
    merged: Option<Batch>,
    /// Evaluation sessions: what the session plays, and how far it is (from the last reply).
    eval_plan: Option<pb::EvalPlan>,
    eval_progress: Option<pb::EvalProgress>,
}

fn backend(e: ClientError) -> EnvError {
    EnvError::Backend(Box::new(e))
}

impl RemoteVecEnv {
    fn step_with(&mut self, actions: &[u8], hold: Option<&[bool]>) -> Result<&Batch, EnvError> {
        // Checked here first, so a bad batch reaches no shard (and none steps alone).
        check_actions(actions, &self.spec)?;
        let a = self.spec.num_agents;
        let client_id = self.conn.client_id().to_string();
        self.exchange(SessionOp::Step, "step", |s| {
            let rows = &actions[s.offset * a..(s.offset + s.num_envs) * a];
            let hold = hold.map(|hold| &hold[s.offset..s.offset + s.num_envs]);
            step_request(&s.token, &client_id, rows, (s.num_envs, a), hold).encode_to_vec()
        })
        .map_err(backend)
    }

    /// Makes the env as one session on `server`.
    pub fn make(
        conn: &Arc<Connection>,
        server: &str,
        config: &EnvConfig,
    ) -> Result<RemoteVecEnv, ClientError> {
        RemoteVecEnv::make_spread(conn, &[server.to_string()], config)
    }

    /// [`RemoteVecEnv::make`] without compact batches: every reply carries every observation
    /// in full, the instruction embedding of every env included (what a client that does not
    /// set `MakeRequest.compact_batches` gets). The batches are the same; only the bytes on the
    /// wire differ. For benchmarks and tests.
    pub fn make_full(
        conn: &Arc<Connection>,
        server: &str,
        config: &EnvConfig,
    ) -> Result<RemoteVecEnv, ClientError> {
        RemoteVecEnv::make_shards(conn, &[server.to_string()], config, None, false)
    }

    /// Makes the env on every live server, spread as evenly as possible.
    pub fn make_on_all(
        conn: &Arc<Connection>,
        config: &EnvConfig,
    ) -> Result<RemoteVecEnv, ClientError> {
        let servers = conn.wait_for_servers(1, conn.timeouts.discovery)?;
        RemoteVecEnv::make_spread(conn, &servers, config)
    }

    /// Makes an evaluation session on `server`: it plays the scene's fixed test set once per
    /// episode and the server records every episode (see `EvalRequest` in the schema).
    /// `config.split`/`order` are set to val/sequential; everything else the protocol forbids
    /// is refused by the server with a FORBIDDEN error.
    pub fn make_eval(
        conn: &Arc<Connection>,
        server: &str,
        config: &EnvConfig,
        eval: pb::EvalRequest,
    ) -> Result<RemoteVecEnv, ClientError> {
        let mut config = config.clone();
        config.split = crona_sim::task::Split::Val;
        config.order = crona_sim::env::EpisodeOrder::Sequential;
        RemoteVecEnv::make_shards(conn, &[server.to_string()], &config, Some(eval), true)
    }

    /// Makes the env spread over `servers` in order: server k gets a contiguous run of envs
    /// (as equal as possible; servers beyond `num_envs` get none).
    pub fn make_spread(
        conn: &Arc<Connection>,
        servers: &[String],
        config: &EnvConfig,
    ) -> Result<RemoteVecEnv, ClientError> {
        RemoteVecEnv::make_shards(conn, servers, config, None, true)
    }

    /// The plan of an evaluation session (`None` for an ordinary one).
    pub fn eval_plan(&self) -> Option<&pb::EvalPlan> {
        self.eval_plan.as_ref()
    }

    /// An evaluation session's progress as of the last reset or step.
    pub fn eval_progress(&self) -> Option<&pb::EvalProgress> {
        self.eval_progress.as_ref()
    }

    /// Makes one session per server; `compact`: ask for compact batches (per-episode
    /// observations only for the envs that started an episode; the receivers fill the rest).
    fn make_shards(
        conn: &Arc<Connection>,
        servers: &[String],
        config: &EnvConfig,
        eval: Option<pb::EvalRequest>,
        compact: bool,
    ) -> Result<RemoteVecEnv, ClientError> {
        if servers.is_empty() {
            return Err(ClientError::Config {
                problem: "make_spread: no servers given".into(),
            });
        }
        let n = config.num_envs;
        let total = config.total_envs.unwrap_or(n);
        let pending: Vec<(String, usize, usize, Pending)> = servers
            .iter()
            .zip(shard_runs(n, servers.len()))
            .map(|(server, (offset, size))| {
                let server = server.clone();
                let mut shard_config = config.clone();
                shard_config.num_envs = size;
                shard_config.first_env = config.first_env + offset;
                shard_config.total_envs = Some(total);
                let request = make_request(conn.client_id(), &shard_config, eval.clone(), compact);
                let p = conn.send(
                    &server,
                    &keys::make(&server),
                    request.encode_to_vec(),
                    "make",
                    conn.timeouts.make,
                )?;
                Ok((server, offset, size, p))
            })
            .collect::<Result<_, ClientError>>()?;
        let mut shards = Vec::new();
        let mut eval_plan = None;
        let mut first_error = None;
        for (server, offset, size, p) in pending {
            let made = p
                .decode::<pb::MakeReply>()
                .and_then(|reply| match reply.result {
                    Some(pb::make_reply::Result::Session(s)) => {
                        let wire = s
                            .spec
                            .as_ref()
                            .ok_or_else(|| empty_reply(&server, "make"))?;
                        let in_error = |error| ClientError::Server {
                            server: server.clone(),
                            error,
                        };
                        let spec = env_spec_from_pb(wire).map_err(in_error)?;
                        // The server says which observations are per-episode; a server that
                        // predates compact batches lists none and sends every one in full.
                        let rx = if compact {
                            BatchReceiver::compact(spec, &wire.per_episode).map_err(in_error)?
                        } else {
                            BatchReceiver::new(spec)
                        };
                        eval_plan = eval_plan.take().or(s.eval);
                        Ok(Shard {
                            server: server.clone(),
                            session: s.session_id,
                            token: s.token,
                            offset,
                            num_envs: size,
                            rx,
                            closed: false,
                        })
                    }
                    Some(pb::make_reply::Result::Error(e)) => Err(server_error(&server, e)),
                    None => Err(empty_reply(&server, "make")),
                });
            match made {
                Ok(shard) => shards.push(shard),
                Err(e) => first_error = first_error.or(Some(e)),
            }
        }
        let mut env = RemoteVecEnv {
            conn: conn.clone(),
            spec: merged_spec(&shards, n),
            merged: None,
            shards,
            eval_plan,
            eval_progress: None,
        };
        if let Some(e) = first_error {
            // Closes the shards that were made (in Drop).
            return Err(e);
        }
        if env.shards.len() > 1 {
            env.merged = Some(BatchReceiver::new(env.spec.clone()).batch().clone());
        }
        Ok(env)
    }

    /// `(server, session, envs)` of each shard.
    pub fn shards(&self) -> Vec<(String, String, usize)> {
        self.shards
            .iter()
            .map(|s| (s.server.clone(), s.session.clone(), s.num_envs))
            .collect()
    }

    /// A bird's-eye PNG of env `env` (the scene, its episode's targets, the agents).
    pub fn render(&self, env: usize, pixels_per_m: Option<u32>) -> Result<Vec<u8>, ClientError> {
        let shard = self
            .shards
            .iter()
            .find(|s| (s.offset..s.offset + s.num_envs).contains(&env))
            .ok_or_else(|| ClientError::Config {
                problem: format!(
                    "render: env {env} is out of range 0..{}",
                    self.spec.num_envs
                ),
            })?;
        let request = render_request(
            &shard.token,
            self.conn.client_id(),
            (env - shard.offset) as u32,
            pixels_per_m,
        );
        let reply: pb::RenderReply = self.conn.request(
            &shard.server,
            &shard.key(SessionOp::Render),
            request.encode_to_vec(),
            "render",
            self.conn.timeouts.request,
        )?;
        match reply.result {
            Some(pb::render_reply::Result::Image(i)) => Ok(i.png.to_vec()),
            Some(pb::render_reply::Result::Error(e)) => Err(server_error(&shard.server, e)),
            None => Err(empty_reply(&shard.server, "render")),
        }
    }

    /// Closes every session (also done on drop).
    pub fn close(&mut self) -> Result<(), ClientError> {
        let mut result = Ok(());
        let pending: Vec<_> = self
            .shards
            .iter_mut()
            .filter(|s| !s.closed)
            .map(|s| {
                s.closed = true;
                let request = close_request(&s.token, self.conn.client_id());
                (
                    s.server.clone(),
                    self.conn.send(
                        &s.server,
                        &s.key(SessionOp::Close),
                        request.encode_to_vec(),
                        "close",
                        Duration::from_secs(5).min(self.conn.timeouts.request),
                    ),
                )
            })
            .collect();
        for (server, p) in pending {
            let r = p
                .and_then(|p| p.decode::<pb::CloseReply>())
                .and_then(|r| match r.result {
                    Some(pb::close_reply::Result::Closed(_)) => Ok(()),
                    Some(pb::close_reply::Result::Error(e)) => Err(server_error(&server, e)),
                    None => Err(empty_reply(&server, "close")),
                });
            if result.is_ok() {
                result = r;
            }
        }
        result
    }

    /// Sends one request per shard, then gathers the replies into the batch.
    fn exchange(
        &mut self,
        op: SessionOp,
        what: &'static str,
        payload: impl Fn(&Shard) -> Vec<u8>,
    ) -> Result<&Batch, ClientError> {
        let timeout = self.conn.timeouts.request;
        let pending: Vec<Pending> = self
            .shards
            .iter()
            .map(|s| {
                self.conn
                    .send(&s.server, &s.key(op), payload(s), what, timeout)
            })
            .collect::<Result<_, _>>()?;
        for (shard, p) in self.shards.iter_mut().zip(pending) {
            let reply: pb::StepReply = p.decode()?;
            match reply.result {
                Some(pb::step_reply::Result::Batch(b)) => {
                    shard.rx.apply(&b).map_err(|error| ClientError::Server {
                        server: shard.server.clone(),
                        error,
                    })?;
                    if b.eval.is_some() {
                        self.eval_progress = b.eval;
                    }
                }
                Some(pb::step_reply::Result::Error(e)) => {
                    return Err(server_error(&shard.server, e));
                }
                None => return Err(empty_reply(&shard.server, what)),
            }
        }
        match &mut self.merged {
            None => Ok(self.shards[0].rx.batch()),
            Some(merged) => {
                for s in &self.shards {
                    merge_into(merged, s.rx.batch(), s.offset, self.spec.num_agents);
                }
                Ok(merged)
            }
        }
    }
}

impl Drop for RemoteVecEnv {
    fn drop(&mut self) {
        // Best effort: a server that is gone has lost the sessions anyway, and the lease
        // reclaims them when this process ends.
        let _ = self.close();
    }
}

/// How `num_envs` envs are spread over `servers` servers: one contiguous run `(offset, size)`
/// per server in order, as equal as possible (the first `num_envs % k` one larger); servers
/// beyond `num_envs` get none, and no envs are still one (empty) run, whose make the server
/// refuses.
fn shard_runs(num_envs: usize, servers: usize) -> Vec<(usize, usize)> {
    let k = servers.min(num_envs.max(1));
    let mut offset = 0;
    (0..k)
        .map(|i| {
            let size = num_envs / k + usize::from(i < num_envs % k);
            offset += size;
            (offset - size, size)
        })
        .collect()
}

/// The spec of the whole env from its shards' specs.
fn merged_spec(shards: &[Shard], num_envs: usize) -> EnvSpec {
    let Some(first) = shards.first() else {
        return EnvSpec {
            scene: String::new(),
            scene_hash: String::new(),
            num_envs: 0,
            num_agents: 0,
            agent_sensors: Vec::new(),
            num_actions: 0,
            horizon: 0,
            split: crona_sim::task::Split::Train,
            episodes: 0,
            max_targets: 1,
            reward: crona_sim::task::RewardConfig::SINGLE_OBJECT,
            observations: Vec::new(),
            state: Vec::new(),
        };
    };
    let mut spec = first.rx.spec().clone();
    spec.num_envs = num_envs;
    for t in spec.observations.iter_mut().chain(spec.state.iter_mut()) {
        t.shape[0] = num_envs;
    }
    spec
}

fn copy_rows(dst: &mut TensorData, src: &TensorData, at: usize, len: usize) {
    match (dst, src) {
        (TensorData::F32(d), TensorData::F32(s)) => d[at..at + len].copy_from_slice(&s[..len]),
        (TensorData::U8(d), TensorData::U8(s)) => d[at..at + len].copy_from_slice(&s[..len]),
        (TensorData::U32(d), TensorData::U32(s)) => d[at..at + len].copy_from_slice(&s[..len]),
        _ => {}
    }
}

/// Copies a shard's batch into the whole batch at env `offset`.
fn merge_into(whole: &mut Batch, part: &Batch, offset: usize, agents: usize) {
    let n = part.reward.len();
    for (d, s) in whole
        .observations
        .iter_mut()
        .zip(&part.observations)
        .chain(
            whole
                .final_observations
                .iter_mut()
                .zip(&part.final_observations),
        )
        .chain(whole.state.iter_mut().zip(&part.state))
    {
        let per = s.spec.per_env();
        copy_rows(&mut d.data, &s.data, offset * per, n * per);
    }
    let r = offset..offset + n;
    let ra = offset * agents..(offset + n) * agents;
    whole.reward[r.clone()].copy_from_slice(&part.reward);
    whole.terminated[r.clone()].copy_from_slice(&part.terminated);
    whole.truncated[r.clone()].copy_from_slice(&part.truncated);
    whole.metrics[r.clone()].copy_from_slice(&part.metrics);
    whole.episode_id[r.clone()].copy_from_slice(&part.episode_id);
    whole.final_episode_id[r].copy_from_slice(&part.final_episode_id);
    whole.collided[ra.clone()].copy_from_slice(&part.collided);
    whole.instruction_text[ra].clone_from_slice(&part.instruction_text);
}

impl VecEnv for RemoteVecEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<&Batch, EnvError> {
        let client_id = self.conn.client_id().to_string();
        self.exchange(SessionOp::Reset, "reset", |s| {
            reset_request(&s.token, &client_id, seed).encode_to_vec()
        })
        .map_err(backend)
    }

    fn step(&mut self, actions: &[u8]) -> Result<&Batch, EnvError> {
        self.step_with(actions, None)
    }

    fn step_holding(&mut self, actions: &[u8], hold: &[bool]) -> Result<&Batch, EnvError> {
        check_hold(hold, &self.spec)?;
        self.step_with(actions, Some(hold))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use crona_protocol::batch_difference;
    use crona_sim::env::SimVecEnv;
    use crona_sim::policy::RandomPolicy;
    use crona_sim::sensors::TeamPreset;

    use super::*;

    #[test]
    fn envs_are_spread_in_contiguous_runs_as_equal_as_possible() {
        assert_eq!(shard_runs(10, 3), [(0, 4), (4, 3), (7, 3)]);
        assert_eq!(shard_runs(6, 2), [(0, 3), (3, 3)]);
        assert_eq!(shard_runs(1, 1), [(0, 1)]);
        // Servers beyond the envs get none; no envs is one empty run (refused at make).
        assert_eq!(shard_runs(2, 5), [(0, 1), (1, 1)]);
        assert_eq!(shard_runs(0, 3), [(0, 0)]);
        for n in 0..40 {
            for k in 1..8 {
                let runs = shard_runs(n, k);
                assert_eq!(runs.len(), k.min(n.max(1)), "{n} over {k}");
                let mut next = 0;
                for &(offset, size) in &runs {
                    assert_eq!(offset, next, "{n} over {k}: contiguous");
                    next += size;
                }
                assert_eq!(next, n, "{n} over {k}: every env once");
                let sizes: Vec<usize> = runs.iter().map(|r| r.1).collect();
                assert!(
                    sizes.windows(2).all(|w| w[0] >= w[1] && w[0] - w[1] <= 1),
                    "{n} over {k}: {sizes:?}"
                );
            }
        }
    }

    /// The shards of a spread env, played in process: each is the env of its run
    /// (`first_env`, `total_envs`), as a server makes it.
    fn shard_envs(config: &EnvConfig, servers: usize) -> Vec<(usize, SimVecEnv)> {
        shard_runs(config.num_envs, servers)
            .into_iter()
            .map(|(offset, size)| {
                let mut c = config.clone();
                c.num_envs = size;
                c.first_env = offset;
                c.total_envs = Some(config.num_envs);
                (offset, SimVecEnv::new(&c).unwrap())
            })
            .collect()
    }

    #[test]
    fn merged_shards_are_the_batch_of_the_whole_env() {
        let mut config = EnvConfig::new("studio", 5, TeamPreset::Crona.agents());
        config.seed = 9;
        config.horizon = Some(6);
        config.state = true;
        let mut whole = SimVecEnv::new(&config).unwrap();
        let mut shards = shard_envs(&config, 2);
        let spec = whole.spec().clone();
        let receivers: Vec<Shard> = shards
            .iter()
            .map(|(offset, env)| Shard {
                server: "s".into(),
                session: "x".into(),
                token: String::new(),
                offset: *offset,
                num_envs: env.spec().num_envs,
                rx: BatchReceiver::new(env.spec().clone()),
                closed: true,
            })
            .collect();
        assert_eq!(merged_spec(&receivers, spec.num_envs), spec);
        let mut merged = BatchReceiver::new(spec.clone()).batch().clone();
        let a = spec.num_agents;
        let mut policy = RandomPolicy::new(4);
        let mut actions = vec![0u8; spec.num_envs * a];
        for t in 0..20 {
            let expected = if t == 0 {
                whole.reset(None).unwrap()
            } else {
                policy.act(&mut actions);
                whole.step(&actions).unwrap()
            };
            for (offset, env) in &mut shards {
                let n = env.spec().num_envs;
                let part = if t == 0 {
                    env.reset(None).unwrap()
                } else {
                    env.step(&actions[*offset * a..(*offset + n) * a]).unwrap()
                };
                merge_into(&mut merged, part, *offset, a);
            }
            assert_eq!(batch_difference(&merged, expected), None, "step {t}");
        }
    }
}
