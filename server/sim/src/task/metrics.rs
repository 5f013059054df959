//! Episode metrics, reported when an episode ends; [`METRICS`] defines each (the paper's
//! definitions, Table 1 and tex 407/422; docs/paper-fidelity.md says how each was read).

use serde::{Deserialize, Serialize};

use super::limits::{MAX_AGENTS, MAX_TARGETS};

/// Metric names, in [`EpisodeMetrics::values`] order (the names of [`METRICS`]).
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

/// What bounds a metric from above.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MetricBound {
    /// A rate: 0 or 1 per episode (or in [0, 1]).
    One,
    /// The number of targets in an episode of the set.
    Targets,
    /// The episode horizon.
    Horizon,
    /// No upper bound (metres).
    Unbounded,
}

/// One metric: its name, unit and definition (the one place they are written; the wire
/// spec, the docs and the leaderboard read them from here).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MetricDef {
    pub name: &'static str,
    /// The paper's column (Table 1), or "—" where it has none.
    pub paper: &'static str,
    /// `1`, `targets`, `m` or `steps`.
    pub unit: &'static str,
    pub bound: MetricBound,
    pub definition: &'static str,
}

impl MetricDef {
    /// The largest value an episode can have, given the most targets in one episode of the
    /// set and the horizon.
    pub fn upper_bound(&self, max_targets: usize, horizon: u32) -> f32 {
        match self.bound {
            MetricBound::One => 1.0,
            MetricBound::Targets => max_targets as f32,
            MetricBound::Horizon => horizon as f32,
            MetricBound::Unbounded => f32::INFINITY,
        }
    }
}

/// Every metric, in [`METRIC_NAMES`] order.
pub const METRICS: [MetricDef; 8] = [
    MetricDef {
        name: "succ",
        paper: "Succ",
        unit: "1",
        bound: MetricBound::One,
        definition: "1 if every target of the episode was found, else 0",
    },
    MetricDef {
        name: "detect",
        paper: "Detect",
        unit: "targets",
        bound: MetricBound::Targets,
        definition: "targets found, a count from 0 to the episode's number of targets",
    },
    MetricDef {
        name: "dist",
        paper: "Dist",
        unit: "m",
        bound: MetricBound::Unbounded,
        definition: "mean over agents of the geodesic distance from the agent's final position to \
its nearest target object, found or not: along the grid to the object's success region, then \
straight to its footprint",
    },
    MetricDef {
        name: "steps",
        paper: "Steps",
        unit: "steps",
        bound: MetricBound::Horizon,
        definition: "steps the episode took, up to the horizon",
    },
    MetricDef {
        name: "timeout",
        paper: "Timeout",
        unit: "1",
        bound: MetricBound::One,
        definition: "1 if the episode failed and reached the horizon",
    },
    MetricDef {
        name: "spl",
        paper: "—",
        unit: "1",
        bound: MetricBound::One,
        definition: "success weighted by path length: succ · L* / max(L, L*), with L the metres \
all agents walked and L* the shortest total team walk that finds every target",
    },
    MetricDef {
        name: "soft_spl",
        paper: "—",
        unit: "1",
        bound: MetricBound::One,
        definition: "progress weighted by path length: the mean over targets of 1 if found, else \
max(0, 1 − d_end / d_start) (nearest agent to its success region), times L* / max(L, L*)",
    },
    MetricDef {
        name: "early_stop",
        paper: "EarlyStop",
        unit: "1",
        bound: MetricBound::One,
        definition: "1 if the episode failed before the horizon (every agent called STOP), so \
succ + timeout + early_stop = 1",
    },
];

/// Every metric's definition and unit, one indented line each: the footer of the tables that
/// show them (`crona demo`, `crona leaderboard`).
pub fn metric_definitions() -> String {
    METRICS
        .iter()
        .map(|m| format!("  {:<11} {} ({})\n", m.name, m.definition, m.unit))
        .collect()
}

/// The definition of metric `name`.
pub fn metric(name: &str) -> Option<&'static MetricDef> {
    METRICS.iter().find(|m| m.name == name)
}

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

    /// The metrics of values in [`METRIC_NAMES`] order (the inverse of [`Self::values`]).
    pub fn from_values(v: [f32; 8]) -> EpisodeMetrics {
        let [
            succ,
            detect,
            dist,
            steps,
            timeout,
            spl,
            soft_spl,
            early_stop,
        ] = v;
        EpisodeMetrics {
            succ,
            detect,
            dist,
            steps,
            timeout,
            spl,
            soft_spl,
            early_stop,
        }
    }
}

/// The best way for a team to find every target: which targets each agent visits, in which
/// order, and the total walk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TeamPlan {
    /// Total metres all agents walk.
    pub length_m: f32,
    /// Per agent: the target indices it visits, in order (`visits[a][..counts[a]]`).
    pub visits: [[usize; MAX_TARGETS]; MAX_AGENTS],
    pub counts: [usize; MAX_AGENTS],
}

