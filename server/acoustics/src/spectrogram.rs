//! The audio observation: a pooled log-magnitude binaural spectrogram, shape 2 × 65 × 26.
//!
//! Per channel: |STFT| with n_fft 512, hop 160, window length 400 (periodic Hann, zero-padded
//! centred in the 512-sample frame, as torch.stft and librosa do), centred frames: the 16 000
//! samples are padded with 256 **zeros** on each side (librosa ≥ 0.10's default
//! `pad_mode="constant"`; older librosa and torch.stft's default reflect instead), giving 101
//! frames × 257 bins. Then 4 × 4 mean pooling with zero padding (257 × 101 → 65 × 26: cells
//! beyond the edge count as zeros in the mean over 16), then log1p. Layout
//! `[channel][frequency bin 0..65][frame 0..26]`, row-major.
//!
//! Both channels go through one complex FFT per frame (left as the real part, right as the
//! imaginary part; each channel's spectrum is then the conjugate-symmetric or the
//! antisymmetric part), and the frames through batched calls: a quarter of the work of
//! 202 separate real FFTs.

use std::sync::{Arc, OnceLock};

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

use crate::error::{AcousticsError, Result};
use crate::signal::BLOCK_LEN;

/// FFT length.
pub const N_FFT: usize = 512;
/// Hop between frames, samples.
pub const HOP: usize = 160;
/// Hann window length, samples.
pub const WIN_LEN: usize = 400;
/// STFT frames of one second.
pub const FRAMES: usize = 1 + BLOCK_LEN / HOP;
/// Frequency bins.
pub const BINS: usize = N_FFT / 2 + 1;
/// Pooling factor along both axes.
pub const POOL: usize = 4;
/// Output shape `[channels, frequency, time]`.
pub const SPECTROGRAM_SHAPE: [usize; 3] = [2, BINS.div_ceil(POOL), FRAMES.div_ceil(POOL)];
/// Number of floats in one spectrogram.
pub const SPECTROGRAM_LEN: usize =
    SPECTROGRAM_SHAPE[0] * SPECTROGRAM_SHAPE[1] * SPECTROGRAM_SHAPE[2];

/// Computes spectrograms; holds the FFT plan and window (build once, reuse; `Sync`).
pub struct Spectrogrammer {
    fft: Arc<dyn Fft<f32>>,
    window: [f32; N_FFT],
}

impl std::fmt::Debug for Spectrogrammer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Spectrogrammer")
    }
}

impl Default for Spectrogrammer {
    fn default() -> Self {
        Self::new()
    }
}

