//! The bird's-eye view of a world: a top-down map with an optional episode overlay.
//!
//! Drawing order, bottom to top: room floors, grid edges, walls, objects (lowest top first, so
//! that a cushion lies on its sofa and a picture on its wall), grid nodes, target highlights,
//! trajectories, agent starts, room names; then the title above the map and the scale bar and
//! legend below it.

use tiny_skia::Pixmap;

use super::colour::{self, INK, INK_SOFT, PAPER, Rgb, WALL, WHITE};
use super::paint::{self, Px};
use super::text::{self, Align, TextStyle, Weight};
use super::{RenderError, encode, labels, new_pixmap};
use crona_sim::World;
use crona_sim::footprint::Footprint;
use crona_sim::geometry::wall_solid_intervals;
use crona_sim::scene::Category;

/// Episode content drawn over the map. Every field is optional (empty or `None`).
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// Replaces the default title (the scene's name).
    pub title: Option<String>,
    /// Replaces the default subtitle (grid statistics and target categories).
    pub subtitle: Option<String>,
    /// Agent start poses `(node, heading index)`, drawn as arrows in the agents' colours
    /// (agent 0 blue, 1 green, 2 orange, 3 purple).
    pub agent_starts: Vec<(u32, u8)>,
    /// Scene object indices to highlight as targets (outline and star); when the object is of
    /// a sounding category its goal nodes are ringed.
    pub targets: Vec<usize>,
    /// Per-agent paths of `(node, heading index)`, drawn as polylines that fade in from the
    /// start, with a marker at the end.
    pub trajectories: Vec<Vec<(u32, u8)>>,
}

/// Scale, layout and which layers to draw.
#[derive(Clone, Debug)]
pub struct Style {
    /// Map scale, pixels per metre; `None` picks one from the scene size (see the other
    /// scale fields).
    pub px_per_m: Option<f32>,
    /// The automatic scale aims the map's longer side at this many pixels...
    pub target_map_side_px: f32,
    /// ...within these bounds, pixels per metre...
    pub min_px_per_m: f32,
    pub max_px_per_m: f32,
    /// ...and never wider than this (the Maze, 50 m, stays within ~2400 px in all).
    pub max_map_width_px: f32,
    /// Multiplies every text size and marker; `None` grows it gently with the map width.
    pub text_scale: Option<f32>,
    pub show_nodes: bool,
    /// Writes every node's index beside it (what `--node` options take).
    pub show_node_labels: bool,
    pub show_edges: bool,
    pub show_room_names: bool,
    pub show_legend: bool,
    pub show_scale_bar: bool,
    pub show_title: bool,
}

impl Default for Style {
    fn default() -> Style {
        Style {
            px_per_m: None,
            target_map_side_px: 1100.0,
            min_px_per_m: 40.0,
            max_px_per_m: 110.0,
            max_map_width_px: 2300.0,
            text_scale: None,
            show_nodes: true,
            show_node_labels: false,
            show_edges: true,
            show_room_names: true,
            show_legend: true,
            show_scale_bar: true,
            show_title: true,
        }
    }
}

impl Style {
    /// The pixels per metre used for a map `width_m` × `height_m`.
    pub fn scale_px_per_m(&self, width_m: f32, height_m: f32) -> f32 {
        if let Some(s) = self.px_per_m {
            return s;
        }
        let side = width_m.max(height_m).max(1.0);
        (self.target_map_side_px / side)
            .clamp(self.min_px_per_m, self.max_px_per_m.max(self.min_px_per_m))
            .min(self.max_map_width_px / width_m.max(1.0))
    }

    fn check(&self) -> Result<(), RenderError> {
        let positive = |what: &'static str, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RenderError::InvalidParameter {
                    what,
                    problem: format!("{v} is not a positive finite number"),
                })
            }
        };
        if let Some(s) = self.px_per_m {
            positive("px_per_m", s)?;
        }
        if let Some(k) = self.text_scale {
            positive("text_scale", k)?;
        }
        positive("target_map_side_px", self.target_map_side_px)?;
        positive("min_px_per_m", self.min_px_per_m)?;
        positive("max_px_per_m", self.max_px_per_m)?;
        positive("max_map_width_px", self.max_map_width_px)
    }
}

