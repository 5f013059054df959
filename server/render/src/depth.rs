//! Depth maps: normalised depth (0 at the camera, 1 at the sensor's maximum range) shaded with
//! viridis reversed, so that near is bright yellow and far is dark blue-purple, optionally
//! with a colour bar labelled in metres.

use tiny_skia::{Paint, PathBuilder, Rect, Stroke, Transform};

use super::colour::{ColourMap, INK, PAPER, Rgb};
use super::field::{check_shape, check_unit, paint_cells};
use super::text::{self, Align, TextStyle, Weight};
use super::{RenderError, encode, new_pixmap};

/// The colour of a normalised depth: near (0) bright, far (1) dark.
pub fn depth_colour(depth: f32) -> Rgb {
    ColourMap::Viridis.at(1.0 - depth)
}

/// A square depth map (`resolution × resolution` values in 0..=1, row-major, row 0 at the
/// top) as a PNG, each pixel a `scale_px` × `scale_px` block.
pub fn depth_image(
    depth: &[f32],
    resolution: usize,
    scale_px: u32,
) -> Result<Vec<u8>, RenderError> {
    check_depth(depth, resolution, scale_px)?;
    let s = scale_px as usize;
    let side = (resolution * s) as u64;
    let mut pixmap = new_pixmap(side, side)?;
    paint_cells(&mut pixmap, (0, 0), (resolution, resolution), s, |r, c| {
        depth_colour(depth[r * resolution + c])
    });
    encode(&pixmap)
}

/// [`depth_image`] with a white margin and a vertical colour bar on the right, labelled in
/// metres from 0 (bottom) to `max_depth_m` (top; the depth that 1.0 stands for).
pub fn depth_image_with_colour_bar(
    depth: &[f32],
    resolution: usize,
    scale_px: u32,
    max_depth_m: f32,
) -> Result<Vec<u8>, RenderError> {
    depth_image_titled(depth, resolution, scale_px, max_depth_m, &[])
}

