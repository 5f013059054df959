//! crona's evaluation protocol and results: which episodes an evaluation plays and how
//! (`test_set`), an env wrapper and bookkeeping that enforce it and record every episode
//! (`session`), what one evaluation produces (`record`), the statistics over episodes, seeds
//! and scenes (`stats`), the SQLite store of results (`store`, feature `store`), and the
//! leaderboard in the paper's layout, as text, JSON, marl-eval JSON and a web page
//! (`leaderboard`, `export`, `page`).
//!
//! It knows nothing of networks or torch: the server runs evaluation sessions with it, the
//! trainers evaluate checkpoints with it in-process, and the `crona` binary stores and ranks.

pub mod export;
pub mod leaderboard;
pub mod page;
pub mod record;
pub mod session;
pub mod stats;
#[cfg(feature = "store")]
pub mod store;
pub mod test_set;

pub use leaderboard::{EvalInput, Leaderboard, LeaderboardError, LeaderboardOptions};
pub use record::{
    EpisodeRecord, EvalRecord, Evaluation, PolicyMode, Submission, TrainBudget, params_mib,
};
pub use session::{EvalEnv, EvalTracker, Progress};
pub use stats::BootstrapConfig;
#[cfg(feature = "store")]
pub use store::{EvalFilter, Inserted, Replaced, Store, StoreError, StoredEvaluation};
pub use test_set::{EvalError, EvalPlan, PROTOCOL_VERSION};
