//! Scene file v1: a hand-written valid scene loads, and every class of structural error is
//! reported with the right variant and field path; JSON round-trips keep the content hash.

#![allow(clippy::unwrap_used)]

use crona_sim::World;
use crona_sim::scene::{Category, Scene, SceneError};
use proptest::prelude::*;
use serde_json::{Value, json};

/// Two rooms side by side (west 4×3 m, east 3×3 m), outer walls, a middle wall at x = 4 with
/// a 1 m door at y ∈ [1, 2], and four objects: a picture (target), a table (target), a chair
/// and a sofa.
const TWO_ROOMS: &str = r#"{
  "format": "crona-scene",
  "version": 1,
  "name": "two_rooms",
  "description": "hand-written test scene",
  "ceiling_height_m": 2.6,
  "targets": ["picture", "table"],
  "rooms": [
    {"name": "west", "kind": "living", "min_m": [0.0, 0.0], "max_m": [4.0, 3.0]},
    {"name": "east", "kind": "bedroom", "min_m": [4.0, 0.0], "max_m": [7.0, 3.0]}
  ],
  "walls": [
    {"from_m": [0.0, 0.0], "to_m": [7.0, 0.0]},
    {"from_m": [7.0, 0.0], "to_m": [7.0, 3.0]},
    {"from_m": [7.0, 3.0], "to_m": [0.0, 3.0]},
    {"from_m": [0.0, 3.0], "to_m": [0.0, 0.0]},
    {"from_m": [4.0, 0.0], "to_m": [4.0, 3.0], "doors": [{"offset_m": 1.5}]}
  ],
  "objects": [
    {"category": "picture", "center_m": [2.0, 2.9, 1.6], "size_m": [0.8, 0.05, 0.6]},
    {"category": "table", "center_m": [6.0, 2.0, 0.375], "size_m": [0.5, 0.5, 0.75]},
    {"category": "chair", "material": "wood_floor", "center_m": [1.0, 1.0, 0.45], "size_m": [0.3, 0.3, 0.9], "yaw_deg": 30.0},
    {"category": "sofa", "center_m": [5.5, 0.35, 0.4], "size_m": [1.0, 0.4, 0.8]}
  ]
}"#;

fn base() -> Value {
    serde_json::from_str(TWO_ROOMS).expect("the test scene is JSON")
}

fn load(value: &Value) -> Result<Scene, SceneError> {
    Scene::from_json(&value.to_string())
}

/// The error of loading `value`, which must fail.
fn error_of(value: &Value) -> SceneError {
    match load(value) {
        Ok(_) => panic!("scene unexpectedly loaded"),
        Err(e) => e,
    }
}

/// Asserts a `SceneError::Field` with exactly this path and a problem containing `problem`.
fn assert_field(err: &SceneError, path: &str, problem: &str) {
    match err {
        SceneError::Field {
            path: p,
            problem: m,
        } => {
            assert_eq!(p, path, "wrong path in {err}");
            assert!(m.contains(problem), "problem {m:?} lacks {problem:?}");
        }
        other => panic!("expected Field at {path}, got {other:?}"),
    }
    assert!(
        err.to_string().starts_with(&format!("{path}: ")),
        "message {err} does not start with the path"
    );
}

/// Asserts a `SceneError::Parse` with this path and a message containing `message`.
fn assert_parse(err: &SceneError, path: &str, message: &str) {
    match err {
        SceneError::Parse {
            path: p,
            message: m,
        } => {
            assert_eq!(p, path, "wrong path in {err}");
            assert!(m.contains(message), "message {m:?} lacks {message:?}");
        }
        other => panic!("expected Parse at {path}, got {other:?}"),
    }
}