/// Per-thread work buffers: a batch of frames, and the FFT's scratch.
struct Frames {
    frames: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl Spectrogrammer {
    /// Plans the FFT and builds the window.
    pub fn new() -> Self {
        let mut window = [0.0f32; N_FFT];
        let offset = (N_FFT - WIN_LEN) / 2;
        for n in 0..WIN_LEN {
            let phase = std::f64::consts::TAU * n as f64 / WIN_LEN as f64;
            window[offset + n] = (0.5 - 0.5 * phase.cos()) as f32;
        }
        Spectrogrammer {
            fft: FftPlanner::<f32>::new().plan_fft_forward(N_FFT),
            window,
        }
    }

    /// Calls `visit(frame, left magnitudes, right magnitudes)` for each of the 101 frames of
    /// a pair of channels of [`BLOCK_LEN`] samples each, without allocating (per-thread
    /// buffers).
    fn for_each_frame(
        &self,
        left: &[f32],
        right: &[f32],
        visit: impl FnMut(usize, &[f32; BINS], &[f32; BINS]),
    ) -> Result<()> {
        for channel in [left, right] {
            if channel.len() != BLOCK_LEN {
                return Err(AcousticsError::WrongLength {
                    what: "spectrogram channel",
                    got: channel.len(),
                    expected: BLOCK_LEN,
                });
            }
        }
        thread_local! {
            static BUFFERS: std::cell::RefCell<Frames> = const {
                std::cell::RefCell::new(Frames { frames: Vec::new(), scratch: Vec::new() })
            };
        }
        BUFFERS.with_borrow_mut(|Frames { frames, scratch }| {
            frames.resize(FRAME_BATCH * N_FFT, Complex32::ZERO);
            scratch.resize(self.fft.get_inplace_scratch_len(), Complex32::ZERO);
            pulp::Arch::new().dispatch(FramePass {
                spectrogrammer: self,
                left,
                right,
                frames,
                scratch,
                visit,
            });
        });
        Ok(())
    }

    /// Frame `f` of both channels, windowed, as `left + i·right`: sample n of the frame is
    /// sample f·HOP + n − N_FFT/2 of the zero-padded signal.
    #[inline(always)]
    fn window_frame(&self, left: &[f32], right: &[f32], f: usize, frame: &mut [Complex32]) {
        let pad = N_FFT / 2;
        match (f * HOP).checked_sub(pad) {
            Some(start) if start + N_FFT <= BLOCK_LEN => {
                let (l, r) = (&left[start..start + N_FFT], &right[start..start + N_FFT]);
                for (((z, l), r), w) in frame.iter_mut().zip(l).zip(r).zip(&self.window) {
                    *z = Complex32::new(l * w, r * w);
                }
            }
            _ => {
                for (n, z) in frame.iter_mut().enumerate() {
                    let at = (f * HOP + n).checked_sub(pad).filter(|&i| i < BLOCK_LEN);
                    let w = self.window[n];
                    *z = match at {
                        Some(i) => Complex32::new(left[i] * w, right[i] * w),
                        None => Complex32::ZERO,
                    };
                }
            }
        }
    }

    /// |STFT| of one channel of [`BLOCK_LEN`] samples, `[frame][bin]` (101 × 257).
    pub fn magnitudes(&self, channel: &[f32]) -> Result<Vec<[f32; BINS]>> {
        let mut out = Vec::with_capacity(FRAMES);
        let silence = vec![0.0; channel.len()];
        self.for_each_frame(channel, &silence, |_, mags, _| out.push(*mags))?;
        Ok(out)
    }

    /// The observation of a 2-channel second, `wave` laid out `[channel][sample]` (2 × 16 000),
    /// into `out` (length [`SPECTROGRAM_LEN`], layout `[channel][65][26]`). Allocates nothing.
    pub fn compute_into(&self, wave: &[f32], out: &mut [f32]) -> Result<()> {
        if wave.len() != 2 * BLOCK_LEN {
            return Err(AcousticsError::WrongLength {
                what: "binaural wave",
                got: wave.len(),
                expected: 2 * BLOCK_LEN,
            });
        }
        if out.len() != SPECTROGRAM_LEN {
            return Err(AcousticsError::WrongLength {
                what: "spectrogram output",
                got: out.len(),
                expected: SPECTROGRAM_LEN,
            });
        }
        let [_, fq, tq] = SPECTROGRAM_SHAPE;
        let (left, right) = wave.split_at(BLOCK_LEN);
        let (left_plane, right_plane) = out.split_at_mut(fq * tq);
        // The pooled column of the current group of POOL frames, per channel: the frames'
        // group sums added in frame order (each group summed left to right), then written out.
        let mut columns = [[0.0f32; POOLED_BINS]; 2];
        self.for_each_frame(left, right, |t, l, r| {
            for (column, frame) in columns.iter_mut().zip([l, r]) {
                add_group_sums(frame, column);
            }
            if t % POOL == POOL - 1 || t + 1 == FRAMES {
                for (column, plane) in columns
                    .iter_mut()
                    .zip([&mut *left_plane, &mut *right_plane])
                {
                    for (j, v) in column.iter_mut().enumerate() {
                        plane[j * tq + t / POOL] = std::mem::take(v);
                    }
                }
            }
        })?;
        out.iter_mut()
            .for_each(|v| *v = (*v / (POOL * POOL) as f32).ln_1p());
        Ok(())
    }

    /// [`Self::compute_into`] into a new vector.
    pub fn compute(&self, wave: &[f32]) -> Result<Vec<f32>> {
        let mut out = vec![0.0; SPECTROGRAM_LEN];
        self.compute_into(wave, &mut out)?;
        Ok(out)
    }
}

/// The frames of [`Spectrogrammer::for_each_frame`] as a pulp operation, so that windowing
/// and magnitudes are compiled for each instruction set (the visitor too, where the compiler
/// inlines it; closures need not be). Elementwise IEEE operations in a fixed order: the same
/// bits on every CPU.
struct FramePass<'a, F> {
    spectrogrammer: &'a Spectrogrammer,
    left: &'a [f32],
    right: &'a [f32],
    frames: &'a mut [Complex32],
    scratch: &'a mut [Complex32],
    visit: F,
}

