//! The depth camera: known distances, planar depth, image orientation, the per-(node,
//! heading) cache, golden images of the studio scene and configuration validation.
//!
//! Golden files live in `tests/golden/`. After an intended change to rendering, re-bless them
//! with `CRONA_BLESS=1 cargo test -p crona-sim --test depth` and commit the result.

#![allow(clippy::unwrap_used)]

use std::f32::consts::FRAC_PI_2;
use std::path::PathBuf;
use std::sync::Arc;

use crona_sim::World;
use crona_sim::scene::Scene;
use crona_sim::sensors::depth::{DepthConfig, depth_cache, render_depth};
use crona_sim::world::benchmark_world;
use serde_json::{Value, json};

const R: usize = 16;

/// A 12 × 3 m hall with its four walls plus `walls` and `objects`; the required picture hangs
/// high on the east wall, far beyond the camera's 5 m range from the west end.
fn hall(walls: Vec<Value>, objects: Vec<Value>) -> World {
    let mut all_walls = vec![
        json!({"from_m": [0.0, 0.0], "to_m": [12.0, 0.0]}),
        json!({"from_m": [12.0, 0.0], "to_m": [12.0, 3.0]}),
        json!({"from_m": [12.0, 3.0], "to_m": [0.0, 3.0]}),
        json!({"from_m": [0.0, 3.0], "to_m": [0.0, 0.0]}),
    ];
    all_walls.extend(walls);
    let mut all_objects = vec![
        json!({"category": "picture", "center_m": [11.93, 1.5, 2.3], "size_m": [0.02, 0.4, 0.2]}),
    ];
    all_objects.extend(objects);
    let scene = json!({
        "format": "crona-scene", "version": 1, "name": "depth_test", "ceiling_height_m": 2.6,
        "targets": ["picture"],
        "rooms": [{"name": "hall", "kind": "hall", "min_m": [0.0, 0.0], "max_m": [12.0, 3.0]}],
        "walls": all_walls,
        "objects": all_objects
    });
    World::build(Scene::from_json(&scene.to_string()).expect("valid scene")).expect("world")
}

fn config() -> DepthConfig {
    let c = DepthConfig::default();
    assert_eq!(
        (c.resolution, c.hfov_deg, c.max_depth_m, c.camera_height_m),
        (16, 10.0, 5.0, 1.25),
        "the paper's main-text camera"
    );
    c
}

/// The cached image at the node at `xy` looking along heading index `heading`.
fn image_at(world: &World, xy: [f32; 2], heading: u8) -> Vec<f32> {
    let node = world.grid().node_at(xy).expect("a node there");
    assert_eq!(world.grid().position_m(node), xy);
    let cache = depth_cache(world, &config());
    let image = cache.image(node, heading).to_vec();
    // The cache holds exactly what render_depth gives at that pose.
    let mut direct = vec![0.0; R * R];
    render_depth(
        world,
        &config(),
        xy,
        heading as f32 * FRAC_PI_2,
        &mut direct,
    );
    assert_eq!(
        image, direct,
        "cache vs render_depth at {xy:?}, heading {heading}"
    );
    image
}

fn px(image: &[f32], v: usize, u: usize) -> f32 {
    image[v * R + u]
}

fn assert_all_near(image: &[f32], expected: f32, what: &str) {
    for v in 0..R {
        for u in 0..R {
            let got = px(image, v, u);
            assert!(
                (got - expected).abs() < 1e-4,
                "{what}: pixel ({v}, {u}) reads {got}, expected {expected}"
            );
        }
    }
}

#[test]
fn a_wall_at_a_known_distance_reads_that_distance() {
    for d in [1.45f32, 2.45, 3.45] {
        // The camera at node (0.5, 1.5) faces +x; a 0.1 m wall centred d metres ahead.
        let x = 0.5 + d;
        let world = hall(vec![json!({"from_m": [x, 0.0], "to_m": [x, 3.0]})], vec![]);
        let image = image_at(&world, [0.5, 1.5], 0);
        let expected = (d - 0.05) / 5.0;
        let centre = px(&image, R / 2, R / 2);
        assert!(
            (centre - expected).abs() < 1e-4,
            "d = {d}: centre reads {centre}, expected {expected}"
        );
        // Planar depth: every pixel of the flat wall reads the same, corners included
        // (Euclidean distance would be ~0.8 % larger at the corners).
        assert_all_near(&image, expected, &format!("wall at d = {d}"));
    }
}

