//! Seeded furniture placement: each room gets the items its kind calls for, against walls,
//! in the middle (tables with chairs around) or mounted on walls, without blocking a door
//! and without cutting the free floor into more pieces.
//!
//! Placement reasons on the 1 m cell model the navigation grid uses (a cell's centre is
//! blocked when an object's footprint comes within the agent radius of it), with a small
//! safety margin; the real grid is built afterwards from the actual geometry.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::body::{AGENT_HEIGHT_M, AGENT_RADIUS_M, STEP_HEIGHT_M};
use crate::scene::footprint::Footprint;
use crate::scene::{Category, Object, RoomKind};

use super::plan::{Plan, WALL_THICKNESS_M, Walls};

/// Margin added to the agent radius when the generator decides what an object blocks, metres.
const BLOCK_MARGIN_M: f32 = 0.03;
/// Gap between an object and the wall it stands against, metres.
const WALL_GAP_M: f32 = 0.02;

#[derive(Clone, Copy, Debug)]
enum Placement {
    /// Back against a solid wall.
    Wall,
    /// Free-standing, away from walls; `chairs` chairs are set around it.
    Center { chairs: u32 },
    /// On a wall, its centre at height `z_m`.
    Mounted { z_m: f32 },
}

#[derive(Clone, Copy, Debug)]
struct Item {
    category: Category,
    /// Size along the wall (x), depth (y) and height (z), metres.
    size_m: [f32; 3],
    placement: Placement,
    /// Minimum and maximum count (inclusive).
    count: (u32, u32),
}

const fn item(
    category: Category,
    size_m: [f32; 3],
    placement: Placement,
    count: (u32, u32),
) -> Item {
    Item {
        category,
        size_m,
        placement,
        count,
    }
}

const WALL: Placement = Placement::Wall;
const fn center(chairs: u32) -> Placement {
    Placement::Center { chairs }
}
const fn mounted(z_m: f32) -> Placement {
    Placement::Mounted { z_m }
}

use Category as C;