#[test]
fn valid_scene_loads_with_defaults_and_builds_a_world() {
    let scene = Scene::from_json(TWO_ROOMS).expect("valid scene");
    let file = scene.file();
    assert_eq!(scene.name(), "two_rooms");
    assert_eq!(file.rooms.len(), 2);
    assert_eq!(file.walls.len(), 5);
    assert_eq!(file.objects.len(), 4);
    // Defaults of the format.
    assert_eq!(file.grid_origin_m, [0.5, 0.5]);
    assert_eq!(file.walls[0].thickness_m, 0.1);
    let door = &file.walls[4].doors[0];
    assert_eq!((door.width_m, door.height_m), (1.0, 2.1));
    assert_eq!(
        file.objects[0].material(),
        Category::Picture.default_material()
    );
    assert_eq!(
        file.objects[2].material(),
        crona_sim::scene::Material::WoodFloor
    );
    assert_eq!(scene.content_hash().len(), 64);

    let world = World::build(scene).expect("world builds");
    // 4×3 + 3×3 lattice points, minus (5.5, 0.5) which the sofa blocks.
    assert_eq!(world.grid().len(), 20);
    assert_eq!(world.grid().node_at([5.5, 0.5]), None);
    assert_eq!(
        world.grid().component_sizes().len(),
        1,
        "the door joins the rooms"
    );
    assert_eq!(world.reachable_targets(Category::Picture).count(), 1);
    assert_eq!(world.reachable_targets(Category::Table).count(), 1);
}

#[test]
fn content_hash_changes_with_content() {
    let a = load(&base()).unwrap();
    let mut v = base();
    v["objects"][1]["center_m"][0] = json!(6.1);
    let b = load(&v).unwrap();
    assert_ne!(a.content_hash(), b.content_hash());
    // Formatting does not matter: the hash is of the canonical JSON.
    let c = Scene::from_json(&serde_json::to_string_pretty(&base()).unwrap()).unwrap();
    assert_eq!(a.content_hash(), c.content_hash());
}

#[test]
fn unknown_field_is_a_parse_error() {
    let mut v = base();
    v["colour"] = json!("blue");
    let err = error_of(&v);
    assert_parse(&err, "colour", "unknown field `colour`, expected one of");
    // Nested too, with the full path.
    let mut v = base();
    v["walls"][2]["colour"] = json!("blue");
    let err = error_of(&v);
    assert_parse(&err, "walls[2].colour", "unknown field `colour`");
    assert!(
        err.to_string()
            .starts_with("walls[2].colour: unknown field")
    );
}

#[test]
fn wrong_type_shows_the_path() {
    let mut v = base();
    v["objects"][1]["center_m"][2] = json!("high");
    let err = error_of(&v);
    assert_parse(
        &err,
        "objects[1].center_m[2]",
        "invalid type: string \"high\"",
    );
    assert!(
        err.to_string()
            .starts_with("objects[1].center_m[2]: invalid type")
    );

    let mut v = base();
    v["ceiling_height_m"] = json!([2.6]);
    assert_parse(&error_of(&v), "ceiling_height_m", "invalid type");
}

#[test]
fn missing_field_is_reported() {
    let mut v = base();
    v["rooms"][1].as_object_mut().unwrap().remove("kind");
    assert_parse(&error_of(&v), "rooms[1]", "missing field `kind`");
}

#[test]
fn root_level_errors_name_the_root() {
    let mut v = base();
    v.as_object_mut().unwrap().remove("targets");
    assert_parse(&error_of(&v), "(root)", "missing field `targets`");
    assert_parse(
        &Scene::from_json("42").unwrap_err(),
        "(root)",
        "invalid type",
    );
}

#[test]
fn goal_nodes_are_within_one_metre_with_no_wall_between() {
    // A picture on the west face of the middle wall at y = 0.5. Within 1 m of it: (3.5, 0.5)
    // and (3.5, 1.5) in the west room; (4.5, 0.5) and (4.5, 1.5) in the east room are
    // within 1 m too, but behind the wall (the door is at y ∈ [1, 2]).
    let mut v = base();
    v["objects"][0]["center_m"] = json!([3.93, 0.5, 1.6]);
    v["objects"][0]["size_m"] = json!([0.02, 0.4, 0.6]);
    let world = World::build(load(&v).unwrap()).unwrap();
    let grid = world.grid();
    let picture = world
        .target_object(0)
        .expect("the picture is a target object");
    assert_eq!(picture.category, Category::Picture);
    let goals: Vec<[f32; 2]> = picture
        .goal_nodes
        .iter()
        .map(|&n| grid.position_m(n))
        .collect();
    assert_eq!(goals, [[3.5, 0.5], [3.5, 1.5]]);
    // Distances run through the door: (4.5, 0.5) → (4.5, 1.5) → (3.5, 1.5).
    let east = grid.node_at([4.5, 0.5]).unwrap();
    assert_eq!(picture.distance_m(east), Some(2.0));
    assert!(picture.is_goal(grid.node_at([3.5, 1.5]).unwrap()));
    assert!(!picture.is_goal(east));
    // Non-sounding objects (the sofa) have no target record.
    assert!(world.target_object(3).is_none());
    // Target–target distance: picture goal region to the table's (around (6, 2)).
    let table = world
        .target_objects()
        .iter()
        .position(|t| t.object == 1)
        .unwrap();
    let picture_index = world
        .target_objects()
        .iter()
        .position(|t| t.object == 0)
        .unwrap();
    let d = world.target_distance_m(picture_index, table).unwrap();
    assert_eq!(d, world.target_distance_m(table, picture_index).unwrap());
    assert!(d >= 1.0, "{d}");
}