/// [`depth_image_with_colour_bar`] under a title of `title` lines (the first bold), e.g. the
/// scene, node, heading and field of view the camera looked from; the picture widens to fit.
pub fn depth_image_titled(
    depth: &[f32],
    resolution: usize,
    scale_px: u32,
    max_depth_m: f32,
    title: &[&str],
) -> Result<Vec<u8>, RenderError> {
    check_depth(depth, resolution, scale_px)?;
    if !(max_depth_m.is_finite() && max_depth_m > 0.0) {
        return Err(RenderError::InvalidParameter {
            what: "max_depth_m",
            problem: format!("{max_depth_m} is not a positive finite depth"),
        });
    }
    let s = scale_px as usize;
    let side = resolution * s;
    let label = TextStyle::new(12.0, Weight::Regular, INK);
    let caption = TextStyle::new(12.0, Weight::Bold, INK);
    let pad = 10.0;
    let caption_h = 20.0;
    let bar_w = 14.0;
    let bar_gap = 12.0;
    let (step, ticks) = nice_ticks(max_depth_m);
    let decimals = if step < 1.0 { 1 } else { 0 };
    let tick_text = |v: f32| format!("{v:.decimals$}");
    let mut label_w: f32 = 0.0;
    for &v in &ticks {
        label_w = label_w.max(text::measure(&tick_text(v), &label)?.width_px);
    }
    let caption_w = text::measure("depth (m)", &caption)?.width_px;
    let img_h = (side as f32).max(120.0);
    let bar_x = pad + side as f32 + bar_gap;
    let title_bold = TextStyle::new(14.0, Weight::Bold, INK);
    let title_line_h = 18.0;
    let mut title_w: f32 = 0.0;
    for (i, line) in title.iter().enumerate() {
        let st = if i == 0 { &title_bold } else { &label };
        title_w = title_w.max(text::measure(line, st)?.width_px);
    }
    let title_h = title_line_h * title.len() as f32 + if title.is_empty() { 0.0 } else { 4.0 };
    let width = (bar_x + (bar_w + 6.0 + label_w).max(caption_w) + pad)
        .max(pad + title_w + pad)
        .ceil();
    let height = (pad + title_h + caption_h + img_h + pad).ceil();
    let mut pixmap = new_pixmap(width as u64, height as u64)?;
    pixmap.fill(PAPER.skia(1.0));
    for (i, line) in title.iter().enumerate() {
        let st = if i == 0 { &title_bold } else { &label };
        text::draw(
            &mut pixmap,
            line,
            pad,
            pad + title_line_h * (i as f32 + 1.0) - 4.0,
            Align::Left,
            st,
        )?;
    }
    let img_y = (pad + title_h + caption_h).round();
    paint_cells(
        &mut pixmap,
        (pad as usize, img_y as usize),
        (resolution, resolution),
        s,
        |r, c| depth_colour(depth[r * resolution + c]),
    );

    // The bar: one row per pixel, 0 m at the bottom.
    let (bar_top, bar_bottom) = (img_y + 6.0, img_y + img_h - 6.0);
    let bar_h = bar_bottom - bar_top;
    let rows = bar_h.round().max(1.0) as usize;
    let value_at_row = |r: usize| 1.0 - r as f32 / (rows - 1).max(1) as f32;
    paint_cells(
        &mut pixmap,
        (bar_x as usize, bar_top as usize),
        (rows, bar_w as usize),
        1,
        |r, _| depth_colour(value_at_row(r)),
    );
    let mut paint = Paint::default();
    paint.set_color(INK.skia(1.0));
    paint.anti_alias = true;
    let outline = Stroke {
        width: 1.0,
        ..Stroke::default()
    };
    if let Some(rect) = Rect::from_xywh(
        bar_x.floor() + 0.5,
        bar_top.floor() + 0.5,
        bar_w - 1.0,
        rows as f32 - 1.0,
    ) {
        let path = PathBuilder::from_rect(rect);
        pixmap.stroke_path(&path, &paint, &outline, Transform::identity(), None);
    }
    let bar_y0 = bar_top.floor() + 0.5;
    let span = rows as f32 - 1.0;
    for &v in &ticks {
        let y = bar_y0 + span * (1.0 - v / max_depth_m);
        let mut pb = PathBuilder::new();
        pb.move_to(bar_x + bar_w - 1.0, y);
        pb.line_to(bar_x + bar_w + 3.0, y);
        if let Some(path) = pb.finish() {
            pixmap.stroke_path(&path, &paint, &outline, Transform::identity(), None);
        }
        text::draw(
            &mut pixmap,
            &tick_text(v),
            bar_x + bar_w + 6.0,
            y + 4.0,
            Align::Left,
            &label,
        )?;
    }
    text::draw(
        &mut pixmap,
        "depth (m)",
        bar_x,
        pad + title_h + 12.0,
        Align::Left,
        &caption,
    )?;
    encode(&pixmap)
}

fn check_depth(depth: &[f32], resolution: usize, scale_px: u32) -> Result<(), RenderError> {
    check_shape("depth", depth, &[resolution, resolution], scale_px)?;
    check_unit("depth", depth)
}

/// A round tick step for 0..=`max` and the ticks (at most six).
fn nice_ticks(max: f32) -> (f32, Vec<f32>) {
    let raw = max / 5.0;
    let magnitude = 10f32.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * magnitude);
    let count = (max / step + 1e-4).floor() as usize;
    (step, (0..=count).map(|i| i as f32 * step).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        assert_eq!(nice_ticks(10.0).1, vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(nice_ticks(3.0).0, 1.0);
        assert_eq!(nice_ticks(1.0).0, 0.2);
    }

    #[test]
    fn near_is_brighter_than_far() {
        assert!(depth_colour(0.0).luma() > depth_colour(1.0).luma() + 0.5);
    }
}
