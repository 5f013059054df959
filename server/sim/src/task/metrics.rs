//! Episode metrics, reported when an episode ends.
//!
//! * `succ`: 1 when every target was found.
//! * `detect`: number of targets found (the paper's Detect column is this count).
//! * `dist`: mean over agents of the geodesic distance to the nearest target object of the
//!   episode at the end, metres.
//! * `steps`: steps taken. `timeout`: 1 when the horizon ended the episode.
//! * `spl`: `succ · L* / max(L, L*)` with `L` the metres all agents walked and `L*` the
//!   shortest total team walk that finds every target (best assignment of targets to agents
//!   and visiting order, legs between goal regions).
//! * `soft_spl`: the same efficiency times progress, the mean over targets of 1 if found else
//!   `max(0, 1 − d_end / d_start)` (d: nearest agent's geodesic distance to that target).
//! * `early_stop`: 1 when some agent called STOP away from every unfound target.

use serde::{Deserialize, Serialize};

/// Metric names, in [`EpisodeMetrics::values`] order.
pub const METRIC_NAMES: [&str; 8] = [
    "succ",
    "detect",
    "dist",
    "steps",
    "timeout",
    "spl",
    "soft_spl",
    "early_stop",
];

/// Metrics of one finished episode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    pub succ: f32,
    pub detect: f32,
    pub dist: f32,
    pub steps: f32,
    pub timeout: f32,
    pub spl: f32,
    pub soft_spl: f32,
    pub early_stop: f32,
}

impl EpisodeMetrics {
    /// The values in [`METRIC_NAMES`] order.
    pub fn values(&self) -> [f32; 8] {
        [
            self.succ,
            self.detect,
            self.dist,
            self.steps,
            self.timeout,
            self.spl,
            self.soft_spl,
            self.early_stop,
        ]
    }
}

/// Shortest total team walk (metres) that finds every target: the best assignment of targets
/// to agents and order per agent. `start[a][t]`: agent a's start distance to target t;
/// `between[s][t]`: distance from target s's goal region to target t's.
pub fn optimal_team_path_m(start: &[Vec<f32>], between: &[Vec<f32>]) -> f32 {
    let agents = start.len();
    let targets = between.len();
    if targets == 0 || agents == 0 {
        return 0.0;
    }
    let mut best = f32::INFINITY;
    // Each target's agent: agents^targets assignments (≤ 4³).
    let assignments = agents.pow(targets as u32);
    for code in 0..assignments {
        let mut owner = vec![0usize; targets];
        let mut c = code;
        for o in owner.iter_mut() {
            *o = c % agents;
            c /= agents;
        }
        let total: f32 = (0..agents)
            .map(|a| {
                let mine: Vec<usize> = (0..targets).filter(|&t| owner[t] == a).collect();
                best_order(&start[a], between, &mine)
            })
            .sum();
        best = best.min(total);
    }
    best
}

fn best_order(start: &[f32], between: &[Vec<f32>], targets: &[usize]) -> f32 {
    if targets.is_empty() {
        return 0.0;
    }
    let mut order = targets.to_vec();
    let mut best = f32::INFINITY;
    permute(&mut order, 0, &mut |o| {
        let mut cost = start[o[0]];
        for w in o.windows(2) {
            cost += between[w[0]][w[1]];
        }
        best = best.min(cost);
    });
    best
}

fn permute(items: &mut [usize], k: usize, visit: &mut impl FnMut(&[usize])) {
    if k == items.len() {
        visit(items);
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permute(items, k + 1, visit);
        items.swap(k, i);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optimal_path_splits_targets_between_agents() {
        // Two agents, two targets: each agent is close to one target.
        let start = vec![vec![2.0, 9.0], vec![8.0, 3.0]];
        let between = vec![vec![0.0, 6.0], vec![6.0, 0.0]];
        assert_eq!(optimal_team_path_m(&start, &between), 5.0);
        // One agent must walk to both, best order first.
        let solo = vec![vec![2.0, 9.0]];
        assert_eq!(optimal_team_path_m(&solo, &between), 8.0);
    }
}
