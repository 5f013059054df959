//! Spectra stored at half precision, for in-memory caches of IR spectra: a set takes half
//! the memory, so a cache of the same size holds twice as many.
//!
//! Each spectrum is scaled by a power of two so that its largest part lies in [2¹⁴, 2¹⁵)
//! before rounding to IEEE binary16, so every part keeps 11 significant bits (relative error
//! ≤ 2⁻¹¹, about −66 dB of each bin) down to 2⁻²⁹ of the largest (−175 dB): far below what a
//! spectrogram or a listener can tell. The scaling is exact, f16 → f32 conversion is exact and
//! f32 → f16 rounds to nearest even on every CPU (F16C or software, through `half`), so packed
//! spectra and everything computed from them are the same bits everywhere.

use half::f16;
use half::slice::HalfFloatSliceExt;
use realfft::num_complex::Complex32;

use crate::error::{AcousticsError, Result};

/// Exponent of the power of two the largest part is scaled into (just under f16's 65 504).
const TOP_EXPONENT: i32 = 14;
/// Bins converted per pass (a stack buffer of 2 × 256 f32).
const CHUNK_BINS: usize = 256;

/// A complex spectrum at half precision: `value = stored · scale`.
#[derive(Clone, Debug, PartialEq)]
pub struct HalfSpectrum {
    /// A power of two.
    scale: f32,
    /// Real and imaginary parts, interleaved.
    parts: Vec<f16>,
}

impl Default for HalfSpectrum {
    fn default() -> Self {
        HalfSpectrum {
            scale: 1.0,
            parts: Vec::new(),
        }
    }
}

impl HalfSpectrum {
    /// `spectrum` at half precision.
    pub fn pack(spectrum: &[Complex32]) -> HalfSpectrum {
        let mut packed = HalfSpectrum::default();
        packed.pack_from(spectrum);
        packed
    }

    /// Overwrites this with `spectrum` at half precision, reusing its buffer.
    pub fn pack_from(&mut self, spectrum: &[Complex32]) {
        let largest = largest_part(spectrum);
        // Clamped so that both 2^shift and 2^-shift are normal f32s; a spectrum that small
        // is silence and merely loses bits.
        let shift = if largest > 0.0 && largest.is_finite() {
            (TOP_EXPONENT - exponent_of(largest)).clamp(-120, 120)
        } else {
            0
        };
        let up = 2f32.powi(shift);
        self.scale = 2f32.powi(-shift);
        // Every part is overwritten below: a reused buffer of the right length is not zeroed.
        self.parts.resize(2 * spectrum.len(), f16::ZERO);
        let mut scaled = [0.0f32; 2 * CHUNK_BINS];
        for (bins, parts) in spectrum
            .chunks(CHUNK_BINS)
            .zip(self.parts.chunks_mut(2 * CHUNK_BINS))
        {
            let scaled = &mut scaled[..2 * bins.len()];
            for (pair, c) in scaled.chunks_exact_mut(2).zip(bins) {
                pair[0] = c.re * up;
                pair[1] = c.im * up;
            }
            parts.convert_from_f32_slice(scaled);
        }
    }

    /// Bins.
    pub fn len(&self) -> usize {
        self.parts.len() / 2
    }

    /// Whether it has no bins.
    pub fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// The stored spectrum at single precision.
    pub fn unpack(&self) -> Vec<Complex32> {
        let mut out = vec![Complex32::ZERO; self.len()];
        self.for_each_chunk(&mut out, |out, h| *out = h);
        out
    }

    /// `acc[k] += x[k] · self[k]` for every bin, as `Complex32` arithmetic (an overlap-save
    /// convolution's multiply-add). All three must have the same length.
    pub fn add_product_to(&self, x: &[Complex32], acc: &mut [Complex32]) -> Result<()> {
        for len in [x.len(), acc.len()] {
            if len != self.len() {
                return Err(AcousticsError::WrongLength {
                    what: "spectrum bins",
                    got: len,
                    expected: self.len(),
                });
            }
        }
        let mut offset = 0;
        self.for_each_chunk(acc, |acc, h| {
            *acc += x[offset] * h;
            offset += 1;
        });
        Ok(())
    }

