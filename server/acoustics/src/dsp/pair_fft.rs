//! The spectra of two real signals from one complex FFT.
//!
//! With z = a + i·b and Z its FFT, A[k] = (Z[k] + conj Z[N−k]) / 2 and
//! B[k] = (Z[k] − conj Z[N−k]) / 2i, for k = 0 (Z[N] is Z[0]) and 1..=N/2: one complex FFT
//! instead of two real ones (`cargo bench -p crona-acoustics` measures the renderer that uses
//! it). Rounding leaks between the two only at the level of the larger one's last bits.

use std::sync::Arc;

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

use super::split_spectrum::SplitSpectrum;

/// A forward FFT of `len` points for pairs of real signals.
pub(crate) struct PairFft {
    fft: Arc<dyn Fft<f32>>,
}

/// Work buffers of a [`PairFft`] (per thread: they are large).
#[derive(Default)]
pub(crate) struct PairBuffers {
    z: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl PairFft {
    pub fn new(len: usize) -> PairFft {
        PairFft {
            fft: FftPlanner::<f32>::new().plan_fft_forward(len),
        }
    }

    /// Bins of each real spectrum: `len / 2 + 1`.
    pub fn bins(&self) -> usize {
        self.fft.len() / 2 + 1
    }

    /// Z = FFT(a + i·b), `a` and `b` zero-padded to the FFT's length (both at most that long).
    fn transform<'b>(&self, a: &[f32], b: &[f32], buffers: &'b mut PairBuffers) -> &'b [Complex32] {
        let n = self.fft.len();
        let PairBuffers { z, scratch } = buffers;
        // One pass that writes every point (no zeroing first: these are 256 KB a call).
        z.resize(n, Complex32::ZERO);
        let (a, b) = (&a[..a.len().min(n)], &b[..b.len().min(n)]);
        let both = a.len().min(b.len());
        for ((z, &a), &b) in z.iter_mut().zip(&a[..both]).zip(&b[..both]) {
            *z = Complex32::new(a, b);
        }
        // At most one of these two runs: the rest of the longer signal.
        for (z, &a) in z[both..].iter_mut().zip(&a[both..]) {
            *z = Complex32::new(a, 0.0);
        }
        for (z, &b) in z[both..].iter_mut().zip(&b[both..]) {
            *z = Complex32::new(0.0, b);
        }
        z[a.len().max(b.len())..].fill(Complex32::ZERO);
        scratch.resize(self.fft.get_inplace_scratch_len(), Complex32::ZERO);
        self.fft.process_with_scratch(z, scratch);
        z
    }

    /// The spectra of `a` and `b` as split spectra (resized to [`Self::bins`]).
    pub fn split_spectra(
        &self,
        a: &[f32],
        b: &[f32],
        buffers: &mut PairBuffers,
        out_a: &mut SplitSpectrum,
        out_b: &mut SplitSpectrum,
    ) {
        let bins = self.bins();
        for out in [&mut *out_a, &mut *out_b] {
            out.re.resize(bins, 0.0);
            out.im.resize(bins, 0.0);
        }
        let z = self.transform(a, b, buffers);
        let (ar, ai) = (&mut out_a.re[..], &mut out_a.im[..]);
        let (br, bi) = (&mut out_b.re[..], &mut out_b.im[..]);
        (ar[0], ai[0], br[0], bi[0]) = (z[0].re, 0.0, z[0].im, 0.0);
        let bins_from_1 = ar[1..]
            .iter_mut()
            .zip(&mut ai[1..])
            .zip(br[1..].iter_mut().zip(&mut bi[1..]));
        for (((ar, ai), (br, bi)), (z, w)) in bins_from_1.zip(mirrored_pairs(z)) {
            let (a, b) = unmix(z, w);
            (*ar, *ai, *br, *bi) = (a.re, a.im, b.re, b.im);
        }
    }

    /// The spectra of `a` and `b`, interleaved (resized to [`Self::bins`]).
    pub fn spectra(
        &self,
        a: &[f32],
        b: &[f32],
        buffers: &mut PairBuffers,
        out_a: &mut Vec<Complex32>,
        out_b: &mut Vec<Complex32>,
    ) {
        let bins = self.bins();
        out_a.resize(bins, Complex32::ZERO);
        out_b.resize(bins, Complex32::ZERO);
        let z = self.transform(a, b, buffers);
        out_a[0] = Complex32::new(z[0].re, 0.0);
        out_b[0] = Complex32::new(z[0].im, 0.0);
        for ((a, b), (z, w)) in out_a[1..]
            .iter_mut()
            .zip(&mut out_b[1..])
            .zip(mirrored_pairs(z))
        {
            (*a, *b) = unmix(z, w);
        }
    }
}

/// `(A[k], B[k])` from `z` = Z[k] and `w` = Z[N−k].
#[inline(always)]
fn unmix(z: &Complex32, w: &Complex32) -> (Complex32, Complex32) {
    (
        Complex32::new(0.5 * (z.re + w.re), 0.5 * (z.im - w.im)),
        Complex32::new(0.5 * (z.im + w.im), 0.5 * (w.re - z.re)),
    )
}

/// `(Z[k], Z[N−k])` for k = 1..=N/2.
fn mirrored_pairs(z: &[Complex32]) -> impl Iterator<Item = (&Complex32, &Complex32)> {
    let half = z.len() / 2;
    z[1..=half].iter().zip(z[half..].iter().rev())
}

#[cfg(test)]
mod tests {
    use realfft::RealFftPlanner;

    use super::*;

    /// Each signal's spectrum equals its own real FFT, to rounding, even with one 60 dB quieter.
    #[test]
    fn a_pair_equals_two_real_ffts() {
        let n = 64;
        let a: Vec<f32> = (0..50)
            .map(|i| ((i * 37 % 17) as f32 - 8.0) / 8.0)
            .collect();
        let b: Vec<f32> = (0..n).map(|i| 1e-3 * ((i as f32) * 0.7).sin()).collect();
        let real = RealFftPlanner::<f32>::new().plan_fft_forward(n);
        let reference = |x: &[f32]| {
            let mut input = vec![0.0; n];
            input[..x.len()].copy_from_slice(x);
            let mut out = real.make_output_vec();
            real.process(&mut input, &mut out).expect("plan's buffers");
            out
        };
        let pair = PairFft::new(n);
        let mut buffers = PairBuffers::default();
        let (mut sa, mut sb) = (Vec::new(), Vec::new());
        pair.spectra(&a, &b, &mut buffers, &mut sa, &mut sb);
        let (mut split_a, mut split_b) = (SplitSpectrum::default(), SplitSpectrum::default());
        pair.split_spectra(&a, &b, &mut buffers, &mut split_a, &mut split_b);
        for (got, split, want) in [
            (&sa, &split_a, reference(&a)),
            (&sb, &split_b, reference(&b)),
        ] {
            assert_eq!(got.len(), n / 2 + 1);
            for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((g - w).norm() < 2e-5, "bin {k}: {g} vs {w}");
                assert_eq!((split.re[k], split.im[k]), (g.re, g.im), "bin {k}");
            }
        }
    }
}
