//! The navigation grid on hand-made scenes: lattice nodes, 4-neighbour edges, blocking by the
//! agent's radius, doors, components and geodesic distances.

#![allow(clippy::unwrap_used)]

use crona_sim::geometry::SceneGeometry;
use crona_sim::grid::{AGENT_RADIUS_M, HEADING_STEPS, NavGrid};
use crona_sim::scene::{Scene, SceneFile};
use proptest::prelude::*;
use serde_json::{Value, json};

/// A rectangular room [0, w] × [0, h] with its four walls, plus extra walls and objects.
fn room(w: f32, h: f32, walls: Vec<Value>, objects: Vec<Value>) -> Value {
    let mut all_walls = vec![
        json!({"from_m": [0.0, 0.0], "to_m": [w, 0.0]}),
        json!({"from_m": [w, 0.0], "to_m": [w, h]}),
        json!({"from_m": [w, h], "to_m": [0.0, h]}),
        json!({"from_m": [0.0, h], "to_m": [0.0, 0.0]}),
    ];
    all_walls.extend(walls);
    // A picture flat on the south wall, above the agent: the required target, blocking nothing.
    let mut all_objects = vec![
        json!({"category": "picture", "center_m": [0.5, 0.08, 2.0], "size_m": [0.4, 0.02, 0.4]}),
    ];
    all_objects.extend(objects);
    json!({
        "format": "crona-scene", "version": 1, "name": "grid_test", "ceiling_height_m": 2.6,
        "targets": ["picture"],
        "rooms": [{"name": "r", "kind": "living", "min_m": [0.0, 0.0], "max_m": [w, h]}],
        "walls": all_walls,
        "objects": all_objects
    })
}

/// Validates the scene and builds its grid.
fn grid_of(scene: &Value) -> NavGrid {
    let scene = Scene::from_json(&scene.to_string()).expect("valid test scene");
    let file = scene.file();
    NavGrid::build(file, &SceneGeometry::build(file))
}

/// The grid of a scene file that skips validation (for generated scenes).
fn grid_of_file(file: &SceneFile) -> NavGrid {
    NavGrid::build(file, &SceneGeometry::build(file))
}

fn node(grid: &NavGrid, x: f32, y: f32) -> u32 {
    grid.node_at([x, y])
        .unwrap_or_else(|| panic!("no node at ({x}, {y})"))
}

fn positions(grid: &NavGrid) -> Vec<[f32; 2]> {
    (0..grid.len() as u32).map(|n| grid.position_m(n)).collect()
}

/// Undirected edges as position pairs (smaller node first).
fn edges(grid: &NavGrid) -> Vec<([f32; 2], [f32; 2])> {
    let mut out = Vec::new();
    for a in 0..grid.len() as u32 {
        for h in 0..4u8 {
            if let Some(b) = grid.neighbour(a, h)
                && a < b
            {
                out.push((grid.position_m(a), grid.position_m(b)));
            }
        }
    }
    out
}

#[test]
fn empty_four_by_three_room() {
    let grid = grid_of(&room(4.0, 3.0, vec![], vec![]));
    assert_eq!(grid.len(), 12);
    assert_eq!(grid.edge_count(), 17);
    assert_eq!(edges(&grid).len(), 17);
    assert_eq!(grid.component_sizes(), [12]);
    // Nodes are ordered by row, then column, from the grid origin (0.5, 0.5).
    let expected: Vec<[f32; 2]> = (0..3)
        .flat_map(|r| (0..4).map(move |c| [0.5 + c as f32, 0.5 + r as f32]))
        .collect();
    assert_eq!(positions(&grid), expected);
    // Headings: 0 → +x, 1 → +y, 2 → −x, 3 → −y.
    let corner = node(&grid, 0.5, 0.5);
    assert_eq!(grid.neighbour(corner, 0), Some(node(&grid, 1.5, 0.5)));
    assert_eq!(grid.neighbour(corner, 1), Some(node(&grid, 0.5, 1.5)));
    assert_eq!(grid.neighbour(corner, 2), None);
    assert_eq!(grid.neighbour(corner, 3), None);
    let middle = node(&grid, 1.5, 1.5);
    for h in 0..4u8 {
        let next = grid
            .neighbour(middle, h)
            .expect("inner node has 4 neighbours");
        let [dx, dy] = HEADING_STEPS[h as usize];
        assert_eq!(grid.position_m(next), [1.5 + dx as f32, 1.5 + dy as f32]);
    }
}

