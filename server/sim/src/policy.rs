//! Scripted reference policies: uniform random, and a privileged shortest-path oracle that
//! reads the simulator's state (for demos, tests and as an upper-bound baseline).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::SimVecEnv;
use crate::task::metrics::optimal_team_plan;
use crate::task::runner::{MAX_TARGETS, MOVE_FORWARD, NUM_ACTIONS, STOP, TURN_LEFT, TURN_RIGHT};
use crate::world::World;

/// Uniformly random actions from a seeded stream.
pub struct RandomPolicy {
    rng: ChaCha8Rng,
}

impl RandomPolicy {
    /// A random policy seeded with `seed`.
    pub fn new(seed: u64) -> RandomPolicy {
        RandomPolicy {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Fills `actions` with uniform random actions.
    pub fn act(&mut self, actions: &mut [u8]) {
        for a in actions {
            *a = self.rng.random_range(0..NUM_ACTIONS);
        }
    }
}

/// The shortest-path oracle: targets are split between agents by the optimal team plan
/// (the one SPL's `L*` uses); each agent walks the geodesic to its next target and calls
/// STOP there. Agents never all stop on one step unless that finds the last target, so the
/// episode does not end early; an agent with nothing left to do turns in place.
pub struct ShortestPathPolicy {
    /// Per env: the episode step counter seen last (to detect resets), and per agent the
    /// queue of target slots (indices into the runner's targets) to visit in order.
    plans: Vec<(u32, u32, Vec<Vec<usize>>)>,
}

impl ShortestPathPolicy {
    /// A policy for `num_envs` envs.
    pub fn new(num_envs: usize) -> ShortestPathPolicy {
        ShortestPathPolicy {
            plans: vec![(u32::MAX, u32::MAX, Vec::new()); num_envs],
        }
    }

    /// Chooses every agent's action for every env of `env`.
    pub fn act(&mut self, env: &SimVecEnv, actions: &mut [u8]) {
        let agents = env.poses(0).len();
        for (i, plan) in self.plans.iter_mut().enumerate() {
            let runner = env.runner(i);
            let episode = env.episode_id(i);
            if runner.t() == 0 || plan.0 != episode || runner.t() < plan.1 {
                plan.2 = team_plan(env.world(), env, i);
            }
            plan.0 = episode;
            plan.1 = runner.t();
            let found: Vec<bool> = runner.targets().map(|(_, f)| f).collect();
            let slots: Vec<usize> = runner.targets().map(|(t, _)| t).collect();
            let objects = env.world().target_objects();
            let grid = env.world().grid();
            let mut stops = 0usize;
            let mut finds: Vec<bool> = found.clone();
            for a in 0..agents {
                let pose = env.poses(i)[a];
                let queue = &mut plan.2[a];
                while queue.first().is_some_and(|&k| found[k]) {
                    queue.remove(0);
                }
                let action = match queue.first() {
                    None => TURN_LEFT,
                    Some(&k) => {
                        let field = &objects[slots[k]].distance;
                        if field[pose.node as usize] == 0 {
                            STOP
                        } else {
                            step_toward(grid, field, pose.node, pose.heading)
                        }
                    }
                };
                let action = if action == STOP {
                    let newly: Vec<usize> = (0..slots.len())
                        .filter(|&k| !finds[k] && objects[slots[k]].is_goal(pose.node))
                        .collect();
                    let unfound_after = finds.iter().filter(|&&f| !f).count() - newly.len();
                    // All of a team stopping on one step ends the episode: only do it when
                    // that finds the last target.
                    let all_stop = agents > 1 && stops + 1 == agents;
                    if all_stop && unfound_after > 0 {
                        TURN_LEFT
                    } else {
                        for k in newly {
                            finds[k] = true;
                        }
                        stops += 1;
                        STOP
                    }
                } else {
                    action
                };
                actions[i * agents + a] = action;
            }
        }
    }
}

/// The action that moves one step along the geodesic descending `field` (turning first).
fn step_toward(grid: &crate::grid::NavGrid, field: &[u16], node: u32, heading: u8) -> u8 {
    let here = field[node as usize];
    // Prefer the current heading, then left, then right, then behind.
    for (turns, action) in [
        (0u8, MOVE_FORWARD),
        (1, TURN_LEFT),
        (3, TURN_RIGHT),
        (2, TURN_LEFT),
    ] {
        let h = (heading + turns) & 3;
        if let Some(next) = grid.neighbour(node, h)
            && field[next as usize] < here
        {
            return action;
        }
    }
    TURN_LEFT
}

/// The optimal assignment and order of an env's unfound targets to its agents.
fn team_plan(world: &World, env: &SimVecEnv, i: usize) -> Vec<Vec<usize>> {
    let runner = env.runner(i);
    let poses = env.poses(i);
    let objects = world.target_objects();
    let slots: Vec<(usize, bool)> = runner.targets().collect();
    let open: Vec<usize> = (0..slots.len()).filter(|&k| !slots[k].1).collect();
    let mut start = vec![[0.0f32; MAX_TARGETS]; poses.len()];
    let mut between = [[0.0f32; MAX_TARGETS]; MAX_TARGETS];
    for (row, p) in start.iter_mut().zip(poses) {
        for (cell, &k) in row.iter_mut().zip(&open) {
            *cell = objects[slots[k].0].distance[p.node as usize] as f32;
        }
    }
    for (row, &s) in between.iter_mut().zip(&open) {
        for (cell, &t) in row.iter_mut().zip(&open) {
            *cell = world
                .target_distance_m(slots[s].0, slots[t].0)
                .unwrap_or(0.0);
        }
    }
    let plan = optimal_team_plan(&start, &between, open.len());
    (0..poses.len())
        .map(|a| plan.route(a).iter().map(|&t| open[t]).collect())
        .collect()
}
