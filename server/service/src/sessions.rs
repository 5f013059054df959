//! The session table: who owns which envs, under which limits, and until when.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crona_protocol::pb::ErrorCode;
use crona_protocol::{WireError, keys};
use crona_sim::env::SimVecEnv;
use zenoh::Wait;

use super::Limits;
use super::eval::{EvalState, SharedSink};

/// Closed session ids remembered (to answer SESSION_CLOSED rather than UNKNOWN_SESSION).
const REMEMBER_CLOSED: usize = 4096;

/// One session: its owner, its secret, its envs.
pub(crate) struct Session {
    pub token: String,
    pub client: String,
    pub num_envs: usize,
    pub first_env: usize,
    pub total_envs: usize,
    /// Made with `compact_batches`: per-episode observations travel only for the envs that
    /// started an episode (see `encode_step_reply`).
    pub compact: bool,
    pub env: Mutex<SessionEnv>,
}

/// A session's env and, for an evaluation session, its bookkeeping (under one lock).
pub(crate) struct SessionEnv {
    pub sim: SimVecEnv,
    pub eval: Option<EvalState>,
}

impl Session {
    /// The env, unless an earlier request broke it.
    pub fn lock(&self) -> Result<MutexGuard<'_, SessionEnv>, WireError> {
        self.env.lock().map_err(|_| {
            WireError::new(
                ErrorCode::Internal,
                "this session's env was broken by an internal error; close it and make a new one",
            )
        })
    }
}

#[derive(Default)]
struct Table {
    open: HashMap<String, Arc<Session>>,
    closed: HashMap<String, &'static str>,
    closed_order: VecDeque<String>,
    /// Sessions and envs held, including makes still building.
    sessions: usize,
    envs: usize,
    live_clients: HashSet<String>,
}

impl Table {
    /// Gives back the room one session of `envs` envs held.
    fn unreserve(&mut self, envs: usize) {
        self.sessions -= 1;
        self.envs -= envs;
    }

    fn forget(&mut self, id: &str, entry: &Session, why: &'static str) {
        self.unreserve(entry.num_envs);
        self.closed.insert(id.to_string(), why);
        self.closed_order.push_back(id.to_string());
        while self.closed_order.len() > REMEMBER_CLOSED {
            if let Some(old) = self.closed_order.pop_front() {
                self.closed.remove(&old);
            }
        }
    }
}

/// Every session of a server.
pub(crate) struct Sessions {
    pub server_id: String,
    pub limits: Limits,
    /// Where complete evaluations go.
    pub sink: Option<SharedSink>,
    zenoh: zenoh::Session,
    table: Mutex<Table>,
}

/// A reservation of capacity for a session being built.
pub(crate) struct Reservation {
    envs: usize,
}

impl Sessions {
    pub fn new(
        server_id: String,
        limits: Limits,
        zenoh: zenoh::Session,
        sink: Option<SharedSink>,
    ) -> Sessions {
        Sessions {
            server_id,
            limits,
            sink,
            zenoh,
            table: Mutex::new(Table::default()),
        }
    }

    /// The IR-cache memory of the envs this server makes, MB.
    pub fn ir_cache_mb(&self) -> usize {
        self.limits.ir_cache_mb
    }

    fn table(&self) -> MutexGuard<'_, Table> {
        // The table is only ever left consistent (no panics while held), so a poisoned lock
        // still holds a valid table.
        self.table.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Open sessions and their envs.
    pub fn load(&self) -> (usize, usize) {
        let t = self.table();
        (t.open.len(), t.open.values().map(|e| e.num_envs).sum())
    }

    /// Whether `client` holds a live lease (its liveliness token).
    pub fn lease_alive(&self, client: &str) -> bool {
        if self.table().live_clients.contains(client) {
            return true;
        }
        // The token's announcement may not have reached the subscriber yet: ask.
        let Ok(replies) = self
            .zenoh
            .liveliness()
            .get(keys::client_alive(client))
            .timeout(Duration::from_secs(2))
            .wait()
        else {
            return false;
        };
        let alive = replies.recv().is_ok_and(|r| r.result().is_ok());
        if alive {
            self.table().live_clients.insert(client.to_string());
        }
        alive
    }

    pub fn lease_started(&self, client: &str) {
        self.table().live_clients.insert(client.to_string());
    }

    /// Reclaims every session of a client whose lease ended; returns how many.
    pub fn lease_ended(&self, client: &str) -> usize {
        let mut t = self.table();
        t.live_clients.remove(client);
        let ids: Vec<String> = t
            .open
            .iter()
            .filter(|(_, e)| e.client == client)
            .map(|(id, _)| id.clone())
            .collect();
        for id in &ids {
            if let Some(entry) = t.open.remove(id) {
                t.forget(id, &entry, "reclaimed when its client's lease ended");
            }
        }
        ids.len()
    }

