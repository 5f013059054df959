//! Hand-computed reward sums for short scripted trajectories in each of the paper's designs,
//! on the line scene (see `common`): distances are hop counts along one row of nodes.
#![allow(clippy::unwrap_used)]

mod common;

use common::{line_scene, node, target};
use crona_sim::World;
use crona_sim::task::runner::{MOVE_FORWARD as F, STOP as S, TURN_LEFT as L, TURN_RIGHT as R};
use crona_sim::task::{EpisodeRunner, ResolvedEpisode, RewardConfig, Split};

const EAST: u8 = 0;
const WEST: u8 = 2;

fn episode(targets: Vec<usize>, starts: Vec<(u32, u8)>) -> ResolvedEpisode {
    ResolvedEpisode {
        id: 0,
        split: Split::Train,
        seed: 0,
        targets,
        starts,
    }
}

/// Runs the script; returns per-step (reward, terminated, truncated) and the runner.
fn play(runner: &mut EpisodeRunner, script: &[&[u8]]) -> Vec<(f32, bool, bool)> {
    let mut collided = [0u8; 4];
    script
        .iter()
        .map(|actions| {
            let r = runner.step(actions, &mut collided[..actions.len()]);
            (r.reward, r.terminated, r.truncated)
        })
        .collect()
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-5
}

/// Starts the bed-and-sink episode with agent 0 a metre east of the bed's goal node facing
/// it and agent 1 a metre west of the sink's, facing it.
fn start_bed_and_sink(runner: &mut EpisodeRunner, w: &World) {
    runner.reset(
        &episode(vec![target(w, "bed"), target(w, "sink")], vec![]),
        &[(node(w, 2.5), WEST), (node(w, 5.5), EAST)],
    );
}

#[test]
fn line_scene_has_the_expected_geometry() {
    let w = line_scene(&["sink"]);
    assert_eq!(w.grid().len(), 6, "nodes at x = 1.5 .. 6.5");
    let sink = &w.target_objects()[target(&w, "sink")];
    assert_eq!(sink.goal_nodes, vec![node(&w, 6.5)]);
    assert_eq!(sink.distance_m(node(&w, 1.5)), Some(5.0));
}

#[test]
fn single_object_rewards_slack_progress_and_success_per_agent() {
    let w = line_scene(&["sink"]);
    let sink = target(&w, "sink");
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::SINGLE_OBJECT, 70, 2);
    runner.reset(
        &episode(vec![sink], vec![]),
        &[(node(&w, 3.5), EAST), (node(&w, 4.5), EAST)],
    );
    let steps = play(&mut runner, &[&[F, F], &[L, F], &[F, S]]);
    // Step 1: both move 1 m closer: 2 × (−0.02 + 1).
    assert!(close(steps[0].0, 1.96), "{steps:?}");
    // Step 2: agent 0 turns (0), agent 1 moves closer (1): 2 × −0.02 + 1.
    assert!(close(steps[1].0, 0.96), "{steps:?}");
    // Step 3: agent 0 bumps the wall (0), agent 1 stops at the sink: 2 × −0.02 + 20.
    assert!(close(steps[2].0, 19.96), "{steps:?}");
    assert_eq!((steps[2].1, steps[2].2), (true, false), "found: terminated");
    let m = runner.metrics();
    assert_eq!(
        (m.succ, m.detect, m.steps, m.timeout, m.early_stop),
        (1.0, 1.0, 3.0, 0.0, 0.0)
    );
    // dist, to the sink itself (its footprint starts at x = 7.4): agent 0 ends 2 m from the
    // goal node at x = 6.5 plus that node's 0.9 m to the sink, agent 1 on the goal node.
    assert!(close(m.dist, (2.9 + 0.9) / 2.0), "dist {}", m.dist);
    // L* = 2 (agent 1's start), L = 1 + 2 metres walked.
    assert!(close(m.spl, 2.0 / 3.0), "spl {}", m.spl);
    assert!(close(m.soft_spl, 2.0 / 3.0));
}

#[test]
fn single_object_both_agents_stopping_at_the_target_both_earn_success() {
    let w = line_scene(&["sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::SINGLE_OBJECT, 70, 2);
    let at = node(&w, 6.5);
    runner.reset(
        &episode(vec![target(&w, "sink")], vec![]),
        &[(at, EAST), (at, WEST)],
    );
    let steps = play(&mut runner, &[&[S, S]]);
    assert!(close(steps[0].0, 2.0 * (-0.02 + 20.0)));
    assert!(steps[0].1);
}

#[test]
fn multi_object_pays_10_then_20_with_stop_penalties() {
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 500, 2);
    start_bed_and_sink(&mut runner, &w);
    let steps = play(&mut runner, &[&[F, F], &[S, L], &[L, S]]);
    // Step 1: team slack −0.02, both 1 m closer to their nearest target.
    assert!(close(steps[0].0, 1.98), "{steps:?}");
    // Step 2: agent 0 finds the bed: −0.02 − 0.2 (one stop) + 20 · 1/2.
    assert!(close(steps[1].0, 9.78), "{steps:?}");
    assert!(!steps[1].1, "one of two found: not done");
    // Step 3: agent 1 finds the sink: −0.02 − 0.2 + 20 · 2/2.
    assert!(close(steps[2].0, 19.78), "{steps:?}");
    assert!(steps[2].1);
    let m = runner.metrics();
    assert_eq!((m.succ, m.detect, m.early_stop), (1.0, 2.0, 0.0));
    assert!(close(m.spl, 1.0), "each agent walked its optimal 1 m");
}

#[test]
fn multi_object_both_stop_terminates_without_penalty_beyond_stops() {
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 500, 2);
    runner.reset(
        &episode(vec![target(&w, "bed"), target(&w, "sink")], vec![]),
        &[(node(&w, 3.5), WEST), (node(&w, 4.5), EAST)],
    );
    let steps = play(&mut runner, &[&[S, S]]);
    assert!(close(steps[0].0, -0.02 - 0.4), "{steps:?}");
    assert_eq!((steps[0].1, steps[0].2), (true, false));
    let m = runner.metrics();
    assert_eq!(
        (m.succ, m.detect, m.early_stop, m.spl),
        (0.0, 0.0, 1.0, 0.0)
    );
}