#[test]
fn headings_look_along_plus_x_plus_y_minus_x_minus_y() {
    let world = hall(vec![], vec![]);
    // From (0.5, 1.5): north wall face at y = 2.95, south at 0.05, west at 0.05.
    assert_all_near(
        &image_at(&world, [0.5, 1.5], 1),
        1.45 / 5.0,
        "heading 1 (+y)",
    );
    assert_all_near(
        &image_at(&world, [0.5, 1.5], 3),
        1.45 / 5.0,
        "heading 3 (−y)",
    );
    assert_all_near(
        &image_at(&world, [0.5, 1.5], 2),
        0.45 / 5.0,
        "heading 2 (−x)",
    );
    assert_all_near(
        &image_at(&world, [0.5, 2.5], 1),
        0.45 / 5.0,
        "heading 1 near the wall",
    );
    // East wall face at 11.95 from (8.5, 1.5): 3.45 m.
    assert_all_near(
        &image_at(&world, [8.5, 1.5], 0),
        3.45 / 5.0,
        "heading 0 (+x)",
    );
}

#[test]
fn beyond_max_depth_reads_one() {
    let world = hall(vec![], vec![]);
    // The east wall is 11.45 m ahead; the floor and ceiling come into view only past 14 m.
    let image = image_at(&world, [0.5, 1.5], 0);
    assert!(image.iter().all(|&v| v == 1.0), "{image:?}");
    // Just inside the range: 4.45 m.
    assert_all_near(&image_at(&world, [7.5, 1.5], 0), 4.45 / 5.0, "4.45 m");
}

/// Columns 0..R/2 are the left half, R/2..R the right; rows 0..R/2 the top half.
fn half_means(image: &[f32]) -> ([f32; 2], [f32; 2]) {
    let mean = |f: &dyn Fn(usize, usize) -> bool| {
        let mut s = 0.0;
        let mut n = 0.0;
        for v in 0..R {
            for u in 0..R {
                if f(v, u) {
                    s += px(image, v, u);
                    n += 1.0;
                }
            }
        }
        s / n
    };
    (
        [mean(&|_, u| u < R / 2), mean(&|_, u| u >= R / 2)],
        [mean(&|v, _| v < R / 2), mean(&|v, _| v >= R / 2)],
    )
}

#[test]
fn an_object_on_the_left_appears_in_the_left_columns() {
    // A tall panel at x ∈ [2.45, 2.55] covering y ∈ [1.5, 1.9]: left of the optical axis for
    // a camera at (0.5, 1.5) facing +x (left = +y).
    let panel =
        json!({"category": "cabinet", "center_m": [2.5, 1.7, 1.25], "size_m": [0.1, 0.4, 2.5]});
    let world = hall(vec![], vec![panel]);
    let image = image_at(&world, [0.5, 1.5], 0);
    for v in 0..R {
        for u in 0..R {
            let expected = if u < R / 2 { 1.95 / 5.0 } else { 1.0 };
            assert!(
                (px(&image, v, u) - expected).abs() < 1e-4,
                "facing +x: pixel ({v}, {u}) = {}",
                px(&image, v, u)
            );
        }
    }
    // Facing −x from (4.5, 1.5), the same panel (at +y) is on the right; the west wall face
    // is 4.45 m away.
    let image = image_at(&world, [4.5, 1.5], 2);
    for v in 0..R {
        for u in 0..R {
            let expected = if u >= R / 2 { 1.95 / 5.0 } else { 4.45 / 5.0 };
            assert!(
                (px(&image, v, u) - expected).abs() < 1e-4,
                "facing −x: pixel ({v}, {u}) = {}",
                px(&image, v, u)
            );
        }
    }
    let (lr, _) = half_means(&image);
    assert!(lr[1] < lr[0]);
}