/// Scene metres to map pixels (y flipped: +y is up on the page).
struct View {
    px_per_m: f32,
    min_m: [f32; 2],
    max_m: [f32; 2],
    origin_px: Px,
}

impl View {
    fn px(&self, p: [f32; 2]) -> Px {
        (
            self.origin_px.0 + (p[0] - self.min_m[0]) * self.px_per_m,
            self.origin_px.1 + (self.max_m[1] - p[1]) * self.px_per_m,
        )
    }

    fn size_px(&self) -> Px {
        (
            (self.max_m[0] - self.min_m[0]) * self.px_per_m,
            (self.max_m[1] - self.min_m[1]) * self.px_per_m,
        )
    }
}

/// A legend entry's symbol.
#[derive(Clone, Copy, Debug)]
pub(super) enum Swatch {
    Box(Rgb),
    Dot(Rgb),
    Arrow(Rgb),
    Star,
    Ring,
    /// A trajectory's line, fading in from the start.
    Path(Rgb),
    /// A trajectory's end marker (a disc with the heading as an arrow).
    End(Rgb),
}

/// The legend: categories present, grid, overlay (agents, trajectories, targets).
pub(super) fn legend_entries(
    world: &World,
    overlay: &Overlay,
    style: &Style,
) -> Vec<(Swatch, String)> {
    let file = world.scene().file();
    let mut entries: Vec<(Swatch, String)> = Vec::new();
    if style.show_legend {
        for category in Category::ALL {
            if file.objects.iter().any(|o| o.category == category) {
                let label = category.name().replace('_', " ");
                entries.push((Swatch::Box(Rgb::from_array(category.colour())), label));
            }
        }
        let grid = world.grid();
        if style.show_nodes && !grid.is_empty() {
            entries.push((Swatch::Dot(colour::NODE), "navigable node".to_string()));
            if grid.component_sizes().len() > 1 {
                entries.push((
                    Swatch::Dot(colour::NODE_ISOLATED),
                    "node outside the largest component".to_string(),
                ));
            }
        }
        let agents = overlay.agent_starts.len().max(overlay.trajectories.len());
        for a in 0..agents {
            let label = if a < overlay.agent_starts.len() {
                format!("agent {a} start")
            } else {
                format!("agent {a}")
            };
            entries.push((Swatch::Arrow(colour::agent(a)), label));
        }
        if overlay.trajectories.iter().any(|t| !t.is_empty()) {
            let c = colour::agent(0);
            entries.push((
                Swatch::Path(c),
                "trajectory (light at the start, dark at the end)".to_string(),
            ));
            entries.push((
                Swatch::End(c),
                "trajectory end (arrow: heading)".to_string(),
            ));
        }
        if !overlay.targets.is_empty() {
            entries.push((Swatch::Star, "target object".to_string()));
            if overlay
                .targets
                .iter()
                .any(|&t| world.target_object(t).is_some())
            {
                entries.push((Swatch::Ring, "goal node".to_string()));
            }
        }
    }
    entries
}

