//! crona-sim: the simulator of crona's cross-modal multi-agent navigation task.
//!
//! One responsibility: turn scenes into vectorized, deterministic environments. It owns the
//! scene format and generator ([`scene`]), geometry as a parry3d compound ([`geometry`]), the
//! 1 m navigation grid ([`grid`]), sensors ([`sensors`]), episodes, rewards and metrics
//! ([`task`]) and the [`env::VecEnv`] trait with its in-process implementation. It is a pure
//! library: no network, no Python, no async.

pub mod acoustic;
pub mod body;
pub mod env;
pub mod geometry;
pub mod grid;
pub mod policy;
pub mod rng;
pub mod scene;
pub mod sensors;
pub mod task;
pub mod world;

/// The floor-plane shapes, at their old path (they live in [`scene::footprint`]).
pub use scene::footprint;

pub use env::{Batch, EnvConfig, EnvError, EnvSpec, SimVecEnv, VecEnv};
pub use world::World;
