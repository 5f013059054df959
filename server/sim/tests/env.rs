//! The in-process vectorized env: determinism, same-step reset, typed errors, observations,
//! the state group, and the shortest-path policy succeeding on every val episode.
#![allow(clippy::unwrap_used)]

use crona_sim::env::{EnvConfig, EnvError, EpisodeOrder, SimVecEnv, VecEnv};
use crona_sim::policy::{RandomPolicy, ShortestPathPolicy};
use crona_sim::scene::benchmark::BENCHMARK_SCENES;
use crona_sim::sensors::depth::depth_cache;
use crona_sim::sensors::{Sensor, SensorSet, TeamPreset, parse_team};
use crona_sim::task::Split;

fn depth_team() -> Vec<SensorSet> {
    parse_team("depth+pose,depth+pose").unwrap()
}

/// Every byte a rollout produces: observations, final observations, rewards, flags, metrics.
fn rollout_bytes(config: &EnvConfig, steps: usize) -> Vec<u8> {
    let mut env = SimVecEnv::new(config).unwrap();
    let n = env.spec().num_envs * env.spec().num_agents;
    let mut policy = RandomPolicy::new(11);
    let mut actions = vec![0u8; n];
    let mut out = Vec::new();
    let batch = env.reset(None).unwrap();
    for t in &batch.observations {
        out.extend_from_slice(t.as_bytes());
    }
    for _ in 0..steps {
        policy.act(&mut actions);
        let b = env.step(&actions).unwrap();
        for t in b.observations.iter().chain(&b.final_observations) {
            out.extend_from_slice(t.as_bytes());
        }
        for r in &b.reward {
            out.extend_from_slice(&r.to_le_bytes());
        }
        out.extend_from_slice(&b.terminated);
        out.extend_from_slice(&b.truncated);
        out.extend_from_slice(&b.collided);
        for (i, m) in b.metrics.iter().enumerate() {
            if b.done(i) {
                for v in m.values() {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
        }
        for id in &b.episode_id {
            out.extend_from_slice(&id.to_le_bytes());
        }
    }
    out
}

#[test]
fn same_seed_gives_identical_bytes_across_runs_and_thread_counts() {
    // Enough envs that the step splits across threads (runs of 128 envs).
    let mut config = EnvConfig::new("ranch", 300, TeamPreset::Vla.agents());
    config.seed = 42;
    config.state = true;
    config.threads = Some(1);
    let one = rollout_bytes(&config, 120);
    config.threads = Some(2);
    let two = rollout_bytes(&config, 120);
    config.threads = Some(3);
    let three = rollout_bytes(&config, 120);
    assert_eq!(one.len(), two.len());
    assert!(one == two, "1 vs 2 threads differ");
    assert!(one == three, "1 vs 3 threads differ");
    config.seed = 43;
    let other = rollout_bytes(&config, 120);
    assert!(
        one != other,
        "a different seed must give a different stream"
    );
}

#[test]
fn shards_play_exactly_the_episodes_of_the_whole() {
    // Two shards (envs 0..3 and 3..5 of 5) step like one vectorized env of 5, in both orders.
    for order in [EpisodeOrder::Random, EpisodeOrder::Sequential] {
        let mut whole = EnvConfig::new("studio", 5, depth_team());
        whole.seed = 9;
        whole.order = order;
        let mut envs: Vec<SimVecEnv> = [(0, 3), (3, 2)]
            .into_iter()
            .map(|(first, n)| {
                let mut c = whole.clone();
                c.num_envs = n;
                c.first_env = first;
                c.total_envs = Some(5);
                SimVecEnv::new(&c).unwrap()
            })
            .collect();
        let mut one = SimVecEnv::new(&whole).unwrap();
        let ids = |b: &crona_sim::env::Batch| b.episode_id.clone();
        let mut got: Vec<u32> = envs
            .iter_mut()
            .flat_map(|e| ids(e.reset(None).unwrap()))
            .collect();
        assert_eq!(got, ids(one.reset(None).unwrap()));
        let mut policy = RandomPolicy::new(4);
        let mut actions = vec![0u8; 10];
        for _ in 0..60 {
            policy.act(&mut actions);
            let b = one.step(&actions).unwrap();
            let want: Vec<u8> = b.observations[1].as_bytes().to_vec();
            let want_ids = ids(b);
            let first = envs[0].step(&actions[..6]).unwrap();
            let mut bytes = first.observations[1].as_bytes().to_vec();
            got = ids(first);
            let second = envs[1].step(&actions[6..]).unwrap();
            bytes.extend_from_slice(second.observations[1].as_bytes());
            got.extend(ids(second));
            assert_eq!(got, want_ids, "{order:?}");
            assert!(bytes == want, "{order:?}: shard observations differ");
        }
    }
    let mut bad = EnvConfig::new("studio", 4, depth_team());
    bad.first_env = 2;
    bad.total_envs = Some(5);
    let err = SimVecEnv::new(&bad).err().unwrap().to_string();
    assert!(err.contains("total_envs") && err.contains("6"), "{err}");
}

#[test]
fn reset_with_a_seed_restarts_the_stream() {
    let mut config = EnvConfig::new("apartment", 8, depth_team());
    config.seed = 5;
    let mut env = SimVecEnv::new(&config).unwrap();
    let first: Vec<u8> = env.reset(None).unwrap().observations[1].as_bytes().to_vec();
    env.step(&[1; 16]).unwrap();
    let again: Vec<u8> = env.reset(Some(5)).unwrap().observations[1]
        .as_bytes()
        .to_vec();
    assert_eq!(first, again);
}

#[test]
fn same_step_reset_keeps_the_final_observation_and_metrics() {
    let mut config = EnvConfig::new("studio", 4, depth_team());
    config.seed = 3;
    let mut env = SimVecEnv::new(&config).unwrap();
    env.reset(None).unwrap();
    // Turn once so the final pose differs from any start heading, then both agents stop.
    env.step(&[2; 8]).unwrap();
    let before: Vec<f32> = env.batch_pose();
    let batch = env.step(&[0; 8]).unwrap();
    for i in 0..4 {
        assert!(batch.done(i), "both agents stopped: env {i} ends");
        assert_eq!(batch.terminated[i], 1);
        assert_eq!(batch.metrics[i].steps, 2.0);
        assert_eq!(
            batch.metrics[i].early_stop, 1.0,
            "stopped away from the picture (start–goal ≥ 2 m)"
        );
    }
    let pose = batch
        .observations
        .iter()
        .find(|t| t.spec.name == "pose")
        .unwrap();
    let final_pose = batch
        .final_observations
        .iter()
        .find(|t| t.spec.name == "pose")
        .unwrap();
    let now = pose.f32s().unwrap();
    let fin = final_pose.f32s().unwrap();
    // The final observation is the stopped pose at t = 2; the current one a new start at t = 0.
    for k in 0..8 {
        assert_eq!(&fin[k * 4..k * 4 + 3], &before[k * 4..k * 4 + 3]);
        assert_eq!(fin[k * 4 + 3], 2.0);
        assert_eq!(now[k * 4 + 3], 0.0);
    }
}

trait PoseOf {
    fn batch_pose(&mut self) -> Vec<f32>;
}

impl PoseOf for SimVecEnv {
    fn batch_pose(&mut self) -> Vec<f32> {
        let mut out = Vec::new();
        for i in 0..self.spec().num_envs {
            for p in self.poses(i) {
                let [x, y] = self.world().grid().position_m(p.node);
                out.extend_from_slice(&[x, y, p.heading as f32 * std::f32::consts::FRAC_PI_2, 0.0]);
            }
        }
        out
    }
}

#[test]
fn observations_match_the_simulator_state() {
    let mut config = EnvConfig::new("ranch", 6, TeamPreset::Vla.agents());
    config.seed = 9;
    let mut env = SimVecEnv::new(&config).unwrap();
    let cache = depth_cache(env.world(), &config.depth);
    env.reset(None).unwrap();
    let mut policy = RandomPolicy::new(1);
    let mut actions = vec![0u8; 12];
    for _ in 0..30 {
        policy.act(&mut actions);
        env.step(&actions).unwrap();
    }
    let batch = env.step(&[3; 12]).unwrap().clone();
    let depth = batch.observation("depth").unwrap();
    assert_eq!(depth.spec.shape, vec![6, 2, 16, 16]);
    let instruction = batch.observation("instruction").unwrap();
    for i in 0..6 {
        for (a, pose) in env.poses(i).iter().enumerate() {
            let row = &depth.f32s().unwrap()[(i * 2 + a) * 256..(i * 2 + a + 1) * 256];
            assert_eq!(row, cache.image(pose.node, pose.heading));
            let e = &instruction.f32s().unwrap()[(i * 2 + a) * 384..(i * 2 + a + 1) * 384];
            let norm: f32 = e.iter().map(|v| v * v).sum();
            assert!((norm - 1.0).abs() < 1e-4, "unit-norm embedding");
            let text = &batch.instruction_text[i * 2 + a];
            assert!(!text.is_empty());
            let table = crona_lang::EmbeddingTable::benchmark().get(text).unwrap();
            assert_eq!(e, table, "embedding of the agent's own text");
        }
    }
}

#[test]
fn heterogeneous_teams_lay_out_each_key_over_its_carriers() {
    let team = parse_team("pose+depth,pose+rgb,pose").unwrap();
    let mut config = EnvConfig::new("apartment", 3, team);
    // The apartment's episodes have two starts: three agents need more.
    assert!(matches!(
        SimVecEnv::new(&config),
        Err(EnvError::Config {
            field: "agents",
            ..
        })
    ));
    config.agents.truncate(2);
    let env = SimVecEnv::new(&config).unwrap();
    let spec = env.spec();
    let find = |n: &str| spec.observations.iter().find(|s| s.name == n).unwrap();
    assert_eq!(find("pose").shape, vec![3, 2, 4]);
    assert_eq!(find("depth").shape, vec![3, 1, 16, 16]);
    assert_eq!(find("depth").agents, Some(vec![0]));
    assert_eq!(find("rgb").shape, vec![3, 1, 16, 16, 3]);
    assert_eq!(find("rgb").agents, Some(vec![1]));
}

#[test]
fn the_state_group_carries_targets_and_belief_labels() {
    let mut config = EnvConfig::new("ranch", 2, depth_team());
    config.state = true;
    let mut env = SimVecEnv::new(&config).unwrap();
    let batch = env.reset(None).unwrap();
    let get = |n: &str| {
        batch
            .state
            .iter()
            .find(|t| t.spec.name == n)
            .unwrap()
            .f32s()
            .unwrap()
    };
    let mask = get("target_mask");
    let category = get("belief_category");
    for i in 0..2 {
        assert_eq!(
            &mask[i * 3..i * 3 + 3],
            &[1.0, 1.0, 0.0],
            "ranch has two targets"
        );
        // picture and table, in TARGET_CATEGORIES order (chair, table, picture, ...).
        assert_eq!(
            &category[i * 14..i * 14 + 7],
            &[0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        );
    }
    let goal = get("belief_goal");
    let targets = get("target_position");
    for i in 0..2 {
        let g = &goal[i * 4..i * 4 + 2];
        let candidates = [&targets[i * 6..i * 6 + 2], &targets[i * 6 + 2..i * 6 + 4]];
        assert!(candidates.contains(&g), "belief goal is one of the targets");
    }
    assert!(
        env.spec()
            .observations
            .iter()
            .all(|s| !s.name.starts_with("target"))
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let config = EnvConfig::new("studio", 2, depth_team());
    let mut env = SimVecEnv::new(&config).unwrap();
    assert!(matches!(env.step(&[0; 4]), Err(EnvError::NotReset)));
    env.reset(None).unwrap();
    let e = env.step(&[0, 1, 2, 4]).unwrap_err();
    assert!(
        matches!(
            e,
            EnvError::ActionOutOfRange {
                index: 3,
                env: 1,
                agent: 1,
                value: 4
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("0 STOP, 1 MOVE_FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT")
    );
    assert!(matches!(
        env.step(&[0; 3]),
        Err(EnvError::ActionCount {
            expected: 4,
            got: 3
        })
    ));
    // The env is still usable after refusals.
    env.step(&[1; 4]).unwrap();

    let unknown = SimVecEnv::new(&EnvConfig::new("mansion", 1, depth_team()))
        .err()
        .unwrap();
    assert!(
        unknown.to_string().contains("unknown scene `mansion`"),
        "{unknown}"
    );
    assert!(
        unknown
            .to_string()
            .contains("studio, corridor, apartment, ranch, maze")
    );
    assert!(
        parse_team("wizards")
            .unwrap_err()
            .contains("single, vla, ala, avla, crona")
    );
    assert!(
        parse_team("depth+sonar")
            .unwrap_err()
            .contains("unknown sensor `sonar`")
    );
    let zero = SimVecEnv::new(&EnvConfig::new("studio", 0, depth_team()))
        .err()
        .unwrap();
    assert!(zero.to_string().contains("num_envs: is 0"), "{zero}");
    let mut bad_depth = EnvConfig::new("studio", 1, depth_team());
    bad_depth.depth.resolution = 0;
    assert!(
        SimVecEnv::new(&bad_depth)
            .err()
            .unwrap()
            .to_string()
            .contains("depth.resolution")
    );
    let five = EnvConfig::new("studio", 1, vec![SensorSet::of(&[Sensor::Pose]); 5]);
    assert!(
        SimVecEnv::new(&five)
            .err()
            .unwrap()
            .to_string()
            .contains("1..=4")
    );
}

#[test]
fn shortest_path_policy_succeeds_on_every_val_episode_of_every_scene() {
    for scene in BENCHMARK_SCENES {
        for team in [depth_team(), parse_team("depth+pose").unwrap()] {
            let agents = team.len();
            let mut config = EnvConfig::new(scene.name, 1, team);
            config.split = Split::Val;
            config.order = EpisodeOrder::Sequential;
            config.num_envs = scene.val_episodes() as usize;
            let mut env = SimVecEnv::new(&config).unwrap();
            let n = config.num_envs;
            assert_eq!(env.spec().episodes, n);
            let mut policy = ShortestPathPolicy::new(n);
            let mut actions = vec![0u8; n * agents];
            env.reset(None).unwrap();
            let mut done: Vec<Option<f32>> = vec![None; n];
            let mut ids = vec![0u32; n];
            for _ in 0..scene.horizon {
                policy.act(&env, &mut actions);
                let b = env.step(&actions).unwrap();
                for i in 0..n {
                    if done[i].is_none() && b.done(i) {
                        done[i] = Some(b.metrics[i].succ);
                        ids[i] = b.final_episode_id[i];
                    }
                }
                if done.iter().all(Option::is_some) {
                    break;
                }
            }
            for i in 0..n {
                assert_eq!(
                    done[i],
                    Some(1.0),
                    "{} with {agents} agent(s): val episode {} not solved",
                    scene.name,
                    ids[i]
                );
            }
        }
    }
}