/// Renders the bird's-eye view of `world` with `overlay` as PNG bytes.
pub fn birds_eye(world: &World, overlay: &Overlay, style: &Style) -> Result<Vec<u8>, RenderError> {
    style.check()?;
    check_overlay(world, overlay)?;
    let file = world.scene().file();

    // Scene extent: rooms and walls, with a small margin.
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    let mut grow = |p: [f32; 2], r: f32| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k] - r);
            hi[k] = hi[k].max(p[k] + r);
        }
    };
    for room in &file.rooms {
        grow(room.min_m, 0.0);
        grow(room.max_m, 0.0);
    }
    for wall in &file.walls {
        grow(wall.from_m, wall.thickness_m);
        grow(wall.to_m, wall.thickness_m);
    }
    let pad_m = 0.3;
    let (min_m, max_m) = (
        [lo[0] - pad_m, lo[1] - pad_m],
        [hi[0] + pad_m, hi[1] + pad_m],
    );
    let px_per_m = style.scale_px_per_m(max_m[0] - min_m[0], max_m[1] - min_m[1]);
    let map_w = (max_m[0] - min_m[0]) * px_per_m;
    let k = style
        .text_scale
        .unwrap_or_else(|| (map_w / 1100.0).clamp(1.0, 1.6));

    let title_style = TextStyle::new(22.0 * k, Weight::Bold, INK);
    let subtitle_style = TextStyle::new(13.5 * k, Weight::Regular, INK_SOFT);
    let legend_style = TextStyle::new(13.0 * k, Weight::Regular, INK);
    let margin = (22.0 * k).round();

    // Header.
    let title = overlay
        .title
        .clone()
        .unwrap_or_else(|| default_title(world));
    let subtitle = overlay
        .subtitle
        .clone()
        .unwrap_or_else(|| default_subtitle(world));
    let mut header_h = margin * 0.8;
    let mut header_w: f32 = 0.0;
    if style.show_title {
        let t = text::measure(&title, &title_style)?;
        let s = text::measure(&subtitle, &subtitle_style)?;
        header_w = t.width_px.max(s.width_px);
        header_h += t.ascent_px + t.descent_px + 4.0 * k + s.ascent_px + s.descent_px + 12.0 * k;
    }

    let entries = legend_entries(world, overlay, style);

    let content_w = map_w.max(header_w).ceil();
    let canvas_w = (content_w + 2.0 * margin).ceil();

    // Footer: scale bar row, then legend rows that wrap at the content width.
    let swatch_w = 18.0 * k;
    let item_gap = 20.0 * k;
    let row_h = 22.0 * k;
    let mut rows: Vec<Vec<(Swatch, String, f32)>> = Vec::new();
    let mut row_w = 0.0;
    for (swatch, label) in entries {
        let w = swatch_w + 6.0 * k + text::measure(&label, &legend_style)?.width_px;
        if rows.is_empty() || (row_w + item_gap + w > content_w && row_w > 0.0) {
            rows.push(Vec::new());
            row_w = 0.0;
        } else {
            row_w += item_gap;
        }
        row_w += w;
        if let Some(row) = rows.last_mut() {
            row.push((swatch, label, w));
        }
    }
    let scale_bar_h = if style.show_scale_bar { 34.0 * k } else { 0.0 };
    let footer_h = 14.0 * k + scale_bar_h + rows.len() as f32 * row_h + margin * 0.6;

    let map_h = (max_m[1] - min_m[1]) * px_per_m;
    let canvas_h = (header_h + map_h + footer_h).ceil();
    let mut pixmap = new_pixmap(canvas_w as u64, canvas_h as u64)?;
    pixmap.fill(PAPER.skia(1.0));
    let view = View {
        px_per_m,
        min_m,
        max_m,
        origin_px: (((canvas_w - map_w) / 2.0).round(), header_h.round()),
    };

    draw_map(&mut pixmap, world, overlay, style, &view, k)?;

    if style.show_title {
        let t = text::measure(&title, &title_style)?;
        let baseline = margin * 0.8 + t.ascent_px;
        text::draw(
            &mut pixmap,
            &title,
            margin,
            baseline,
            Align::Left,
            &title_style,
        )?;
        let s = text::measure(&subtitle, &subtitle_style)?;
        text::draw(
            &mut pixmap,
            &subtitle,
            margin,
            baseline + t.descent_px + 4.0 * k + s.ascent_px,
            Align::Left,
            &subtitle_style,
        )?;
    }

    let mut y = view.origin_px.1 + map_h + 14.0 * k;
    if style.show_scale_bar {
        draw_scale_bar(&mut pixmap, margin, y, px_per_m, content_w, k)?;
        y += scale_bar_h;
    }
    for row in rows {
        let mut x = margin;
        let mid = y + row_h / 2.0;
        for (swatch, label, w) in row {
            draw_swatch(&mut pixmap, swatch, (x + swatch_w / 2.0, mid), swatch_w, k);
            let m = text::measure(&label, &legend_style)?;
            let baseline = mid + (m.ascent_px - m.descent_px) / 2.0 - 1.0;
            text::draw(
                &mut pixmap,
                &label,
                x + swatch_w + 6.0 * k,
                baseline,
                Align::Left,
                &legend_style,
            )?;
            x += w + item_gap;
        }
        y += row_h;
    }
    encode(&pixmap)
}

