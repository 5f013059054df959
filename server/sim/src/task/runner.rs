//! One environment's episode: transitions, termination, rewards and metrics.
//!
//! Actions: `0 STOP`, `1 MOVE_FORWARD` (to the neighbour along the heading; without an edge
//! the agent stays and a collision is flagged), `2 TURN_LEFT` (+90°), `3 TURN_RIGHT` (−90°).
//! Agents do not block each other. An agent calling STOP within the success distance of an
//! unfound target finds it (its sound stops). The episode terminates when every target is
//! found or when all agents call STOP on the same step (except a lone agent's STOP that finds
//! a target), and is truncated at the horizon.

use std::sync::Arc;

use crate::grid::UNREACHABLE;
use crate::world::World;

use super::episode::ResolvedEpisode;
use super::metrics::{EpisodeMetrics, optimal_team_path_m};
use super::reward::{RewardConfig, StepOutcome};

/// Number of discrete actions.
pub const NUM_ACTIONS: u8 = 4;
/// STOP.
pub const STOP: u8 = 0;
/// MOVE_FORWARD.
pub const MOVE_FORWARD: u8 = 1;
/// TURN_LEFT (+90°).
pub const TURN_LEFT: u8 = 2;
/// TURN_RIGHT (−90°).
pub const TURN_RIGHT: u8 = 3;
pub use super::limits::{MAX_AGENTS, MAX_TARGETS};

/// An agent's pose on the grid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AgentPose {
    pub node: u32,
    /// Heading index: θ = heading · 90° counter-clockwise from +x.
    pub heading: u8,
}

/// What one step did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepResult {
    pub reward: f32,
    pub terminated: bool,
    pub truncated: bool,
}

impl StepResult {
    /// Whether the episode ended.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// The running episode of one env.
pub struct EpisodeRunner {
    world: Arc<World>,
    reward: RewardConfig,
    horizon: u32,
    agents: usize,
    /// Episode in play: target indices into `world.target_objects()`.
    targets: [usize; MAX_TARGETS],
    num_targets: usize,
    found: [bool; MAX_TARGETS],
    poses: [AgentPose; MAX_AGENTS],
    t: u32,
    walked_m: f32,
    optimal_m: f32,
    start_distance_m: [f32; MAX_TARGETS],
    // Per-step scratch, sized once.
    distance_reduction_m: [f32; MAX_AGENTS],
    stopped: [bool; MAX_AGENTS],
    stopped_at_target: [bool; MAX_AGENTS],
}

impl EpisodeRunner {
    /// A runner for `agents` agents (1..=MAX_AGENTS); call [`Self::reset`] before stepping.
    pub fn new(world: Arc<World>, reward: RewardConfig, horizon: u32, agents: usize) -> Self {
        EpisodeRunner {
            world,
            reward,
            horizon,
            agents,
            targets: [0; MAX_TARGETS],
            num_targets: 0,
            found: [false; MAX_TARGETS],
            poses: [AgentPose::default(); MAX_AGENTS],
            t: 0,
            walked_m: 0.0,
            optimal_m: 0.0,
            start_distance_m: [0.0; MAX_TARGETS],
            distance_reduction_m: [0.0; MAX_AGENTS],
            stopped: [false; MAX_AGENTS],
            stopped_at_target: [false; MAX_AGENTS],
        }
    }

    /// Starts `episode` with the agents at `starts` (one per agent).
    pub fn reset(&mut self, episode: &ResolvedEpisode, starts: &[(u32, u8)]) {
        self.num_targets = episode.targets.len().min(MAX_TARGETS);
        self.targets[..self.num_targets].copy_from_slice(&episode.targets[..self.num_targets]);
        self.found = [false; MAX_TARGETS];
        for (pose, &(node, heading)) in self.poses.iter_mut().zip(starts).take(self.agents) {
            *pose = AgentPose { node, heading };
        }
        self.t = 0;
        self.walked_m = 0.0;
        let objects = self.world.target_objects();
        for k in 0..self.num_targets {
            self.start_distance_m[k] = (0..self.agents)
                .map(|a| distance_m(objects[self.targets[k]].distance[self.poses[a].node as usize]))
                .fold(f32::INFINITY, f32::min);
        }
        let mut start = [[0.0f32; MAX_TARGETS]; MAX_AGENTS];
        let mut between = [[0.0f32; MAX_TARGETS]; MAX_TARGETS];
        let targets = &self.targets[..self.num_targets];
        for (row, pose) in start.iter_mut().zip(&self.poses[..self.agents]) {
            for (cell, &t) in row.iter_mut().zip(targets) {
                *cell = distance_m(objects[t].distance[pose.node as usize]);
            }
        }
        for (row, &s) in between.iter_mut().zip(targets) {
            for (cell, &t) in row.iter_mut().zip(targets) {
                *cell = self.world.target_distance_m(s, t).unwrap_or(0.0);
            }
        }
        self.optimal_m = optimal_team_path_m(&start[..self.agents], &between, self.num_targets);
    }

