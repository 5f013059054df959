//! A spectrogram as a PNG picture: the two ears side by side, low frequencies at the bottom,
//! each cell a `scale` × `scale` block, shaded from black (0) to white (the largest value).

use std::path::Path;

use crate::error::{AcousticsError, Result, io_error};
use crate::spectrogram::{SPECTROGRAM_LEN, SPECTROGRAM_SHAPE};

/// Writes a spectrogram (layout `[2][65][26]`, see [the spectrogram module](mod@crate::spectrogram)) as a grayscale PNG.
pub fn write_spectrogram_png(
    path: impl AsRef<Path>,
    spectrogram: &[f32],
    scale: usize,
) -> Result<()> {
    let path = path.as_ref();
    if spectrogram.len() != SPECTROGRAM_LEN {
        return Err(AcousticsError::WrongLength {
            what: "spectrogram",
            got: spectrogram.len(),
            expected: SPECTROGRAM_LEN,
        });
    }
    let scale = scale.clamp(1, 64);
    let [channels, fq, tq] = SPECTROGRAM_SHAPE;
    let gap = scale;
    let width = channels * tq * scale + (channels - 1) * gap;
    let height = fq * scale;
    let max = spectrogram
        .iter()
        .fold(0.0f32, |m, &v| m.max(v))
        .max(f32::MIN_POSITIVE);
    let mut pixels = vec![0u8; width * height];
    for c in 0..channels {
        for k in 0..fq {
            for t in 0..tq {
                let v = spectrogram[(c * fq + k) * tq + t] / max;
                let shade = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                let x0 = c * (tq * scale + gap) + t * scale;
                let y0 = (fq - 1 - k) * scale;
                for y in y0..y0 + scale {
                    pixels[y * width + x0..y * width + x0 + scale].fill(shade);
                }
            }
        }
    }
    let png_err = |reason: String| AcousticsError::Png {
        path: path.to_owned(),
        reason,
    };
    let file = std::fs::File::create(path).map_err(io_error(path))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| png_err(e.to_string()))?;
    writer
        .write_image_data(&pixels)
        .map_err(|e| png_err(e.to_string()))?;
    writer.finish().map_err(|e| png_err(e.to_string()))
}