fn check_overlay(world: &World, overlay: &Overlay) -> Result<(), RenderError> {
    let nodes = world.grid().len();
    let check_pose = |what: String, (node, heading): (u32, u8)| {
        if node as usize >= nodes {
            return Err(RenderError::NodeOutOfRange { what, node, nodes });
        }
        if heading > 3 {
            return Err(RenderError::HeadingOutOfRange { what, heading });
        }
        Ok(())
    };
    for (a, &pose) in overlay.agent_starts.iter().enumerate() {
        check_pose(format!("start of agent {a}"), pose)?;
    }
    for (a, path) in overlay.trajectories.iter().enumerate() {
        for (i, &pose) in path.iter().enumerate() {
            check_pose(format!("trajectory of agent {a}, step {i}"), pose)?;
        }
    }
    let objects = world.scene().file().objects.len();
    if let Some(&object) = overlay.targets.iter().find(|&&t| t >= objects) {
        return Err(RenderError::ObjectOutOfRange { object, objects });
    }
    Ok(())
}

fn default_title(world: &World) -> String {
    let name = world.scene().name();
    let mut chars = name.chars();
    match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => "Scene".to_string(),
    }
}

fn default_subtitle(world: &World) -> String {
    let file = world.scene().file();
    let grid = world.grid();
    let components = grid.component_sizes().len();
    let targets: Vec<String> = file
        .targets
        .iter()
        .map(|c| c.name().replace('_', " "))
        .collect();
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for room in &file.rooms {
        for k in 0..2 {
            lo[k] = lo[k].min(room.min_m[k]);
            hi[k] = hi[k].max(room.max_m[k]);
        }
    }
    format!(
        "{} room{} · {:.0} × {:.0} m · {} navigable nodes in {} component{} · targets: {}",
        file.rooms.len(),
        if file.rooms.len() == 1 { "" } else { "s" },
        hi[0] - lo[0],
        hi[1] - lo[1],
        grid.len(),
        components,
        if components == 1 { "" } else { "s" },
        if targets.is_empty() {
            "none".to_string()
        } else {
            targets.join(", ")
        }
    )
}

