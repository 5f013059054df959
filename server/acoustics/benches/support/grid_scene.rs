//! A Maze-sized test scene shared by the bench and the `scene_build` example: a grid of
//! 4 m × 4 m rooms (10 × 10, ≈ 1600 m²) with 1 m doors, carpet floor, acoustic-tile ceiling,
//! gypsum walls and a table per room; two receiver nodes per room at ear height.

use crona_acoustics::{AcousticBox, AcousticGeometry, AcousticScene, Materials};

const ROOM_M: f32 = 4.0;
const ROOMS: usize = 10;
const HEIGHT_M: f32 = 2.7;

/// The scene.
pub fn grid_scene() -> AcousticScene {
    let m = Materials::builtin();
    let (wall, floor, ceiling, table) = (
        m.by_label("wall").expect("known"),
        m.by_label("floor").expect("known"),
        m.by_label("ceiling").expect("known"),
        m.by_label("table").expect("known"),
    );
    let size = ROOM_M * ROOMS as f32;
    let mut boxes = vec![
        AcousticBox::from_corners([-0.1, -0.1, -0.2], [size + 0.1, size + 0.1, 0.0], floor),
        AcousticBox::from_corners(
            [-0.1, -0.1, HEIGHT_M],
            [size + 0.1, size + 0.1, HEIGHT_M + 0.2],
            ceiling,
        ),
    ];
    let t = 0.05;
    for i in 0..=ROOMS {
        let c = i as f32 * ROOM_M;
        for j in 0..ROOMS {
            let (a, b) = (j as f32 * ROOM_M, (j + 1) as f32 * ROOM_M);
            let door = i > 0 && i < ROOMS;
            let (d0, d1) = (a + 1.5, a + 2.5);
            // Walls along y at x = c, and along x at y = c, each with a door gap inside the grid.
            for (lo, hi) in if door {
                vec![(a, d0), (d1, b)]
            } else {
                vec![(a, b)]
            } {
                boxes.push(AcousticBox::from_corners(
                    [c - t, lo, 0.0],
                    [c + t, hi, HEIGHT_M],
                    wall,
                ));
                boxes.push(AcousticBox::from_corners(
                    [lo, c - t, 0.0],
                    [hi, c + t, HEIGHT_M],
                    wall,
                ));
            }
        }
    }
    for i in 0..ROOMS {
        for j in 0..ROOMS {
            let (x, y) = (i as f32 * ROOM_M + 2.8, j as f32 * ROOM_M + 1.2);
            boxes.push(AcousticBox::new(
                [x, y, 0.375],
                [0.6, 0.4, 0.375],
                0.3,
                table,
            ));
        }
    }
    AcousticScene::new(&AcousticGeometry::new(boxes), m).expect("valid scene")
}

/// 200 receivers, two per room, at 1.25 m.
#[allow(dead_code)]
pub fn receivers() -> Vec<[f32; 3]> {
    // Two nodes per room on a 1 m lattice offset, ear height 1.25 m.
    (0..ROOMS * ROOMS)
        .flat_map(|r| {
            let (x, y) = ((r % ROOMS) as f32 * ROOM_M, (r / ROOMS) as f32 * ROOM_M);
            [[x + 1.0, y + 2.5, 1.25], [x + 3.0, y + 3.0, 1.25]]
        })
        .collect()
}

/// The navigation lattice: 1 m spacing, 16 nodes per room (1600 in all), at 1.25 m.
#[allow(dead_code)]
pub fn lattice_receivers() -> Vec<[f32; 3]> {
    let n = (ROOM_M as usize) * ROOMS;
    (0..n * n)
        .map(|i| [(i % n) as f32 + 0.5, (i / n) as f32 + 0.5, 1.25])
        .collect()
}
