//! The frozen benchmark episodes: counts per split, every constraint of the paper's dataset
//! table re-checked independently from the world, reproducibility from the recorded seed,
//! and the errors of malformed or mismatched episode files.

#![allow(clippy::unwrap_used)]

use std::collections::HashSet;

use crona_sim::World;
use crona_sim::scene::benchmark::BENCHMARK_SCENES;
use crona_sim::task::dataset::{DatasetSpec, Range};
use crona_sim::task::episode::{self, EPISODES_FORMAT, EPISODES_VERSION};
use crona_sim::task::{
    BENCHMARK_AGENTS, BENCHMARK_EPISODE_SEED, EpisodeError, EpisodeSet, Split, benchmark_episodes,
    benchmark_episodes_json, paper_dataset,
};
use crona_sim::world::benchmark_world;
use serde_json::{Value, json};

fn in_range(range: &Range, d: u16) -> bool {
    let d = d as f32;
    d >= range.min_m && range.max_m.is_none_or(|max| d <= max)
}

/// Shortest grid distance between two node sets, computed from the all-pairs table.
fn set_distance(world: &World, a: &[u32], b: &[u32]) -> Option<u16> {
    a.iter()
        .flat_map(|&x| b.iter().filter_map(move |&y| world.grid().distance(x, y)))
        .min()
}

