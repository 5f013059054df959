//! The simulator's defaults against the paper's numbers, transcribed once in
//! `docs/paper-numbers.toml` (each with its tex line): a silent change to a horizon, a
//! dataset constraint, a reward coefficient, a sensor parameter or a team fails here.
//! baselines/crona-train/tests/paper.rs checks the trainer's sections of the same file.

use std::collections::BTreeSet;

use crona_sim::scene::benchmark::{benchmark_scene, scene_names};
use crona_sim::sensors::depth::{DepthConfig, PAPER_RESOLUTIONS};
use crona_sim::sensors::{SensorSet, TeamPreset};
use crona_sim::task::{METRICS, NUM_ACTIONS, Range, RewardConfig, paper_dataset};
use crona_sim::world::SUCCESS_DISTANCE_M;
use crona_sim::world::benchmark_world;
use crona_sim::{EnvConfig, SimVecEnv, VecEnv};
use toml::Value;

/// Sections this test checks.
const SIM_SECTIONS: [&str; 6] = ["task", "scenes", "dataset", "reward", "sensors", "teams"];
/// Sections baselines/crona-train/tests/paper.rs checks (it needs torch, so it runs in
/// scripts/test.d/40-train).
const TRAIN_SECTIONS: [&str; 5] = ["ppo", "model", "budget", "table2a", "single_agent"];

fn paper() -> toml::Table {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/paper-numbers.toml");
    let text = std::fs::read_to_string(path).expect("docs/paper-numbers.toml");
    text.parse().expect("docs/paper-numbers.toml parses")
}

fn section<'a>(t: &'a toml::Table, name: &str) -> &'a toml::Table {
    t[name]
        .as_table()
        .unwrap_or_else(|| panic!("[{name}] is a table"))
}

fn f(v: &Value) -> f64 {
    v.as_float()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("{v} is a number"))
}

fn u(v: &Value) -> u64 {
    v.as_integer()
        .and_then(|i| u64::try_from(i).ok())
        .unwrap_or_else(|| panic!("{v} is a count"))
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("{v} is an array"))
        .iter()
        .map(|s| s.as_str().expect("a string").to_string())
        .collect()
}

/// A `[min, max]` pair (max = inf: unbounded) as the sim's range.
fn range(v: &Value) -> Range {
    let a = v.as_array().expect("[min, max]");
    let (min, max) = (f(&a[0]) as f32, f(&a[1]));
    if max.is_infinite() {
        Range::at_least(min)
    } else {
        Range::between(min, max as f32)
    }
}

/// Every key of a section (but `tex` and `conflicts`) has a tex line, so each number can be
/// found in the paper.
fn assert_cited(name: &str, s: &toml::Table) {
    let tex = s
        .get("tex")
        .and_then(Value::as_table)
        .unwrap_or_else(|| panic!("[{name}] has a tex table"));
    for (key, line) in tex {
        let line = u(line);
        assert!(
            (1..=2078).contains(&line),
            "[{name}] tex.{key} = {line} is not a line of the paper"
        );
    }
    for key in s.keys() {
        let sub_table = s[key].is_table() && key != "tex" && key != "conflicts";
        if key == "tex" || key == "conflicts" || sub_table {
            continue;
        }
        assert!(
            tex.contains_key(key) || key.ends_with("tolerance"),
            "[{name}] {key} has no tex line"
        );
    }
}

#[test]
fn every_section_of_the_paper_file_is_checked_by_a_test() {
    let p = paper();
    let sections: BTreeSet<&str> = p.keys().map(String::as_str).collect();
    let checked: BTreeSet<&str> = SIM_SECTIONS
        .iter()
        .chain(&TRAIN_SECTIONS)
        .copied()
        .collect();
    assert_eq!(
        sections, checked,
        "docs/paper-numbers.toml sections vs the tests that check them"
    );
    for name in SIM_SECTIONS.iter().chain(&TRAIN_SECTIONS) {
        assert_cited(name, section(&p, name));
    }
}

#[test]
fn task_rules_are_the_papers() {
    let p = paper();
    let t = section(&p, "task");
    assert_eq!(u(&t["actions"]), u64::from(NUM_ACTIONS));
    assert_eq!(f(&t["success_distance_m"]), f64::from(SUCCESS_DISTANCE_M));
    for preset in [
        TeamPreset::Vla,
        TeamPreset::Ala,
        TeamPreset::Avla,
        TeamPreset::Crona,
    ] {
        assert_eq!(preset.agents().len() as u64, u(&t["agents"]), "{preset:?}");
    }
    // Val episodes are a third of the train episodes (3:1), rounded.
    let ratio = f(&t["train_to_val"]);
    for scene in scene_names() {
        let d = paper_dataset(scene).expect("a benchmark scene has the paper's dataset");
        let want = (f64::from(d.train_episodes) / ratio).round() as u32;
        assert_eq!(d.val_episodes, want, "{scene}");
    }
}

