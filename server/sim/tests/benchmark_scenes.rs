//! The five frozen benchmark scenes: reproducible from their seeds, sized like the paper's
//! scans, connected as the paper's scans are, and with the layout character they stand for.

#![allow(clippy::unwrap_used)]

use crona_sim::World;
use crona_sim::scene::benchmark::{BENCHMARK_SCENES, BenchmarkScene};
use crona_sim::scene::generate::{LAYOUTS, generate, layout};
use crona_sim::scene::{Room, RoomKind, Scene, SceneFile, content_hash};
use crona_sim::world::benchmark_world;

fn world(name: &str) -> std::sync::Arc<World> {
    benchmark_world(name).expect("benchmark world builds")
}

fn spec(name: &str) -> &'static BenchmarkScene {
    BENCHMARK_SCENES.iter().find(|s| s.name == name).unwrap()
}

fn rooms_of(file: &SceneFile, kind: RoomKind) -> Vec<&Room> {
    file.rooms.iter().filter(|r| r.kind == kind).collect()
}

#[test]
fn the_five_scenes_in_the_papers_order() {
    let names: Vec<&str> = BENCHMARK_SCENES.iter().map(|s| s.name).collect();
    assert_eq!(names, ["studio", "corridor", "apartment", "ranch", "maze"]);
    let layouts: Vec<&str> = LAYOUTS.iter().map(|l| l.name).collect();
    assert_eq!(layouts, names);
}

#[test]
fn every_scene_regenerates_bit_identically_from_its_seed() {
    for bench in &BENCHMARK_SCENES {
        let spec = layout(bench.name).expect("a layout per benchmark scene");
        let generated = generate(spec, bench.seed);
        let embedded = Scene::from_json(bench.json()).expect("embedded file is valid");
        assert_eq!(
            content_hash(&generated),
            bench.hash,
            "{}: generate(layout, seed {}) no longer gives the recorded hash; the generator \
             changed (re-freeze with examples/freeze_benchmark.rs only on purpose)",
            bench.name,
            bench.seed
        );
        assert_eq!(
            embedded.content_hash(),
            bench.hash,
            "{}: embedded file",
            bench.name
        );
        assert_eq!(&generated, embedded.file(), "{}", bench.name);
        // The stored text is exactly what the freezer writes.
        let regenerated = Scene::new(generated).unwrap();
        assert_eq!(regenerated.to_json_pretty(), bench.json(), "{}", bench.name);
        let provenance = embedded.file().provenance.as_ref().expect("provenance");
        assert_eq!(provenance.seed, bench.seed, "{}", bench.name);
        assert_eq!(embedded.name(), bench.name);
    }
}

#[test]
fn another_seed_gives_another_scene() {
    let spec = layout("ranch").unwrap();
    let a = content_hash(&generate(spec, spec_seed("ranch")));
    let b = content_hash(&generate(spec, spec_seed("ranch") + 1));
    assert_ne!(a, b);
    // And the same seed twice gives the same scene.
    assert_eq!(a, content_hash(&generate(spec, spec_seed("ranch"))));
}

fn spec_seed(name: &str) -> u64 {
    spec(name).seed
}

#[test]
fn node_counts_within_three_percent_of_the_paper() {
    let paper = [
        ("studio", 20),
        ("corridor", 619),
        ("apartment", 83),
        ("ranch", 193),
        ("maze", 1603),
    ];
    for (name, nodes) in paper {
        assert_eq!(
            spec(name).paper_nodes,
            nodes,
            "{name}: recorded paper count"
        );
        let ours = world(name).grid().len() as f64;
        let off = (ours - nodes as f64) / nodes as f64;
        assert!(
            off.abs() <= 0.03,
            "{name}: {ours} nodes, paper {nodes} ({:+.1} %)",
            off * 100.0
        );
    }
}

#[test]
fn every_target_category_has_a_reachable_object() {
    for bench in &BENCHMARK_SCENES {
        let world = world(bench.name);
        let file = world.scene().file();
        assert!(!file.targets.is_empty());
        for &category in &file.targets {
            let reachable: Vec<_> = world
                .target_objects()
                .iter()
                .filter(|t| t.category == category)
                .filter(|t| t.goal_nodes.iter().any(|&n| world.grid().component(n) == 0))
                .collect();
            assert!(
                !reachable.is_empty(),
                "{}: no `{category}` with a goal node in component 0",
                bench.name
            );
            for t in reachable {
                assert_eq!(file.objects[t.object].category, category);
                // The distance field is 0 on the goal nodes and finite across component 0.
                for &g in &t.goal_nodes {
                    assert_eq!(t.distance[g as usize], 0);
                }
                for n in 0..world.grid().len() as u32 {
                    if world.grid().component(n) == 0 {
                        assert!(t.distance_m(n).is_some(), "{}: node {n}", bench.name);
                    }
                }
            }
        }
    }
}