#[test]
fn unknown_material() {
    let mut v = base();
    v["objects"][0]["material"] = json!("velvet");
    let err = error_of(&v);
    assert_parse(&err, "objects[0].material", "unknown variant `velvet`");
    assert!(
        err.to_string()
            .starts_with("objects[0].material: unknown variant `velvet`"),
        "{err}"
    );
}

#[test]
fn unknown_category() {
    let mut v = base();
    v["objects"][2]["category"] = json!("lamp");
    let err = error_of(&v);
    assert_parse(&err, "objects[2].category", "unknown variant `lamp`");
    let mut v = base();
    v["targets"][1] = json!("unicorn");
    assert_parse(&error_of(&v), "targets[1]", "unknown variant `unicorn`");
}

#[test]
fn non_positive_size() {
    for bad in [0.0, -0.5] {
        let mut v = base();
        v["objects"][3]["size_m"][1] = json!(bad);
        let err = error_of(&v);
        assert_field(&err, "objects[3].size_m", "must be > 0");
        assert_eq!(err.to_string(), "objects[3].size_m: must be > 0");
    }
}

#[test]
fn non_finite_numbers() {
    // JSON cannot spell NaN or infinity; a file built in code can.
    let mut file = Scene::from_json(TWO_ROOMS).unwrap().file().clone();
    file.objects[1].center_m[0] = f32::NAN;
    let err = Scene::new(file).unwrap_err();
    assert_field(&err, "objects[1].center_m", "must be finite numbers");

    let mut file = Scene::from_json(TWO_ROOMS).unwrap().file().clone();
    file.walls[2].to_m[1] = f32::INFINITY;
    assert_field(
        &Scene::new(file).unwrap_err(),
        "walls[2].to_m",
        "must be finite numbers",
    );

    let mut file = Scene::from_json(TWO_ROOMS).unwrap().file().clone();
    file.objects[0].yaw_deg = f32::NEG_INFINITY;
    assert_field(
        &Scene::new(file).unwrap_err(),
        "objects[0].yaw_deg",
        "must be finite numbers",
    );

    // An overflowing JSON number is a parse error, not an infinity.
    let text = TWO_ROOMS.replace("\"ceiling_height_m\": 2.6", "\"ceiling_height_m\": 1e999");
    assert!(matches!(
        Scene::from_json(&text),
        Err(SceneError::Parse { .. })
    ));
}

#[test]
fn object_through_the_ceiling() {
    let mut v = base();
    // Ceiling 2.6 m: a box centred at 2.3 m, 0.8 m tall, reaches 2.7 m.
    v["objects"][2]["center_m"][2] = json!(2.3);
    v["objects"][2]["size_m"][2] = json!(0.8);
    let err = error_of(&v);
    assert_field(
        &err,
        "objects[2].center_m",
        "must stay within floor and ceiling [0, 2.6] m",
    );
    assert!(err.to_string().contains("[1.90, 2.70]"), "{err}");
    // And through the floor.
    let mut v = base();
    v["objects"][2]["center_m"][2] = json!(0.2);
    assert_field(&error_of(&v), "objects[2].center_m", "must stay within");
    // Touching the ceiling exactly is fine.
    let mut v = base();
    v["objects"][0]["center_m"][2] = json!(2.3);
    v["objects"][0]["size_m"][2] = json!(0.6);
    load(&v).expect("a box touching the ceiling is valid");
}

#[test]
fn door_narrower_than_one_metre() {
    let mut v = base();
    v["walls"][4]["doors"][0]["width_m"] = json!(0.9);
    let err = error_of(&v);
    assert_field(&err, "walls[4].doors[0].width_m", "must be >= 1 m");
}