fn draw_map(
    pixmap: &mut Pixmap,
    world: &World,
    overlay: &Overlay,
    style: &Style,
    view: &View,
    k: f32,
) -> Result<(), RenderError> {
    let file = world.scene().file();
    let grid = world.grid();
    let s = view.px_per_m;

    // Backdrop of the map area, then room floors.
    let (w, h) = view.size_px();
    if let Some(path) = paint::rect(view.origin_px, (view.origin_px.0 + w, view.origin_px.1 + h)) {
        paint::fill(pixmap, &path, colour::OUTSIDE, 1.0);
    }
    for room in &file.rooms {
        let a = view.px([room.min_m[0], room.max_m[1]]);
        let b = view.px([room.max_m[0], room.min_m[1]]);
        if let Some(path) = paint::rect(a, b) {
            paint::fill(pixmap, &path, colour::room_floor(room.kind), 1.0);
        }
    }

    if style.show_edges {
        let width = (0.03 * s).clamp(0.9, 2.0);
        for node in 0..grid.len() as u32 {
            for heading in [0u8, 1] {
                if let Some(next) = grid.neighbour(node, heading) {
                    let a = view.px(grid.position_m(node));
                    let b = view.px(grid.position_m(next));
                    paint::line(pixmap, a, b, colour::EDGE, 0.75, width);
                }
            }
        }
    }

    // Walls: solid pieces as filled boxes, at least 5 px thick, door gaps left open.
    for wall in &file.walls {
        let (dx, dy) = (wall.to_m[0] - wall.from_m[0], wall.to_m[1] - wall.from_m[1]);
        let length = (dx * dx + dy * dy).sqrt();
        if length <= 0.0 {
            continue;
        }
        let (ux, uy) = (dx / length, dy / length);
        let half = (wall.thickness_m * s).max(5.0 * k.sqrt()) / 2.0 / s;
        let (nx, ny) = (-uy * half, ux * half);
        for [a, b] in wall_solid_intervals(length, half, &wall.doors) {
            let at = |t: f32, sign: f32| {
                view.px([
                    wall.from_m[0] + ux * t + sign * nx,
                    wall.from_m[1] + uy * t + sign * ny,
                ])
            };
            if let Some(path) = paint::polygon(&[at(a, -1.0), at(b, -1.0), at(b, 1.0), at(a, 1.0)])
            {
                paint::fill(pixmap, &path, WALL, 1.0);
            }
        }
    }

    // Objects, lowest top first; thin ones (pictures) widened to stay visible.
    let mut order: Vec<usize> = (0..file.objects.len()).collect();
    order.sort_by(|&a, &b| {
        let top = |i: usize| file.objects[i].center_m[2] + file.objects[i].size_m[2] / 2.0;
        top(a).total_cmp(&top(b))
    });
    let min_half_m = 2.2 / s;
    let outline_px = (0.02 * s).clamp(1.0, 1.6);
    for &i in &order {
        let object = &file.objects[i];
        let mut footprint = Footprint::of(object);
        footprint.half_m = footprint.half_m.map(|h| h.max(min_half_m));
        let corners: Vec<Px> = footprint.corners().iter().map(|&c| view.px(c)).collect();
        if let Some(path) = paint::polygon(&corners) {
            let fill = Rgb::from_array(object.category.colour());
            paint::fill(pixmap, &path, fill, 1.0);
            paint::stroke(pixmap, &path, fill.darken(0.45), 1.0, outline_px);
        }
    }

    let node_radius = (0.055 * s).clamp(1.6, 4.0);
    if style.show_nodes {
        for node in 0..grid.len() as u32 {
            // Nodes outside the largest component: red and a little larger, to stand out.
            let (colour, radius) = if grid.component(node) == 0 {
                (colour::NODE, node_radius)
            } else {
                (colour::NODE_ISOLATED, node_radius * 1.35)
            };
            if let Some(path) = paint::circle(view.px(grid.position_m(node)), radius) {
                paint::fill(pixmap, &path, colour, 1.0);
            }
        }
    }

    // Targets: thick outline, goal nodes ringed, a star on top.
    for &t in &overlay.targets {
        let object = &file.objects[t];
        let mut footprint = Footprint::of(object);
        let grow_m = 3.0 * k / s;
        footprint.half_m = footprint.half_m.map(|h| h.max(min_half_m) + grow_m);
        let corners: Vec<Px> = footprint.corners().iter().map(|&c| view.px(c)).collect();
        if let Some(path) = paint::polygon(&corners) {
            paint::stroke(pixmap, &path, colour::TARGET, 1.0, 2.5 * k);
        }
        if let Some(target) = world.target_object(t) {
            let ring = (0.24 * s).max(6.0 * k);
            for &node in &target.goal_nodes {
                if let Some(path) = paint::circle(view.px(grid.position_m(node)), ring) {
                    paint::stroke(pixmap, &path, colour::TARGET, 0.85, 1.8 * k);
                }
            }
        }
    }
    for &t in &overlay.targets {
        let object = &file.objects[t];
        let center = view.px([object.center_m[0], object.center_m[1]]);
        let radius = (0.2 * s).clamp(9.0 * k, 16.0 * k);
        if let Some(path) = paint::star(center, radius) {
            paint::stroke(pixmap, &path, WHITE, 1.0, 3.0 * k);
            paint::fill(pixmap, &path, colour::TARGET, 1.0);
        }
    }

    // Trajectories: each agent offset a little so that shared stretches stay visible.
    let agents = overlay.trajectories.len();
    for (a, path) in overlay.trajectories.iter().enumerate() {
        let offset_m = (a as f32 - (agents as f32 - 1.0) / 2.0) * (0.1_f32).max(3.5 * k / s);
        let mut points: Vec<Px> = Vec::with_capacity(path.len());
        let mut last_node = None;
        for &(node, _) in path {
            if last_node != Some(node) {
                let p = grid.position_m(node);
                points.push(view.px([p[0] + offset_m, p[1] + offset_m]));
                last_node = Some(node);
            }
        }
        let base = colour::agent(a);
        let width = (0.08 * s).clamp(2.5 * k, 5.0 * k);
        let segments = points.len().saturating_sub(1);
        for i in 0..segments {
            let t = (i + 1) as f32 / segments as f32;
            let c = base.lighten(0.6 * (1.0 - t));
            paint::line(pixmap, points[i], points[i + 1], c, 1.0, width);
        }
        if let Some(&end) = points.last() {
            let r = (0.13 * s).clamp(5.0 * k, 9.0 * k);
            if let Some(marker) = paint::circle(end, r) {
                paint::stroke(pixmap, &marker, WHITE, 1.0, 2.5 * k);
                paint::fill(pixmap, &marker, base, 1.0);
            }
            if let Some(&(_, heading)) = path.last()
                && let Some(arrow) = paint::arrow(end, heading_rad(heading), r * 1.3)
            {
                paint::fill(pixmap, &arrow, WHITE, 1.0);
            }
        }
    }

    for (a, &(node, heading)) in overlay.agent_starts.iter().enumerate() {
        let p = view.px(grid.position_m(node));
        let length = (0.6 * s).clamp(20.0 * k, 44.0 * k);
        if let Some(arrow) = paint::arrow(p, heading_rad(heading), length) {
            paint::stroke(pixmap, &arrow, WHITE, 1.0, 3.0 * k);
            paint::fill(pixmap, &arrow, colour::agent(a), 1.0);
        }
    }

    if style.show_room_names {
        draw_room_names(pixmap, world, view, k, min_half_m, node_radius)?;
    }
    if style.show_node_labels {
        draw_node_labels(pixmap, world, view, node_radius)?;
    }
    Ok(())
}