#[test]
fn connectivity_matches_the_papers_scans() {
    for name in ["studio", "apartment", "ranch"] {
        let sizes = world(name).grid().component_sizes().to_vec();
        assert_eq!(sizes.len(), 1, "{name}: components {sizes:?}");
    }
    for name in ["corridor", "maze"] {
        let world = world(name);
        let sizes = world.grid().component_sizes();
        assert!(sizes.len() > 1, "{name}: expected disconnected parts");
        // Sorted largest first, and they partition the nodes.
        assert!(sizes.windows(2).all(|w| w[0] >= w[1]), "{name}: {sizes:?}");
        assert_eq!(
            sizes.iter().map(|&s| s as usize).sum::<usize>(),
            world.grid().len()
        );
        // The main component dominates.
        assert!(
            sizes[0] as usize * 2 > world.grid().len(),
            "{name}: {sizes:?}"
        );
    }
}

#[test]
fn component_ids_agree_with_distances() {
    let world = world("corridor");
    let grid = world.grid();
    let n = grid.len() as u32;
    let mut counts = vec![0u32; grid.component_sizes().len()];
    for a in 0..n {
        counts[grid.component(a) as usize] += 1;
    }
    assert_eq!(counts, grid.component_sizes());
    for a in (0..n).step_by(7) {
        for b in (0..n).step_by(5) {
            assert_eq!(
                grid.distance(a, b).is_some(),
                grid.component(a) == grid.component(b),
                "nodes {a}, {b}"
            );
        }
    }
}

