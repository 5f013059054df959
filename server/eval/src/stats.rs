//! Statistics over episodes, training seeds and scenes, after rliable (Agarwal et al., 2021)
//! and marl-eval (Gorsane et al., 2022).
//!
//! * [`bootstrap_mean`]: the percentile bootstrap confidence interval of a mean (default 90 %,
//!   2000 resamples).
//! * [`scene_estimate`]: one method on one scene, `R` training seeds × `E` episodes (the same
//!   episodes, in the same order, for every seed). The point estimate is the uniform mean over
//!   all `R·E` values; the CI *over episodes* resamples episode indices (one draw shared by all
//!   seeds, since the seeds played the same episodes); the CI *over seeds* resamples seeds and
//!   takes the mean of the drawn seeds' means.
//! * [`aggregate`]: across scenes, the interquartile mean ([`iqm`], `scipy.stats.trim_mean(x,
//!   0.25)` of the flattened run × scene matrix) and the optimality gap ([`optimality_gap`],
//!   `γ − mean(min(x, γ))` with γ = 1) of per-run per-scene scores, with stratified bootstrap
//!   CIs (rliable's `StratifiedBootstrap`: the runs of each scene are resampled independently,
//!   with replacement, and the statistic is taken over the flattened resample).
//!
//! Every bootstrap is driven by a ChaCha8 stream seeded from [`BootstrapConfig::seed`], so the
//! same inputs give the same intervals on every machine. Percentiles interpolate linearly
//! between order statistics (numpy's default).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How bootstrap intervals are computed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BootstrapConfig {
    /// Coverage of the interval, in (0, 1). Default 0.90.
    pub confidence: f64,
    /// Bootstrap resamples. Default 2000.
    pub resamples: usize,
    /// Seed of the resampling stream. Default 0.
    pub seed: u64,
}

impl Default for BootstrapConfig {
    fn default() -> BootstrapConfig {
        BootstrapConfig {
            confidence: 0.90,
            resamples: 2000,
            seed: 0,
        }
    }
}

/// A closed interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    /// The zero-width interval at `x`.
    pub fn point(x: f64) -> Interval {
        Interval { lo: x, hi: x }
    }

    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }
}

/// A point estimate with its confidence interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub mean: f64,
    pub ci: Interval,
}

/// One method's estimate of one metric on one scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneEstimate {
    /// Uniform mean over every episode of every seed.
    pub mean: f64,
    /// CI from resampling episodes (shared across seeds).
    pub ci_episodes: Interval,
    /// CI from resampling seeds (zero width with one seed).
    pub ci_seeds: Interval,
    pub seeds: usize,
    pub episodes: usize,
}

/// Inputs the statistics cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    #[error("no values to estimate from")]
    Empty,
    #[error(
        "seeds played different numbers of episodes ({0:?}); every seed must play the same episode set"
    )]
    Ragged(Vec<usize>),
}

/// The arithmetic mean (NaN for no values).
pub fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

/// The `q`-th percentile (0..=100) of sorted values, interpolating linearly between order
/// statistics like numpy's default.
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let pos = (q / 100.0).clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            let frac = pos - lo as f64;
            sorted[lo] + (sorted[hi] - sorted[lo]) * frac
        }
    }
}

/// The percentile interval of bootstrap replicates at `confidence` (sorts them).
pub fn percentile_interval(replicates: &mut [f64], confidence: f64) -> Interval {
    replicates.sort_by(f64::total_cmp);
    let tail = 100.0 * (1.0 - confidence) / 2.0;
    Interval {
        lo: percentile_sorted(replicates, tail),
        hi: percentile_sorted(replicates, 100.0 - tail),
    }
}

/// Runs `config.resamples` replicates of `replicate` (which draws its resample from the
/// stream it is given) and returns their percentile interval.
pub fn bootstrap<F>(config: &BootstrapConfig, mut replicate: F) -> Interval
where
    F: FnMut(&mut ChaCha8Rng) -> f64,
{
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut reps: Vec<f64> = (0..config.resamples.max(1))
        .map(|_| replicate(&mut rng))
        .collect();
    percentile_interval(&mut reps, config.confidence)
}

