//! Spectra with their real and imaginary parts in separate arrays, and the sums of products
//! over them that binaural rendering spends most of its time in.
//!
//! Split parts vectorise without the shuffles that interleaved complex numbers need, and the
//! kernel runs with the widest SIMD the CPU has (pulp's runtime dispatch). It does only
//! elementwise IEEE products and sums, in a fixed order, exactly as `Complex32` arithmetic
//! does, so its results are the same bits on every CPU and equal to the plain complex loop.

use pulp::Arch;
use realfft::num_complex::Complex32;

/// A spectrum as separate real and imaginary parts of the same length.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct SplitSpectrum {
    pub re: Vec<f32>,
    pub im: Vec<f32>,
}

impl SplitSpectrum {
    pub fn from_interleaved(spectrum: &[Complex32]) -> SplitSpectrum {
        SplitSpectrum {
            re: spectrum.iter().map(|c| c.re).collect(),
            im: spectrum.iter().map(|c| c.im).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.re.len()
    }
}

/// One sum of products: `acc[k] += x₀[k]·h₀[k] + x₁[k]·h₁[k] + …`, the terms added one after
/// another (`(acc + x₀h₀) + x₁h₁ …`), as a loop of `*a += x * h` over `Complex32` would.
pub(crate) struct ProductSum<'a> {
    pub acc: &'a mut [Complex32],
    pub terms: Vec<(&'a SplitSpectrum, &'a SplitSpectrum)>,
}

/// Bins per pass: every sum's accumulator and the terms' parts of one chunk stay in L1/L2
/// while all sums that share those terms use them.
const CHUNK: usize = 256;

/// Adds every sum's products into its accumulator. All accumulators and terms must have the
/// same length (the callers make them from one FFT plan).
pub(crate) fn add_product_sums(sums: &mut [ProductSum<'_>]) {
    let bins = sums.first().map_or(0, |s| s.acc.len());
    let same_length = sums.iter().all(|s| {
        s.acc.len() == bins
            && s.terms
                .iter()
                .all(|(x, h)| x.len() == bins && h.len() == bins)
    });
    assert!(
        same_length,
        "product sums over spectra of different lengths"
    );
    Arch::new().dispatch(AddProductSums(sums));
}

/// [`add_product_sums`] as a pulp operation, so that it is compiled for each instruction set.
struct AddProductSums<'s, 'a>(&'s mut [ProductSum<'a>]);

impl pulp::WithSimd for AddProductSums<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let bins = self.0.first().map_or(0, |s| s.acc.len());
        for start in (0..bins).step_by(CHUNK) {
            let end = (start + CHUNK).min(bins);
            for sum in self.0.iter_mut() {
                add_chunk(sum, start, end);
            }
        }
    }
}

/// Bins whose accumulators stay in registers while every term is added (two AVX vectors per
/// part; fixed-size arrays, so that the compiler vectorises and unrolls them).
const LANES: usize = 16;

/// Adds a sum's terms over bins `start..end`: [`LANES`] bins at a time, all terms, so that
/// each term's parts are loaded once and the accumulators are not.
#[inline(always)]
fn add_chunk(sum: &mut ProductSum<'_>, start: usize, end: usize) {
    let blocks_end = start + (end - start) / LANES * LANES;
    for block in (start..blocks_end).step_by(LANES) {
        let acc = &mut sum.acc[block..block + LANES];
        let mut re: [f32; LANES] = std::array::from_fn(|l| acc[l].re);
        let mut im: [f32; LANES] = std::array::from_fn(|l| acc[l].im);
        for (x, h) in &sum.terms {
            let (xr, xi) = (&x.re[block..block + LANES], &x.im[block..block + LANES]);
            let (hr, hi) = (&h.re[block..block + LANES], &h.im[block..block + LANES]);
            for l in 0..LANES {
                // (a + ib)(c + id), as `Complex32`'s `Mul` computes it, then added.
                re[l] += xr[l] * hr[l] - xi[l] * hi[l];
                im[l] += xr[l] * hi[l] + xi[l] * hr[l];
            }
        }
        for (c, (r, i)) in acc.iter_mut().zip(re.into_iter().zip(im)) {
            *c = Complex32::new(r, i);
        }
    }
    for k in blocks_end..end {
        let mut c = sum.acc[k];
        for (x, h) in &sum.terms {
            c.re += x.re[k] * h.re[k] - x.im[k] * h.im[k];
            c.im += x.re[k] * h.im[k] + x.im[k] * h.re[k];
        }
        sum.acc[k] = c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spectrum(seed: u32, len: usize) -> Vec<Complex32> {
        (0..len as u32)
            .map(|k| {
                let v = k
                    .wrapping_mul(2_654_435_761)
                    .wrapping_add(seed.wrapping_mul(40_503));
                Complex32::new(
                    (v % 1000) as f32 / 333.0 - 1.5,
                    (v / 1000 % 1000) as f32 / 250.0 - 2.0,
                )
            })
            .collect()
    }

    /// The same bits as the plain interleaved loop, over lengths that leave partial chunks.
    #[test]
    fn equals_the_complex_loop_bit_for_bit() {
        for len in [1, 255, 257, 1025] {
            let xs: Vec<Vec<Complex32>> = (0..5).map(|s| spectrum(s, len)).collect();
            let split: Vec<SplitSpectrum> = xs
                .iter()
                .map(|x| SplitSpectrum::from_interleaved(x))
                .collect();
            let start = spectrum(99, len);
            let mut expected = start.clone();
            for (x, h) in [(0, 1), (2, 3), (4, 0)] {
                for ((a, x), h) in expected.iter_mut().zip(&xs[x]).zip(&xs[h]) {
                    *a += x * h;
                }
            }
            let (mut got, mut other) = (start.clone(), start);
            add_product_sums(&mut [
                ProductSum {
                    acc: &mut got,
                    terms: vec![
                        (&split[0], &split[1]),
                        (&split[2], &split[3]),
                        (&split[4], &split[0]),
                    ],
                },
                ProductSum {
                    acc: &mut other,
                    terms: vec![],
                },
            ]);
            assert!(got == expected, "length {len}");
            assert_eq!(other, spectrum(99, len), "no terms, no change");
        }
    }
}
