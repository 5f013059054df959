//! Floor plans: integer-metre rectangular rooms joined by doors or open sides, turned into
//! the walls of a scene file.
//!
//! Walls are derived from room boundaries on unit segments: every boundary metre of every room
//! is a wall metre, shared boundaries count once, a door removes one metre (a 1 m gap centred
//! on a grid line) and an open connection removes the whole shared boundary. Collinear runs
//! are then merged into long walls with their door gaps.

use std::collections::{BTreeMap, BTreeSet};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::scene::{Door, Material, Room, RoomKind, Wall};

/// Wall thickness used by generated scenes, metres.
pub const WALL_THICKNESS_M: f32 = 0.1;

/// Index of a room in a [`Plan`].
pub type RoomId = usize;

/// How two rooms are joined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Join {
    /// A 1 m door somewhere along the shared boundary (seeded).
    Door,
    /// No wall at all on the shared boundary (open plan).
    Open,
}

/// A floor plan under construction.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    pub rooms: Vec<PlanRoom>,
    pub joins: Vec<(RoomId, RoomId, Join)>,
}

/// A room of a plan: integer corners (x0, y0, x1, y1), metres.
#[derive(Clone, Debug)]
pub struct PlanRoom {
    pub name: String,
    pub kind: RoomKind,
    pub rect: [i32; 4],
}

impl PlanRoom {
    /// Number of 1 m cells (= lattice points when empty).
    pub fn cells(&self) -> i32 {
        (self.rect[2] - self.rect[0]) * (self.rect[3] - self.rect[1])
    }
}

/// A unit wall segment: horizontal (along x from `(a, k)` to `(a+1, k)`) or vertical (along y
/// from `(k, a)` to `(k, a+1)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(crate) struct Unit {
    vertical: bool,
    k: i32,
    a: i32,
}

impl Plan {
    /// Adds a room and returns its id.
    pub fn room(&mut self, name: &str, kind: RoomKind, rect: [i32; 4]) -> RoomId {
        self.rooms.push(PlanRoom {
            name: name.to_string(),
            kind,
            rect,
        });
        self.rooms.len() - 1
    }

    /// Joins two rooms with a door.
    pub fn door(&mut self, a: RoomId, b: RoomId) {
        self.joins.push((a, b, Join::Door));
    }

    /// Joins two rooms openly.
    pub fn open(&mut self, a: RoomId, b: RoomId) {
        self.joins.push((a, b, Join::Open));
    }

    /// Length of the boundary two rooms share, metres.
    pub fn shared_len(&self, a: RoomId, b: RoomId) -> usize {
        boundary(self.rooms[a].rect)
            .intersection(&boundary(self.rooms[b].rect))
            .count()
    }

    /// Scene rooms, in plan order.
    pub fn scene_rooms(&self) -> Vec<Room> {
        self.rooms
            .iter()
            .map(|r| Room {
                name: r.name.clone(),
                kind: r.kind,
                min_m: [r.rect[0] as f32, r.rect[1] as f32],
                max_m: [r.rect[2] as f32, r.rect[3] as f32],
            })
            .collect()
    }

    /// Builds the walls. Doors are placed by `rng` on the shared boundary, away from corners
    /// where the boundary allows. Panics if two joined rooms share no boundary (a plan bug).
    pub fn build_walls(&self, rng: &mut ChaCha8Rng) -> Walls {
        let mut units: BTreeSet<Unit> = BTreeSet::new();
        for room in &self.rooms {
            units.extend(boundary(room.rect));
        }
        let mut doors: BTreeSet<Unit> = BTreeSet::new();
        for &(a, b, join) in &self.joins {
            let shared: Vec<Unit> = boundary(self.rooms[a].rect)
                .intersection(&boundary(self.rooms[b].rect))
                .copied()
                .collect();
            assert!(
                !shared.is_empty(),
                "plan bug: rooms {} and {} share no boundary",
                self.rooms[a].name,
                self.rooms[b].name
            );
            match join {
                Join::Open => {
                    for u in &shared {
                        units.remove(u);
                    }
                }
                Join::Door => {
                    // Prefer units whose both neighbours along the wall are shared too, so
                    // the door does not sit in a corner.
                    let inner: Vec<Unit> = shared
                        .iter()
                        .filter(|u| {
                            shared.contains(&Unit { a: u.a - 1, ..**u })
                                && shared.contains(&Unit { a: u.a + 1, ..**u })
                        })
                        .copied()
                        .collect();
                    let pool = if inner.is_empty() { &shared } else { &inner };
                    doors.insert(pool[rng.random_range(0..pool.len())]);
                }
            }
        }
        for d in &doors {
            units.remove(d);
        }
        let mut all = units.clone();
        all.extend(doors.iter().copied());
        Walls {
            walls: merge(&all, &doors),
            wall_units: units,
            door_units: doors,
        }
    }
}