#[test]
fn door_outside_the_wall() {
    let mut v = base();
    // The wall is 3 m long: a 1 m door centred at 2.8 m ends at 3.3 m.
    v["walls"][4]["doors"][0]["offset_m"] = json!(2.8);
    let err = error_of(&v);
    assert_field(
        &err,
        "walls[4].doors[0].offset_m",
        "door [2.30, 3.30] m must lie within the wall's length 3.00 m",
    );
    let mut v = base();
    v["walls"][4]["doors"][0]["offset_m"] = json!(0.4);
    assert_field(&error_of(&v), "walls[4].doors[0].offset_m", "[-0.10, 0.90]");
}

#[test]
fn door_taller_than_the_ceiling() {
    let mut v = base();
    v["walls"][4]["doors"][0]["height_m"] = json!(2.7);
    assert_field(
        &error_of(&v),
        "walls[4].doors[0].height_m",
        "agent height to ceiling",
    );
}

#[test]
fn overlapping_doors() {
    let mut v = base();
    v["walls"][0]["doors"] = json!([{"offset_m": 2.0}, {"offset_m": 5.0}, {"offset_m": 2.6}]);
    let err = error_of(&v);
    assert_field(&err, "walls[0].doors[2]", "overlaps walls[0].doors[0]");
    // Doors that merely touch do not overlap.
    let mut v = base();
    v["walls"][0]["doors"] = json!([{"offset_m": 2.0}, {"offset_m": 3.0}]);
    load(&v).expect("adjacent doors are valid");
}

#[test]
fn door_closed_by_another_wall() {
    let mut v = base();
    // A wall across the door's opening (door at x = 4, y ∈ [1, 2]).
    v["walls"]
        .as_array_mut()
        .unwrap()
        .push(json!({"from_m": [3.0, 1.5], "to_m": [5.0, 1.5]}));
    let err = error_of(&v);
    assert_field(&err, "walls[4].doors[0]", "is closed by walls[5]");
    assert_eq!(err.to_string(), "walls[4].doors[0]: is closed by walls[5]");
    // A wall ending at the door's edge (a T-junction at y = 1) does not close it.
    let mut v = base();
    v["walls"]
        .as_array_mut()
        .unwrap()
        .push(json!({"from_m": [4.0, 1.0], "to_m": [7.0, 1.0], "doors": [{"offset_m": 1.5}]}));
    load(&v).expect("a wall meeting the door's edge leaves it open");
}

#[test]
fn no_navigable_point() {
    // One 1×1 m room whose only lattice point (0.5, 0.5) a table covers.
    let v = json!({
        "format": "crona-scene", "version": 1, "name": "cupboard", "ceiling_height_m": 2.4,
        "targets": ["table"],
        "rooms": [{"name": "c", "kind": "storage", "min_m": [0.0, 0.0], "max_m": [1.0, 1.0]}],
        "walls": [],
        "objects": [{"category": "table", "center_m": [0.5, 0.5, 0.4], "size_m": [0.5, 0.5, 0.8]}]
    });
    let scene = load(&v).expect("structurally valid");
    let err = World::build(scene).err().expect("no navigable point");
    assert!(matches!(err, SceneError::NoNavigablePoint), "{err:?}");
    // Without the table, the point is navigable.
    let mut v2 = v.clone();
    v2["objects"][0]["center_m"] = json!([0.5, 0.5, 2.0]);
    v2["objects"][0]["size_m"] = json!([0.5, 0.5, 0.2]);
    let world = World::build(load(&v2).unwrap()).expect("an overhead box blocks nothing");
    assert_eq!(world.grid().len(), 1);
}

#[test]
fn target_category_absent() {
    let mut v = base();
    v["targets"] = json!(["picture", "bed"]);
    let err = error_of(&v);
    assert!(
        matches!(
            err,
            SceneError::TargetAbsent {
                category: Category::Bed
            }
        ),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "targets: no object of category `bed` in the scene"
    );
}

#[test]
fn target_not_sounding_or_listed_twice() {
    let mut v = base();
    v["targets"] = json!(["sofa"]);
    assert_field(
        &error_of(&v),
        "targets[0]",
        "`sofa` is not a sounding category",
    );
    let mut v = base();
    v["targets"] = json!(["table", "table"]);
    assert_field(&error_of(&v), "targets[1]", "`table` is listed twice");
    let mut v = base();
    v["targets"] = json!([]);
    assert_field(&error_of(&v), "targets", "must list 1 to 3");
}