/// The mean of `values` with its percentile bootstrap CI.
pub fn bootstrap_mean(values: &[f64], config: &BootstrapConfig) -> Result<Estimate, StatsError> {
    if values.is_empty() {
        return Err(StatsError::Empty);
    }
    let n = values.len();
    let ci = bootstrap(config, |rng| {
        (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64
    });
    Ok(Estimate {
        mean: mean(values),
        ci,
    })
}

/// One metric of one method on one scene: `scores[seed][episode]`, every seed with the same
/// episodes in the same order.
pub fn scene_estimate(
    scores: &[Vec<f64>],
    config: &BootstrapConfig,
) -> Result<SceneEstimate, StatsError> {
    let seeds = scores.len();
    let episodes = scores.first().map_or(0, Vec::len);
    if seeds == 0 || episodes == 0 {
        return Err(StatsError::Empty);
    }
    if scores.iter().any(|s| s.len() != episodes) {
        return Err(StatsError::Ragged(scores.iter().map(Vec::len).collect()));
    }
    // Episode i's mean over seeds: a resample of episode indices shared by every seed has the
    // mean of these at the drawn indices.
    let per_episode: Vec<f64> = (0..episodes)
        .map(|i| scores.iter().map(|s| s[i]).sum::<f64>() / seeds as f64)
        .collect();
    let per_seed: Vec<f64> = scores.iter().map(|s| mean(s)).collect();
    let overall = mean(&per_episode);
    let ci_episodes = bootstrap_mean(&per_episode, config)?.ci;
    let ci_seeds = if seeds == 1 {
        Interval::point(overall)
    } else {
        bootstrap_mean(&per_seed, config)?.ci
    };
    Ok(SceneEstimate {
        mean: overall,
        ci_episodes,
        ci_seeds,
        seeds,
        episodes,
    })
}

/// `scipy.stats.trim_mean(x, proportion)`: the mean of the values left after cutting
/// `floor(proportion · n)` from each end of the sorted values (NaN for no values).
pub fn trim_mean(x: &[f64], proportion: f64) -> f64 {
    let n = x.len();
    if n == 0 {
        return f64::NAN;
    }
    let cut = (proportion * n as f64).floor() as usize;
    if 2 * cut >= n {
        return f64::NAN;
    }
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    mean(&sorted[cut..n - cut])
}

/// The interquartile mean: [`trim_mean`] with 25 % cut from each end.
pub fn iqm(x: &[f64]) -> f64 {
    trim_mean(x, 0.25)
}

/// The optimality gap with target `gamma`: the mean shortfall `max(γ − x, 0)`.
pub fn optimality_gap(x: &[f64], gamma: f64) -> f64 {
    x.iter().map(|v| (gamma - v).max(0.0)).sum::<f64>() / x.len() as f64
}

/// rliable's stratified bootstrap: the statistic of the flattened `columns` (one per scene,
/// one value per run), with its CI from resampling each column's runs independently.
pub fn stratified_bootstrap<S>(
    columns: &[Vec<f64>],
    statistic: S,
    config: &BootstrapConfig,
) -> Result<Estimate, StatsError>
where
    S: Fn(&[f64]) -> f64,
{
    let flat: Vec<f64> = columns.iter().flatten().copied().collect();
    if flat.is_empty() {
        return Err(StatsError::Empty);
    }
    let mut buf = Vec::with_capacity(flat.len());
    let ci = bootstrap(config, |rng| {
        buf.clear();
        for col in columns.iter().filter(|c| !c.is_empty()) {
            let n = col.len();
            buf.extend((0..n).map(|_| col[rng.random_range(0..n)]));
        }
        statistic(&buf)
    });
    Ok(Estimate {
        mean: statistic(&flat),
        ci,
    })
}

/// Aggregates across scenes of one method.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    pub iqm: Estimate,
    /// Optimality gap at γ = 1 (lower is better).
    pub optimality_gap: Estimate,
    /// Scenes that went in.
    pub scenes: usize,
    /// Run × scene scores that went in.
    pub scores: usize,
}

