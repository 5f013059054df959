//! Zenoh key expressions of crona.v1 (the schema README lists them with their messages).
//!
//! ```text
//! crona/v1/server/{server_id}/info                       InfoRequest   → InfoReply
//! crona/v1/server/{server_id}/make                       MakeRequest   → MakeReply
//! crona/v1/server/{server_id}/session/{session_id}/reset ResetRequest  → StepReply
//! crona/v1/server/{server_id}/session/{session_id}/step  StepRequest   → StepReply
//! crona/v1/server/{server_id}/session/{session_id}/close CloseRequest  → CloseReply
//! crona/v1/server/{server_id}/session/{session_id}/render RenderRequest → RenderReply
//! crona/v1/alive/server/{server_id}   liveliness token of a live server
//! crona/v1/alive/client/{client_id}   liveliness token of a client (its lease)
//! ```

/// Every key starts with this.
pub const PREFIX: &str = "crona/v1";
/// Info of every server on the fabric: one reply per server with Zenoh's default
/// consolidation, since each server replies on its own [`info`] key.
pub const ALL_INFO: &str = "crona/v1/server/*/info";
/// Liveliness tokens of every live server.
pub const ALL_SERVERS_ALIVE: &str = "crona/v1/alive/server/*";
/// Liveliness tokens of every client lease.
pub const ALL_CLIENTS_ALIVE: &str = "crona/v1/alive/client/*";

/// A per-session operation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionOp {
    Reset,
    Step,
    Close,
    Render,
}

impl SessionOp {
    /// Every operation.
    pub const ALL: [SessionOp; 4] = [
        SessionOp::Reset,
        SessionOp::Step,
        SessionOp::Close,
        SessionOp::Render,
    ];

    /// The last chunk of its key.
    pub fn name(self) -> &'static str {
        match self {
            SessionOp::Reset => "reset",
            SessionOp::Step => "step",
            SessionOp::Close => "close",
            SessionOp::Render => "render",
        }
    }
}

/// `crona/v1/server/{server}/info`.
pub fn info(server: &str) -> String {
    format!("{PREFIX}/server/{server}/info")
}

/// `crona/v1/server/{server}/make`.
pub fn make(server: &str) -> String {
    format!("{PREFIX}/server/{server}/make")
}

/// `crona/v1/server/{server}/session/{session}/{op}`.
pub fn session(server: &str, session: &str, op: SessionOp) -> String {
    format!("{PREFIX}/server/{server}/session/{session}/{}", op.name())
}

/// Every per-session key of one server (what its queryable declares).
pub fn sessions_of(server: &str) -> String {
    format!("{PREFIX}/server/{server}/session/*/*")
}

/// `crona/v1/alive/server/{server}`.
pub fn server_alive(server: &str) -> String {
    format!("{PREFIX}/alive/server/{server}")
}

/// `crona/v1/alive/client/{client}`.
pub fn client_alive(client: &str) -> String {
    format!("{PREFIX}/alive/client/{client}")
}

/// The last chunk of a key (the id of a liveliness token).
pub fn last_chunk(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or(key)
}

/// `(session id, operation)` of a per-session key, if it is one.
pub fn parse_session(key: &str) -> Option<(&str, SessionOp)> {
    let mut parts = key.rsplitn(3, '/');
    let op = parts.next()?;
    let session = parts.next()?;
    let rest = parts.next()?;
    if !rest.ends_with("/session") {
        return None;
    }
    let op = SessionOp::ALL.into_iter().find(|o| o.name() == op)?;
    Some((session, op))
}

/// Whether `key` names one concrete key: no wildcard chunk (`*`, `**`) and no `$*` in a
/// chunk. A server answers `make` and session operations only on such keys (else
/// `AMBIGUOUS_KEY`): a wildcard would reach several servers or sessions at once.
pub fn is_concrete(key: &str) -> bool {
    !key.contains('*')
}

/// Whether `id` can be a server, session or client id: 1–64 of `[a-z0-9_-]`.
pub fn valid_id(id: &str) -> bool {
    (1..=64).contains(&id.len())
        && id
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn session_keys_parse_back() {
        for op in SessionOp::ALL {
            let key = session("s1", "abc", op);
            assert_eq!(parse_session(&key), Some(("abc", op)));
        }
        assert_eq!(parse_session("crona/v1/server/s1/make"), None);
        assert_eq!(parse_session("crona/v1/server/s1/session/abc/jump"), None);
        assert!(valid_id("host-1_a") && !valid_id("A") && !valid_id("a/b") && !valid_id(""));
        assert_eq!(last_chunk(&client_alive("c7")), "c7");
        assert!(is_concrete(&make("s1")) && is_concrete(&session("s1", "abc", SessionOp::Step)));
        for wild in [
            ALL_INFO,
            "crona/v1/server/*/make",
            "crona/v1/**",
            "crona/v1/server/s$*/make",
            "crona/v1/server/s1/session/*/step",
        ] {
            assert!(!is_concrete(wild), "{wild}");
        }
    }
}
