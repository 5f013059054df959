//! A reduced CRONA config learns on Studio: after 8192 env steps (16 updates) its success rate
//! over the last four updates is clearly above the uniform random policy's on the same env.
//! Fixed seeds; no timing assertion (a few minutes of CPU).

#![allow(clippy::unwrap_used)]

use std::path::Path;

use crona_train::env::{self, Backend};
use crona_train::random::random_policy;
use crona_train::{TrainConfig, Trainer};

#[test]
fn reduced_crona_learns_on_studio() {
    tch::set_num_threads(1);
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/test/studio-crona-small.toml");
    let cfg = TrainConfig::load(&path).unwrap();
    let random = random_policy(&cfg, 400, 11).unwrap();
    let env = env::open(&cfg.env, Backend::Local, 0).unwrap();
    let mut t = Trainer::new(cfg.clone(), env, tch::Device::Cpu, 0).unwrap();
    let mut stats = Vec::new();
    while (t.update as u64) < cfg.budget().updates {
        stats.push(t.train_update().unwrap());
    }
    let last = &stats[stats.len() - 4..];
    let episodes: u64 = last.iter().map(|s| s.window_episodes).sum();
    let successes: f64 = last
        .iter()
        .map(|s| s.success_rate.unwrap_or(0.0) * s.window_episodes as f64)
        .sum();
    let learned = successes / episodes.max(1) as f64;
    eprintln!(
        "random success {:.3} over {} episodes; trained success {:.3} over the last {} episodes",
        random.success_rate, random.episodes, learned, episodes
    );
    assert!(episodes >= 20, "too few episodes finished: {episodes}");
    assert!(
        learned > random.success_rate + 0.1 && learned > 2.0 * random.success_rate,
        "trained success {learned:.3} is not clearly above random {:.3}",
        random.success_rate
    );
}