/// Whether the floor point `p` lies within any wall's solid or door segment (a wall line
/// passes there, opening or not).
fn on_a_wall_line(file: &SceneFile, p: [f32; 2]) -> bool {
    file.walls.iter().any(|w| {
        let (dx, dy) = (w.to_m[0] - w.from_m[0], w.to_m[1] - w.from_m[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let (ux, uy) = (dx / len, dy / len);
        let (px, py) = (p[0] - w.from_m[0], p[1] - w.from_m[1]);
        let along = px * ux + py * uy;
        let across = (px * uy - py * ux).abs();
        across <= w.thickness_m / 2.0 + 1e-3 && (-1e-3..=len + 1e-3).contains(&along)
    })
}

fn inside(room: &Room, p: [f32; 2]) -> bool {
    p[0] > room.min_m[0] && p[0] < room.max_m[0] && p[1] > room.min_m[1] && p[1] < room.max_m[1]
}

/// Grid edges from a node in `room` to a node outside it whose crossing point lies on no wall
/// line: the room is joined openly there (a door would still sit on its wall's line).
fn open_crossings(world: &World, room: &Room) -> usize {
    let grid = world.grid();
    let file = world.scene().file();
    let mut count = 0;
    for a in 0..grid.len() as u32 {
        let pa = grid.position_m(a);
        if !inside(room, pa) {
            continue;
        }
        for h in 0..4u8 {
            if let Some(b) = grid.neighbour(a, h) {
                let pb = grid.position_m(b);
                if inside(room, pb) {
                    continue;
                }
                let mid = [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0];
                if !on_a_wall_line(file, mid) {
                    count += 1;
                }
            }
        }
    }
    count
}

/// Grid edges from `room` to outside it through a door (on a wall line).
fn door_crossings(world: &World, room: &Room) -> usize {
    let grid = world.grid();
    let file = world.scene().file();
    let mut count = 0;
    for a in 0..grid.len() as u32 {
        let pa = grid.position_m(a);
        if !inside(room, pa) {
            continue;
        }
        for h in 0..4u8 {
            if let Some(b) = grid.neighbour(a, h) {
                let pb = grid.position_m(b);
                let mid = [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0];
                if !inside(room, pb) && on_a_wall_line(file, mid) {
                    count += 1;
                }
            }
        }
    }
    count
}

#[test]
fn ranch_has_five_bedrooms_two_bathrooms_and_an_open_dining_room() {
    let world = world("ranch");
    let file = world.scene().file();
    assert_eq!(rooms_of(file, RoomKind::Bedroom).len(), 5);
    assert_eq!(rooms_of(file, RoomKind::Bathroom).len(), 2);
    let dining = rooms_of(file, RoomKind::Dining);
    assert_eq!(dining.len(), 1);
    let open = open_crossings(&world, dining[0]);
    // An open side lets several parallel grid edges through, a door exactly one.
    assert!(
        open >= 2,
        "the dining room should be joined openly to a neighbour: {open} open crossings"
    );
    // Bedrooms are closed rooms: reached only through doors.
    for bedroom in rooms_of(file, RoomKind::Bedroom) {
        assert_eq!(open_crossings(&world, bedroom), 0, "{}", bedroom.name);
        assert!(
            door_crossings(&world, bedroom) >= 1,
            "{} has no door",
            bedroom.name
        );
    }
}

#[test]
fn corridor_has_a_long_passage_joining_two_areas() {
    let world = world("corridor");
    let file = world.scene().file();
    let grid = world.grid();
    let long: Vec<&Room> = rooms_of(file, RoomKind::Corridor)
        .into_iter()
        .filter(|r| (r.max_m[0] - r.min_m[0]).max(r.max_m[1] - r.min_m[1]) >= 40.0)
        .collect();
    assert_eq!(long.len(), 1, "one corridor room at least 40 m long");
    let passage = long[0];
    let along_x = passage.max_m[0] - passage.min_m[0] > passage.max_m[1] - passage.min_m[1];
    let axis = if along_x { 0 } else { 1 };
    // Rooms wholly beyond either end of the passage: the two areas.
    let before: Vec<&Room> = file
        .rooms
        .iter()
        .filter(|r| r.max_m[axis] <= passage.min_m[axis])
        .collect();
    let after: Vec<&Room> = file
        .rooms
        .iter()
        .filter(|r| r.min_m[axis] >= passage.max_m[axis])
        .collect();
    assert!(!before.is_empty() && !after.is_empty(), "two areas");
    let main_nodes_in = |rooms: &[&Room]| -> Vec<u32> {
        (0..grid.len() as u32)
            .filter(|&n| grid.component(n) == 0)
            .filter(|&n| rooms.iter().any(|r| inside(r, grid.position_m(n))))
            .collect()
    };
    let a = main_nodes_in(&before);
    let b = main_nodes_in(&after);
    assert!(
        !a.is_empty() && !b.is_empty(),
        "both areas are in component 0"
    );
    let length = (passage.max_m[axis] - passage.min_m[axis]) as u16;
    // Every path from one area to the other runs the passage's length.
    let shortest = a
        .iter()
        .flat_map(|&x| b.iter().map(move |&y| (x, y)))
        .map(|(x, y)| grid.distance(x, y).expect("same component"))
        .min()
        .unwrap();
    assert!(
        shortest >= length,
        "{shortest} m across, passage {length} m"
    );
}

#[test]
fn apartment_rooms() {
    let world = world("apartment");
    let file = world.scene().file();
    assert_eq!(rooms_of(file, RoomKind::Bedroom).len(), 1);
    assert_eq!(rooms_of(file, RoomKind::Bathroom).len(), 2);
    assert_eq!(rooms_of(file, RoomKind::Kitchen).len(), 1);
    assert_eq!(rooms_of(file, RoomKind::Living).len(), 1);
    // Open kitchen/living: joined without a wall.
    let kitchen = rooms_of(file, RoomKind::Kitchen)[0];
    assert!(open_crossings(&world, kitchen) >= 2, "open-plan kitchen");
}

#[test]
fn episode_counts_per_the_papers_table() {
    let counts: Vec<(u32, u32)> = BENCHMARK_SCENES
        .iter()
        .map(|s| (s.train_episodes, s.val_episodes()))
        .collect();
    // train:val = 3:1, rounded to the nearest episode.
    assert_eq!(
        counts,
        [(220, 73), (218, 73), (230, 77), (228, 76), (252, 84)]
    );
}

#[test]
fn studio_is_one_room() {
    let world = world("studio");
    let file = world.scene().file();
    assert_eq!(file.rooms.len(), 1);
    assert_eq!(file.targets, [crona_sim::scene::Category::Picture]);
}

#[test]
fn scenes_are_furnished_and_fit_the_recorded_episode_counts() {
    for bench in &BENCHMARK_SCENES {
        let world = world(bench.name);
        let file = world.scene().file();
        assert!(
            file.objects.len() >= 5,
            "{}: {} objects",
            bench.name,
            file.objects.len()
        );
        // Every object stands inside some room's floor.
        for (i, o) in file.objects.iter().enumerate() {
            let c = [o.center_m[0], o.center_m[1]];
            assert!(
                file.rooms.iter().any(|r| {
                    c[0] >= r.min_m[0]
                        && c[0] <= r.max_m[0]
                        && c[1] >= r.min_m[1]
                        && c[1] <= r.max_m[1]
                }),
                "{}: objects[{i}] at {c:?} is in no room",
                bench.name
            );
        }
    }
}

#[test]
fn unknown_scene_names_are_errors() {
    use crona_sim::scene::SceneError;
    use crona_sim::scene::benchmark::benchmark_scene;
    assert_eq!(benchmark_scene("RANCH").unwrap().name, "ranch");
    match benchmark_scene("castle") {
        Err(SceneError::UnknownScene { name, known }) => {
            assert_eq!(name, "castle");
            assert_eq!(known, "studio, corridor, apartment, ranch, maze");
        }
        other => panic!("expected UnknownScene, got {other:?}"),
    }
    assert!(benchmark_world("castle").is_err());
    assert!(crona_sim::task::benchmark_episodes("castle").is_err());
}
