//! Drawing primitives on a tiny-skia pixmap in pixel coordinates: filled and stroked
//! polygons, circles, lines, arrows and stars, all anti-aliased.

use tiny_skia::{
    FillRule, LineCap, LineJoin, Paint, Path, PathBuilder, Pixmap, Stroke, StrokeDash, Transform,
};

use super::colour::Rgb;

/// A point in pixels (x right, y down).
pub type Px = (f32, f32);

fn paint(colour: Rgb, alpha: f32) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color(colour.skia(alpha));
    paint.anti_alias = true;
    paint
}

/// A closed polygon path, if it has at least three points.
pub fn polygon(points: &[Px]) -> Option<Path> {
    let (first, rest) = points.split_first()?;
    let mut pb = PathBuilder::new();
    pb.move_to(first.0, first.1);
    for p in rest {
        pb.line_to(p.0, p.1);
    }
    pb.close();
    pb.finish()
}

/// An open polyline path.
pub fn polyline(points: &[Px]) -> Option<Path> {
    let (first, rest) = points.split_first()?;
    let mut pb = PathBuilder::new();
    pb.move_to(first.0, first.1);
    for p in rest {
        pb.line_to(p.0, p.1);
    }
    pb.finish()
}

pub fn fill(pixmap: &mut Pixmap, path: &Path, colour: Rgb, alpha: f32) {
    pixmap.fill_path(
        path,
        &paint(colour, alpha),
        FillRule::Winding,
        Transform::identity(),
        None,
    );
}

pub fn stroke(pixmap: &mut Pixmap, path: &Path, colour: Rgb, alpha: f32, width_px: f32) {
    stroke_with(pixmap, path, colour, alpha, width_px, None);
}

/// Strokes with round joins and caps, optionally dashed (`[on, off]` pixels).
pub fn stroke_with(
    pixmap: &mut Pixmap,
    path: &Path,
    colour: Rgb,
    alpha: f32,
    width_px: f32,
    dash_px: Option<[f32; 2]>,
) {
    let stroke = Stroke {
        width: width_px,
        line_cap: LineCap::Round,
        line_join: LineJoin::Round,
        dash: dash_px.and_then(|d| StrokeDash::new(d.to_vec(), 0.0)),
        ..Stroke::default()
    };
    pixmap.stroke_path(
        path,
        &paint(colour, alpha),
        &stroke,
        Transform::identity(),
        None,
    );
}

pub fn circle(center: Px, radius_px: f32) -> Option<Path> {
    PathBuilder::from_circle(center.0, center.1, radius_px.max(0.1))
}

pub fn line(pixmap: &mut Pixmap, a: Px, b: Px, colour: Rgb, alpha: f32, width_px: f32) {
    if let Some(path) = polyline(&[a, b]) {
        stroke(pixmap, &path, colour, alpha, width_px);
    }
}

/// Axis-aligned rectangle from its corners.
pub fn rect(min: Px, max: Px) -> Option<Path> {
    polygon(&[min, (max.0, min.1), max, (min.0, max.1)])
}

/// An arrow head ("chevron" with a notch) of length `length_px` centred on `center`, pointing
/// along `angle_rad` (counter-clockwise on screen, i.e. already flipped to y-down).
pub fn arrow(center: Px, angle_rad: f32, length_px: f32) -> Option<Path> {
    let shape = [(0.55, 0.0), (-0.45, 0.42), (-0.22, 0.0), (-0.45, -0.42)];
    polygon(&rotated(center, angle_rad, length_px, &shape))
}

/// A five-pointed star of outer radius `radius_px`, one point up.
pub fn star(center: Px, radius_px: f32) -> Option<Path> {
    let points: Vec<Px> = (0..10)
        .map(|i| {
            let r = if i % 2 == 0 {
                radius_px
            } else {
                radius_px * 0.45
            };
            let a = -std::f32::consts::FRAC_PI_2 + i as f32 * std::f32::consts::PI / 5.0;
            (center.0 + r * a.cos(), center.1 + r * a.sin())
        })
        .collect();
    polygon(&points)
}

/// `shape` (unit coordinates, x forward, y left) scaled, rotated to screen angle `angle_rad`
/// (counter-clockwise as seen on screen) and moved to `center`.
fn rotated(center: Px, angle_rad: f32, scale: f32, shape: &[(f32, f32)]) -> Vec<Px> {
    let (s, c) = angle_rad.sin_cos();
    shape
        .iter()
        .map(|&(x, y)| {
            // Rotate in the scene's y-up frame, then flip y for the screen.
            let (x, y) = (x * scale, y * scale);
            (center.0 + c * x - s * y, center.1 - (s * x + c * y))
        })
        .collect()
}