/// Every node's index, small, up and right of its dot, with a white halo.
fn draw_node_labels(
    pixmap: &mut Pixmap,
    world: &World,
    view: &View,
    node_radius: f32,
) -> Result<(), RenderError> {
    let grid = world.grid();
    let size = (view.px_per_m * 0.24).clamp(8.0, 12.0);
    let style = TextStyle::new(size, Weight::Regular, INK).with_halo(WHITE, 1.5);
    for node in 0..grid.len() as u32 {
        let (x, y) = view.px(grid.position_m(node));
        text::draw(
            pixmap,
            &node.to_string(),
            x + node_radius + 1.0,
            y - node_radius - 1.0,
            Align::Left,
            &style,
        )?;
    }
    Ok(())
}

/// Room names, each where it covers no object (see [`labels`]), on two lines or smaller when
/// the room is narrow.
fn draw_room_names(
    pixmap: &mut Pixmap,
    world: &World,
    view: &View,
    k: f32,
    min_half_m: f32,
    node_radius_px: f32,
) -> Result<(), RenderError> {
    let file = world.scene().file();
    let grid = world.grid();
    let s = view.px_per_m;
    let base = TextStyle::new(12.5 * k, Weight::Regular, INK_SOFT).with_halo(WHITE, 2.0 * k);
    let obstacles: Vec<Footprint> = file
        .objects
        .iter()
        .map(|o| {
            let mut f = Footprint::of(o);
            f.half_m = f.half_m.map(|h| h.max(min_half_m));
            f
        })
        .collect();
    let nodes: Vec<[f32; 2]> = (0..grid.len() as u32).map(|n| grid.position_m(n)).collect();
    for room in &file.rooms {
        let room_w_px = (room.max_m[0] - room.min_m[0] - 0.3) * s;
        let label = labels::fit(&room.name, room_w_px, &base)?;
        let half_m = [
            (label.width_px / 2.0 + 2.0 * k) / s,
            (label.height_px / 2.0 + 1.0 * k) / s,
        ];
        let at = labels::place(room, half_m, &obstacles, &nodes, node_radius_px / s);
        let c = view.px(at);
        let top = c.1 - label.height_px / 2.0;
        for (i, line) in label.lines.iter().enumerate() {
            let baseline = top + label.line_h_px * i as f32 + label.ascent_px;
            text::draw(pixmap, line, c.0, baseline, Align::Centre, &label.style)?;
        }
    }
    Ok(())
}

fn heading_rad(heading: u8) -> f32 {
    (heading & 3) as f32 * std::f32::consts::FRAC_PI_2
}

