//! The uniform random policy on a config's env: the reference the learning test and the
//! README's results compare against.

use anyhow::Result;
use serde::{Deserialize, Serialize};

use crate::config::TrainConfig;
use crate::model::NUM_ACTIONS;

/// What the uniform random policy achieves on a config's env.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RandomResult {
    pub episodes: usize,
    pub return_mean: f64,
    pub success_rate: f64,
    pub spl: f64,
}

/// Runs the uniform random policy for `episodes` episodes (the learning test's reference).
pub fn random_policy(config: &TrainConfig, episodes: usize, seed: u64) -> Result<RandomResult> {
    use rand::{Rng, SeedableRng};
    let mut env = crate::env::open(&config.env, crate::env::Backend::Local, seed)?;
    let n = env.spec().num_envs;
    let a = env.spec().num_agents;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    env.reset(Some(seed))?;
    let mut ret = vec![0.0f64; n];
    let (mut count, mut r_sum, mut s_sum, mut spl_sum) = (0usize, 0.0, 0.0, 0.0);
    while count < episodes {
        let actions: Vec<u8> = (0..n * a)
            .map(|_| rng.random_range(0..NUM_ACTIONS as u8))
            .collect();
        let b = env.step(&actions)?;
        for (i, r) in ret.iter_mut().enumerate() {
            *r += b.reward[i] as f64;
            if b.done(i) {
                count += 1;
                r_sum += *r;
                s_sum += b.metrics[i].succ as f64;
                spl_sum += b.metrics[i].spl as f64;
                *r = 0.0;
            }
        }
    }
    let c = count as f64;
    Ok(RandomResult {
        episodes: count,
        return_mean: r_sum / c,
        success_rate: s_sum / c,
        spl: spl_sum / c,
    })
}