    /// Reserves room for a session of `envs` envs, or says which limit forbids it.
    pub fn reserve(&self, envs: usize) -> Result<Reservation, WireError> {
        let l = self.limits;
        let limit = |name: &str, allowed: usize, requested: usize, what: String| {
            WireError::new(ErrorCode::LimitExceeded, what)
                .detail("limit", name)
                .detail("allowed", allowed.to_string())
                .detail("requested", requested.to_string())
        };
        if envs > l.max_envs_per_session {
            return Err(limit(
                "max_envs_per_session",
                l.max_envs_per_session,
                envs,
                format!(
                    "num_envs {envs} is over this server's max_envs_per_session {}; ask for fewer or spread them over sessions",
                    l.max_envs_per_session
                ),
            ));
        }
        let mut t = self.table();
        if t.sessions >= l.max_sessions {
            return Err(limit(
                "max_sessions",
                l.max_sessions,
                t.sessions + 1,
                format!(
                    "this server already holds its max_sessions {}; close one first",
                    l.max_sessions
                ),
            ));
        }
        if t.envs + envs > l.max_total_envs {
            return Err(limit(
                "max_total_envs",
                l.max_total_envs,
                t.envs + envs,
                format!(
                    "{envs} more envs would exceed this server's max_total_envs {} ({} in use)",
                    l.max_total_envs, t.envs
                ),
            ));
        }
        t.sessions += 1;
        t.envs += envs;
        Ok(Reservation { envs })
    }

    /// Gives back a reservation whose session could not be built.
    pub fn release(&self, r: Reservation) {
        self.table().unreserve(r.envs);
    }

    /// Opens a session on a reservation; returns its id and token. If the client's lease
    /// ended while the env was being built, the session is dropped at once.
    pub fn insert(&self, r: Reservation, entry: Session) -> Result<(String, String), WireError> {
        let token = format!("{:032x}", rand::random::<u128>());
        let id = format!("s{:016x}", rand::random::<u64>());
        let mut entry = entry;
        entry.token = token.clone();
        let mut t = self.table();
        if !t.live_clients.contains(&entry.client) {
            t.unreserve(r.envs);
            return Err(WireError::new(
                ErrorCode::NoLease,
                "the client's lease ended while its session was being made",
            )
            .detail("lease_key", keys::client_alive(&entry.client)));
        }
        t.open.insert(id.clone(), Arc::new(entry));
        Ok((id, token))
    }

    /// The session `id` if `token` owns it.
    pub fn get(&self, id: &str, token: &str) -> Result<Arc<Session>, WireError> {
        let t = self.table();
        match t.open.get(id) {
            Some(e) if e.token == token => Ok(e.clone()),
            Some(_) => Err(WireError::new(
                ErrorCode::WrongToken,
                format!("session {id}: the token does not match the one make returned"),
            )),
            None => Err(match t.closed.get(id) {
                Some(why) => WireError::new(
                    ErrorCode::SessionClosed,
                    format!("session {id} is closed ({why}); make a new one"),
                ),
                None => WireError::new(
                    ErrorCode::UnknownSession,
                    format!("no session {id} on server {}", self.server_id),
                ),
            }),
        }
    }

    /// The session `id` if `token` is its token and `client` its owner with a live lease:
    /// unknown or closed sessions and wrong tokens first (as [`Sessions::get`]), then
    /// `NOT_OWNER`. A token alone is not enough: it must come with the id of the lease that
    /// made the session.
    pub fn get_owned(
        &self,
        id: &str,
        token: &str,
        client: &str,
    ) -> Result<Arc<Session>, WireError> {
        let entry = self.get(id, token)?;
        if client != entry.client {
            let got = if client.is_empty() {
                "no client_id".to_string()
            } else {
                format!("client_id {client:?}")
            };
            return Err(WireError::new(
                ErrorCode::NotOwner,
                format!(
                    "session {id} belongs to the client that made it, and the request carries {got}: \
                     send every session request with the client_id of the make request (the last \
                     chunk of that client's lease key {})",
                    keys::client_alive("{client_id}")
                ),
            )
            .detail("client_id", client));
        }
        if !self.lease_alive(client) {
            let lease = keys::client_alive(client);
            return Err(WireError::new(
                ErrorCode::NotOwner,
                format!(
                    "session {id}: its client {client} has no live lease (the liveliness token \
                     {lease} is gone); a session lives only as long as the lease that made it"
                ),
            )
            .detail("client_id", client)
            .detail("lease_key", lease));
        }
        Ok(entry)
    }

    /// Closes session `id` (its `token`, from its owner `client`); returns the envs released.
    pub fn close(&self, id: &str, token: &str, client: &str) -> Result<usize, WireError> {
        let entry = self.get_owned(id, token, client)?;
        let mut t = self.table();
        if t.open.remove(id).is_some() {
            t.forget(id, &entry, "closed by its client");
        }
        Ok(entry.num_envs)
    }

    /// Closes every session (server shutdown).
    pub fn close_all(&self) {
        let mut t = self.table();
        let all: Vec<(String, Arc<Session>)> = t.open.drain().collect();
        for (id, e) in all {
            t.forget(&id, &e, "closed when the server stopped");
        }
    }
}
