//! crona-client: remote vectorized envs over Zenoh. [`RemoteVecEnv`] implements crona-sim's
//! [`VecEnv`](crona_sim::env::VecEnv) trait against one or many crona servers, so the same
//! training code runs in-process or remotely; for the same config both give bit-identical
//! batches. A [`Connection`] holds the process's Zenoh session and its lease (servers reclaim
//! a vanished client's sessions); servers are discovered by their liveliness tokens.
//! Timeouts and lost servers are typed errors ([`ClientError`]).

mod conn;
mod error;
pub mod net;
mod remote;

pub use conn::{Connection, Timeouts};
pub use error::ClientError;
pub use net::{Mode, NetConfig};
pub use remote::RemoteVecEnv;
