//! The floor plans of the five benchmark scenes: procedural analogs of the paper's
//! Matterport3D scans (which cannot be redistributed), sized to their navigable-point counts.
//! Each takes the scene's seed stream for its seeded choices (Maze's rooms, door positions and
//! furniture come from it).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::scene::RoomKind as K;

use super::plan::{Plan, RoomId};

/// Studio (GdvgFV5R1Z5): one room with a kitchenette, a bed and pictures.
pub fn studio(_rng: &mut ChaCha8Rng) -> Plan {
    let mut p = Plan::default();
    p.room("studio", K::Studio, [0, 0, 5, 6]);
    p
}

/// Apartment (17DRP5sb8fy): a bedroom, two bathrooms and an open kitchen/living room.
pub fn apartment(_rng: &mut ChaCha8Rng) -> Plan {
    let mut p = Plan::default();
    let living = p.room("living", K::Living, [0, 0, 7, 5]);
    let kitchen = p.room("kitchen", K::Kitchen, [7, 0, 12, 5]);
    let hall = p.room("hallway", K::Hallway, [0, 5, 12, 6]);
    let bedroom = p.room("bedroom", K::Bedroom, [0, 6, 5, 10]);
    let bath1 = p.room("bathroom 1", K::Bathroom, [5, 6, 7, 9]);
    let bath2 = p.room("bathroom 2", K::Bathroom, [7, 6, 9, 9]);
    p.open(living, kitchen);
    p.door(living, hall);
    p.door(hall, bedroom);
    p.door(hall, bath1);
    p.door(hall, bath2);
    p
}

/// Ranch (JeFG25nYj2p): five bedrooms, two bathrooms and an open dining room beside the
/// living room and kitchen, off a long hallway.
pub fn ranch(_rng: &mut ChaCha8Rng) -> Plan {
    let mut p = Plan::default();
    let dining = p.room("dining room", K::Dining, [0, 0, 8, 6]);
    let living = p.room("living room", K::Living, [8, 0, 13, 6]);
    let kitchen = p.room("kitchen", K::Kitchen, [13, 0, 17, 6]);
    let hall = p.room("hallway", K::Hallway, [0, 6, 17, 8]);
    let bed1 = p.room("bedroom 1", K::Bedroom, [0, 8, 4, 12]);
    let bed2 = p.room("bedroom 2", K::Bedroom, [4, 8, 8, 12]);
    let bed3 = p.room("bedroom 3", K::Bedroom, [8, 8, 11, 12]);
    let bath1 = p.room("bathroom 1", K::Bathroom, [11, 8, 13, 11]);
    let bed4 = p.room("bedroom 4", K::Bedroom, [13, 8, 17, 12]);
    let bed5 = p.room("bedroom 5", K::Bedroom, [17, 4, 21, 8]);
    let bath2 = p.room("bathroom 2", K::Bathroom, [17, 1, 20, 4]);
    let sunroom = p.room("sunroom", K::Living, [0, -3, 7, 0]);
    p.open(dining, living);
    p.open(dining, sunroom);
    p.door(living, kitchen);
    p.open(dining, hall);
    for room in [bed1, bed2, bed3, bath1, bed4, bed5] {
        p.door(hall, room);
    }
    p.door(bed5, bath2);
    p
}

/// Corridor (ac26ZMwG7aT): two areas joined by a long passage, plus a sealed store room
/// (a disconnected part, as in the scan).
pub fn corridor(_rng: &mut ChaCha8Rng) -> Plan {
    let mut p = Plan::default();
    // West area.
    let kitchen_w = p.room("west kitchen", K::Kitchen, [0, 0, 8, 6]);
    let dining_w = p.room("west dining room", K::Dining, [0, 6, 8, 14]);
    let bath_w = p.room("west bathroom", K::Bathroom, [8, 0, 11, 4]);
    let lounge_w = p.room("west lounge", K::Living, [8, 4, 14, 14]);
    p.open(kitchen_w, dining_w);
    p.door(kitchen_w, bath_w);
    p.door(dining_w, lounge_w);
    p.door(bath_w, lounge_w);
    let bed_w = p.room("west bedroom", K::Bedroom, [0, 14, 8, 20]);
    p.door(dining_w, bed_w);
    // The passage.
    let passage = p.room("passage", K::Corridor, [14, 8, 64, 10]);
    p.open(lounge_w, passage);
    // East area.
    let hall_e = p.room("east hall", K::Hall, [64, 2, 76, 16]);
    let bath_e = p.room("east bathroom", K::Bathroom, [76, 2, 80, 6]);
    let kitchen_e = p.room("east kitchen", K::Kitchen, [76, 6, 82, 12]);
    let office_e = p.room("east office", K::Office, [64, 16, 72, 24]);
    let bed_e = p.room("east bedroom", K::Bedroom, [72, 16, 78, 24]);
    p.open(passage, hall_e);
    p.door(hall_e, bath_e);
    p.door(hall_e, kitchen_e);
    p.door(hall_e, office_e);
    p.door(hall_e, bed_e);
    // Sealed store room beside the passage: no door.
    p.room("store room", K::Storage, [30, 10, 36, 14]);
    p
}