#[test]
fn a_stop_away_from_targets_is_penalised_and_flagged_but_does_not_end_alone() {
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 500, 2);
    runner.reset(
        &episode(vec![target(&w, "bed"), target(&w, "sink")], vec![]),
        &[(node(&w, 3.5), WEST), (node(&w, 4.5), EAST)],
    );
    let steps = play(&mut runner, &[&[S, L]]);
    assert!(close(steps[0].0, -0.02 - 0.2));
    assert!(!steps[0].1);
}

#[test]
fn timeout_truncates_at_the_horizon() {
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 3, 2);
    runner.reset(
        &episode(vec![target(&w, "bed"), target(&w, "sink")], vec![]),
        &[(node(&w, 3.5), WEST), (node(&w, 4.5), EAST)],
    );
    let steps = play(&mut runner, &[&[L, L], &[L, L], &[L, L]]);
    for (k, s) in steps.iter().enumerate() {
        assert!(close(s.0, -0.02), "step {k}: {s:?}");
    }
    assert_eq!((steps[1].1, steps[1].2), (false, false));
    assert_eq!((steps[2].1, steps[2].2), (false, true));
    let m = runner.metrics();
    assert_eq!(
        (m.timeout, m.steps, m.succ, m.early_stop),
        (1.0, 3.0, 0.0, 0.0)
    );
    // No progress: soft SPL 0.
    assert!(close(m.soft_spl, 0.0));
}

#[test]
fn maze_adjustment_scales_distance_progressively_and_success() {
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MAZE, 1500, 2);
    runner.reset(
        &episode(vec![target(&w, "bed"), target(&w, "sink")], vec![]),
        &[(node(&w, 2.5), WEST), (node(&w, 4.5), EAST)],
    );
    let steps = play(&mut runner, &[&[F, L], &[S, R], &[L, F]]);
    // Step 1: −0.002 + 2.0 · 1 (agent 0 one metre closer, agent 1 turns).
    assert!(close(steps[0].0, -0.002 + 2.0), "{steps:?}");
    // Step 2: agent 0 finds the bed: stop −0.2, goal 3.0 · 20 · 1/2 = 30.
    assert!(close(steps[1].0, -0.002 - 0.2 + 30.0), "{steps:?}");
    // Step 3: one target found before: agent 1's metre toward the sink counts 2.0 · 1.5.
    assert!(close(steps[2].0, -0.002 + 3.0), "{steps:?}");
}

#[test]
fn a_lone_agent_stopping_at_one_of_two_targets_goes_on() {
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 500, 1);
    runner.reset(
        &episode(vec![target(&w, "bed"), target(&w, "sink")], vec![]),
        &[(node(&w, 1.5), EAST)],
    );
    let steps = play(&mut runner, &[&[S]]);
    assert!(close(steps[0].0, -0.02 - 0.2 + 10.0));
    assert!(!steps[0].1, "the second target is still to find");
    // Its next stop away from the sink ends the episode.
    let steps = play(&mut runner, &[&[S]]);
    assert!(steps[0].1);
    assert_eq!(runner.metrics().detect, 1.0);
}

#[test]
fn early_stop_is_a_failure_before_the_horizon_not_a_wrong_stop() {
    // The paper's EarlyStop = 100 − Succ − Timeout: a wrong STOP on the way to a success
    // does not count.
    let w = line_scene(&["bed", "sink"]);
    let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 500, 2);
    start_bed_and_sink(&mut runner, &w);
    play(&mut runner, &[&[S, L], &[F, R], &[S, F], &[L, S]]);
    let m = runner.metrics();
    assert_eq!((m.succ, m.timeout, m.early_stop), (1.0, 0.0, 0.0), "{m:?}");
    // Every agent stopping before the targets are found ends a failed episode early.
    start_bed_and_sink(&mut runner, &w);
    let steps = play(&mut runner, &[&[F, L], &[S, S]]);
    assert!(steps[1].1);
    let m = runner.metrics();
    assert_eq!(
        (m.succ, m.detect, m.timeout, m.early_stop),
        (0.0, 1.0, 0.0, 1.0),
        "{m:?}"
    );
    // dist counts the found bed too: agent 0 stands on its goal node, 0.9 m from it; agent 1
    // is 1 m from the sink's goal node, which is 0.9 m from the sink.
    assert!(close(m.dist, (0.9 + 1.9) / 2.0), "dist {}", m.dist);
}

#[test]
fn succ_timeout_and_early_stop_partition_every_episode() {
    let w = line_scene(&["bed", "sink"]);
    for script in [
        &[&[L, L][..], &[L, L], &[L, L], &[L, L]][..],
        &[&[S, S][..]],
        &[&[F, F][..], &[S, R], &[L, S]],
        &[&[F, F][..], &[S, S]],
    ] {
        let mut runner = EpisodeRunner::new(w.clone(), RewardConfig::MULTI_OBJECT, 4, 2);
        start_bed_and_sink(&mut runner, &w);
        let steps = play(&mut runner, script);
        let last = steps.last().unwrap();
        assert!(last.1 || last.2, "the script ends the episode: {steps:?}");
        let m = runner.metrics();
        assert_eq!(m.succ + m.timeout + m.early_stop, 1.0, "{m:?}");
    }
}