#[test]
fn grid_origin_shifts_the_lattice() {
    let mut scene = room(4.0, 3.0, vec![], vec![]);
    scene["grid_origin_m"] = json!([0.0, 0.0]);
    // Lattice points on the walls (x or y = 0, 4, 3) are off the floor; (1..3, 1..2) remain
    // but those at 1 m from the walls are free: (1,1), (2,1), (3,1), (1,2), (2,2), (3,2).
    let grid = grid_of(&scene);
    assert_eq!(grid.len(), 6);
    assert_eq!(grid.position_m(0), [1.0, 1.0]);
    assert_eq!(grid.edge_count(), 7);
}

#[test]
fn geodesic_is_manhattan_in_an_empty_room() {
    let grid = grid_of(&room(5.0, 4.0, vec![], vec![]));
    assert_eq!(grid.len(), 20);
    for a in 0..grid.len() as u32 {
        for b in 0..grid.len() as u32 {
            let (pa, pb) = (grid.position_m(a), grid.position_m(b));
            let manhattan = ((pa[0] - pb[0]).abs() + (pa[1] - pb[1]).abs()).round() as u16;
            assert_eq!(grid.distance(a, b), Some(manhattan), "{pa:?} → {pb:?}");
            assert_eq!(grid.distance(a, b), grid.distance(b, a));
        }
    }
    // The distance field from one source is the same row.
    let source = node(&grid, 2.5, 1.5);
    let field = grid.distance_field(&[source]);
    for b in 0..grid.len() as u32 {
        assert_eq!(Some(field[b as usize]), grid.distance(source, b));
    }
    // Several sources: the nearest one counts.
    let two = grid.distance_field(&[node(&grid, 0.5, 0.5), node(&grid, 4.5, 3.5)]);
    assert_eq!(two[node(&grid, 4.5, 0.5) as usize], 3);
    assert_eq!(two[node(&grid, 2.5, 1.5) as usize], 3);
    assert_eq!(two[node(&grid, 0.5, 3.5) as usize], 3);
}

#[test]
fn geodesic_goes_around_a_wall() {
    // A partition from the south wall up to y = 2 at x = 2: only the top row crosses it.
    let grid = grid_of(&room(
        5.0,
        3.0,
        vec![json!({"from_m": [2.0, 0.0], "to_m": [2.0, 2.0]})],
        vec![],
    ));
    assert_eq!(grid.len(), 15);
    assert_eq!(grid.edge_count(), 22 - 2);
    let (a, b) = (node(&grid, 1.5, 0.5), node(&grid, 2.5, 0.5));
    assert_eq!(grid.neighbour(a, 0), None);
    assert_eq!(grid.distance(a, b), Some(5), "up 2, across 1, down 2");
    assert_eq!(
        grid.distance(node(&grid, 1.5, 1.5), node(&grid, 2.5, 1.5)),
        Some(3)
    );
    assert_eq!(
        grid.distance(node(&grid, 1.5, 2.5), node(&grid, 2.5, 2.5)),
        Some(1)
    );
    // Unaffected pairs keep their Manhattan distance.
    assert_eq!(
        grid.distance(node(&grid, 0.5, 0.5), node(&grid, 4.5, 2.5)),
        Some(6)
    );
    assert_eq!(grid.distance(b, a), Some(5));
}

/// West room 4×3, east room 3×3, the wall between at x = 4 with the given doors.
fn two_rooms(doors: Value) -> Value {
    let mut scene = room(
        7.0,
        3.0,
        vec![json!({"from_m": [4.0, 0.0], "to_m": [4.0, 3.0], "doors": doors})],
        vec![],
    );
    scene["rooms"] = json!([
        {"name": "w", "kind": "living", "min_m": [0.0, 0.0], "max_m": [4.0, 3.0]},
        {"name": "e", "kind": "bedroom", "min_m": [4.0, 0.0], "max_m": [7.0, 3.0]}
    ]);
    scene
}

fn crossings(grid: &NavGrid) -> Vec<([f32; 2], [f32; 2])> {
    edges(grid)
        .into_iter()
        .filter(|(p, q)| (p[0] < 4.0) != (q[0] < 4.0))
        .collect()
}

#[test]
fn a_one_metre_door_gives_exactly_one_crossing_edge() {
    let grid = grid_of(&two_rooms(json!([{"offset_m": 1.5}])));
    assert_eq!(grid.len(), 21);
    assert_eq!(crossings(&grid), [([3.5, 1.5], [4.5, 1.5])]);
    assert_eq!(grid.edge_count(), 17 + 12 + 1);
    assert_eq!(grid.component_sizes(), [21]);
    // Through the door: (3.5, 0.5) → (4.5, 0.5) goes up, across and down.
    assert_eq!(
        grid.distance(node(&grid, 3.5, 0.5), node(&grid, 4.5, 0.5)),
        Some(3)
    );

    // The door at the wall's end: the crossing moves with it.
    let grid = grid_of(&two_rooms(json!([{"offset_m": 2.5}])));
    assert_eq!(crossings(&grid), [([3.5, 2.5], [4.5, 2.5])]);
}