#[test]
fn low_objects_appear_in_the_bottom_rows_and_high_ones_in_the_top_rows() {
    // A bench up to the camera's height (1.25 m) across the hall, 1.95 m ahead.
    let low =
        json!({"category": "counter", "center_m": [2.5, 1.5, 0.625], "size_m": [0.1, 2.0, 1.25]});
    let image = image_at(&hall(vec![], vec![low]), [0.5, 1.5], 0);
    for v in 0..R {
        let expected = if v >= R / 2 { 1.95 / 5.0 } else { 1.0 };
        for u in 0..R {
            assert!(
                (px(&image, v, u) - expected).abs() < 1e-4,
                "low object: pixel ({v}, {u}) = {}",
                px(&image, v, u)
            );
        }
    }
    // A soffit from the camera's height to the ceiling: the top rows.
    let high =
        json!({"category": "cabinet", "center_m": [2.5, 1.5, 1.925], "size_m": [0.1, 2.0, 1.35]});
    let image = image_at(&hall(vec![], vec![high]), [0.5, 1.5], 0);
    let (_, tb) = half_means(&image);
    assert!((tb[0] - 1.95 / 5.0).abs() < 1e-4, "top half {}", tb[0]);
    assert_eq!(tb[1], 1.0, "bottom half");
    // A tall object whose top is at 1.3 m, 0.95 m ahead: its top edge is seen just above the
    // middle, so the top row sees past it and the bottom row sees it.
    let short =
        json!({"category": "cabinet", "center_m": [1.5, 1.5, 0.65], "size_m": [0.1, 2.0, 1.3]});
    let image = image_at(&hall(vec![], vec![short]), [0.5, 1.5], 0);
    assert_eq!(px(&image, 0, R / 2), 1.0);
    assert!((px(&image, R - 1, R / 2) - 0.95 / 5.0).abs() < 1e-4);
    // 0.05 m above the axis at 0.95 m is tan⁻¹(0.05/0.95) ≈ 3.0° of the 5° half-field: rows
    // whose ray passes below 1.3 m at the face see the object.
    let t = 5f32.to_radians().tan();
    for v in 0..R {
        let b = t * (1.0 - 2.0 * (v as f32 + 0.5) / R as f32);
        let z = 1.25 + b * 0.95;
        let hits = z < 1.3;
        let got = px(&image, v, R / 2);
        assert_eq!(got < 1.0, hits, "row {v}: z at the face {z}, reads {got}");
    }
}