/// Maze (B6ByNegPMKs): a large building of corridors and many rooms cut by binary space
/// partitioning; a few rooms are sealed, leaving disconnected parts like the scan's.
pub fn maze(rng: &mut ChaCha8Rng) -> Plan {
    const W: i32 = 50;
    const H: i32 = 38;
    const SPINE_Y: i32 = 18;
    let mut p = Plan::default();
    // Corridors: a 2 m spine along x, and two 2 m cross corridors above and below it.
    let spine = p.room("main corridor", K::Corridor, [0, SPINE_Y, W, SPINE_Y + 2]);
    let mut corridors = vec![spine];
    for (i, x) in [18, 38].into_iter().enumerate() {
        let south = p.room(
            &format!("corridor {}s", i + 1),
            K::Corridor,
            [x, 0, x + 2, SPINE_Y],
        );
        let north = p.room(
            &format!("corridor {}n", i + 1),
            K::Corridor,
            [x, SPINE_Y + 2, x + 2, H],
        );
        p.open(spine, south);
        p.open(spine, north);
        corridors.extend([south, north]);
    }
    // The blocks between corridors, cut into rooms.
    let blocks = [
        [0, 0, 18, SPINE_Y],
        [20, 0, 38, SPINE_Y],
        [40, 0, W, SPINE_Y],
        [0, SPINE_Y + 2, 18, H],
        [20, SPINE_Y + 2, 38, H],
        [40, SPINE_Y + 2, W, H],
    ];
    let mut leaves = Vec::new();
    for block in blocks {
        split(block, rng, &mut leaves);
    }
    let kinds = [
        K::Office,
        K::Office,
        K::Bedroom,
        K::Bathroom,
        K::Hall,
        K::Dining,
        K::Living,
        K::Kitchen,
        K::Storage,
    ];
    let mut rooms: Vec<RoomId> = Vec::new();
    for (i, rect) in leaves.iter().enumerate() {
        let area = (rect[2] - rect[0]) * (rect[3] - rect[1]);
        let kind = if area >= 80 {
            K::Hall
        } else if area <= 12 {
            K::Bathroom
        } else {
            kinds[rng.random_range(0..kinds.len())]
        };
        rooms.push(p.room(&format!("{} {}", kind.name(), i + 1), kind, *rect));
    }
    // Seal three rooms that touch a corridor (so no other room depends on them).
    let touches_corridor = |p: &Plan, r: RoomId| corridors.iter().any(|&c| p.shared_len(r, c) >= 1);
    let mut sealed = Vec::new();
    while sealed.len() < 3 {
        let r = rooms[rng.random_range(0..rooms.len())];
        if !sealed.contains(&r) && touches_corridor(&p, r) {
            sealed.push(r);
        }
    }
    // Doors: a room on a corridor opens onto it; the others open onto a connected neighbour.
    let mut connected: Vec<RoomId> = Vec::new();
    for &r in &rooms {
        if sealed.contains(&r) {
            continue;
        }
        if let Some(&c) = corridors.iter().find(|&&c| p.shared_len(r, c) >= 3) {
            p.door(r, c);
            connected.push(r);
        }
    }
    loop {
        let pending: Vec<RoomId> = rooms
            .iter()
            .copied()
            .filter(|r| !sealed.contains(r) && !connected.contains(r))
            .collect();
        if pending.is_empty() {
            break;
        }
        let mut progressed = false;
        for r in pending {
            if let Some(&n) = connected.iter().find(|&&n| p.shared_len(r, n) >= 3) {
                p.door(r, n);
                connected.push(r);
                progressed = true;
            }
        }
        if !progressed {
            // Left over rooms with no long shared wall: they stay sealed.
            break;
        }
    }
    p
}

/// Binary space partitioning of a block into rooms 4–11 m on a side.
fn split(rect: [i32; 4], rng: &mut ChaCha8Rng, out: &mut Vec<[i32; 4]>) {
    const MIN: i32 = 4;
    const MAX: i32 = 11;
    let (w, h) = (rect[2] - rect[0], rect[3] - rect[1]);
    let can_x = w >= 2 * MIN;
    let can_y = h >= 2 * MIN;
    let must = w > MAX || h > MAX;
    if !(can_x || can_y) || (!must && rng.random_bool(0.35)) {
        out.push(rect);
        return;
    }
    let along_x = if can_x && can_y { w >= h } else { can_x };
    if along_x {
        let cut = rect[0] + rng.random_range(MIN..=w - MIN);
        split([rect[0], rect[1], cut, rect[3]], rng, out);
        split([cut, rect[1], rect[2], rect[3]], rng, out);
    } else {
        let cut = rect[1] + rng.random_range(MIN..=h - MIN);
        split([rect[0], rect[1], rect[2], cut], rng, out);
        split([rect[0], cut, rect[2], rect[3]], rng, out);
    }
}