impl<F: FnMut(usize, &[f32; BINS], &[f32; BINS])> pulp::WithSimd for FramePass<'_, F> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let FramePass {
            spectrogrammer,
            left,
            right,
            frames,
            scratch,
            mut visit,
        } = self;
        let mut mags = [[0.0f32; BINS]; 2];
        let mut mirrored = [Complex32::ZERO; BINS];
        for first in (0..FRAMES).step_by(FRAME_BATCH) {
            let batch = FRAME_BATCH.min(FRAMES - first);
            let frames = &mut frames[..batch * N_FFT];
            for (f, frame) in (first..).zip(frames.chunks_exact_mut(N_FFT)) {
                spectrogrammer.window_frame(left, right, f, frame);
            }
            // The batch's frames in one call.
            spectrogrammer.fft.process_with_scratch(frames, scratch);
            for (f, z) in (first..).zip(frames.chunks_exact(N_FFT)) {
                split_magnitudes(z, &mut mirrored, &mut mags);
                visit(f, &mags[0], &mags[1]);
            }
        }
    }
}

/// Frames windowed and transformed together: 8 × 512 complex values (32 KB) stay in L1/L2
/// between the windowing, the FFT and the magnitudes.
const FRAME_BATCH: usize = 8;

/// Both channels' magnitudes of one frame's spectrum `z` of `left + i·right`: with
/// L[k] = (Z[k] + conj Z[N−k]) / 2 and R[k] = (Z[k] − conj Z[N−k]) / 2i, for k = 0 (Z[N] is
/// Z[0]) and 1..=N/2 (Z[N−k] runs down from Z[N−1] to Z[N/2]).
#[inline(always)]
fn split_magnitudes(
    z: &[Complex32],
    mirrored: &mut [Complex32; BINS],
    mags: &mut [[f32; BINS]; 2],
) {
    mirrored[0] = z[0].conj();
    for (m, b) in mirrored[1..].iter_mut().zip(z[N_FFT / 2..].iter().rev()) {
        *m = b.conj();
    }
    // Plain loops over arrays, so that they vectorise: squared magnitudes, then roots
    // (√(re² + im²), not `norm`'s hypot: several times faster, same to rounding).
    let [left, right] = mags;
    for (((a, b), l), r) in z[..BINS]
        .iter()
        .zip(mirrored.iter())
        .zip(left.iter_mut())
        .zip(right.iter_mut())
    {
        let (sum, diff) = (a + b, a - b);
        *l = sum.re * sum.re + sum.im * sum.im;
        *r = diff.re * diff.re + diff.im * diff.im;
    }
    for channel in [left, right] {
        for m in channel.iter_mut() {
            *m = 0.5 * m.sqrt();
        }
    }
}

/// Pooled frequency rows.
const POOLED_BINS: usize = SPECTROGRAM_SHAPE[1];

/// Adds each group of [`POOL`] bins of `frame`, summed left to right, to its pooled row (the
/// last group is bin 256 alone). Fixed-size groups, so that it vectorises.
#[inline(always)]
fn add_group_sums(frame: &[f32; BINS], column: &mut [f32; POOLED_BINS]) {
    let (groups, rest) = frame.as_chunks::<POOL>();
    for (c, g) in column.iter_mut().zip(groups) {
        *c += ((g[0] + g[1]) + g[2]) + g[3];
    }
    if let (Some(c), Some(&last)) = (column.last_mut(), rest.first()) {
        *c += last;
    }
}

/// The observation spectrogram of a 2 × 16 000 wave (`[channel][sample]`) with a shared planner.
pub fn spectrogram(wave: &[f32]) -> Result<Vec<f32>> {
    static PLANNER: OnceLock<Spectrogrammer> = OnceLock::new();
    PLANNER.get_or_init(Spectrogrammer::new).compute(wave)
}

