//! Binaural rendering: a heading-independent [`Response`] becomes a 2-channel impulse response at
//! 16 kHz for a listener heading.
//!
//! - Each discrete arrival gets the HRIR of its direction relative to the listener (azimuth
//!   = scene azimuth − heading), its delay (fractional, by a linear phase), and its six band gains
//!   as a zero-phase filter (amplitude √gain interpolated in log-frequency between band centres),
//!   synthesised together in a 512-point spectrum.
//! - The late field becomes, per azimuth sector, a decaying noise tail: seeded white noise split
//!   into the six octave bands (brick-wall bands that sum back to white), each band scaled
//!   sample by sample so that its energy per histogram bin matches the histogram (linear
//!   interpolation of energy density between bin centres), then filtered by the sector's
//!   horizontal-plane HRIR. The noise bank is fixed by `noise_seed`; each source reads it at an
//!   offset derived from its position, so the tails of different sources are uncorrelated.

use std::sync::{Arc, OnceLock};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use realfft::num_complex::Complex32;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use crate::error::{AcousticsError, Result};
use crate::hrtf::HrirTable;
use crate::materials::{BAND_CENTRES_HZ, BAND_COUNT, Bands};
use crate::propagate::response::{LATE_AZIMUTH_BINS, Response, late_azimuth_bin_centre_rad};

/// Sample rate of everything this crate renders, Hz.
pub const SAMPLE_RATE_HZ: u32 = 16_000;

const SHORT_FFT: usize = 512;
/// Samples an arrival's zero-phase band filter may ring before its delay.
const PRE_DELAY: usize = 64;

/// A 2-channel impulse response at [`SAMPLE_RATE_HZ`]; both channels have the same length.
#[derive(Clone, Debug, PartialEq)]
pub struct BinauralIr {
    /// Left ear.
    pub left: Vec<f32>,
    /// Right ear.
    pub right: Vec<f32>,
}

impl BinauralIr {
    /// Length in samples.
    pub fn len(&self) -> usize {
        self.left.len()
    }

    /// Whether it has no samples.
    pub fn is_empty(&self) -> bool {
        self.left.is_empty()
    }

    /// The channels as `[left, right]`.
    pub fn channels(&self) -> [&[f32]; 2] {
        [&self.left, &self.right]
    }
}

/// Rendering parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderParams {
    /// Length of the late tail, seconds (the IR is this plus the HRIR length). Default 1.0.
    pub ir_duration_s: f32,
    /// Seed of the late-field noise bank. Default 0.
    pub noise_seed: u64,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            ir_duration_s: 1.0,
            noise_seed: 0,
        }
    }
}

type Spectra = [Vec<Complex32>; 2];

/// Renders binaural IRs from responses. Build once and share (`Sync`); FFT plans, HRTF spectra
/// and the noise bank are made once (the latter two lazily).
pub struct BinauralRenderer {
    table: Arc<HrirTable>,
    params: RenderParams,
    late_len: usize,
    ir_len: usize,
    long_len: usize,
    long_forward: Arc<dyn RealToComplex<f32>>,
    long_inverse: Arc<dyn ComplexToReal<f32>>,
    short_inverse: Arc<dyn ComplexToReal<f32>>,
    short_spectra: Vec<Spectra>,
    long_spectra: Vec<OnceLock<Spectra>>,
    noise: OnceLock<Vec<f32>>,
}

impl std::fmt::Debug for BinauralRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BinauralRenderer")
            .field("params", &self.params)
            .field("ir_len", &self.ir_len)
            .finish()
    }
}

fn spectrum_of(fft: &dyn RealToComplex<f32>, taps: &[f32]) -> Vec<Complex32> {
    let mut input = fft.make_input_vec();
    let n = taps.len().min(input.len());
    input[..n].copy_from_slice(&taps[..n]);
    let mut out = fft.make_output_vec();
    // Lengths come from the plan itself, so this cannot fail.
    fft.process(&mut input, &mut out)
        .expect("buffers made by the plan");
    out
}

fn inverse_into(fft: &dyn ComplexToReal<f32>, spectrum: &mut [Complex32], out: &mut [f32]) {
    if let Some(first) = spectrum.first_mut() {
        first.im = 0.0;
    }
    if let Some(last) = spectrum.last_mut() {
        last.im = 0.0;
    }
    fft.process(spectrum, out)
        .expect("buffers made by the plan");
}