#[test]
fn scenes_have_the_papers_horizons_targets_and_navigable_points() {
    let p = paper();
    let s = section(&p, "scenes");
    let tolerance = f(&s["navigable_points_tolerance"]);
    let mut seen = BTreeSet::new();
    for (name, want) in s.iter().filter(|(_, v)| v.is_table()) {
        if name == "tex" {
            continue;
        }
        seen.insert(name.as_str());
        let scene = benchmark_scene(name).expect("a benchmark scene");
        assert_eq!(
            u64::from(scene.horizon),
            u(&want["horizon"]),
            "{name} horizon"
        );
        let world = benchmark_world(name).expect("world");
        let nodes = world.grid().len() as f64;
        let paper_nodes = f(&want["navigable_points"]);
        assert!(
            (nodes / paper_nodes - 1.0).abs() <= tolerance,
            "{name}: {nodes} navigable points, the paper's scan has {paper_nodes}"
        );
        let targets: Vec<&str> = world
            .scene()
            .file()
            .targets
            .iter()
            .map(|c| c.name())
            .collect();
        assert_eq!(targets, strings(&want["targets"]), "{name} targets");
        // The env runs on that horizon unless told otherwise.
        let env = SimVecEnv::new(&EnvConfig::new(name, 1, TeamPreset::Vla.agents())).expect("env");
        assert_eq!(u64::from(env.spec().horizon), u(&want["horizon"]));
    }
    assert_eq!(
        seen,
        scene_names().into_iter().collect(),
        "every benchmark scene is in the file"
    );
}

#[test]
fn episode_sets_follow_the_papers_dataset_table() {
    let p = paper();
    let d = section(&p, "dataset");
    for scene in scene_names() {
        let want = d[scene].as_table().expect("a scene table");
        let got = paper_dataset(scene).expect("dataset");
        assert_eq!(
            got.start_goal_distance,
            range(&want["start_goal_m"]),
            "{scene}"
        );
        assert_eq!(
            got.agent_distance,
            range(&want["agent_distance_m"]),
            "{scene}"
        );
        assert_eq!(
            got.target_distance,
            want.get("target_distance_m").map(range),
            "{scene} target distance"
        );
        assert_eq!(
            u64::from(got.train_episodes),
            u(&want["train_episodes"]),
            "{scene}"
        );
    }
}

#[test]
fn every_scene_uses_the_papers_reward_design_and_coefficients() {
    let p = paper();
    let r = section(&p, "reward");
    let designs = r["scene_design"].as_table().expect("scene_design");
    let coefficients = |name: &str| {
        let c = r[name].as_table().expect("a design table");
        (
            f(&c["slack"]) as f32,
            f(&c["success_reward"]) as f32,
            f(&c["stop_penalty"]) as f32,
            f(&c["success_scale"]) as f32,
            f(&c["distance_scale"]) as f32,
            f(&c["progressive_distance_scale"]) as f32,
        )
    };
    let of = |c: &RewardConfig| {
        (
            c.slack,
            c.success_reward,
            c.stop_penalty,
            c.success_scale,
            c.distance_scale,
            c.progressive_distance_scale,
        )
    };
    assert_eq!(
        of(&RewardConfig::SINGLE_OBJECT),
        coefficients("single_object")
    );
    assert_eq!(
        of(&RewardConfig::MULTI_OBJECT),
        coefficients("multi_object")
    );
    assert_eq!(of(&RewardConfig::MAZE), coefficients("maze"));
    for scene in scene_names() {
        let design = designs[scene].as_str().expect("a design name");
        // What an env of the scene really runs with, not only what paper_default says.
        let env = SimVecEnv::new(&EnvConfig::new(scene, 1, TeamPreset::Vla.agents())).expect("env");
        assert_eq!(
            of(&env.spec().reward),
            coefficients(design),
            "{scene} uses {design}"
        );
        let expected = match design {
            "single_object" => RewardConfig::SINGLE_OBJECT,
            "multi_object" => RewardConfig::MULTI_OBJECT,
            _ => RewardConfig::MAZE,
        };
        assert_eq!(env.spec().reward, expected, "{scene}: the design itself");
    }
}

#[test]
fn sensors_default_to_the_papers_parameters() {
    let p = paper();
    let s = section(&p, "sensors");
    let depth = DepthConfig::default();
    assert_eq!(depth.resolution as u64, u(&s["depth_resolution"]));
    assert_eq!(f64::from(depth.hfov_deg), f(&s["depth_hfov_deg"]));
    assert_eq!(f64::from(depth.max_depth_m), f(&s["depth_max_m"]));
    let resolutions: Vec<u64> = s["depth_resolutions"]
        .as_array()
        .expect("array")
        .iter()
        .map(u)
        .collect();
    assert_eq!(resolutions, PAPER_RESOLUTIONS.map(|r| r as u64).to_vec());
    assert_eq!(crona_lang::EMBEDDING_DIM as u64, u(&s["instruction_dim"]));
}

#[test]
fn each_methods_team_has_the_papers_sensors() {
    let p = paper();
    let t = section(&p, "teams");
    for preset in TeamPreset::ALL {
        let want: Vec<SensorSet> = strings(&t[preset.name()])
            .iter()
            .map(|s| SensorSet::parse(s).expect("sensors"))
            .collect();
        assert_eq!(preset.agents(), want, "team {}", preset.name());
    }
}

#[test]
fn the_readmes_metric_table_is_the_code_s() {
    // The README defines the metrics for users; METRICS defines them for the wire spec: the
    // two must say the same, word for word.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md");
    let readme = std::fs::read_to_string(path).expect("README.md");
    for m in METRICS {
        let row = format!(
            "| `{}` | {} | {} | {} |",
            m.name, m.paper, m.unit, m.definition
        );
        assert!(readme.contains(&row), "README.md lacks the row\n{row}");
    }
}