#[test]
fn depth_cache_is_shared_per_scene_and_configuration() {
    let world = hall(vec![], vec![]);
    let a = depth_cache(&world, &config());
    let b = depth_cache(&world, &config());
    assert!(Arc::ptr_eq(&a, &b));
    assert_eq!(a.per_image(), R * R);
    let small = DepthConfig {
        resolution: 4,
        ..config()
    };
    let c = depth_cache(&world, &small);
    assert!(!Arc::ptr_eq(&a, &c));
    assert_eq!(c.per_image(), 16);
    // Every value is in [0, 1].
    for n in 0..world.grid().len() as u32 {
        for h in 0..4 {
            assert!(a.image(n, h).iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }
}

#[test]
fn config_validation() {
    config().validate().expect("defaults are valid");
    for resolution in [1, 4, 8, 32, 256] {
        DepthConfig {
            resolution,
            ..config()
        }
        .validate()
        .expect("in range");
    }
    let err = DepthConfig {
        resolution: 0,
        ..config()
    }
    .validate()
    .unwrap_err();
    assert_eq!(err.field, "resolution");
    assert_eq!(
        err.to_string(),
        "depth.resolution: is 0, must be in 1..=256 (paper: 4, 8, 16, 32)"
    );
    let err = DepthConfig {
        resolution: 300,
        ..config()
    }
    .validate()
    .unwrap_err();
    assert_eq!(err.field, "resolution");
    assert!(err.problem.starts_with("is 300,"), "{err}");
    for hfov_deg in [0.0, -10.0, 180.0, f32::NAN] {
        let err = DepthConfig {
            hfov_deg,
            ..config()
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "hfov_deg", "{hfov_deg}");
        assert!(err.to_string().starts_with("depth.hfov_deg: is "), "{err}");
    }
    for max_depth_m in [0.0, f32::INFINITY] {
        let err = DepthConfig {
            max_depth_m,
            ..config()
        }
        .validate()
        .unwrap_err();
        assert_eq!(err.field, "max_depth_m");
    }
    let err = DepthConfig {
        camera_height_m: -1.0,
        ..config()
    }
    .validate()
    .unwrap_err();
    assert_eq!(err.field, "camera_height_m");
    // The config is read from JSON with defaults and no unknown fields.
    let parsed: DepthConfig = serde_json::from_str(r#"{"resolution": 8}"#).unwrap();
    assert_eq!(
        parsed,
        DepthConfig {
            resolution: 8,
            ..config()
        }
    );
    assert!(serde_json::from_str::<DepthConfig>(r#"{"fov": 8}"#).is_err());
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn blessing() -> bool {
    std::env::var("CRONA_BLESS").is_ok_and(|v| v == "1")
}

const BLESS_HINT: &str = "if the change is intended, re-bless with `CRONA_BLESS=1 cargo test -p crona-sim --test depth` \
     and commit server/sim/tests/golden/";

fn le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Compares `actual` with the committed golden file, or writes it when blessing.
fn check_golden(name: &str, actual: &[u8], describe: impl Fn(&[u8]) -> String) {
    let path = golden_dir().join(name);
    if blessing() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        std::fs::write(&path, actual).unwrap();
        eprintln!("blessed {}", path.display());
        return;
    }
    let expected = std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "golden file {} is missing ({e}); {BLESS_HINT}",
            path.display()
        )
    });
    assert!(
        expected == actual,
        "{} differs from the rendering: {}; {BLESS_HINT}",
        path.display(),
        describe(&expected)
    );
}

/// The (node, heading) pairs with committed 16×16 golden images: views with an object's
/// edge in them (most of the studio's 10° views see one flat wall).
const GOLDEN_POSES: [(u32, u8); 3] = [(9, 1), (14, 2), (19, 3)];

#[test]
fn studio_depth_cache_matches_the_golden_files() {
    let world = benchmark_world("studio").unwrap();
    let cache = depth_cache(&world, &config());
    let nodes = world.grid().len() as u32;
    assert_eq!(nodes, 20, "the frozen studio scene has 20 nodes");
    let mut hasher = blake3::Hasher::new();
    for n in 0..nodes {
        for h in 0..4 {
            hasher.update(&le_bytes(cache.image(n, h)));
        }
    }
    let hash = hasher.finalize().to_hex().to_string() + "\n";
    check_golden("studio_depth_r16.blake3", hash.as_bytes(), |expected| {
        format!(
            "blake3 of the whole R=16 cache is {}, committed {}",
            hash.trim(),
            String::from_utf8_lossy(expected).trim()
        )
    });
    for (node, heading) in GOLDEN_POSES {
        let image = cache.image(node, heading);
        // A view with structure: more than one depth in it, some within range.
        assert!(
            image.iter().any(|&v| v < 1.0),
            "node {node} heading {heading}"
        );
        assert!(
            image.iter().any(|&v| v != image[0]),
            "node {node} heading {heading} is a flat view"
        );
        check_golden(
            &format!("studio_depth_{node}_{heading}.f32"),
            &le_bytes(image),
            |expected| {
                let committed: Vec<f32> = expected
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect();
                if committed.len() != image.len() {
                    return format!(
                        "{} values committed, {} rendered",
                        committed.len(),
                        image.len()
                    );
                }
                let (i, diff) = committed
                    .iter()
                    .zip(image)
                    .map(|(a, b)| (a - b).abs())
                    .enumerate()
                    .fold((0, 0.0f32), |m, (i, d)| if d > m.1 { (i, d) } else { m });
                format!("largest difference {diff} at pixel ({}, {})", i / R, i % R)
            },
        );
    }
}
