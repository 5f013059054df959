//! crona-train: trains crona teams — CRONA (belief predictor, history transformer,
//! centralized critic, MAPPO), the paper's Single-Agent / VLA- / ALA- / AVLA-Collab baselines and
//! its ablations — from one code path on tch-rs, through any `crona_sim::env::VecEnv`
//! (in-process or remote), and plots training curves.
//!
//! One responsibility: turn a training config into checkpoints and metrics. The networks are in
//! [`model`]; a batch as tensors in `obs`; acting (observations, beliefs, history cache,
//! actions) in [`actor`]; a rollout's tensors and their serialisation in [`rollout`]; the PPO
//! formulas in [`ppo`] and the loss of a mini-batch in [`loss`]; rollouts and updates in
//! [`trainer`]; the run loop and its metrics in [`run`]; the run directory in [`checkpoint`];
//! backends in [`env`]; checkpoint evaluation on the benchmark protocol in [`eval`]; the random
//! policy in [`random`]; curves in [`plot`]; parameter counts (`crona-train info`) in [`size`];
//! the PyTorch parity dump in [`dump`]; thread pools and the allocator on a CPU in [`host`].

pub mod actor;
pub mod checkpoint;
pub mod config;
pub mod dump;
pub mod env;
pub mod eval;
pub mod host;
pub mod loss;
pub mod model;
mod obs;
pub mod plot;
pub mod ppo;
pub mod random;
pub mod rollout;
pub mod run;
pub mod size;
pub mod trainer;

pub use config::TrainConfig;
pub use run::{RunOptions, UpdateStats};
pub use trainer::Trainer;

/// A progress bar of `len` units drawn with `template` (indicatif's syntax), or a hidden one
/// when `show` is false (a quiet run still counts its position).
pub fn progress_bar(
    show: bool,
    len: u64,
    template: &str,
) -> anyhow::Result<indicatif::ProgressBar> {
    let bar = if show {
        indicatif::ProgressBar::new(len)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(indicatif::ProgressStyle::with_template(template)?.progress_chars("=> "));
    Ok(bar)
}

/// Parses `cpu`, `cuda` or `cuda:N`.
pub fn parse_device(text: &str) -> anyhow::Result<tch::Device> {
    match text {
        "cpu" => Ok(tch::Device::Cpu),
        "cuda" | "cuda:0" if tch::Cuda::is_available() => Ok(tch::Device::Cuda(0)),
        t if t.starts_with("cuda") => {
            if !tch::Cuda::is_available() {
                anyhow::bail!("--device {t}: CUDA is not available (torch sees no GPU)");
            }
            let i: usize = t
                .strip_prefix("cuda:")
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| anyhow::anyhow!("--device {t}: use cpu, cuda or cuda:N"))?;
            Ok(tch::Device::Cuda(i))
        }
        t => anyhow::bail!("--device {t}: use cpu, cuda or cuda:N"),
    }
}
