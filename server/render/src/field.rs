//! Images of 2-D arrays (sensor observations): gray images, heat maps and spectrograms, each
//! cell a `scale_px` × `scale_px` block.

use tiny_skia::Pixmap;

use super::colour::{ColourMap, PAPER, Rgb};
use super::{RenderError, check_finite, encode, new_pixmap};

/// Checks a `rows × cols` (× `channels`) buffer of finite values and a cell scale.
pub(super) fn check_shape(
    what: &'static str,
    values: &[f32],
    dims: &[usize],
    scale_px: u32,
) -> Result<(), RenderError> {
    check_dims(what, values.len(), dims, scale_px)?;
    check_finite(what, values)
}

/// Checks that a buffer of `len` values has shape `dims`, and a cell scale.
fn check_dims(
    what: &'static str,
    len: usize,
    dims: &[usize],
    scale_px: u32,
) -> Result<(), RenderError> {
    if dims.contains(&0) {
        return Err(RenderError::InvalidParameter {
            what: "shape",
            problem: format!("{what} shape {dims:?} has a zero dimension"),
        });
    }
    if scale_px == 0 {
        return Err(RenderError::InvalidParameter {
            what: "scale_px",
            problem: "must be at least 1".to_string(),
        });
    }
    let expected = dims
        .iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or(RenderError::InvalidParameter {
            what: "shape",
            problem: format!("{what} shape {dims:?} overflows"),
        })?;
    if len != expected {
        return Err(RenderError::BufferLength {
            what,
            expected,
            actual: len,
        });
    }
    Ok(())
}

/// Checks that every value lies in 0..=1.
pub(super) fn check_unit(what: &'static str, values: &[f32]) -> Result<(), RenderError> {
    match values.iter().position(|v| !(0.0..=1.0).contains(v)) {
        Some(index) => Err(RenderError::OutOfRange {
            what,
            index,
            value: values[index],
            range: "[0, 1]",
        }),
        None => Ok(()),
    }
}

/// Fills `rows × cols` blocks of `scale_px` with opaque colours, top-left at (`x0`, `y0`).
pub(super) fn paint_cells(
    pixmap: &mut Pixmap,
    (x0, y0): (usize, usize),
    (rows, cols): (usize, usize),
    scale_px: usize,
    colour_of: impl Fn(usize, usize) -> Rgb,
) {
    let width = pixmap.width() as usize;
    let height = pixmap.height() as usize;
    let data = pixmap.data_mut();
    for r in 0..rows {
        for c in 0..cols {
            let Rgb(red, green, blue) = colour_of(r, c);
            for y in y0 + r * scale_px..(y0 + (r + 1) * scale_px).min(height) {
                for x in x0 + c * scale_px..(x0 + (c + 1) * scale_px).min(width) {
                    let i = (y * width + x) * 4;
                    data[i..i + 4].copy_from_slice(&[red, green, blue, 255]);
                }
            }
        }
    }
}

/// A gray image of values in 0..=1 (0 black, 1 white), row-major with row 0 at the top.
pub fn gray_image(
    values: &[f32],
    rows: usize,
    cols: usize,
    scale_px: u32,
) -> Result<Vec<u8>, RenderError> {
    check_shape("gray image", values, &[rows, cols], scale_px)?;
    check_unit("gray image", values)?;
    let s = scale_px as usize;
    let mut pixmap = new_pixmap((cols * s) as u64, (rows * s) as u64)?;
    paint_cells(&mut pixmap, (0, 0), (rows, cols), s, |r, c| {
        ColourMap::Gray.at(values[r * cols + c])
    });
    encode(&pixmap)
}

/// A colour image (`rows × cols × 3` sRGB bytes, row-major, row 0 at the top), e.g. the
/// flat-shaded `rgb` sensor, each pixel a `scale_px` × `scale_px` block.
pub fn rgb_image(
    rgb: &[u8],
    rows: usize,
    cols: usize,
    scale_px: u32,
) -> Result<Vec<u8>, RenderError> {
    check_dims("rgb image", rgb.len(), &[rows, cols, 3], scale_px)?;
    let s = scale_px as usize;
    let mut pixmap = new_pixmap((cols * s) as u64, (rows * s) as u64)?;
    paint_cells(&mut pixmap, (0, 0), (rows, cols), s, |r, c| {
        let i = (r * cols + c) * 3;
        Rgb(rgb[i], rgb[i + 1], rgb[i + 2])
    });
    encode(&pixmap)
}

/// A heat map of arbitrary finite values, row-major with row 0 at the top. `range` maps to the
/// two ends of the colour map (values outside are clamped); `None` uses the values' min..max.
pub fn heatmap(
    values: &[f32],
    rows: usize,
    cols: usize,
    scale_px: u32,
    colour_map: ColourMap,
    range: Option<(f32, f32)>,
) -> Result<Vec<u8>, RenderError> {
    check_shape("heatmap", values, &[rows, cols], scale_px)?;
    let (lo, hi) = value_range(values, range)?;
    let s = scale_px as usize;
    let mut pixmap = new_pixmap((cols * s) as u64, (rows * s) as u64)?;
    paint_cells(&mut pixmap, (0, 0), (rows, cols), s, |r, c| {
        colour_map.at(normalise(values[r * cols + c], lo, hi))
    });
    encode(&pixmap)
}

/// A spectrogram laid out `[channel][row][col]` (e.g. the 2 × 65 × 26 binaural observation:
/// rows are frequency bins, columns time frames): channels side by side, left to right, with
/// a white gap, low frequencies (row 0) at the bottom, shaded with magma over the min..max of
/// all channels together so that the ears compare.
pub fn spectrogram_image(
    values: &[f32],
    channels: usize,
    rows: usize,
    cols: usize,
    scale_px: u32,
) -> Result<Vec<u8>, RenderError> {
    check_shape("spectrogram", values, &[channels, rows, cols], scale_px)?;
    let (lo, hi) = value_range(values, None)?;
    let s = scale_px as usize;
    let gap = (2 * s).max(4);
    let width = channels * cols * s + (channels - 1) * gap;
    let mut pixmap = new_pixmap(width as u64, (rows * s) as u64)?;
    pixmap.fill(PAPER.skia(1.0));
    for ch in 0..channels {
        let plane = &values[ch * rows * cols..(ch + 1) * rows * cols];
        let x0 = ch * (cols * s + gap);
        paint_cells(&mut pixmap, (x0, 0), (rows, cols), s, |r, c| {
            ColourMap::Magma.at(normalise(plane[(rows - 1 - r) * cols + c], lo, hi))
        });
    }
    encode(&pixmap)
}

fn value_range(values: &[f32], range: Option<(f32, f32)>) -> Result<(f32, f32), RenderError> {
    match range {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo < hi => Ok((lo, hi)),
        Some((lo, hi)) => Err(RenderError::InvalidParameter {
            what: "range",
            problem: format!("({lo}, {hi}) is not a finite increasing interval"),
        }),
        None => Ok(values
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })),
    }
}

fn normalise(v: f32, lo: f32, hi: f32) -> f32 {
    if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }
}
