//! crona's Python package, Rust side: the native module `crona._native` (feature `python`,
//! built by maturin) and what it shares with the Rust tools beside it (the config builder,
//! used by `dump_observations`, the Rust half of the cross-language determinism test in the
//! repository's `tests/cross_language`).
//!
//! Without the `python` feature this is a plain Rust library: `cargo test --workspace` and
//! clippy build it without a Python interpreter, and no test binary links libpython.

use crona_sim::env::{EnvConfig, EpisodeOrder};
use crona_sim::sensors::{SensorSet, parse_team};
use crona_sim::task::Split;

#[cfg(feature = "python")]
mod py;

/// A team: a preset or `depth+pose,audio+pose` text, or one sensor-name list per agent.
#[derive(Clone, Debug, PartialEq)]
pub enum Team {
    Text(String),
    Agents(Vec<Vec<String>>),
}

/// What a Python caller (or the dump tool) passes to build an env.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    pub scene: String,
    pub num_envs: usize,
    pub team: Team,
    pub split: String,
    pub seed: u64,
    pub horizon: Option<u32>,
    pub state: bool,
    pub order: String,
    pub depth_resolution: usize,
    pub threads: Option<usize>,
    /// Memory for the IR-spectra cache of hearing agents, MB (`None`: the default).
    pub ir_cache_mb: Option<usize>,
}

impl Options {
    /// Paper defaults for `scene` with `num_envs` envs of the CRONA team.
    pub fn new(scene: &str, num_envs: usize) -> Options {
        Options {
            scene: scene.to_string(),
            num_envs,
            team: Team::Text("crona".into()),
            split: "train".into(),
            seed: 0,
            horizon: None,
            state: false,
            order: "random".into(),
            depth_resolution: 16,
            threads: None,
            ir_cache_mb: None,
        }
    }
}

/// A field and what is wrong with it.
#[derive(Clone, Debug, PartialEq)]
pub struct OptionError {
    pub field: &'static str,
    pub problem: String,
}

impl std::fmt::Display for OptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.problem)
    }
}

/// Parses a team into each agent's sensors.
pub fn parse_agents(team: &Team) -> Result<Vec<SensorSet>, OptionError> {
    let bad = |problem: String| OptionError {
        field: "team",
        problem,
    };
    match team {
        Team::Text(text) => parse_team(text.trim()).map_err(bad),
        Team::Agents(agents) => agents
            .iter()
            .map(|names| SensorSet::parse(&names.join("+")).map_err(bad))
            .collect(),
    }
}

/// The env config the options describe (the env itself validates the rest: scene, counts,
/// horizon, resolution, ...).
pub fn env_config(options: &Options) -> Result<EnvConfig, OptionError> {
    let agents = parse_agents(&options.team)?;
    let scene = options.scene.trim().to_ascii_lowercase();
    let mut config = EnvConfig::new(&scene, options.num_envs, agents);
    config.split = match options.split.as_str() {
        "train" => Split::Train,
        "val" => Split::Val,
        other => {
            return Err(OptionError {
                field: "split",
                problem: format!("unknown split `{other}`; allowed: train, val"),
            });
        }
    };
    config.order = match options.order.as_str() {
        "random" => EpisodeOrder::Random,
        "sequential" => EpisodeOrder::Sequential,
        other => {
            return Err(OptionError {
                field: "order",
                problem: format!("unknown episode order `{other}`; allowed: random, sequential"),
            });
        }
    };
    config.seed = options.seed;
    config.horizon = options.horizon;
    config.state = options.state;
    config.depth.resolution = options.depth_resolution;
    config.threads = options.threads;
    if let Some(mb) = options.ir_cache_mb {
        config.audio.ir_cache_mb = mb;
    }
    Ok(config)
}

/// The numpy dtype name of a tensor dtype.
pub fn numpy_dtype(dtype: crona_sim::env::DType) -> &'static str {
    match dtype {
        crona_sim::env::DType::F32 => "float32",
        crona_sim::env::DType::U8 => "uint8",
        crona_sim::env::DType::U32 => "uint32",
    }
}