/// IQM and optimality gap (γ = 1) of per-run per-scene scores (`columns[scene][run]`), each
/// with its stratified bootstrap CI.
pub fn aggregate(columns: &[Vec<f64>], config: &BootstrapConfig) -> Result<Aggregate, StatsError> {
    Ok(Aggregate {
        iqm: stratified_bootstrap(columns, iqm, config)?,
        optimality_gap: stratified_bootstrap(columns, |x| optimality_gap(x, 1.0), config)?,
        scenes: columns.iter().filter(|c| !c.is_empty()).count(),
        scores: columns.iter().map(Vec::len).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn trim_mean_follows_scipy() {
        // [1..8]: n = 8, cut floor(2.0) = 2 each end → [3, 4, 5, 6] → 4.5.
        let x: Vec<f64> = (1..=8).map(f64::from).collect();
        assert!(close(iqm(&x), 4.5));
        // [1..10]: cut floor(2.5) = 2 → [3..8] → 5.5; unsorted input gives the same.
        let mut y: Vec<f64> = (1..=10).map(f64::from).collect();
        y.reverse();
        assert!(close(iqm(&y), 5.5));
        // [0, 0, 0, 100]: cut 1 → [0, 0] → 0 (the outlier is trimmed).
        assert!(close(iqm(&[0.0, 0.0, 0.0, 100.0]), 0.0));
        // n = 3: cut floor(0.75) = 0 → plain mean (1 + 2 + 6) / 3 = 3.
        assert!(close(iqm(&[6.0, 1.0, 2.0]), 3.0));
        // one value: itself.
        assert!(close(iqm(&[0.7]), 0.7));
        assert!(iqm(&[]).is_nan());
        // proportion 0.1 of [1..10]: cut 1 → [2..9] → 5.5.
        assert!(close(trim_mean(&y, 0.1), 5.5));
    }

    #[test]
    fn optimality_gap_is_the_mean_shortfall() {
        // γ = 1: [0.2, 0.5, 1.0, 1.3] → shortfalls [0.8, 0.5, 0, 0] → 1.3 / 4 = 0.325.
        assert!(close(optimality_gap(&[0.2, 0.5, 1.0, 1.3], 1.0), 0.325));
        // γ = 0.5: [0.2, 0.9] → [0.3, 0] → 0.15.
        assert!(close(optimality_gap(&[0.2, 0.9], 0.5), 0.15));
        assert!(close(optimality_gap(&[1.0, 1.0], 1.0), 0.0));
    }

    #[test]
    fn percentiles_interpolate_like_numpy() {
        let s = [1.0, 2.0, 3.0, 4.0];
        // np.percentile([1,2,3,4], 5) = 1 + 0.05·3 = 1.15; 95 → 3.85; 50 → 2.5.
        assert!(close(percentile_sorted(&s, 5.0), 1.15));
        assert!(close(percentile_sorted(&s, 95.0), 3.85));
        assert!(close(percentile_sorted(&s, 50.0), 2.5));
        assert!(close(percentile_sorted(&s, 0.0), 1.0));
        assert!(close(percentile_sorted(&s, 100.0), 4.0));
        let mut reps = vec![4.0, 1.0, 3.0, 2.0];
        let iv = percentile_interval(&mut reps, 0.9);
        assert!(close(iv.lo, 1.15) && close(iv.hi, 3.85));
    }

    #[test]
    fn bootstrap_is_deterministic_and_covers_the_mean() {
        let x: Vec<f64> = (0..50).map(|i| f64::from((i * 37) % 11)).collect();
        let cfg = BootstrapConfig::default();
        let a = bootstrap_mean(&x, &cfg).expect("values");
        let b = bootstrap_mean(&x, &cfg).expect("values");
        assert_eq!(a, b);
        assert!(a.ci.contains(a.mean), "{a:?}");
        assert!(a.ci.width() > 0.0);
        // Another seed draws other resamples (the interval moves, if only a little).
        let c = bootstrap_mean(&x, &BootstrapConfig { seed: 7, ..cfg }).expect("values");
        assert_eq!(c.mean, a.mean);
        assert_ne!(c.ci, a.ci);
        // A wider confidence gives a wider interval.
        let w = bootstrap_mean(
            &x,
            &BootstrapConfig {
                confidence: 0.99,
                ..cfg
            },
        )
        .expect("values");
        assert!(w.ci.lo <= a.ci.lo && w.ci.hi >= a.ci.hi);
        // Standard error of the mean ≈ sd/√n; a 90 % interval is about ±1.645 of it.
        let m = a.mean;
        let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 49.0).sqrt();
        let half = 1.645 * sd / 50f64.sqrt();
        assert!(
            (a.ci.width() / (2.0 * half) - 1.0).abs() < 0.2,
            "{a:?} vs ±{half}"
        );
    }

    #[test]
    fn a_constant_has_a_zero_width_interval() {
        let x = vec![0.25; 30];
        let e = bootstrap_mean(&x, &BootstrapConfig::default()).expect("values");
        assert_eq!(e.mean, 0.25);
        assert_eq!(e.ci, Interval::point(0.25));
        let s =
            scene_estimate(&[x.clone(), x.clone()], &BootstrapConfig::default()).expect("values");
        assert_eq!(s.ci_episodes, Interval::point(0.25));
        assert_eq!(s.ci_seeds, Interval::point(0.25));
        let agg =
            aggregate(&[vec![1.0, 1.0], vec![1.0]], &BootstrapConfig::default()).expect("values");
        assert_eq!(agg.iqm.ci, Interval::point(1.0));
        assert_eq!(agg.optimality_gap.ci, Interval::point(0.0));
    }

    #[test]
    fn scene_estimate_over_episodes_and_seeds() {
        // Seed 0 = [1, 0, 1, 0] (mean 0.5), seed 1 = [1, 1, 1, 0] (0.75): overall 5/8.
        let scores = vec![vec![1.0, 0.0, 1.0, 0.0], vec![1.0, 1.0, 1.0, 0.0]];
        let cfg = BootstrapConfig::default();
        let s = scene_estimate(&scores, &cfg).expect("values");
        assert!(close(s.mean, 0.625));
        assert_eq!((s.seeds, s.episodes), (2, 4));
        assert!(s.ci_episodes.contains(s.mean));
        // Over seeds, every resample's mean is 0.5, 0.625 or 0.75.
        assert!(s.ci_seeds.lo >= 0.5 && s.ci_seeds.hi <= 0.75);
        assert!(s.ci_seeds.contains(s.mean));
        // Per-episode means over seeds: [1, .5, 1, 0]; resample means lie in [0, 1].
        assert!(s.ci_episodes.lo >= 0.0 && s.ci_episodes.hi <= 1.0);
        // Seeds that agree on every episode vary only over episodes.
        let same = scene_estimate(&[scores[0].clone(), scores[0].clone()], &cfg).expect("v");
        assert_eq!(same.ci_seeds, Interval::point(0.5));
        assert!(same.ci_episodes.width() > 0.0);
        // One seed: no spread over seeds.
        let one = scene_estimate(&scores[..1], &cfg).expect("values");
        assert_eq!(one.ci_seeds, Interval::point(0.5));
        assert_eq!(scene_estimate(&[], &cfg), Err(StatsError::Empty));
        assert_eq!(
            scene_estimate(&[vec![1.0], vec![1.0, 0.0]], &cfg),
            Err(StatsError::Ragged(vec![1, 2]))
        );
    }

    #[test]
    fn stratified_bootstrap_resamples_within_scenes() {
        // Scene A's runs all score 0, scene B's all 1: every stratified resample keeps two of
        // each, so the IQM of [0, 0, 1, 1] (cut 1 → [0, 1] → 0.5) never moves; an unstratified
        // resample of the flattened four would.
        let cols = vec![vec![0.0, 0.0], vec![1.0, 1.0]];
        let agg = aggregate(&cols, &BootstrapConfig::default()).expect("values");
        assert_eq!(agg.iqm.mean, 0.5);
        assert_eq!(agg.iqm.ci, Interval::point(0.5));
        // Optimality gap: shortfalls [1, 1, 0, 0] → 0.5, also fixed.
        assert_eq!(agg.optimality_gap.mean, 0.5);
        assert_eq!(agg.optimality_gap.ci, Interval::point(0.5));
        assert_eq!((agg.scenes, agg.scores), (2, 4));
        // Varied runs: point estimates over the flattened matrix, CIs around them.
        let cols = vec![
            vec![0.1, 0.4, 0.3],
            vec![0.9, 0.6, 0.8],
            vec![0.2, 0.5, 0.7],
        ];
        let cfg = BootstrapConfig::default();
        let agg = aggregate(&cols, &cfg).expect("values");
        // Flattened sorted: .1 .2 .3 .4 .5 .6 .7 .8 .9; cut floor(2.25) = 2 → .3..=.7 → 0.5.
        assert!(close(agg.iqm.mean, 0.5));
        // Shortfalls sum: .9+.6+.7+.1+.4+.2+.8+.5+.3 = 4.5 → 0.5.
        assert!(close(agg.optimality_gap.mean, 0.5));
        assert!(agg.iqm.ci.contains(agg.iqm.mean));
        assert!(agg.optimality_gap.ci.contains(agg.optimality_gap.mean));
        assert_eq!(aggregate(&cols, &cfg), Ok(agg));
        assert_eq!(aggregate(&[], &cfg), Err(StatsError::Empty));
    }
}