/// Upper edge (Hz) of each octave band: geometric means of neighbouring centres; the last band
/// runs to Nyquist.
pub(crate) fn band_upper_edges_hz() -> Bands {
    std::array::from_fn(|b| {
        if b + 1 < BAND_COUNT {
            (BAND_CENTRES_HZ[b] * BAND_CENTRES_HZ[b + 1]).sqrt()
        } else {
            SAMPLE_RATE_HZ as f32 / 2.0
        }
    })
}

/// Amplitude at `f_hz` of the zero-phase filter with energy gains `gains` per band.
fn band_amplitude(gains: &Bands, f_hz: f32) -> f32 {
    let amp = gains.map(|g| g.max(0.0).sqrt());
    if f_hz <= BAND_CENTRES_HZ[0] {
        return amp[0];
    }
    if f_hz >= BAND_CENTRES_HZ[BAND_COUNT - 1] {
        return amp[BAND_COUNT - 1];
    }
    let x = (f_hz / BAND_CENTRES_HZ[0]).log2();
    let i = (x.floor() as usize).min(BAND_COUNT - 2);
    let w = x - i as f32;
    amp[i] * (1.0 - w) + amp[i + 1] * w
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl BinauralRenderer {
    /// A renderer with the embedded KEMAR HRIRs.
    pub fn new(params: RenderParams) -> Result<Self> {
        Self::with_table(HrirTable::kemar().clone(), params)
    }

    /// A renderer with another HRIR table (it must be at 16 kHz).
    pub fn with_table(table: HrirTable, params: RenderParams) -> Result<Self> {
        if table.sample_rate_hz() != SAMPLE_RATE_HZ {
            return Err(AcousticsError::InvalidParameter {
                name: "HRIR sample rate",
                value: f64::from(table.sample_rate_hz()),
                allowed: "16000 Hz",
            });
        }
        if !(params.ir_duration_s > 0.0 && params.ir_duration_s <= 10.0) {
            return Err(AcousticsError::InvalidParameter {
                name: "ir_duration_s",
                value: f64::from(params.ir_duration_s),
                allowed: "(0, 10] s",
            });
        }
        let late_len = (params.ir_duration_s * SAMPLE_RATE_HZ as f32).round() as usize;
        let ir_len = late_len + table.taps();
        let long_len = (ir_len + table.taps()).next_power_of_two();
        let mut planner = RealFftPlanner::<f32>::new();
        let short_forward = planner.plan_fft_forward(SHORT_FFT);
        let short_spectra = (0..table.direction_count())
            .map(|d| {
                table
                    .hrir(d)
                    .map(|taps| spectrum_of(short_forward.as_ref(), taps))
            })
            .collect();
        let long_spectra = (0..table.direction_count())
            .map(|_| OnceLock::new())
            .collect();
        Ok(BinauralRenderer {
            long_forward: planner.plan_fft_forward(long_len),
            long_inverse: planner.plan_fft_inverse(long_len),
            short_inverse: planner.plan_fft_inverse(SHORT_FFT),
            table: Arc::new(table),
            params,
            late_len,
            ir_len,
            long_len,
            short_spectra,
            long_spectra,
            noise: OnceLock::new(),
        })
    }

    /// Length in samples of every IR this renderer makes.
    pub fn ir_len(&self) -> usize {
        self.ir_len
    }

    /// The HRIR table in use.
    pub fn hrir_table(&self) -> &HrirTable {
        &self.table
    }

    fn long_spectrum(&self, direction: usize) -> &Spectra {
        self.long_spectra[direction].get_or_init(|| {
            self.table
                .hrir(direction)
                .map(|t| spectrum_of(self.long_forward.as_ref(), t))
        })
    }

    /// Noise bank `[sector][band][2 · late_len]`: unit-variance white noise per sector, split
    /// into octave bands.
    fn noise_bank(&self) -> &[f32] {
        self.noise.get_or_init(|| {
            let span = 2 * self.late_len;
            let n = span.next_power_of_two();
            let mut planner = RealFftPlanner::<f32>::new();
            let (forward, inverse) = (planner.plan_fft_forward(n), planner.plan_fft_inverse(n));
            let edges = band_upper_edges_hz();
            let mut bank = Vec::with_capacity(LATE_AZIMUTH_BINS * BAND_COUNT * span);
            let mut out = vec![0.0f32; n];
            for sector in 0..LATE_AZIMUTH_BINS {
                let mut rng = ChaCha8Rng::seed_from_u64(self.params.noise_seed);
                rng.set_stream(sector as u64);
                let white: Vec<f32> = (0..n)
                    .map(|_| rng.random_range(-3f32.sqrt()..3f32.sqrt()))
                    .collect();
                let spectrum = spectrum_of(forward.as_ref(), &white);
                let mut lower = 0.0f32;
                for upper in edges {
                    let mut band: Vec<Complex32> = spectrum
                        .iter()
                        .enumerate()
                        .map(|(k, &c)| {
                            let f = k as f32 * SAMPLE_RATE_HZ as f32 / n as f32;
                            if f >= lower && (f < upper || upper >= SAMPLE_RATE_HZ as f32 / 2.0) {
                                c
                            } else {
                                Complex32::ZERO
                            }
                        })
                        .collect();
                    inverse_into(inverse.as_ref(), &mut band, &mut out);
                    bank.extend(out[..span].iter().map(|v| v / n as f32));
                    lower = upper;
                }
            }
            bank
        })
    }

    /// Renders the IR heard by a listener at the response's receiver facing `heading_rad`
    /// (scene frame, counter-clockwise from +x).
    pub fn render(&self, response: &Response, heading_rad: f32) -> Result<BinauralIr> {
        if !heading_rad.is_finite() {
            return Err(AcousticsError::NotFinite {
                what: "heading_rad",
                value: f64::from(heading_rad),
            });
        }
        let bin_s = response.late.bin_s;
        if !(bin_s.is_finite() && bin_s >= 1e-4) {
            return Err(AcousticsError::InvalidParameter {
                name: "response.late.bin_s",
                value: f64::from(bin_s),
                allowed: "finite, ≥ 0.0001 s",
            });
        }
        let finite = |v: &f32| v.is_finite();
        let arrivals_ok = response.arrivals.iter().all(|a| {
            a.delay_s.is_finite()
                && a.delay_s >= 0.0
                && a.gain_per_band.iter().all(finite)
                && a.direction.iter().all(finite)
        });
        if !arrivals_ok || !response.late.energy.iter().all(finite) {
            return Err(AcousticsError::NotFinite {
                what: "response value",
                value: f64::NAN,
            });
        }
        let mut spectra = [
            vec![Complex32::ZERO; self.long_len / 2 + 1],
            vec![Complex32::ZERO; self.long_len / 2 + 1],
        ];
        self.add_late(response, heading_rad, &mut spectra);
        let mut channels = [vec![0.0f32; self.long_len], vec![0.0f32; self.long_len]];
        let scale = 1.0 / self.long_len as f32;
        for (spectrum, out) in spectra.iter_mut().zip(channels.iter_mut()) {
            inverse_into(self.long_inverse.as_ref(), spectrum, out);
            out.truncate(self.ir_len);
            out.iter_mut().for_each(|v| *v *= scale);
        }
        self.add_arrivals(response, heading_rad, &mut channels);
        let [left, right] = channels;
        Ok(BinauralIr { left, right })
    }

    fn add_arrivals(&self, response: &Response, heading_rad: f32, channels: &mut [Vec<f32>; 2]) {
        let bins = SHORT_FFT / 2 + 1;
        let mut spectrum = vec![Complex32::ZERO; bins];
        let mut taps = vec![0.0f32; SHORT_FFT];
        for arrival in &response.arrivals {
            let delay = arrival.delay_s * SAMPLE_RATE_HZ as f32;
            let whole = delay.floor();
            let frac = delay - whole;
            let whole = whole as isize;
            if whole >= self.ir_len as isize {
                continue;
            }
            let direction = self
                .table
                .nearest_direction(arrival.azimuth_rad() - heading_rad, arrival.elevation_rad());
            for (ear, out) in channels.iter_mut().enumerate() {
                let hrtf = &self.short_spectra[direction][ear];
                for (k, s) in spectrum.iter_mut().enumerate() {
                    let f = k as f32 * SAMPLE_RATE_HZ as f32 / SHORT_FFT as f32;
                    let phase = -std::f32::consts::TAU * k as f32 * (frac + PRE_DELAY as f32)
                        / SHORT_FFT as f32;
                    *s = hrtf[k]
                        * band_amplitude(&arrival.gain_per_band, f)
                        * Complex32::from_polar(1.0, phase);
                }
                inverse_into(self.short_inverse.as_ref(), &mut spectrum, &mut taps);
                let start = whole - PRE_DELAY as isize;
                for (i, &t) in taps.iter().enumerate() {
                    let at = start + i as isize;
                    if at >= 0 && (at as usize) < out.len() {
                        out[at as usize] += t / SHORT_FFT as f32;
                    }
                }
            }
        }
    }

    fn add_late(&self, response: &Response, heading_rad: f32, spectra: &mut [Vec<Complex32>; 2]) {
        let late = &response.late;
        let bins = late.bins();
        if bins == 0 || late.energy.iter().all(|&e| e <= 0.0) {
            return;
        }
        let noise = self.noise_bank();
        let span = 2 * self.late_len;
        let bits = response
            .source_m
            .iter()
            .fold(self.params.noise_seed, |h, v| {
                splitmix64(h ^ u64::from(v.to_bits()))
            });
        let offset = (bits % self.late_len.max(1) as u64) as usize;
        let bin_samples = late.bin_s * SAMPLE_RATE_HZ as f32;
        let mut signal = self.long_forward.make_input_vec();
        let mut spectrum = self.long_forward.make_output_vec();
        for sector in 0..LATE_AZIMUTH_BINS {
            let density: Vec<[f32; BAND_COUNT]> = (0..bins)
                .map(|i| std::array::from_fn(|b| late.energy_at(i, sector, b) / bin_samples))
                .collect();
            if density.iter().all(|d| d.iter().all(|&e| e <= 0.0)) {
                continue;
            }
            signal.iter_mut().for_each(|v| *v = 0.0);
            for (t, out) in signal.iter_mut().take(self.late_len).enumerate() {
                let x = t as f32 / bin_samples - 0.5;
                let i0 = x.floor().max(0.0) as usize;
                let (lo, hi) = (i0.min(bins - 1), (i0 + 1).min(bins - 1));
                let w = (x - i0 as f32).clamp(0.0, 1.0);
                let mut acc = 0.0f32;
                for b in 0..BAND_COUNT {
                    let d = density[lo][b] * (1.0 - w) + density[hi][b] * w;
                    if d > 0.0 {
                        acc += d.sqrt() * noise[(sector * BAND_COUNT + b) * span + offset + t];
                    }
                }
                *out = acc;
            }
            self.long_forward
                .process(&mut signal, &mut spectrum)
                .expect("buffers made by the plan");
            let azimuth = late_azimuth_bin_centre_rad(sector) - heading_rad;
            let hrtf = self.long_spectrum(self.table.nearest_direction(azimuth, 0.0));
            for (ear, acc) in spectra.iter_mut().enumerate() {
                for ((a, s), h) in acc.iter_mut().zip(&spectrum).zip(&hrtf[ear]) {
                    *a += s * h;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagate::response::{Arrival, LateField};

    fn response() -> Response {
        Response {
            source_m: [1.0, 0.0, 1.5],
            receiver_m: [0.0, 0.0, 1.5],
            arrivals: vec![Arrival {
                delay_s: 0.003,
                gain_per_band: [1.0; BAND_COUNT],
                direction: [1.0, 0.0, 0.0],
                order: 0,
            }],
            late: LateField::zeros(0.01, 100),
        }
    }

    #[test]
    fn a_flat_direct_arrival_renders_the_frontal_hrir_at_its_delay() {
        let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
        let ir = renderer.render(&response(), 0.0).expect("renders");
        assert_eq!(ir.len(), renderer.ir_len());
        let [hl, hr] = renderer.hrir_table().hrir_towards(0.0, 0.0);
        // 3 ms = 48 samples; flat band gains leave the HRIR itself (up to the FFT's rounding).
        for (rendered, hrir) in [(&ir.left, hl), (&ir.right, hr)] {
            for (k, &h) in hrir.iter().enumerate() {
                assert!(
                    (rendered[48 + k] - h).abs() < 1e-3,
                    "tap {k}: {} vs {h}",
                    rendered[48 + k]
                );
            }
            assert!(
                rendered[..40].iter().all(|v| v.abs() < 1e-3),
                "nothing before the arrival"
            );
        }
    }

    #[test]
    fn corrupt_responses_and_headings_are_errors() {
        let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
        assert!(renderer.render(&response(), f32::NAN).is_err());
        let mut bad = response();
        bad.late.bin_s = 0.0;
        assert!(renderer.render(&bad, 0.0).is_err());
        let mut bad = response();
        bad.arrivals[0].delay_s = f32::INFINITY;
        assert!(renderer.render(&bad, 0.0).is_err());
        assert!(
            BinauralRenderer::new(RenderParams {
                ir_duration_s: 0.0,
                noise_seed: 0
            })
            .is_err()
        );
    }
}
