//! Spectra stored at half precision, for in-memory caches of IR spectra: a set takes half
//! the memory, so a cache of the same size holds twice as many.
//!
//! Each spectrum is scaled by a power of two so that its largest part lies in [2¹⁴, 2¹⁵)
//! before rounding to IEEE binary16, so every part keeps 11 significant bits (relative error
//! ≤ 2⁻¹¹, about −66 dB of each bin) down to 2⁻²⁹ of the largest (−175 dB): far below what a
//! spectrogram or a listener can tell. The scaling is exact, f16 → f32 conversion is exact and
//! f32 → f16 rounds to nearest even on every CPU (F16C or software, through `half`), so packed
//! spectra and everything computed from them are the same bits everywhere.
//!
//! Unpacking happens in every observation, so it does not go through `half`'s slice
//! conversion (an out-of-line F16C call per eight values): `f16_bits_to_f32` is the exact
//! conversion in integer arithmetic without branches, which vectorises, inside a pulp
//! operation compiled for each instruction set.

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
        let scale = self.scale;
        self.parts
            .reinterpret_cast()
            .chunks_exact(2)
            .map(|h| Complex32::new(f16_bits_to_f32(h[0]) * scale, f16_bits_to_f32(h[1]) * scale))
            .collect()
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
        pulp::Arch::new().dispatch(AddProduct {
            scale: self.scale,
            parts: self.parts.reinterpret_cast(),
            x,
            acc,
        });
        Ok(())
    }
}

/// [`HalfSpectrum::add_product_to`] as a pulp operation, compiled for each instruction set.
struct AddProduct<'a> {
    scale: f32,
    /// The f16 parts' bits, interleaved.
    parts: &'a [u16],
    x: &'a [Complex32],
    acc: &'a mut [Complex32],
}

impl pulp::WithSimd for AddProduct<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let scale = self.scale;
        for ((acc, x), h) in self
            .acc
            .iter_mut()
            .zip(self.x)
            .zip(self.parts.chunks_exact(2))
        {
            let h = Complex32::new(f16_bits_to_f32(h[0]) * scale, f16_bits_to_f32(h[1]) * scale);
            *acc += x * h;
        }
    }
}

/// The f32 equal to the IEEE binary16 with bits `h`, exactly (NaNs stay NaNs), without
/// branches: the three cases are computed and selected.
#[inline(always)]
fn f16_bits_to_f32(h: u16) -> f32 {
    let h = u32::from(h);
    let sign = (h & 0x8000) << 16;
    // Exponent and mantissa moved to their f32 places (the exponent still biased by 15).
    let magnitude = (h & 0x7fff) << 13;
    let exponent = magnitude & 0x0f80_0000;
    // Rebiased: 2^(e − 15) · 1.m.
    let normal = magnitude + ((127 - 15) << 23);
    // Zero and subnormals, m · 2⁻²⁴: (2⁻¹⁴ + m · 2⁻²⁴) − 2⁻¹⁴, which is exact.
    let subnormal = (f32::from_bits(magnitude + (113 << 23)) - f32::from_bits(113 << 23)).to_bits();
    // Infinities and NaNs: the all-ones exponent, the mantissa kept.
    let special = magnitude | 0x7f80_0000;
    let bits = if exponent == 0 {
        subnormal
    } else if exponent == 0x0f80_0000 {
        special
    } else {
        normal
    };
    f32::from_bits(bits | sign)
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

    /// Every one of the 65 536 binary16 values, against `half`'s conversion.
    #[test]
    fn the_branch_free_conversion_is_exact_for_every_f16() {
        for bits in 0..=u16::MAX {
            let want = f16::from_bits(bits).to_f32();
            let got = f16_bits_to_f32(bits);
            if want.is_nan() {
                assert!(got.is_nan(), "{bits:#06x}");
            } else {
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "{bits:#06x}: {got} vs {want}"
                );
            }
        }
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