#[test]
fn door_width_decides_how_many_edges_pass() {
    // 2 m wide, centred at 1.5: gap [0.5, 2.5]; the swept boxes at y = 0.5 and 2.5 reach
    // 0.2 m past the gap's ends, so still one edge.
    let grid = grid_of(&two_rooms(json!([{"offset_m": 1.5, "width_m": 2.0}])));
    assert_eq!(crossings(&grid).len(), 1);
    // 2.6 m wide: gap [0.2, 2.8], all three rows pass.
    let grid = grid_of(&two_rooms(json!([{"offset_m": 1.5, "width_m": 2.6}])));
    assert_eq!(crossings(&grid).len(), 3);
    // Two doors: two crossings.
    let grid = grid_of(&two_rooms(json!([{"offset_m": 0.5}, {"offset_m": 2.5}])));
    assert_eq!(crossings(&grid).len(), 2);
}

#[test]
fn no_door_gives_two_components_largest_first() {
    let grid = grid_of(&two_rooms(json!([])));
    assert_eq!(grid.len(), 21);
    assert!(crossings(&grid).is_empty());
    assert_eq!(grid.component_sizes(), [12, 9]);
    let (w, e) = (node(&grid, 3.5, 1.5), node(&grid, 4.5, 1.5));
    assert_eq!(grid.component(w), 0);
    assert_eq!(grid.component(e), 1);
    assert_eq!(grid.distance(w, e), None);
    assert_eq!(grid.distance(e, e), Some(0));
    let field = grid.distance_field(&[w]);
    assert_eq!(field[e as usize], crona_sim::grid::UNREACHABLE);
}

/// Lattice points of the 5×3 room with no node, given one object.
fn missing_with(object: Value) -> Vec<[f32; 2]> {
    let grid = grid_of(&room(5.0, 3.0, vec![], vec![object]));
    let present = positions(&grid);
    let mut missing = Vec::new();
    for r in 0..3 {
        for c in 0..5 {
            let p = [0.5 + c as f32, 0.5 + r as f32];
            if !present.contains(&p) {
                missing.push(p);
            }
        }
    }
    missing
}

#[test]
fn a_box_blocks_the_nodes_within_the_agent_radius_and_no_others() {
    assert!((AGENT_RADIUS_M - 0.2).abs() < 1e-6);
    // A box on the node (2.5, 1.5).
    let on = json!({"category": "cabinet", "center_m": [2.5, 1.5, 0.4], "size_m": [0.5, 0.5, 0.8]});
    assert_eq!(missing_with(on), [[2.5, 1.5]]);
    // A box between (1.5, 1.5) and (2.5, 1.5), its faces 0.15 m from both: both blocked.
    let near =
        json!({"category": "cabinet", "center_m": [2.0, 1.5, 0.4], "size_m": [0.7, 0.3, 0.8]});
    assert_eq!(missing_with(near), [[1.5, 1.5], [2.5, 1.5]]);
    // Faces 0.25 m from both: neither blocked, but the edge between them is.
    let between =
        json!({"category": "cabinet", "center_m": [2.0, 1.5, 0.4], "size_m": [0.5, 0.3, 0.8]});
    assert!(missing_with(between.clone()).is_empty());
    let grid = grid_of(&room(5.0, 3.0, vec![], vec![between]));
    assert_eq!(grid.len(), 15);
    assert_eq!(grid.edge_count(), 22 - 1);
    assert_eq!(grid.neighbour(node(&grid, 1.5, 1.5), 0), None);
    assert_eq!(
        grid.distance(node(&grid, 1.5, 1.5), node(&grid, 2.5, 1.5)),
        Some(3)
    );
    // A 1.1 m square table centred at (2, 1) covers the four nodes around it; the next ring
    // of nodes is 0.95 m from its edges and stays.
    let table =
        json!({"category": "table", "center_m": [2.0, 1.0, 0.4], "size_m": [1.1, 1.1, 0.8]});
    assert_eq!(
        missing_with(table),
        [[1.5, 0.5], [2.5, 0.5], [1.5, 1.5], [2.5, 1.5]]
    );
}

#[test]
fn heights_decide_what_blocks() {
    let at = |z: f32, sz: f32| json!({"category": "cabinet", "center_m": [2.5, 1.5, z], "size_m": [0.6, 0.6, sz]});
    // A mat lower than the step height is stepped over.
    assert!(missing_with(at(0.025, 0.05)).is_empty());
    // A shelf above the agent's head blocks nothing.
    assert!(missing_with(at(2.0, 0.4)).is_empty());
    // A box from 1.3 m to 1.9 m reaches below the agent's height (1.5 m): it blocks.
    assert_eq!(missing_with(at(1.6, 0.6)), [[2.5, 1.5]]);
    // A box from 0.05 m to 0.25 m rises above the step height: it blocks.
    assert_eq!(missing_with(at(0.15, 0.2)), [[2.5, 1.5]]);
}

