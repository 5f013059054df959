//! How large a team and an episode may be: fixed, so that per-env state is arrays, not
//! allocations. A leaf module, shared by the runner and the metrics.

/// Most agents per env.
pub const MAX_AGENTS: usize = 4;
/// Most targets per episode.
pub const MAX_TARGETS: usize = 3;