impl TeamPlan {
    /// Agent `a`'s targets, in visiting order.
    pub fn route(&self, a: usize) -> &[usize] {
        &self.visits[a][..self.counts[a]]
    }
}

/// The shortest total team walk that finds every target: the best assignment of targets to
/// agents and order per agent. `start[a][t]`: agent a's start distance to target t (at most
/// [`MAX_AGENTS`] agents); `between[s][t]`: distance from target s's goal region to target
/// t's; `targets` ≤ 3 of the columns are used. Allocation-free (it runs at every reset).
pub fn optimal_team_plan(
    start: &[[f32; MAX_TARGETS]],
    between: &[[f32; MAX_TARGETS]; MAX_TARGETS],
    targets: usize,
) -> TeamPlan {
    let agents = start.len().min(MAX_AGENTS);
    let mut best = TeamPlan {
        length_m: 0.0,
        visits: [[0; MAX_TARGETS]; MAX_AGENTS],
        counts: [0; MAX_AGENTS],
    };
    if targets == 0 || agents == 0 {
        return best;
    }
    best.length_m = f32::INFINITY;
    // Each target's agent: agents^targets assignments (≤ 4³).
    for code in 0..agents.pow(targets as u32) {
        let mut owner = [0usize; MAX_TARGETS];
        let mut c = code;
        for o in owner.iter_mut().take(targets) {
            *o = c % agents;
            c /= agents;
        }
        let mut plan = TeamPlan {
            length_m: 0.0,
            visits: [[0; MAX_TARGETS]; MAX_AGENTS],
            counts: [0; MAX_AGENTS],
        };
        for (a, row) in start.iter().enumerate().take(agents) {
            let mut mine = [0usize; MAX_TARGETS];
            let mut n = 0;
            for (t, _) in owner
                .iter()
                .enumerate()
                .take(targets)
                .filter(|(_, o)| **o == a)
            {
                mine[n] = t;
                n += 1;
            }
            let (cost, order) = best_order(row, between, &mine[..n]);
            plan.length_m += cost;
            plan.visits[a] = order;
            plan.counts[a] = n;
        }
        if plan.length_m < best.length_m {
            best = plan;
        }
    }
    best
}

/// The length of [`optimal_team_plan`], metres.
pub fn optimal_team_path_m(
    start: &[[f32; MAX_TARGETS]],
    between: &[[f32; MAX_TARGETS]; MAX_TARGETS],
    targets: usize,
) -> f32 {
    optimal_team_plan(start, between, targets).length_m
}

/// Shortest walk from a start through `targets` (≤ 3) in the best order, and that order.
fn best_order(
    start: &[f32; MAX_TARGETS],
    between: &[[f32; MAX_TARGETS]; MAX_TARGETS],
    targets: &[usize],
) -> (f32, [usize; MAX_TARGETS]) {
    const ORDERS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let n = targets.len();
    let mut best = (0.0, [0usize; MAX_TARGETS]);
    if n == 0 {
        return best;
    }
    best.0 = f32::INFINITY;
    for o in ORDERS.iter().filter(|o| o[..n].iter().all(|&i| i < n)) {
        let mut order = [0usize; MAX_TARGETS];
        let mut cost = 0.0;
        for (k, &i) in o[..n].iter().enumerate() {
            order[k] = targets[i];
            cost += if k == 0 {
                start[order[0]]
            } else {
                between[order[k - 1]][order[k]]
            };
        }
        if cost < best.0 {
            best = (cost, order);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metric_definitions_are_in_name_order() {
        let names: Vec<&str> = METRICS.iter().map(|m| m.name).collect();
        assert_eq!(names, METRIC_NAMES);
        assert_eq!(metric("detect").map(|m| m.upper_bound(3, 70)), Some(3.0));
        assert_eq!(metric("steps").map(|m| m.upper_bound(3, 70)), Some(70.0));
        assert!(metric("nope").is_none());
    }

    #[test]
    fn optimal_path_splits_targets_between_agents() {
        // Two agents, two targets: each agent is close to one target.
        let start = [[2.0, 9.0, 0.0], [8.0, 3.0, 0.0]];
        let between = [[0.0, 6.0, 0.0], [6.0, 0.0, 0.0], [0.0; 3]];
        assert_eq!(optimal_team_path_m(&start, &between, 2), 5.0);
        // One agent must walk to both, best order first.
        assert_eq!(optimal_team_path_m(&start[..1], &between, 2), 8.0);
        // Three targets, one agent: 1 → 0 → 2 beats every other order.
        let between3 = [[0.0, 2.0, 1.0], [2.0, 0.0, 9.0], [1.0, 9.0, 0.0]];
        assert_eq!(optimal_team_path_m(&[[5.0, 1.0, 9.0]], &between3, 3), 4.0);
        let plan = optimal_team_plan(&[[5.0, 1.0, 9.0]], &between3, 3);
        assert_eq!(plan.route(0), &[1, 0, 2]);
        let split = optimal_team_plan(&start, &between, 2);
        assert_eq!((split.route(0), split.route(1)), (&[0][..], &[1][..]));
    }
}