#[test]
fn node_at_round_trips_position() {
    let grid = grid_of(&room(
        6.0,
        4.0,
        vec![json!({"from_m": [3.0, 0.0], "to_m": [3.0, 2.0]})],
        vec![json!({"category": "bed", "center_m": [4.5, 2.5, 0.3], "size_m": [1.0, 1.0, 0.6]})],
    ));
    assert!(grid.len() > 15);
    for n in 0..grid.len() as u32 {
        let p = grid.position_m(n);
        assert_eq!(grid.node_at(p), Some(n));
        // Within 0.5 m of the lattice point, the same node.
        assert_eq!(grid.node_at([p[0] + 0.3, p[1] - 0.3]), Some(n));
    }
    assert_eq!(grid.node_at([4.5, 2.5]), None, "under the bed");
    assert_eq!(grid.node_at([-0.5, 0.5]), None, "outside the room");
    assert_eq!(grid.node_at([10.5, 10.5]), None);
}

#[derive(Debug, Clone)]
struct Furnished {
    w: u8,
    h: u8,
    boxes: Vec<([f32; 2], [f32; 3], f32, f32)>,
}

fn furnished() -> impl Strategy<Value = Furnished> {
    (3u8..=6, 3u8..=5).prop_flat_map(|(w, h)| {
        let one = (
            (0.0..w as f32, 0.0..h as f32),
            (0.1f32..1.6, 0.1f32..1.6, 0.05f32..1.2),
            0.0f32..1.4,
            -90.0f32..90.0,
        )
            .prop_map(|((x, y), (sx, sy, sz), z0, yaw)| ([x, y], [sx, sy, sz], z0, yaw));
        proptest::collection::vec(one, 0..5).prop_map(move |boxes| Furnished { w, h, boxes })
    })
}

fn scene_file(f: &Furnished) -> SceneFile {
    let objects = f
        .boxes
        .iter()
        .map(|(c, s, z0, yaw)| {
            json!({"category": "cabinet", "center_m": [c[0], c[1], z0 + s[2] / 2.0],
                   "size_m": s, "yaw_deg": yaw})
        })
        .collect();
    serde_json::from_value(room(f.w as f32, f.h as f32, vec![], objects)).expect("scene file")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Edges are mutual and one lattice step long; distances are symmetric, zero only on the
    /// diagonal, finite exactly within a component, and change by at most 1 along an edge.
    #[test]
    fn edges_are_symmetric_and_distances_a_metric(f in furnished()) {
        let grid = grid_of_file(&scene_file(&f));
        let n = grid.len() as u32;
        prop_assert!(n as usize <= f.w as usize * f.h as usize);
        prop_assert_eq!(
            grid.component_sizes().iter().map(|&s| s as usize).sum::<usize>(),
            n as usize
        );
        prop_assert!(grid.component_sizes().windows(2).all(|w| w[0] >= w[1]));
        for a in 0..n {
            prop_assert_eq!(grid.node_at(grid.position_m(a)), Some(a));
            for h in 0..4u8 {
                if let Some(b) = grid.neighbour(a, h) {
                    prop_assert_eq!(grid.neighbour(b, (h + 2) % 4), Some(a));
                    let (pa, pb) = (grid.position_m(a), grid.position_m(b));
                    let [dx, dy] = HEADING_STEPS[h as usize];
                    prop_assert_eq!(pb, [pa[0] + dx as f32, pa[1] + dy as f32]);
                    prop_assert_eq!(grid.distance(a, b), Some(1));
                    prop_assert_eq!(grid.component(a), grid.component(b));
                    for x in 0..n {
                        match (grid.distance(a, x), grid.distance(b, x)) {
                            (Some(da), Some(db)) => prop_assert!(da.abs_diff(db) <= 1),
                            (None, None) => {}
                            other => prop_assert!(false, "edge {a}-{b}, node {x}: {other:?}"),
                        }
                    }
                }
            }
            for b in 0..n {
                let d = grid.distance(a, b);
                prop_assert_eq!(d, grid.distance(b, a));
                prop_assert_eq!(d == Some(0), a == b);
                prop_assert_eq!(d.is_some(), grid.component(a) == grid.component(b));
                if let Some(d) = d {
                    // Never shorter than Manhattan.
                    let (pa, pb) = (grid.position_m(a), grid.position_m(b));
                    let manhattan = ((pa[0] - pb[0]).abs() + (pa[1] - pb[1]).abs()).round() as u16;
                    prop_assert!(d >= manhattan);
                }
            }
        }
    }
}
