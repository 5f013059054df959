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
        let parts = self.parts.reinterpret_cast();
        (0..self.len())
            .map(|k| packed_bin((self.scale, parts), k))
            .collect()
    }
}

/// Adds a source's binaural products to `z`, the full `N`-point spectrum of `left + i·right`
/// (`N = 2·(bins − 1)`), so that one complex inverse FFT of `z` gives both ears: its real part
/// is the left ear's signal and its imaginary part the right's. With `A = x·left` and
/// `B = x·right` (real-FFT bins `k = 0..=N/2`): `Z[k] += A[k] + i·B[k]` and
/// `Z[N−k] += conj A[k] + i·conj B[k]`; at `k = 0` and `N/2` the bins of a real signal are
/// real, so only their real parts are used (as a real inverse FFT does).
pub fn add_binaural_products(
    x: &[Complex32],
    ears: [&HalfSpectrum; 2],
    z: &mut [Complex32],
) -> Result<()> {
    binaural_products::<true>(x, ears, z)
}

/// [`add_binaural_products`] into a `z` whose values do not matter: overwrites it with one
/// source's products (as adding to zeros would, without zeroing 256 KB first).
pub fn write_binaural_products(
    x: &[Complex32],
    ears: [&HalfSpectrum; 2],
    z: &mut [Complex32],
) -> Result<()> {
    binaural_products::<false>(x, ears, z)
}

fn binaural_products<const ADD: bool>(
    x: &[Complex32],
    [left, right]: [&HalfSpectrum; 2],
    z: &mut [Complex32],
) -> Result<()> {
    let bins = left.len();
    for (what, got, expected) in [
        ("right ear bins", right.len(), bins),
        ("source spectrum bins", x.len(), bins),
        ("pair spectrum points", z.len(), 2 * bins.saturating_sub(1)),
    ] {
        if got != expected {
            return Err(AcousticsError::WrongLength {
                what,
                got,
                expected,
            });
        }
    }
    if bins < 2 {
        z.fill(Complex32::ZERO);
        return Ok(());
    }
    pulp::Arch::new().dispatch(BinauralProducts::<ADD> {
        x,
        ears: [left, right].map(|e| (e.scale, e.parts.reinterpret_cast())),
        z,
    });
    Ok(())
}

/// [`add_binaural_products`] (`ADD`) or [`write_binaural_products`] as a pulp operation,
/// compiled for each instruction set.
struct BinauralProducts<'a, const ADD: bool> {
    x: &'a [Complex32],
    /// Per ear, the scale and the f16 parts' bits.
    ears: [(f32, &'a [u16]); 2],
    z: &'a mut [Complex32],
}

impl<const ADD: bool> pulp::WithSimd for BinauralProducts<'_, ADD> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let BinauralProducts { x, ears, z } = self;
        let (n, half) = (z.len(), x.len() - 1);
        for k in [0, half] {
            let (a, b) = products(x, ears, k);
            put::<ADD>(&mut z[k], Complex32::new(a.re, b.re));
        }
        // Blocks of bins in exact chunks (no bounds checks), so that the conversions and
        // products vectorise and the downward half is written as a reversed contiguous block.
        let [(scale_l, parts_l), (scale_r, parts_r)] = ears;
        let blocks = x[1..half]
            .chunks_exact(BLOCK_BINS)
            .zip(parts_l[2..2 * half].chunks_exact(2 * BLOCK_BINS))
            .zip(parts_r[2..2 * half].chunks_exact(2 * BLOCK_BINS));
        let mut k = 1;
        for ((xs, ls), rs) in blocks {
            let mut ups = [Complex32::ZERO; BLOCK_BINS];
            let mut downs = [Complex32::ZERO; BLOCK_BINS];
            for j in 0..BLOCK_BINS {
                let l = packed_bin((scale_l, ls), j);
                let r = packed_bin((scale_r, rs), j);
                let ab = (xs[j] * l, xs[j] * r);
                ups[j] = up(ab);
                downs[BLOCK_BINS - 1 - j] = down(ab);
            }
            for (z, u) in z[k..k + BLOCK_BINS].iter_mut().zip(ups) {
                put::<ADD>(z, u);
            }
            // Z[N−k−j] for j = BLOCK_BINS − 1 down to 0.
            for (z, d) in z[n - k - BLOCK_BINS + 1..=n - k].iter_mut().zip(downs) {
                put::<ADD>(z, d);
            }
            k += BLOCK_BINS;
        }
        for k in k..half {
            let ab = products(x, ears, k);
            put::<ADD>(&mut z[k], up(ab));
            put::<ADD>(&mut z[n - k], down(ab));
        }
    }
}

// Functions, not closures: closures are not inlined into the pulp operation's instruction set.

/// Bin `k` of a packed spectrum (its scale and parts' bits), at single precision.
#[inline(always)]
fn packed_bin((scale, parts): (f32, &[u16]), k: usize) -> Complex32 {
    Complex32::new(
        f16_bits_to_f32(parts[2 * k]) * scale,
        f16_bits_to_f32(parts[2 * k + 1]) * scale,
    )
}

