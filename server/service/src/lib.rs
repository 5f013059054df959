//! crona-server: the crona service and the `crona` command-line tool. The library part is the
//! Zenoh service ([`server`]): it hosts crona-sim's vectorized envs as sessions behind the
//! crona.v1 schema — queryables for info, make, and each session's reset, step, close and
//! render; owned sessions (tokens), client leases (liveliness), configured limits, typed
//! errors, and a liveliness token that lets clients discover the server.

pub mod server;