    /// Applies one action per agent (validated by the caller: `< NUM_ACTIONS`, one per
    /// agent); writes each agent's collision flag into `collided`.
    pub fn step(&mut self, actions: &[u8], collided: &mut [u8]) -> StepResult {
        let grid = self.world.grid();
        let objects = self.world.target_objects();
        let found_before = self.found_count();
        let found_at_start = self.found;
        for a in 0..self.agents {
            let pose = self.poses[a];
            let before = self.nearest_unfound_m(pose.node, &found_at_start);
            let mut next = pose;
            let mut hit = false;
            match actions[a] {
                MOVE_FORWARD => match grid.neighbour(pose.node, pose.heading) {
                    Some(node) => {
                        next.node = node;
                        self.walked_m += 1.0;
                    }
                    None => hit = true,
                },
                TURN_LEFT => next.heading = (pose.heading + 1) & 3,
                TURN_RIGHT => next.heading = (pose.heading + 3) & 3,
                _ => {}
            }
            self.poses[a] = next;
            collided[a] = hit as u8;
            let after = self.nearest_unfound_m(next.node, &found_at_start);
            self.distance_reduction_m[a] = match (before, after) {
                (Some(b), Some(f)) => b - f,
                _ => 0.0,
            };
            self.stopped[a] = actions[a] == STOP;
            self.stopped_at_target[a] = self.stopped[a]
                && (0..self.num_targets)
                    .any(|k| !found_at_start[k] && objects[self.targets[k]].is_goal(next.node));
        }
        // Discoveries, in agent order.
        for a in 0..self.agents {
            if !self.stopped[a] {
                continue;
            }
            for k in 0..self.num_targets {
                if !self.found[k] && objects[self.targets[k]].is_goal(self.poses[a].node) {
                    self.found[k] = true;
                }
            }
        }
        self.t += 1;
        let found_after = self.found_count();
        let reward = self.reward.team_reward(&StepOutcome {
            distance_reduction_m: &self.distance_reduction_m[..self.agents],
            stopped: &self.stopped[..self.agents],
            stopped_at_target: &self.stopped_at_target[..self.agents],
            found_before,
            newly_found: found_after - found_before,
            total: self.num_targets,
        });
        let all_found = found_after == self.num_targets;
        // All agents stopping on one step ends the episode (paper). A lone agent's stop that
        // finds a target does not: otherwise a single agent could never find two targets,
        // which the paper's Single-Agent baseline does.
        let all_stopped = self.stopped[..self.agents].iter().all(|&s| s);
        let lone_find = self.agents == 1 && found_after > found_before;
        let terminated = all_found || (all_stopped && !lone_find);
        StepResult {
            reward,
            terminated,
            truncated: !terminated && self.t >= self.horizon,
        }
    }

    /// Metrics of the episode so far (call when it ended).
    pub fn metrics(&self) -> EpisodeMetrics {
        let objects = self.world.target_objects();
        let found = self.found_count();
        let succ = found == self.num_targets;
        // The paper's Dist: each agent's distance to its nearest target object, found or not
        // (so it is defined for successful episodes too), averaged over agents.
        let dist = (0..self.agents)
            .map(|a| {
                self.targets[..self.num_targets]
                    .iter()
                    .map(|&t| {
                        objects[t]
                            .distance_to_object_m(self.poses[a].node)
                            .unwrap_or(0.0)
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .sum::<f32>()
            / self.agents as f32;
        let timeout = !succ && self.t >= self.horizon;
        let efficiency = if self.optimal_m <= 0.0 {
            1.0
        } else {
            self.optimal_m / self.walked_m.max(self.optimal_m)
        };
        let progress = (0..self.num_targets)
            .map(|k| {
                if self.found[k] {
                    1.0
                } else {
                    let end = (0..self.agents)
                        .map(|a| {
                            distance_m(
                                objects[self.targets[k]].distance[self.poses[a].node as usize],
                            )
                        })
                        .fold(f32::INFINITY, f32::min);
                    let start = self.start_distance_m[k];
                    if start > 0.0 {
                        (1.0 - end / start).max(0.0)
                    } else {
                        0.0
                    }
                }
            })
            .sum::<f32>()
            / self.num_targets.max(1) as f32;
        EpisodeMetrics {
            succ: succ as u8 as f32,
            detect: found as f32,
            dist,
            steps: self.t as f32,
            timeout: timeout as u8 as f32,
            spl: if succ { efficiency } else { 0.0 },
            soft_spl: progress * efficiency,
            // The paper's: a failed episode that ended before the horizon (all agents
            // stopped), so succ + timeout + early_stop = 1 for every episode.
            early_stop: (!succ && !timeout) as u8 as f32,
        }
    }

    /// The agents' poses.
    pub fn poses(&self) -> &[AgentPose] {
        &self.poses[..self.agents]
    }

    /// Steps taken in this episode.
    pub fn t(&self) -> u32 {
        self.t
    }

    /// The horizon.
    pub fn horizon(&self) -> u32 {
        self.horizon
    }

    /// The episode's targets (indices into `world.target_objects()`) and found flags.
    pub fn targets(&self) -> impl Iterator<Item = (usize, bool)> + '_ {
        (0..self.num_targets).map(|k| (self.targets[k], self.found[k]))
    }

    /// The world.
    pub fn world(&self) -> &Arc<World> {
        &self.world
    }

    fn found_count(&self) -> usize {
        self.found[..self.num_targets]
            .iter()
            .filter(|&&f| f)
            .count()
    }

    /// Geodesic distance to the nearest target not found in `found`, metres.
    fn nearest_unfound_m(&self, node: u32, found: &[bool; MAX_TARGETS]) -> Option<f32> {
        let objects = self.world.target_objects();
        (0..self.num_targets)
            .filter(|&k| !found[k])
            .map(|k| objects[self.targets[k]].distance[node as usize])
            .filter(|&d| d != UNREACHABLE)
            .min()
            .map(f32::from)
    }
}

fn distance_m(hops: u16) -> f32 {
    // Episodes start in the targets' component, and agents cannot leave it.
    if hops == UNREACHABLE {
        0.0
    } else {
        hops as f32
    }
}