/// Interleaves a [`crate::convolve::BinauralBlock`] into the `[channel][sample]` layout.
pub fn flatten_block(block: &[Vec<f32>; 2]) -> Vec<f32> {
    block.iter().flat_map(|c| c.iter().copied()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every frame equals a naive DFT of the zero-padded, windowed signal (the definition).
    #[test]
    fn magnitudes_match_a_naive_dft() {
        let signal: Vec<f32> = (0..BLOCK_LEN)
            .map(|n| ((n * 7919 % 1000) as f32 / 500.0) - 1.0)
            .collect();
        let mags = Spectrogrammer::new()
            .magnitudes(&signal)
            .expect("right length");
        assert_eq!(mags.len(), FRAMES);
        for &f in &[0usize, 1, 50, 99, 100] {
            for &k in &[0usize, 1, 37, 128, 256] {
                let (mut re, mut im) = (0.0f64, 0.0f64);
                for n in 0..N_FFT {
                    let at = (f * HOP + n) as isize - (N_FFT / 2) as isize;
                    let x = if at >= 0 && (at as usize) < BLOCK_LEN {
                        f64::from(signal[at as usize])
                    } else {
                        0.0
                    };
                    let w = if (56..456).contains(&n) {
                        0.5 - 0.5 * (std::f64::consts::TAU * (n - 56) as f64 / 400.0).cos()
                    } else {
                        0.0
                    };
                    let phase = -std::f64::consts::TAU * (k * n) as f64 / N_FFT as f64;
                    re += x * w * phase.cos();
                    im += x * w * phase.sin();
                }
                let expected = (re * re + im * im).sqrt() as f32;
                assert!(
                    (mags[f][k] - expected).abs() < 1e-3 * expected.max(1.0),
                    "frame {f} bin {k}"
                );
            }
        }
    }

    /// Both channels share each FFT; each must come out as if computed alone, even when one
    /// ear is 30 dB quieter than the other.
    #[test]
    fn each_channel_is_unaffected_by_the_other() {
        let signal = |seed: usize, gain: f32| -> Vec<f32> {
            (0..BLOCK_LEN)
                .map(|n| gain * (((n * seed) % 1000) as f32 / 500.0 - 0.7))
                .collect()
        };
        let (left, right) = (signal(7919, 1.0), signal(104_729, 0.03));
        let silence = vec![0.0; BLOCK_LEN];
        let both = spectrogram(&[left.clone(), right.clone()].concat()).expect("length");
        let alone_left = spectrogram(&[left, silence.clone()].concat()).expect("length");
        let alone_right = spectrogram(&[silence, right].concat()).expect("length");
        let half = SPECTROGRAM_LEN / 2;
        for (i, (&got, want)) in both
            .iter()
            .zip(alone_left[..half].iter().chain(&alone_right[half..]))
            .enumerate()
        {
            assert!(
                (got - want).abs() <= 1e-5 * want.max(1.0),
                "value {i}: {got} vs {want}"
            );
        }
        // The silent channel of a single-channel run holds only the other's rounding.
        let leak = alone_left[half..]
            .iter()
            .chain(&alone_right[..half])
            .fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(leak < 1e-4, "{leak}");
    }

    #[test]
    fn shape_and_a_pure_tone_peak() {
        assert_eq!(SPECTROGRAM_SHAPE, [2, 65, 26]);
        assert_eq!((FRAMES, BINS), (101, 257));
        let tone: Vec<f32> = (0..BLOCK_LEN)
            .map(|n| (std::f32::consts::TAU * 1000.0 * n as f32 / 16000.0).sin())
            .collect();
        let mags = Spectrogrammer::new()
            .magnitudes(&tone)
            .expect("right length");
        // 1 kHz is bin 32; a windowed unit sine peaks at sum(window)/2 = 100.
        let frame = &mags[50];
        let peak = frame
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|p| p.0);
        assert_eq!(peak, Some(32));
        assert!((frame[32] - 100.0).abs() < 1.0, "{}", frame[32]);
        // Zero padding: the first frame sees half a window of signal.
        assert!(mags[0][32] < 0.75 * frame[32]);
        let wave: Vec<f32> = tone.iter().chain(&tone).copied().collect();
        let spec = spectrogram(&wave).expect("right length");
        assert_eq!(spec.len(), 2 * 65 * 26);
        // Pooled bin 8 holds bins 32..36; frame group 12 holds frames 48..52.
        let expected = ((0..4)
            .map(|t| mags[48 + t][32..36].iter().sum::<f32>())
            .sum::<f32>()
            / 16.0)
            .ln_1p();
        assert!((spec[8 * 26 + 12] - expected).abs() < 1e-5);
        // The last pooled frequency row holds only bin 256 (three padded zero rows).
        let expected = ((0..4).map(|t| mags[t][256]).sum::<f32>() / 16.0).ln_1p();
        assert!((spec[64 * 26] - expected).abs() < 1e-5);
        assert!(spectrogram(&wave[..100]).is_err());
    }
}