#[test]
fn target_unreachable() {
    // Seal the east room (no door) and hang the only picture in it: the west room (12 nodes)
    // is the largest component, the east room's 9 or fewer nodes are another.
    let mut v = base();
    v["walls"][4]["doors"] = json!([]);
    v["objects"][0]["center_m"] = json!([5.5, 2.9, 1.6]);
    let scene = load(&v).expect("structurally valid");
    let err = World::build(scene).err().expect("picture unreachable");
    assert!(
        matches!(
            err,
            SceneError::TargetUnreachable {
                category: Category::Picture
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("`picture`"), "{err}");
    // With the door back, it is reachable.
    v["walls"][4]["doors"] = json!([{"offset_m": 1.5}]);
    World::build(load(&v).unwrap()).expect("reachable through the door");
}

#[test]
fn unsupported_version() {
    let mut v = base();
    v["version"] = json!(2);
    let err = error_of(&v);
    assert!(
        matches!(
            err,
            SceneError::UnsupportedVersion {
                found: 2,
                supported: 1
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().starts_with("version: "), "{err}");
}

#[test]
fn wrong_format_tag() {
    let mut v = base();
    v["format"] = json!("crona-episodes");
    let err = error_of(&v);
    assert_field(
        &err,
        "format",
        "must be \"crona-scene\", found \"crona-episodes\"",
    );
}

#[test]
fn sound_source_out_of_range() {
    let mut v = base();
    v["sound_sources"] = json!([
        {"object": 1, "sound": "camera_shutter"},
        {"object": 4, "sound": "camera_shutter"}
    ]);
    let err = error_of(&v);
    assert_field(
        &err,
        "sound_sources[1].object",
        "is 4, must be an index into objects (0..4)",
    );
    let mut v = base();
    v["sound_sources"] = json!([{"object": 1, "sound": "  "}]);
    assert_field(&error_of(&v), "sound_sources[0].sound", "must not be empty");
    let mut v = base();
    v["sound_sources"] = json!([{"object": 3, "sound": "camera_shutter"}]);
    load(&v).expect("a valid sound source");
}

#[test]
fn bad_rooms_and_walls() {
    let mut v = base();
    v["rooms"][0]["max_m"] = json!([4.0, 0.0]);
    assert_field(&error_of(&v), "rooms[0].max_m", "must be > min_m");
    let mut v = base();
    v["rooms"] = json!([]);
    assert_field(&error_of(&v), "rooms", "at least one room");
    let mut v = base();
    v["walls"][1]["to_m"] = json!([7.0, 0.0]);
    assert_field(&error_of(&v), "walls[1].to_m", "must differ from from_m");
    let mut v = base();
    v["walls"][1]["thickness_m"] = json!(0.0);
    assert_field(&error_of(&v), "walls[1].thickness_m", "must be > 0");
    let mut v = base();
    v["name"] = json!("Two Rooms");
    assert_field(&error_of(&v), "name", "must be non-empty");
    let mut v = base();
    v["ceiling_height_m"] = json!(1.4);
    assert_field(&error_of(&v), "ceiling_height_m", "the agent's height");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Perturbed object positions and sizes survive to_json_pretty → from_json unchanged.
    #[test]
    fn json_round_trip_keeps_the_hash(
        moves in proptest::collection::vec(
            ((-0.4f32..0.4, -0.4f32..0.4), (0.05f32..1.5, 0.05f32..1.5, 0.05f32..1.0), -180.0f32..180.0),
            4,
        )
    ) {
        let mut file = Scene::from_json(TWO_ROOMS).unwrap().file().clone();
        for (object, ((dx, dy), (sx, sy, sz), yaw)) in file.objects.iter_mut().zip(&moves) {
            object.center_m[0] += dx;
            object.center_m[1] += dy;
            object.size_m = [*sx, *sy, *sz];
            object.center_m[2] = sz / 2.0;
            object.yaw_deg = *yaw;
        }
        let scene = Scene::new(file.clone()).expect("perturbed scene stays valid");
        let text = scene.to_json_pretty();
        let again = Scene::from_json(&text).expect("round trip parses");
        prop_assert_eq!(again.content_hash(), scene.content_hash());
        prop_assert_eq!(again.file(), &file);
        prop_assert_eq!(again.to_json_pretty(), text);
    }
}
