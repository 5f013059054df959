//! Text: DejaVu Sans (embedded by the `dejavu` crate) rasterised with `ab_glyph` and blended
//! into a tiny-skia pixmap, with an optional halo that keeps labels readable over drawings.

use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, Glyph, PxScale, ScaleFont, point};
use tiny_skia::Pixmap;

use super::RenderError;
use super::colour::Rgb;

/// Regular or bold DejaVu Sans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Weight {
    Regular,
    Bold,
}

/// Horizontal alignment of a line of text at its anchor point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    Left,
    Centre,
    Right,
}

/// How a line of text looks.
#[derive(Clone, Copy, Debug)]
pub struct TextStyle {
    /// Em size, pixels.
    pub size_px: f32,
    pub weight: Weight,
    pub colour: Rgb,
    /// A soft outline of this colour and radius (pixels) drawn under the glyphs.
    pub halo: Option<(Rgb, f32)>,
}

impl TextStyle {
    pub fn new(size_px: f32, weight: Weight, colour: Rgb) -> TextStyle {
        TextStyle {
            size_px,
            weight,
            colour,
            halo: None,
        }
    }

    pub fn with_halo(self, colour: Rgb, radius_px: f32) -> TextStyle {
        TextStyle {
            halo: Some((colour, radius_px)),
            ..self
        }
    }
}

struct Fonts {
    regular: FontRef<'static>,
    bold: FontRef<'static>,
}

fn fonts() -> Result<&'static Fonts, RenderError> {
    static FONTS: OnceLock<Option<Fonts>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            Some(Fonts {
                regular: FontRef::try_from_slice(dejavu::sans::regular()).ok()?,
                bold: FontRef::try_from_slice(dejavu::sans::bold()).ok()?,
            })
        })
        .as_ref()
        .ok_or(RenderError::Font)
}

fn font(weight: Weight) -> Result<&'static FontRef<'static>, RenderError> {
    let fonts = fonts()?;
    Ok(match weight {
        Weight::Regular => &fonts.regular,
        Weight::Bold => &fonts.bold,
    })
}

/// ab_glyph scales by the font's ascent − descent; convert an em size to that.
fn px_scale(font: &FontRef<'_>, size_px: f32) -> PxScale {
    let em = font.units_per_em().unwrap_or(2048.0);
    PxScale::from(size_px * font.height_unscaled() / em)
}

/// Extent of a laid-out line, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    pub width_px: f32,
    /// Above the baseline (positive).
    pub ascent_px: f32,
    /// Below the baseline (positive).
    pub descent_px: f32,
}

fn layout(text: &str, style: &TextStyle) -> Result<(Vec<Glyph>, Metrics), RenderError> {
    let font = font(style.weight)?;
    let scaled = font.as_scaled(px_scale(font, style.size_px));
    let mut glyphs = Vec::with_capacity(text.len());
    let mut x = 0.0;
    let mut previous = None;
    for c in text.chars() {
        let mut glyph = scaled.scaled_glyph(c);
        if let Some(p) = previous {
            x += scaled.kern(p, glyph.id);
        }
        glyph.position = point(x, 0.0);
        x += scaled.h_advance(glyph.id);
        previous = Some(glyph.id);
        glyphs.push(glyph);
    }
    let metrics = Metrics {
        width_px: x,
        ascent_px: scaled.ascent(),
        descent_px: -scaled.descent(),
    };
    Ok((glyphs, metrics))
}

/// Size of a line of text.
pub fn measure(text: &str, style: &TextStyle) -> Result<Metrics, RenderError> {
    Ok(layout(text, style)?.1)
}