fn catalogue(kind: RoomKind) -> &'static [Item] {
    match kind {
        RoomKind::Studio => {
            const {
                &[
                    item(C::Bed, [1.4, 2.0, 0.55], WALL, (1, 1)),
                    item(C::Counter, [1.8, 0.6, 0.9], WALL, (1, 1)),
                    item(C::Sink, [0.6, 0.5, 0.9], WALL, (1, 1)),
                    item(C::Picture, [0.8, 0.04, 0.6], mounted(1.55), (2, 3)),
                    item(C::Table, [0.9, 0.7, 0.75], center(1), (1, 1)),
                    item(C::Plant, [0.4, 0.4, 0.9], WALL, (0, 1)),
                ]
            }
        }
        RoomKind::Bedroom => {
            const {
                &[
                    item(C::Bed, [1.6, 2.0, 0.55], WALL, (1, 1)),
                    item(C::ChestOfDrawers, [1.0, 0.5, 0.9], WALL, (0, 1)),
                    item(C::Cabinet, [1.2, 0.6, 2.0], WALL, (0, 1)),
                    item(C::Picture, [0.8, 0.04, 0.6], mounted(1.55), (1, 2)),
                    item(C::Plant, [0.4, 0.4, 0.9], WALL, (0, 1)),
                    item(C::Mat, [1.4, 0.9, 0.01], center(0), (0, 1)),
                ]
            }
        }
        RoomKind::Bathroom => {
            const {
                &[
                    item(C::Sink, [0.6, 0.45, 0.85], WALL, (1, 1)),
                    item(C::Toilet, [0.4, 0.65, 0.8], WALL, (1, 1)),
                    item(C::Shower, [0.9, 0.9, 2.0], WALL, (0, 1)),
                    item(C::Mirror, [0.6, 0.03, 0.8], mounted(1.5), (1, 1)),
                ]
            }
        }
        RoomKind::Kitchen => {
            const {
                &[
                    item(C::Counter, [2.4, 0.6, 0.9], WALL, (1, 2)),
                    item(C::Sink, [0.8, 0.5, 0.9], WALL, (1, 1)),
                    item(C::Appliance, [0.7, 0.7, 1.8], WALL, (1, 1)),
                    item(C::Table, [1.2, 0.8, 0.75], center(2), (0, 1)),
                    item(C::Picture, [0.6, 0.04, 0.5], mounted(1.55), (0, 1)),
                ]
            }
        }
        RoomKind::Living => {
            const {
                &[
                    item(C::Sofa, [2.0, 0.9, 0.85], WALL, (1, 1)),
                    item(C::Cabinet, [1.6, 0.45, 0.5], WALL, (0, 1)),
                    item(C::TvMonitor, [1.2, 0.05, 0.7], mounted(1.2), (0, 1)),
                    item(C::Table, [1.0, 0.6, 0.45], center(0), (0, 1)),
                    item(C::Chair, [0.8, 0.8, 0.9], WALL, (0, 2)),
                    item(C::Plant, [0.5, 0.5, 1.2], WALL, (0, 1)),
                    item(C::Picture, [1.0, 0.04, 0.7], mounted(1.6), (1, 3)),
                ]
            }
        }
        RoomKind::Dining => {
            const {
                &[
                    item(C::Table, [1.8, 1.0, 0.75], center(6), (1, 1)),
                    item(C::Cabinet, [1.6, 0.5, 0.9], WALL, (0, 1)),
                    item(C::Picture, [1.0, 0.04, 0.7], mounted(1.6), (1, 2)),
                    item(C::Plant, [0.5, 0.5, 1.2], WALL, (0, 2)),
                ]
            }
        }
        RoomKind::Office => {
            const {
                &[
                    item(C::Table, [1.4, 0.7, 0.75], WALL, (1, 2)),
                    item(C::Chair, [0.55, 0.55, 0.9], WALL, (1, 2)),
                    item(C::Cabinet, [1.0, 0.5, 1.8], WALL, (0, 1)),
                    item(C::ChestOfDrawers, [0.9, 0.5, 0.8], WALL, (0, 1)),
                    item(C::Picture, [0.8, 0.04, 0.6], mounted(1.55), (0, 1)),
                ]
            }
        }
        RoomKind::Hall => {
            const {
                &[
                    item(C::Table, [1.8, 0.9, 0.75], center(4), (1, 2)),
                    item(C::Sofa, [2.2, 0.9, 0.85], WALL, (0, 2)),
                    item(C::ChestOfDrawers, [1.2, 0.5, 0.9], WALL, (0, 2)),
                    item(C::Plant, [0.5, 0.5, 1.4], WALL, (1, 2)),
                    item(C::Picture, [1.2, 0.04, 0.8], mounted(1.7), (1, 3)),
                ]
            }
        }
        RoomKind::Storage => {
            const {
                &[
                    item(C::Cabinet, [1.2, 0.6, 2.0], WALL, (1, 2)),
                    item(C::ChestOfDrawers, [1.0, 0.5, 0.9], WALL, (0, 1)),
                ]
            }
        }
        RoomKind::Hallway | RoomKind::Corridor => {
            const {
                &[
                    item(C::Picture, [0.7, 0.04, 0.5], mounted(1.55), (0, 2)),
                    item(C::Plant, [0.4, 0.4, 0.9], WALL, (0, 1)),
                ]
            }
        }
    }
}

/// Cell model of the scene's floor, used to keep placements from disconnecting it.
struct Floor<'a> {
    walls: &'a Walls,
    /// Lattice cells of every room (cell (i, j) has its centre at (i + 0.5, j + 0.5)).
    cells: Vec<[i32; 2]>,
    blocked: Vec<bool>,
    protected: Vec<bool>,
}