/// (A[k], B[k]) = (x[k]·left[k], x[k]·right[k]).
#[inline(always)]
fn products(x: &[Complex32], [l, r]: [(f32, &[u16]); 2], k: usize) -> (Complex32, Complex32) {
    (x[k] * packed_bin(l, k), x[k] * packed_bin(r, k))
}

/// What bin k adds to Z[k]: A + iB.
#[inline(always)]
fn up((a, b): (Complex32, Complex32)) -> Complex32 {
    Complex32::new(a.re - b.im, a.im + b.re)
}

/// What bin k adds to Z[N−k]: conj A + i·conj B.
#[inline(always)]
fn down((a, b): (Complex32, Complex32)) -> Complex32 {
    Complex32::new(a.re + b.im, b.re - a.im)
}

/// `z += v` or `z = v`.
#[inline(always)]
fn put<const ADD: bool>(z: &mut Complex32, v: Complex32) {
    if ADD {
        *z += v;
    } else {
        *z = v;
    }
}

/// Bins per block of [`BinauralProducts`].
const BLOCK_BINS: usize = 8;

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

    /// The pair spectrum's bins are exactly the single-precision products with the unpacked
    /// ears (bin counts that leave a partial block).
    #[test]
    fn the_pair_spectrum_equals_the_single_precision_products_on_the_unpacked_ears() {
        let bins = 701;
        let ears = [3.0, 0.7].map(|level| HalfSpectrum::pack(&spectrum(bins, level)));
        let x = spectrum(bins, 0.5);
        let start = vec![Complex32::new(0.25, -1.0); 2 * (bins - 1)];
        let mut z = start.clone();
        add_binaural_products(&x, [&ears[0], &ears[1]], &mut z).expect("lengths");
        let [l, r] = [ears[0].unpack(), ears[1].unpack()];
        let n = z.len();
        for k in 0..bins {
            let (a, b) = (x[k] * l[k], x[k] * r[k]);
            if k == 0 || k == bins - 1 {
                assert_eq!(z[k], start[k] + Complex32::new(a.re, b.re), "bin {k}");
            } else {
                assert_eq!(z[k], start[k] + up((a, b)), "bin {k}");
                assert_eq!(z[n - k], start[n - k] + down((a, b)), "bin {}", n - k);
            }
        }
    }

    /// One complex inverse FFT of the pair spectrum gives each ear's real inverse FFT of
    /// x · ear, the sources summed.
    #[test]
    fn the_pair_spectrum_inverts_to_both_ears() {
        use realfft::RealFftPlanner;
        let n = 64;
        let mut planner = RealFftPlanner::<f32>::new();
        let (forward, inverse) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
        let real_spectrum = |seed: u32| {
            let mut signal: Vec<f32> = (0..n as u32)
                .map(|i| ((i * 7919 + seed * 104_729) % 1000) as f32 / 500.0 - 1.0)
                .collect();
            let mut out = forward.make_output_vec();
            forward
                .process(&mut signal, &mut out)
                .expect("plan's buffers");
            out
        };
        let sources: Vec<(Vec<Complex32>, [HalfSpectrum; 2])> = (0..3)
            .map(|s| {
                let ears = [1, 2].map(|e| HalfSpectrum::pack(&real_spectrum(10 * s + e)));
                (real_spectrum(10 * s), ears)
            })
            .collect();
        // The first source overwrites whatever was there.
        let mut z = vec![Complex32::new(f32::NAN, 7.0); n];
        for (i, (x, [l, r])) in sources.iter().enumerate() {
            let products = if i == 0 {
                write_binaural_products
            } else {
                add_binaural_products
            };
            products(x, [l, r], &mut z).expect("lengths");
        }
        rustfft::FftPlanner::<f32>::new()
            .plan_fft_inverse(n)
            .process(&mut z);
        for ear in 0..2 {
            let mut sum = vec![Complex32::ZERO; n / 2 + 1];
            for (x, ears) in &sources {
                for ((s, x), h) in sum.iter_mut().zip(x).zip(ears[ear].unpack()) {
                    *s += x * h;
                }
            }
            sum[0].im = 0.0;
            sum[n / 2].im = 0.0;
            let mut want = vec![0.0; n];
            inverse
                .process(&mut sum, &mut want)
                .expect("plan's buffers");
            let peak = want.iter().fold(0.0f32, |m, w| m.max(w.abs()));
            assert!(peak > 1.0, "a signal to compare");
            for (i, (z, w)) in z.iter().zip(&want).enumerate() {
                let got = if ear == 0 { z.re } else { z.im };
                assert!(
                    (got - w).abs() < 1e-5 * peak,
                    "ear {ear}, sample {i}: {got} vs {w}"
                );
            }
        }
        let (x, [l, r]) = &sources[0];
        assert!(add_binaural_products(&x[1..], [l, r], &mut z).is_err());
        assert!(add_binaural_products(x, [l, r], &mut z[1..]).is_err());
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