/// The walls of a plan, and which unit segments are solid wall or door.
#[derive(Clone, Debug)]
pub struct Walls {
    pub walls: Vec<Wall>,
    pub(crate) wall_units: BTreeSet<Unit>,
    pub(crate) door_units: BTreeSet<Unit>,
}

impl Walls {
    /// Whether the unit boundary between lattice cells `a` and `b` (4-neighbours, integer cell
    /// corners: cell (i, j) spans [i, i+1] × [j, j+1]) is solid wall.
    pub(crate) fn wall_between_cells(&self, a: [i32; 2], b: [i32; 2]) -> bool {
        self.wall_units.contains(&unit_between(a, b))
    }

    /// Whether the whole metre `[a, a+1]` of a room side is solid wall.
    pub(crate) fn is_wall(&self, vertical: bool, k: i32, a: i32) -> bool {
        self.wall_units.contains(&Unit { vertical, k, a })
    }

    /// The two cells on either side of each door.
    pub(crate) fn door_cells(&self) -> Vec<[i32; 2]> {
        let mut out = Vec::new();
        for d in &self.door_units {
            if d.vertical {
                out.push([d.k - 1, d.a]);
                out.push([d.k, d.a]);
            } else {
                out.push([d.a, d.k - 1]);
                out.push([d.a, d.k]);
            }
        }
        out
    }
}

fn unit_between(a: [i32; 2], b: [i32; 2]) -> Unit {
    if a[1] == b[1] {
        Unit {
            vertical: true,
            k: a[0].max(b[0]),
            a: a[1],
        }
    } else {
        Unit {
            vertical: false,
            k: a[1].max(b[1]),
            a: a[0],
        }
    }
}

fn boundary(rect: [i32; 4]) -> BTreeSet<Unit> {
    let [x0, y0, x1, y1] = rect;
    let mut out = BTreeSet::new();
    for a in x0..x1 {
        out.insert(Unit {
            vertical: false,
            k: y0,
            a,
        });
        out.insert(Unit {
            vertical: false,
            k: y1,
            a,
        });
    }
    for a in y0..y1 {
        out.insert(Unit {
            vertical: true,
            k: x0,
            a,
        });
        out.insert(Unit {
            vertical: true,
            k: x1,
            a,
        });
    }
    out
}

/// Merges collinear consecutive units into walls; door units stay inside a run as gaps.
fn merge(units: &BTreeSet<Unit>, doors: &BTreeSet<Unit>) -> Vec<Wall> {
    let mut lines: BTreeMap<(bool, i32), Vec<(i32, bool)>> = BTreeMap::new();
    for u in units {
        lines
            .entry((u.vertical, u.k))
            .or_default()
            .push((u.a, doors.contains(u)));
    }
    let mut walls = Vec::new();
    for ((vertical, k), mut run) in lines {
        run.sort();
        let mut start = 0;
        while start < run.len() {
            let mut end = start;
            while end + 1 < run.len() && run[end + 1].0 == run[end].0 + 1 {
                end += 1;
            }
            let segment = &run[start..=end];
            // A run made only of doors would be a free-standing gap: leave it open.
            if segment.iter().any(|&(_, door)| !door) {
                let (a0, a1) = (segment[0].0, segment[segment.len() - 1].0 + 1);
                let point = |a: i32| {
                    if vertical {
                        [k as f32, a as f32]
                    } else {
                        [a as f32, k as f32]
                    }
                };
                walls.push(Wall {
                    from_m: point(a0),
                    to_m: point(a1),
                    thickness_m: WALL_THICKNESS_M,
                    material: Material::GypsumBoard,
                    doors: segment
                        .iter()
                        .filter(|&&(_, door)| door)
                        .map(|&(a, _)| Door {
                            offset_m: (a - a0) as f32 + 0.5,
                            width_m: 1.0,
                            height_m: 2.1,
                        })
                        .collect(),
                });
            }
            start = end + 1;
        }
    }
    walls
}