/// (scene, target–target, start–goal, agent–agent, train, val).
type TableRow = (&'static str, Option<Range>, Range, Range, u32, u32);

#[test]
fn the_papers_dataset_table() {
    let table: Vec<TableRow> = BENCHMARK_SCENES
        .iter()
        .map(|s| {
            let d = paper_dataset(s.name).unwrap();
            (
                s.name,
                d.target_distance,
                d.start_goal_distance,
                d.agent_distance,
                d.train_episodes,
                d.val_episodes,
            )
        })
        .collect();
    let at_least = Range::at_least;
    let between = Range::between;
    assert_eq!(
        table,
        [
            ("studio", None, at_least(2.0), at_least(1.5), 220, 73),
            (
                "corridor",
                None,
                between(2.0, 5.0),
                between(2.0, 5.0),
                218,
                73
            ),
            (
                "apartment",
                Some(at_least(2.0)),
                at_least(4.0),
                at_least(1.5),
                230,
                77
            ),
            (
                "ranch",
                Some(at_least(2.0)),
                at_least(4.0),
                at_least(1.5),
                228,
                76
            ),
            (
                "maze",
                Some(between(3.0, 10.0)),
                between(3.0, 10.0),
                between(3.0, 10.0),
                252,
                84
            ),
        ]
    );
    assert!(paper_dataset("kitchen").is_none());
    for s in &BENCHMARK_SCENES {
        let d = paper_dataset(s.name).unwrap();
        assert_eq!(
            (d.train_episodes, d.val_episodes),
            (s.train_episodes, s.val_episodes())
        );
    }
}

#[test]
fn frozen_episodes_load_with_the_right_counts() {
    for bench in &BENCHMARK_SCENES {
        let set = benchmark_episodes(bench.name).unwrap_or_else(|e| panic!("{}: {e}", bench.name));
        let file = set.file();
        assert_eq!(file.format, EPISODES_FORMAT);
        assert_eq!(file.version, EPISODES_VERSION);
        assert_eq!(file.scene, bench.name);
        assert_eq!(file.scene_hash, bench.hash);
        assert_eq!(file.seed, BENCHMARK_EPISODE_SEED);
        assert_eq!(
            Some(file.dataset),
            paper_dataset(bench.name),
            "{}",
            bench.name
        );
        let train = set.split(Split::Train).len() as u32;
        let val = set.split(Split::Val).len() as u32;
        assert_eq!(train, bench.train_episodes, "{}: train", bench.name);
        assert_eq!(val, bench.val_episodes(), "{}: val", bench.name);
        assert_eq!(set.episodes().len(), file.episodes.len());
        // Ids are 0..n in file order, training episodes first.
        for (i, e) in file.episodes.iter().enumerate() {
            assert_eq!(e.id as usize, i, "{}", bench.name);
            let expected = if (i as u32) < train {
                Split::Train
            } else {
                Split::Val
            };
            assert_eq!(e.split, expected, "{}: episode {i}", bench.name);
            assert_eq!(e.starts.len(), BENCHMARK_AGENTS);
        }
    }
}

#[test]
fn every_episode_satisfies_every_constraint() {
    for bench in &BENCHMARK_SCENES {
        let world = benchmark_world(bench.name).unwrap();
        let set = benchmark_episodes(bench.name).unwrap();
        let spec: DatasetSpec = paper_dataset(bench.name).unwrap();
        let scene = world.scene().file();
        let grid = world.grid();
        let mut ids = HashSet::new();
        let mut distinct = HashSet::new();
        for (stored, resolved) in set.file().episodes.iter().zip(set.episodes()) {
            let at = format!("{} episode {}", bench.name, stored.id);
            assert!(ids.insert(stored.id), "{at}: duplicate id");
            assert_eq!(resolved.id, stored.id);
            // One target per scene target category, in the scene's order, each an object of
            // that category, reachable from component 0.
            let categories: Vec<_> = stored.targets.iter().map(|t| t.category).collect();
            assert_eq!(categories, scene.targets, "{at}: target categories");
            let mut goals: Vec<Vec<u32>> = Vec::new();
            for (t, &index) in stored.targets.iter().zip(&resolved.targets) {
                assert_eq!(scene.objects[t.object].category, t.category, "{at}");
                let target = world.target_object(t.object).expect("a sounding object");
                assert_eq!(world.target_objects()[index].object, t.object, "{at}");
                assert!(
                    target.goal_nodes.iter().any(|&g| grid.component(g) == 0),
                    "{at}: target object {} unreachable",
                    t.object
                );
                goals.push(target.goal_nodes.clone());
            }
            // Target–target distance, between goal regions.
            if let Some(range) = spec.target_distance {
                for a in 0..goals.len() {
                    for b in a + 1..goals.len() {
                        let d = set_distance(&world, &goals[a], &goals[b]).expect("reachable");
                        assert!(in_range(&range, d), "{at}: targets {a}, {b} at {d} m");
                        let ab = world.target_distance_m(resolved.targets[a], resolved.targets[b]);
                        assert_eq!(ab, Some(d as f32), "{at}: world's target distance");
                    }
                }
            }
            // Starts: on the grid, in component 0, a right-angle heading; start–goal for every
            // agent × target; agent–agent for every pair.
            let mut nodes = Vec::new();
            for (s, &(node, heading)) in stored.starts.iter().zip(&resolved.starts) {
                assert_eq!(grid.node_at(s.position_m), Some(node), "{at}");
                assert_eq!(
                    grid.position_m(node),
                    s.position_m,
                    "{at}: on a lattice point"
                );
                assert_eq!(grid.component(node), 0, "{at}: start off component 0");
                assert!([0, 90, 180, 270].contains(&s.heading_deg), "{at}");
                assert_eq!(heading as u16 * 90, s.heading_deg);
                for (j, goal) in goals.iter().enumerate() {
                    let d = set_distance(&world, &[node], goal).expect("start reaches goal");
                    assert!(
                        in_range(&spec.start_goal_distance, d),
                        "{at}: start {:?} to target {j} at {d} m",
                        s.position_m
                    );
                }
                nodes.push(node);
            }
            for a in 0..nodes.len() {
                for b in a + 1..nodes.len() {
                    let d = grid.distance(nodes[a], nodes[b]).expect("same component");
                    assert!(
                        in_range(&spec.agent_distance, d),
                        "{at}: agents {d} m apart"
                    );
                }
            }
            // No duplicate episode (same targets and starts).
            let key = (resolved.targets.clone(), resolved.starts.clone());
            assert!(distinct.insert(key), "{at}: duplicate episode");
            // The library's own check agrees.
            episode::check_constraints(resolved, &world, &spec).unwrap();
        }
    }
}

#[test]
fn regenerating_with_the_recorded_seed_gives_the_identical_file() {
    for bench in &BENCHMARK_SCENES {
        let world = benchmark_world(bench.name).unwrap();
        let file = benchmark_episodes(bench.name).unwrap();
        let dataset = paper_dataset(bench.name).unwrap();
        let again = episode::generate(&world, &dataset, BENCHMARK_AGENTS, file.file().seed)
            .unwrap_or_else(|e| panic!("{}: {e}", bench.name));
        assert!(
            again.to_json_pretty() == benchmark_episodes_json(bench.name).unwrap(),
            "{}: regenerated episodes differ from data/episodes/{}.json",
            bench.name,
            bench.name
        );
    }
}

#[test]
fn another_seed_gives_other_episodes() {
    let world = benchmark_world("studio").unwrap();
    let dataset = paper_dataset("studio").unwrap();
    let a = episode::generate(&world, &dataset, 2, 7).unwrap();
    let b = episode::generate(&world, &dataset, 2, 8).unwrap();
    assert_ne!(a.file().episodes, b.file().episodes);
    let again = episode::generate(&world, &dataset, 2, 7).unwrap();
    assert_eq!(a.file(), again.file());
    // Three agents: every pair satisfies the agent–agent range.
    let three = episode::generate(&world, &dataset, 3, 7).unwrap();
    for e in three.episodes() {
        assert_eq!(e.starts.len(), 3);
    }
}

#[test]
fn infeasible_constraints_are_reported() {
    let world = benchmark_world("studio").unwrap();
    let mut dataset = paper_dataset("studio").unwrap();
    // The studio is 5 × 6 m: no start is 40 m from a picture.
    dataset.start_goal_distance = Range::at_least(40.0);
    dataset.train_episodes = 3;
    dataset.val_episodes = 1;
    let err = episode::generate(&world, &dataset, 2, 1).unwrap_err();
    assert!(
        matches!(
            err,
            EpisodeError::Infeasible {
                wanted: 4,
                found: 0,
                ..
            }
        ),
        "{err:?}"
    );
}

// ---- malformed and mismatched files (on the studio's episodes) ----

fn studio() -> (std::sync::Arc<World>, Value) {
    let world = benchmark_world("studio").unwrap();
    let json: Value = serde_json::from_str(benchmark_episodes_json("studio").unwrap()).unwrap();
    (world, json)
}

fn load(world: &World, json: &Value) -> Result<EpisodeSet, EpisodeError> {
    EpisodeSet::from_json(&json.to_string(), world)
}

fn field_error(world: &World, json: &Value) -> (String, String) {
    match load(world, json) {
        Err(EpisodeError::Field { path, problem }) => (path, problem),
        Err(other) => panic!("expected a Field error, got {other:?}"),
        Ok(_) => panic!("episodes unexpectedly loaded"),
    }
}

fn assert_field(world: &World, json: &Value, path: &str, problem: &str) {
    let (p, m) = field_error(world, json);
    assert_eq!(p, path, "problem: {m}");
    assert!(m.contains(problem), "{p}: {m:?} lacks {problem:?}");
}

#[test]
fn the_unmodified_file_loads() {
    let (world, json) = studio();
    let set = load(&world, &json).unwrap();
    assert_eq!(set.episodes().len(), 293);
}

#[test]
fn another_scene_version_is_rejected() {
    let (world, mut json) = studio();
    let stale = "0".repeat(64);
    json["scene_hash"] = json!(stale);
    match load(&world, &json) {
        Err(EpisodeError::SceneVersion {
            scene,
            file_hash,
            scene_hash,
        }) => {
            assert_eq!(scene, "studio");
            assert_eq!(file_hash, stale);
            assert!(scene_hash.starts_with(world.scene().content_hash()));
        }
        other => panic!("expected SceneVersion, got {other:?}"),
    }
    let err = load(&world, &json).unwrap_err().to_string();
    assert!(err.starts_with("scene_hash: "), "{err}");
    assert!(err.contains("crona episodes generate studio"), "{err}");
    // The studio's episodes against the apartment's world: also another scene.
    let (_, json) = studio();
    let apartment = benchmark_world("apartment").unwrap();
    assert!(matches!(
        load(&apartment, &json),
        Err(EpisodeError::SceneVersion { .. })
    ));
}

#[test]
fn wrong_version_and_format() {
    let (world, mut json) = studio();
    json["version"] = json!(2);
    assert!(
        matches!(
            load(&world, &json),
            Err(EpisodeError::UnsupportedVersion {
                found: 2,
                supported: 1
            })
        ),
        "version 2"
    );
    let (_, mut json) = studio();
    json["format"] = json!("crona-scene");
    assert_field(
        &world,
        &json,
        "format",
        "must be \"crona-episodes\", found \"crona-scene\"",
    );
}

#[test]
fn parse_errors_carry_the_path() {
    let (world, mut json) = studio();
    json["episodes"][3]["colour"] = json!(1);
    match load(&world, &json) {
        Err(EpisodeError::Parse { path, message }) => {
            assert_eq!(path, "episodes[3].colour");
            assert!(message.contains("unknown field `colour`"), "{message}");
        }
        other => panic!("expected Parse, got {other:?}"),
    }
    let (_, mut json) = studio();
    json["episodes"][0]["split"] = json!("test");
    match load(&world, &json) {
        Err(EpisodeError::Parse { path, message }) => {
            assert_eq!(path, "episodes[0].split");
            assert!(message.contains("unknown variant `test`"), "{message}");
        }
        other => panic!("expected Parse, got {other:?}"),
    }
}

#[test]
fn a_start_off_the_grid() {
    let (world, mut json) = studio();
    json["episodes"][2]["starts"][1]["position_m"] = json!([100.5, 100.5]);
    assert_field(
        &world,
        &json,
        "episodes[2].starts[1].position_m",
        "[100.5, 100.5] is not a navigable grid point",
    );
}

#[test]
fn a_heading_of_45() {
    let (world, mut json) = studio();
    json["episodes"][0]["starts"][0]["heading_deg"] = json!(45);
    assert_field(
        &world,
        &json,
        "episodes[0].starts[0].heading_deg",
        "is 45, must be 0, 90, 180 or 270",
    );
    let (_, mut json) = studio();
    json["episodes"][0]["starts"][1]["heading_deg"] = json!(360);
    assert_field(&world, &json, "episodes[0].starts[1].heading_deg", "is 360");
}

#[test]
fn a_target_object_out_of_range() {
    let (world, mut json) = studio();
    let n = world.scene().file().objects.len();
    json["episodes"][1]["targets"][0]["object"] = json!(n);
    assert_field(
        &world,
        &json,
        "episodes[1].targets[0].object",
        &format!("is {n}, the scene has {n} objects"),
    );
}

#[test]
fn a_category_mismatch() {
    let (world, mut json) = studio();
    let object = json["episodes"][0]["targets"][0]["object"]
        .as_u64()
        .unwrap() as usize;
    assert_eq!(
        world.scene().file().objects[object].category.name(),
        "picture"
    );
    json["episodes"][0]["targets"][0]["category"] = json!("bed");
    assert_field(
        &world,
        &json,
        "episodes[0].targets[0].category",
        &format!("object {object} is a picture, not a bed"),
    );
}

#[test]
fn a_non_sounding_object() {
    let world = benchmark_world("apartment").unwrap();
    let (i, object) = world
        .scene()
        .file()
        .objects
        .iter()
        .enumerate()
        .find(|(_, o)| o.category.target_index().is_none())
        .expect("the apartment has furniture that does not sound");
    let mut json: Value =
        serde_json::from_str(benchmark_episodes_json("apartment").unwrap()).unwrap();
    json["episodes"][0]["targets"][0] = json!({"category": object.category, "object": i});
    assert_field(
        &world,
        &json,
        "episodes[0].targets[0].category",
        "is not a sounding category",
    );
}

#[test]
fn duplicate_ids_and_empty_lists() {
    let (world, mut json) = studio();
    json["episodes"][5]["id"] = json!(2);
    assert_field(&world, &json, "episodes[5].id", "2 is used twice");
    let (_, mut json) = studio();
    json["episodes"][0]["starts"] = json!([]);
    assert_field(&world, &json, "episodes[0].starts", "at least one start");
    let (_, mut json) = studio();
    json["episodes"][0]["targets"] = json!([]);
    assert_field(&world, &json, "episodes[0].targets", "at least one target");
}

#[test]
fn constraint_violations_are_rejected_with_the_offending_start() {
    let (world, mut json) = studio();
    // Both agents on the same node: 0 m apart, the studio wants ≥ 1.5 m.
    let first = json["episodes"][0]["starts"][0]["position_m"].clone();
    json["episodes"][0]["starts"][1]["position_m"] = first;
    assert_field(
        &world,
        &json,
        "episodes[0].starts[1]",
        "agent distance Some(0.0) m to starts[0] is outside ≥ 1.5 m",
    );
    // An agent starting on a goal node: start–goal 0 m, the studio wants ≥ 2 m.
    let (_, mut json) = studio();
    let object = json["episodes"][0]["targets"][0]["object"]
        .as_u64()
        .unwrap() as usize;
    let goal = world.target_object(object).unwrap().goal_nodes[0];
    json["episodes"][0]["starts"][0]["position_m"] = json!(world.grid().position_m(goal));
    assert_field(
        &world,
        &json,
        "episodes[0].starts[0]",
        "start–goal distance Some(0.0) m to the picture is outside ≥ 2 m",
    );
}

#[test]
fn an_episode_must_target_the_scenes_categories() {
    let (world, mut json) = studio();
    // Object 0 of the studio is a bed; the studio's task targets pictures only.
    assert_eq!(world.scene().file().objects[0].category.name(), "bed");
    assert_eq!(world.scene().file().targets.len(), 1);
    // An episode whose starts are ≥ 2 m from the bed, so that only a category check can
    // reject it.
    let bed = world.target_object(0).expect("the bed sounds");
    let set = load(&world, &json).unwrap();
    let e = set
        .episodes()
        .iter()
        .position(|e| {
            e.starts
                .iter()
                .all(|&(n, _)| bed.distance_m(n).is_some_and(|d| d >= 2.0))
        })
        .expect("an episode far from the bed");
    json["episodes"][e]["targets"][0] = json!({"category": "bed", "object": 0});
    let result = load(&world, &json);
    assert!(
        result.is_err(),
        "an episode targeting a bed in the studio loaded"
    );
}

#[test]
fn an_episode_must_list_every_target_category() {
    let world = benchmark_world("apartment").unwrap();
    let mut json: Value =
        serde_json::from_str(benchmark_episodes_json("apartment").unwrap()).unwrap();
    json["episodes"][0]["targets"].as_array_mut().unwrap().pop();
    let result = load(&world, &json);
    assert!(
        result.is_err(),
        "an apartment episode without its counter target loaded"
    );
}

#[test]
fn a_start_between_lattice_points() {
    let (world, mut json) = studio();
    let p = json["episodes"][0]["starts"][0]["position_m"].clone();
    let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
    json["episodes"][0]["starts"][0]["position_m"] = json!([x + 0.4, y]);
    let (path, _) = field_error(&world, &json);
    assert_eq!(path, "episodes[0].starts[0].position_m");
}