/// A 1 m / 5 m scale bar (alternating 1 m segments), shorter when the map is narrow.
fn draw_scale_bar(
    pixmap: &mut Pixmap,
    x: f32,
    y: f32,
    px_per_m: f32,
    content_w: f32,
    k: f32,
) -> Result<(), RenderError> {
    let length_m = [5u32, 2, 1]
        .into_iter()
        .find(|&l| l as f32 * px_per_m <= 0.6 * content_w)
        .unwrap_or(1);
    let bar_h = 6.0 * k;
    let label = TextStyle::new(11.5 * k, Weight::Regular, INK);
    for m in 0..length_m {
        let a = (x + m as f32 * px_per_m, y);
        let b = (x + (m + 1) as f32 * px_per_m, y + bar_h);
        if let Some(path) = paint::rect(a, b) {
            paint::fill(pixmap, &path, if m % 2 == 0 { INK } else { WHITE }, 1.0);
        }
    }
    if let Some(path) = paint::rect((x, y), (x + length_m as f32 * px_per_m, y + bar_h)) {
        paint::stroke(pixmap, &path, INK, 1.0, 1.0);
    }
    let baseline = y + bar_h + 14.0 * k;
    text::draw(pixmap, "0", x, baseline, Align::Centre, &label)?;
    if length_m > 1 {
        text::draw(pixmap, "1", x + px_per_m, baseline, Align::Centre, &label)?;
    }
    // Centre the number on the end tick, with the unit after it.
    let end = format!("{length_m} m");
    let end_x = x + length_m as f32 * px_per_m;
    let number_w = text::measure(&length_m.to_string(), &label)?.width_px;
    text::draw(
        pixmap,
        &end,
        end_x - number_w / 2.0,
        baseline,
        Align::Left,
        &label,
    )?;
    Ok(())
}

fn draw_swatch(pixmap: &mut Pixmap, swatch: Swatch, center: Px, size: f32, k: f32) {
    let (cx, cy) = center;
    match swatch {
        Swatch::Box(fill) => {
            let (hw, hh) = (size / 2.0, size * 0.33);
            if let Some(path) = paint::rect((cx - hw, cy - hh), (cx + hw, cy + hh)) {
                paint::fill(pixmap, &path, fill, 1.0);
                paint::stroke(pixmap, &path, fill.darken(0.45), 1.0, 1.2 * k);
            }
        }
        Swatch::Dot(fill) => {
            if let Some(path) = paint::circle(center, 3.5 * k) {
                paint::fill(pixmap, &path, fill, 1.0);
            }
        }
        Swatch::Arrow(fill) => {
            if let Some(path) = paint::arrow(center, 0.0, size) {
                paint::stroke(pixmap, &path, WHITE, 1.0, 2.0 * k);
                paint::fill(pixmap, &path, fill, 1.0);
            }
        }
        Swatch::Star => {
            if let Some(path) = paint::star(center, size * 0.5) {
                paint::fill(pixmap, &path, colour::TARGET, 1.0);
            }
        }
        Swatch::Ring => {
            if let Some(path) = paint::circle(center, size * 0.33) {
                paint::stroke(pixmap, &path, colour::TARGET, 0.85, 1.8 * k);
            }
        }
        Swatch::Path(base) => {
            let (x0, x1) = (cx - size / 2.0, cx + size / 2.0);
            let n = 4;
            for i in 0..n {
                let t = (i + 1) as f32 / n as f32;
                let xa = x0 + (x1 - x0) * i as f32 / n as f32;
                let xb = x0 + (x1 - x0) * t;
                let c = base.lighten(0.6 * (1.0 - t));
                paint::line(pixmap, (xa, cy), (xb, cy), c, 1.0, 3.0 * k);
            }
        }
        Swatch::End(base) => {
            let r = 6.0 * k;
            if let Some(marker) = paint::circle(center, r) {
                paint::stroke(pixmap, &marker, WHITE, 1.0, 2.0 * k);
                paint::fill(pixmap, &marker, base, 1.0);
            }
            if let Some(arrow) = paint::arrow(center, 0.0, r * 1.3) {
                paint::fill(pixmap, &arrow, WHITE, 1.0);
            }
        }
    }
}
