//! Training curves: return and success against env steps, EMA-smoothed, mean over seeds with a
//! 90 % bootstrap band, as PNG.

use std::path::{Path, PathBuf};

pub fn plot_runs(_runs: &[PathBuf], _out: &Path, _smooth: f64) -> anyhow::Result<()> {
    anyhow::bail!("plot: not yet")
}
