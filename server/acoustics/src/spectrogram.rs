//! The audio observation: a pooled log-magnitude binaural spectrogram, shape 2 × 65 × 26.
//!
//! Per channel: |STFT| with n_fft 512, hop 160, window length 400 (periodic Hann, zero-padded
//! centred in the 512-sample frame, as torch.stft and librosa do), centred frames: the 16 000
//! samples are padded with 256 **zeros** on each side (librosa ≥ 0.10's default
//! `pad_mode="constant"`; older librosa and torch.stft's default reflect instead), giving 101
//! frames × 257 bins. Then 4 × 4 mean pooling with zero padding (257 × 101 → 65 × 26: cells
//! beyond the edge count as zeros in the mean over 16), then log1p. Layout
//! `[channel][frequency bin 0..65][frame 0..26]`, row-major.

use std::sync::{Arc, OnceLock};

use realfft::num_complex::Complex32;
use realfft::{RealFftPlanner, RealToComplex};

use crate::convolve::BLOCK_LEN;
use crate::error::{AcousticsError, Result};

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
    fft: Arc<dyn RealToComplex<f32>>,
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
            fft: RealFftPlanner::<f32>::new().plan_fft_forward(N_FFT),
            window,
        }
    }

    /// Calls `visit(frame, magnitudes)` for each of the 101 frames of one channel of
    /// [`BLOCK_LEN`] samples, without allocating (stack frames, a per-thread FFT scratch).
    fn for_each_frame(
        &self,
        channel: &[f32],
        mut visit: impl FnMut(usize, &[f32; BINS]),
    ) -> Result<()> {
        if channel.len() != BLOCK_LEN {
            return Err(AcousticsError::WrongLength {
                what: "spectrogram channel",
                got: channel.len(),
                expected: BLOCK_LEN,
            });
        }
        thread_local! {
            static SCRATCH: std::cell::RefCell<Vec<Complex32>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        SCRATCH.with_borrow_mut(|scratch| {
            scratch.resize(self.fft.get_scratch_len(), Complex32::ZERO);
            let pad = N_FFT / 2;
            let mut frame = [0.0f32; N_FFT];
            let mut spectrum = [Complex32::ZERO; BINS];
            let mut mags = [0.0f32; BINS];
            for f in 0..FRAMES {
                match (f * HOP).checked_sub(pad) {
                    // Inside the signal: a plain windowed copy.
                    Some(start) if start + N_FFT <= channel.len() => {
                        let samples = &channel[start..start + N_FFT];
                        for ((x, s), w) in frame.iter_mut().zip(samples).zip(&self.window) {
                            *x = s * w;
                        }
                    }
                    _ => {
                        for (n, x) in frame.iter_mut().enumerate() {
                            // Index into the zero-padded signal.
                            let at = (f * HOP + n).checked_sub(pad);
                            let s = at.and_then(|i| channel.get(i)).copied().unwrap_or(0.0);
                            *x = s * self.window[n];
                        }
                    }
                }
                self.fft
                    .process_with_scratch(&mut frame, &mut spectrum, scratch)
                    .expect("buffers sized for the plan");
                // √(re² + im²), not `norm` (hypot): several times faster, same to rounding.
                for (m, c) in mags.iter_mut().zip(&spectrum) {
                    *m = (c.re * c.re + c.im * c.im).sqrt();
                }
                visit(f, &mags);
            }
        });
        Ok(())
    }

    /// |STFT| of one channel of [`BLOCK_LEN`] samples, `[frame][bin]` (101 × 257).
    pub fn magnitudes(&self, channel: &[f32]) -> Result<Vec<[f32; BINS]>> {
        let mut out = Vec::with_capacity(FRAMES);
        self.for_each_frame(channel, |_, mags| out.push(*mags))?;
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
        for (c, channel) in wave.chunks_exact(BLOCK_LEN).enumerate() {
            let plane = &mut out[c * fq * tq..(c + 1) * fq * tq];
            plane.iter_mut().for_each(|v| *v = 0.0);
            self.for_each_frame(channel, |t, frame| {
                for (k, m) in frame.iter().enumerate() {
                    plane[(k / POOL) * tq + t / POOL] += m;
                }
            })?;
            plane
                .iter_mut()
                .for_each(|v| *v = (*v / (POOL * POOL) as f32).ln_1p());
        }
        Ok(())
    }

    /// [`Self::compute_into`] into a new vector.
    pub fn compute(&self, wave: &[f32]) -> Result<Vec<f32>> {
        let mut out = vec![0.0; SPECTROGRAM_LEN];
        self.compute_into(wave, &mut out)?;
        Ok(out)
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
