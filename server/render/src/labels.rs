//! Room name labels: how to fit a name into a room (one or two lines, shrinking if needed)
//! and where to put it (the spot nearest the room's centre whose label box covers no object
//! and as few grid nodes as possible).

use super::RenderError;
use super::text::{self, TextStyle};
use crona_sim::footprint::Footprint;
use crona_sim::scene::Room;

/// A name laid out for a room.
#[derive(Clone, Debug)]
pub struct Label {
    pub lines: Vec<String>,
    pub style: TextStyle,
    /// Widest line, pixels.
    pub width_px: f32,
    /// All lines, pixels.
    pub height_px: f32,
    pub line_h_px: f32,
    /// Ascent of one line (baseline below a line's top), pixels.
    pub ascent_px: f32,
}

/// Lays `name` out within `max_width_px`: one line, else two lines split at the space nearest
/// the middle, else smaller (down to 70 %). The last try is used if nothing fits.
pub fn fit(name: &str, max_width_px: f32, base: &TextStyle) -> Result<Label, RenderError> {
    let mut options: Vec<(Vec<String>, f32)> = vec![(vec![name.to_string()], 1.0)];
    let split = name
        .char_indices()
        .filter(|&(_, c)| c == ' ')
        .min_by_key(|&(i, _)| (2 * i).abs_diff(name.len()))
        .map(|(i, _)| vec![name[..i].to_string(), name[i + 1..].to_string()]);
    for factor in [1.0, 0.85, 0.7] {
        if factor < 1.0 {
            options.push((vec![name.to_string()], factor));
        }
        if let Some(lines) = &split {
            options.push((lines.clone(), factor));
        }
    }
    let mut last = None;
    for (lines, factor) in options {
        let style = TextStyle {
            size_px: base.size_px * factor,
            ..*base
        };
        let mut width_px: f32 = 0.0;
        let mut ascent_px: f32 = 0.0;
        let mut descent_px: f32 = 0.0;
        for line in &lines {
            let m = text::measure(line, &style)?;
            width_px = width_px.max(m.width_px);
            ascent_px = ascent_px.max(m.ascent_px);
            descent_px = descent_px.max(m.descent_px);
        }
        let line_h_px = style.size_px * 1.15;
        let label = Label {
            height_px: line_h_px * (lines.len() - 1) as f32 + ascent_px + descent_px,
            lines,
            style,
            width_px,
            line_h_px,
            ascent_px,
        };
        if label.width_px <= max_width_px {
            return Ok(label);
        }
        last = Some(label);
    }
    last.ok_or(RenderError::Font)
}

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
    use crate::colour::INK;
    use crate::text::Weight;
    use crona_sim::scene::RoomKind;

    #[test]
    fn long_names_split_then_shrink() {
        let base = TextStyle::new(12.0, Weight::Regular, INK);
        let wide = fit("west bathroom", 1000.0, &base).expect("fits");
        assert_eq!(wide.lines.len(), 1);
        let narrow = fit("west bathroom", wide.width_px * 0.7, &base).expect("fits");
        assert_eq!(narrow.lines, vec!["west", "bathroom"]);
        let tiny = fit("west bathroom", 10.0, &base).expect("falls back");
        assert!(tiny.style.size_px < 12.0);
    }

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