    /// Calls `f(out[k], self[k])` for every bin, in order (`out` has [`Self::len`] bins).
    fn for_each_chunk(&self, out: &mut [Complex32], mut f: impl FnMut(&mut Complex32, Complex32)) {
        let mut parts_f32 = [0.0f32; 2 * CHUNK_BINS];
        for (out, parts) in out
            .chunks_mut(CHUNK_BINS)
            .zip(self.parts.chunks(2 * CHUNK_BINS))
        {
            let parts_f32 = &mut parts_f32[..parts.len()];
            parts.convert_to_f32_slice(parts_f32);
            for (out, pair) in out.iter_mut().zip(parts_f32.chunks_exact(2)) {
                f(
                    out,
                    Complex32::new(pair[0] * self.scale, pair[1] * self.scale),
                );
            }
        }
    }
}

/// The largest |part| of a spectrum. Eight independent maxima by comparison (not `f32::max`,
/// whose NaN rules keep it scalar), so that the loop vectorises; rendered spectra are finite,
/// and a non-finite result leaves the scale at 1.
fn largest_part(spectrum: &[Complex32]) -> f32 {
    let larger = |m: f32, v: f32| if v > m { v } else { m };
    let mut lanes = [0.0f32; 8];
    let quads = spectrum.chunks_exact(4);
    let rest = quads.remainder();
    for quad in quads {
        for (pair, c) in lanes.chunks_exact_mut(2).zip(quad) {
            pair[0] = larger(pair[0], c.re.abs());
            pair[1] = larger(pair[1], c.im.abs());
        }
    }
    let tail = rest
        .iter()
        .fold(0.0f32, |m, c| larger(larger(m, c.re.abs()), c.im.abs()));
    lanes.into_iter().fold(tail, larger)
}

/// The binary exponent e of a positive normal or subnormal f32: 2^e ≤ v < 2^(e+1).
fn exponent_of(v: f32) -> i32 {
    let biased = ((v.to_bits() >> 23) & 0xff) as i32;
    if biased == 0 {
        // Subnormal: v = m · 2^-149 with m < 2^23.
        let m = v.to_bits() & 0x7f_ffff;
        31 - m.leading_zeros() as i32 - 149
    } else {
        biased - 127
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spectrum(len: usize, level: f32) -> Vec<Complex32> {
        (0..len)
            .map(|k| {
                let k = k as f32;
                // A 120 dB span of magnitudes across the bins.
                let magnitude = level * 10f32.powf(-6.0 * k / len as f32);
                Complex32::from_polar(magnitude, 0.37 * k)
            })
            .collect()
    }

    #[test]
    fn every_bin_keeps_eleven_bits_over_a_wide_range_of_levels() {
        for level in [1e-30, 3e-7, 1.0, 2.5e4, 1e30] {
            let original = spectrum(1000, level);
            let unpacked = HalfSpectrum::pack(&original).unpack();
            for (k, (u, o)) in unpacked.iter().zip(&original).enumerate() {
                // Each part within 2⁻¹¹ of the bin's magnitude (a part near zero is rounded
                // relative to the spectrum's scale, not its own).
                let tolerance = o.norm() * 2f32.powi(-11);
                for (u, o) in [(u.re, o.re), (u.im, o.im)] {
                    assert!(
                        (u - o).abs() <= tolerance,
                        "level {level}, bin {k}: {u} vs {o}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_product_sum_equals_the_single_precision_one_on_the_unpacked_spectrum() {
        let h = HalfSpectrum::pack(&spectrum(700, 3.0));
        let x = spectrum(700, 0.5);
        let mut acc = vec![Complex32::new(0.25, -1.0); 700];
        let mut want = acc.clone();
        h.add_product_to(&x, &mut acc).expect("same lengths");
        for ((w, x), h) in want.iter_mut().zip(&x).zip(h.unpack()) {
            *w += x * h;
        }
        assert_eq!(acc, want);
        assert!(h.add_product_to(&x[1..], &mut want).is_err());
        assert!(h.add_product_to(&x, &mut want[1..]).is_err());
    }

    #[test]
    fn silence_and_exponents_are_handled() {
        let zeros = vec![Complex32::ZERO; 10];
        assert_eq!(HalfSpectrum::pack(&zeros).unpack(), zeros);
        assert!(HalfSpectrum::pack(&[]).is_empty());
        for v in [1.0f32, 1.5, 2.0, 1e-40, 3e38, f32::MIN_POSITIVE] {
            let e = exponent_of(v);
            assert!(
                2f64.powi(e) <= f64::from(v) && f64::from(v) < 2f64.powi(e + 1),
                "{v}"
            );
        }
    }
}