/// Draws one line with its baseline at `baseline_px`, aligned at `x_px`. Returns its metrics.
pub fn draw(
    pixmap: &mut Pixmap,
    text: &str,
    x_px: f32,
    baseline_px: f32,
    align: Align,
    style: &TextStyle,
) -> Result<Metrics, RenderError> {
    let (glyphs, metrics) = layout(text, style)?;
    let font = font(style.weight)?;
    let left = match align {
        Align::Left => x_px,
        Align::Centre => x_px - metrics.width_px / 2.0,
        Align::Right => x_px - metrics.width_px,
    };
    // Snap the pen to whole pixels so that stems stay crisp.
    let (left, baseline) = (left.round(), baseline_px.round());
    let halo_r = style.halo.map_or(0.0, |(_, r)| r.max(0.0));
    let pad = halo_r.ceil() as i32 + 1;
    let x0 = left.floor() as i32 - pad;
    let y0 = (baseline - metrics.ascent_px).floor() as i32 - pad;
    let w = (metrics.width_px.ceil() as i32 + 2 * pad + 2).max(1) as usize;
    let h = ((metrics.ascent_px + metrics.descent_px).ceil() as i32 + 2 * pad + 2).max(1) as usize;
    let mut coverage = vec![0.0f32; w * h];
    for mut glyph in glyphs {
        glyph.position = point(glyph.position.x + left, baseline);
        let Some(outlined) = font.outline_glyph(glyph) else {
            continue; // whitespace
        };
        let bounds = outlined.px_bounds();
        let (gx, gy) = (bounds.min.x as i32 - x0, bounds.min.y as i32 - y0);
        outlined.draw(|x, y, c| {
            let (px, py) = (gx + x as i32, gy + y as i32);
            if px >= 0 && py >= 0 && (px as usize) < w && (py as usize) < h {
                let cell = &mut coverage[py as usize * w + px as usize];
                *cell = (*cell + c).min(1.0);
            }
        });
    }
    if let Some((halo_colour, radius)) = style.halo {
        let halo = dilate(&coverage, w, h, radius);
        blend_mask(pixmap, &halo, w, h, x0, y0, halo_colour, 0.85);
    }
    blend_mask(pixmap, &coverage, w, h, x0, y0, style.colour, 1.0);
    Ok(metrics)
}

/// Soft disc dilation of a coverage mask.
fn dilate(mask: &[f32], w: usize, h: usize, radius_px: f32) -> Vec<f32> {
    let r = radius_px.ceil() as i32;
    let mut out = vec![0.0f32; w * h];
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let mut best = 0.0f32;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (sx, sy) = (x + dx, y + dy);
                    if sx < 0 || sy < 0 || sx >= w as i32 || sy >= h as i32 {
                        continue;
                    }
                    let d = ((dx * dx + dy * dy) as f32).sqrt();
                    let falloff = (radius_px + 0.5 - d).clamp(0.0, 1.0);
                    best = best.max(mask[sy as usize * w + sx as usize] * falloff);
                }
            }
            out[y as usize * w + x as usize] = best;
        }
    }
    out
}

/// Blends a solid colour through a coverage mask placed at (`x0`, `y0`).
#[allow(clippy::too_many_arguments)]
fn blend_mask(
    pixmap: &mut Pixmap,
    mask: &[f32],
    w: usize,
    h: usize,
    x0: i32,
    y0: i32,
    colour: Rgb,
    opacity: f32,
) {
    let (pw, ph) = (pixmap.width() as i32, pixmap.height() as i32);
    let data = pixmap.data_mut();
    let src = [colour.0 as f32, colour.1 as f32, colour.2 as f32, 255.0];
    for y in 0..h as i32 {
        let py = y0 + y;
        if py < 0 || py >= ph {
            continue;
        }
        for x in 0..w as i32 {
            let px = x0 + x;
            if px < 0 || px >= pw {
                continue;
            }
            let a = mask[y as usize * w + x as usize] * opacity;
            if a <= 0.0 {
                continue;
            }
            let i = (py as usize * pw as usize + px as usize) * 4;
            for k in 0..4 {
                let d = data[i + k] as f32;
                data[i + k] = (src[k] * a + d * (1.0 - a)).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_measured_and_inked() {
        let style = TextStyle::new(20.0, Weight::Regular, Rgb(0, 0, 0));
        let m = measure("Ranch", &style).expect("font loads");
        assert!(m.width_px > 40.0 && m.width_px < 80.0, "{m:?}");
        assert!(m.ascent_px > 14.0 && m.ascent_px < 22.0, "{m:?}");
        let mut pixmap = Pixmap::new(100, 40).expect("pixmap");
        pixmap.fill(tiny_skia::Color::WHITE);
        draw(&mut pixmap, "Ranch", 5.0, 28.0, Align::Left, &style).expect("draws");
        let dark = pixmap.pixels().iter().filter(|p| p.red() < 100).count();
        assert!(dark > 50, "only {dark} inked pixels");
    }
}