impl<'a> Floor<'a> {
    fn new(plan: &'a Plan, walls: &'a Walls) -> Floor<'a> {
        let mut cells = Vec::new();
        for room in &plan.rooms {
            let [x0, y0, x1, y1] = room.rect;
            for j in y0..y1 {
                for i in x0..x1 {
                    cells.push([i, j]);
                }
            }
        }
        cells.sort_by_key(|c| (c[1], c[0]));
        cells.dedup();
        let door_cells = walls.door_cells();
        let protected = cells.iter().map(|c| door_cells.contains(c)).collect();
        let blocked = vec![false; cells.len()];
        Floor {
            walls,
            cells,
            blocked,
            protected,
        }
    }

    fn index(&self, c: [i32; 2]) -> Option<usize> {
        self.cells
            .binary_search_by(|x| (x[1], x[0]).cmp(&(c[1], c[0])))
            .ok()
    }

    fn centre(c: [i32; 2]) -> [f32; 2] {
        [c[0] as f32 + 0.5, c[1] as f32 + 0.5]
    }

    /// Cells an object footprint would block, or `None` if it blocks a protected cell.
    fn blocks(&self, f: &Footprint) -> Option<Vec<usize>> {
        let reach = AGENT_RADIUS_M + BLOCK_MARGIN_M;
        let mut out = Vec::new();
        for (i, &c) in self.cells.iter().enumerate() {
            if f.distance_m(Self::centre(c)) < reach {
                if self.protected[i] {
                    return None;
                }
                out.push(i);
            }
        }
        Some(out)
    }

    fn edge_free(&self, a: [i32; 2], b: [i32; 2], objects: &[Footprint]) -> bool {
        if self.walls.wall_between_cells(a, b) {
            return false;
        }
        let (pa, pb) = (Self::centre(a), Self::centre(b));
        let sweep = Footprint {
            center_m: [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0],
            half_m: [0.5, AGENT_RADIUS_M],
            yaw_rad: (pb[1] - pa[1]).atan2(pb[0] - pa[0]),
        };
        objects.iter().all(|o| !o.overlaps(&sweep, BLOCK_MARGIN_M))
    }

    /// Number of connected pieces of free floor, given blocking footprints.
    fn pieces(&self, blocked: &[bool], objects: &[Footprint]) -> usize {
        let mut seen = blocked.to_vec();
        let mut count = 0;
        for start in 0..self.cells.len() {
            if seen[start] {
                continue;
            }
            count += 1;
            seen[start] = true;
            let mut stack = vec![start];
            while let Some(i) = stack.pop() {
                let c = self.cells[i];
                for [dx, dy] in [[1, 0], [-1, 0], [0, 1], [0, -1]] {
                    let n = [c[0] + dx, c[1] + dy];
                    if let Some(j) = self.index(n)
                        && !seen[j]
                        && self.edge_free(c, n, objects)
                    {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        count
    }

    /// Whether the room's walls are solid along `[a0, a1]` of a side.
    fn solid_side(&self, vertical: bool, k: i32, a0: f32, a1: f32) -> bool {
        let (first, last) = (a0.floor() as i32, (a1.ceil() as i32) - 1);
        (first..=last).all(|a| self.walls.is_wall(vertical, k, a))
    }
}

fn blocks_agent(object: &Object) -> bool {
    let bottom = object.center_m[2] - object.size_m[2] / 2.0;
    let top = object.center_m[2] + object.size_m[2] / 2.0;
    top > STEP_HEIGHT_M && bottom < AGENT_HEIGHT_M
}

/// Places furniture in every room of the plan.
pub fn furnish(plan: &Plan, walls: &Walls, rng: &mut ChaCha8Rng) -> Vec<Object> {
    let mut floor = Floor::new(plan, walls);
    let mut objects: Vec<Object> = Vec::new();
    let mut blockers: Vec<Footprint> = Vec::new();
    let mut footprints: Vec<Footprint> = Vec::new();
    let mut pieces = floor.pieces(&floor.blocked, &blockers);
    for room in &plan.rooms {
        for it in catalogue(room.kind) {
            let count = rng.random_range(it.count.0..=it.count.1);
            for _ in 0..count {
                // A few tries per item; an item that does not fit is left out.
                for _attempt in 0..24 {
                    let Some(candidate) = propose(&floor, room.rect, it, rng) else {
                        continue;
                    };
                    let mut group = vec![candidate];
                    if let Placement::Center { chairs } = it.placement {
                        group.extend(chairs_around(&group[0], chairs));
                    }
                    if let Some(accepted) = try_place(
                        &mut floor,
                        &mut blockers,
                        &mut footprints,
                        &mut pieces,
                        room.rect,
                        &group,
                    ) && accepted
                    {
                        objects.extend(group);
                        break;
                    }
                }
            }
        }
    }
    objects
}

/// Tries to add a group of objects; `Some(true)` when placed.
fn try_place(
    floor: &mut Floor<'_>,
    blockers: &mut Vec<Footprint>,
    footprints: &mut Vec<Footprint>,
    pieces: &mut usize,
    rect: [i32; 4],
    group: &[Object],
) -> Option<bool> {
    let inner = [
        rect[0] as f32 + WALL_THICKNESS_M / 2.0,
        rect[1] as f32 + WALL_THICKNESS_M / 2.0,
        rect[2] as f32 - WALL_THICKNESS_M / 2.0,
        rect[3] as f32 - WALL_THICKNESS_M / 2.0,
    ];
    let mut blocked = floor.blocked.clone();
    let mut new_blockers = blockers.clone();
    for object in group {
        let f = Footprint::of(object);
        let inside = f.corners().iter().all(|p| {
            p[0] >= inner[0] - 1e-3
                && p[0] <= inner[2] + 1e-3
                && p[1] >= inner[1] - 1e-3
                && p[1] <= inner[3] + 1e-3
        });
        if !inside || footprints.iter().any(|o| o.overlaps(&f, 0.05)) {
            return Some(false);
        }
        if blocks_agent(object) {
            for i in floor.blocks(&f)? {
                blocked[i] = true;
            }
            new_blockers.push(f);
        }
    }
    let after = floor.pieces(&blocked, &new_blockers);
    if after > *pieces {
        return Some(false);
    }
    *pieces = after;
    floor.blocked = blocked;
    *blockers = new_blockers;
    footprints.extend(group.iter().map(Footprint::of));
    Some(true)
}

fn snap(v: f32) -> f32 {
    (v * 20.0).round() / 20.0
}

/// Proposes a position for one item in a room, or `None` if the room cannot take it.
fn propose(floor: &Floor<'_>, rect: [i32; 4], it: &Item, rng: &mut ChaCha8Rng) -> Option<Object> {
    let [x0, y0, x1, y1] = rect.map(|v| v as f32);
    let half_t = WALL_THICKNESS_M / 2.0;
    let [sx, sy, sz] = it.size_m;
    match it.placement {
        Placement::Wall | Placement::Mounted { .. } => {
            let side = rng.random_range(0..4u32);
            // Along-wall extent of the side, and the inward normal's offset.
            let (along0, along1) = if side % 2 == 0 { (x0, x1) } else { (y0, y1) };
            let lo = along0 + half_t + sx / 2.0;
            let hi = along1 - half_t - sx / 2.0;
            if hi < lo {
                return None;
            }
            let a = snap(rng.random_range(lo..=hi));
            let (vertical, k) = match side {
                0 => (false, rect[1]),
                1 => (true, rect[2]),
                2 => (false, rect[3]),
                _ => (true, rect[0]),
            };
            if !floor.solid_side(vertical, k, a - sx / 2.0, a + sx / 2.0) {
                return None;
            }
            let depth = half_t + WALL_GAP_M + sy / 2.0;
            let (cx, cy) = match side {
                0 => (a, y0 + depth),
                1 => (x1 - depth, a),
                2 => (a, y1 - depth),
                _ => (x0 + depth, a),
            };
            let z = match it.placement {
                Placement::Mounted { z_m } => z_m,
                _ => sz / 2.0,
            };
            Some(Object {
                category: it.category,
                material: None,
                center_m: [cx, cy, z],
                size_m: it.size_m,
                yaw_deg: 90.0 * side as f32,
            })
        }
        Placement::Center { .. } => {
            let margin = 1.3;
            let (lo_x, hi_x) = (x0 + margin + sx / 2.0, x1 - margin - sx / 2.0);
            let (lo_y, hi_y) = (y0 + margin + sy / 2.0, y1 - margin - sy / 2.0);
            if hi_x < lo_x || hi_y < lo_y {
                return None;
            }
            Some(Object {
                category: it.category,
                material: None,
                center_m: [
                    snap(rng.random_range(lo_x..=hi_x)),
                    snap(rng.random_range(lo_y..=hi_y)),
                    sz / 2.0,
                ],
                size_m: it.size_m,
                yaw_deg: if rng.random_bool(0.5) { 0.0 } else { 90.0 },
            })
        }
    }
}

/// Chairs set around a table: on its long sides first, then its ends.
fn chairs_around(table: &Object, count: u32) -> Vec<Object> {
    let f = Footprint::of(table);
    let (s, c) = f.yaw_rad.sin_cos();
    let [hx, hy] = f.half_m;
    let chair = 0.45;
    let gap = 0.05 + chair / 2.0;
    // Local (x, y) offsets and facing (yaw) of the seats.
    let seats = [
        ([-hx / 2.0, -hy - gap], 90.0),
        ([hx / 2.0, hy + gap], 270.0),
        ([hx / 2.0, -hy - gap], 90.0),
        ([-hx / 2.0, hy + gap], 270.0),
        ([-hx - gap, 0.0], 0.0),
        ([hx + gap, 0.0], 180.0),
    ];
    seats
        .iter()
        .take(count as usize)
        .map(|&([lx, ly], yaw)| Object {
            category: Category::Chair,
            material: None,
            center_m: [
                snap(f.center_m[0] + c * lx - s * ly),
                snap(f.center_m[1] + s * lx + c * ly),
                0.45,
            ],
            size_m: [chair, chair, 0.9],
            yaw_deg: (table.yaw_deg + yaw) % 360.0,
        })
        .collect()
}
