//! Where to put a room's name: the spot inside the room, nearest its centre, whose label box
//! covers no object and as few grid nodes as possible.

use crate::footprint::Footprint;
use crate::scene::Room;

/// Candidate spacing, metres.
const STEP_M: f32 = 0.25;
/// Keep labels this far inside the room's walls, metres.
const INSET_M: f32 = 0.15;

/// The centre (metres) for a label of half size `half_m` in `room`, avoiding `obstacles`
/// (object footprints) and, less strongly, `nodes` (grid node positions, with `node_r_m`
/// their drawn radius).
pub fn place(
    room: &Room,
    half_m: [f32; 2],
    obstacles: &[Footprint],
    nodes: &[[f32; 2]],
    node_r_m: f32,
) -> [f32; 2] {
    let centre = [
        (room.min_m[0] + room.max_m[0]) / 2.0,
        (room.min_m[1] + room.max_m[1]) / 2.0,
    ];
    let near = |p: [f32; 2], r: f32| {
        p[0] > room.min_m[0] - r
            && p[0] < room.max_m[0] + r
            && p[1] > room.min_m[1] - r
            && p[1] < room.max_m[1] + r
    };
    let obstacles: Vec<&Footprint> = obstacles
        .iter()
        .filter(|f| near(f.center_m, f.half_m[0].max(f.half_m[1]) * 1.5))
        .collect();
    let nodes: Vec<&[f32; 2]> = nodes.iter().filter(|&&p| near(p, 0.5)).collect();
    let axis = |k: usize| -> Vec<f32> {
        let lo = room.min_m[k] + INSET_M + half_m[k];
        let hi = room.max_m[k] - INSET_M - half_m[k];
        if hi <= lo {
            return vec![centre[k]];
        }
        let n = ((hi - lo) / STEP_M).floor() as usize;
        let mut v: Vec<f32> = (0..=n).map(|i| lo + i as f32 * STEP_M).collect();
        v.push(centre[k]);
        v
    };
    let (xs, ys) = (axis(0), axis(1));
    let mut best = (f32::INFINITY, centre);
    for &y in &ys {
        for &x in &xs {
            let label = Footprint {
                center_m: [x, y],
                half_m: [half_m[0] + 0.03, half_m[1] + 0.03],
                yaw_rad: 0.0,
            };
            let covered_objects = obstacles.iter().filter(|o| o.overlaps(&label, 0.0)).count();
            let covered_nodes = nodes
                .iter()
                .filter(|p| {
                    (p[0] - x).abs() < half_m[0] + node_r_m
                        && (p[1] - y).abs() < half_m[1] + node_r_m
                })
                .count();
            let distance = ((x - centre[0]).powi(2) + (y - centre[1]).powi(2)).sqrt();
            let score = 100.0 * covered_objects as f32 + 3.0 * covered_nodes as f32 + distance;
            if score < best.0 {
                best = (score, [x, y]);
            }
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::RoomKind;

    #[test]
    fn label_moves_off_a_central_object() {
        let room = Room {
            name: "r".to_string(),
            kind: RoomKind::Living,
            min_m: [0.0, 0.0],
            max_m: [6.0, 6.0],
        };
        let table = Footprint {
            center_m: [3.0, 3.0],
            half_m: [1.0, 1.0],
            yaw_rad: 0.0,
        };
        let p = place(&room, [0.6, 0.15], &[table], &[], 0.05);
        assert!(!table.overlaps(
            &Footprint {
                center_m: p,
                half_m: [0.6, 0.15],
                yaw_rad: 0.0
            },
            0.0
        ));
        assert!(
            p[0] > 0.7 && p[0] < 5.3 && p[1] > 0.3 && p[1] < 5.7,
            "{p:?}"
        );
    }
}
