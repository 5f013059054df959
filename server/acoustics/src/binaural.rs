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
//!
//! Everything is summed in the frequency domain of one long FFT (a power of two ≥ 1 s + the
//! IR): [`BinauralRenderer::render_spectra`] returns those spectra, ready for overlap-save of one
//! second, for several headings at once — the sector tails, their FFTs and the arrivals' band
//! and delay filters do not depend on the heading; only the HRIR directions do.
//! [`BinauralRenderer::render`] is the inverse FFT of one heading's spectra.
//!
//! Speed: a render is dominated by the late field (per sector, the noise shaping and a long
//! FFT; per heading and ear, the sum of sector spectra times HRTFs). The two loops run with the
//! widest SIMD the CPU has, through pulp's runtime dispatch (the HRTF and sector spectra are
//! kept split into real and imaginary parts for it); both are elementwise, so they give the
//! same bits as the plain loops on any CPU. Real signals go through the long FFT in pairs (two
//! sectors, or a heading's two ears: `pair_fft`). Work buffers are per thread, and
//! [`BinauralRenderer::render_spectra_into`] writes into the caller's buffers.

use std::sync::{Arc, OnceLock};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use realfft::num_complex::Complex32;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use crate::dsp::pair_fft::{PairBuffers, PairFft};
use crate::dsp::split_spectrum::{ProductSum, SplitSpectrum, add_product_sums};
use crate::error::{AcousticsError, Result};
use crate::hrtf::HrirTable;
use crate::materials::{BAND_CENTRES_HZ, BAND_COUNT, Bands};
use crate::propagate::response::{LATE_AZIMUTH_BINS, Response, late_azimuth_bin_centre_rad};
use crate::signal::{BLOCK_LEN, SAMPLE_RATE_HZ};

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

/// The spectra `[left, right]` of a binaural IR zero-padded to [`BinauralRenderer::fft_len`]
/// (real-FFT bins, unnormalised: the inverse FFT divided by the length is the IR).
pub type IrSpectra = [Vec<Complex32>; 2];

/// Per-thread work buffers of a render: two real signals of the long FFT's length, the pair
/// FFT's buffers and the late-field sectors' spectra (a pool: the first ones of a render are
/// its sounding sectors'), so that renders do not allocate (and page-fault) each time.
#[derive(Default)]
struct RenderBuffers {
    a: Vec<f32>,
    b: Vec<f32>,
    pair: PairBuffers,
    sector_spectra: Vec<SplitSpectrum>,
    /// The late field's time interpolation for the last histogram layout seen (every
    /// response of a scene has the same one).
    interpolation: Option<Interpolation>,
}

/// How each sample of a late tail interpolates the energy histogram: for one bin width
/// (`bin_s` bits) and bin count.
struct Interpolation {
    bin_s_bits: u32,
    bins: usize,
    /// `(start, end, lower bin, upper bin)`: runs of samples between the same two bin centres.
    runs: Vec<(usize, usize, usize, usize)>,
    /// Per sample, the upper bin's weight.
    weights: Vec<f32>,
}

impl Interpolation {
    fn new(bin_s: f32, bins: usize, late_len: usize) -> Interpolation {
        let bin_samples = bin_s * SAMPLE_RATE_HZ as f32;
        let mut runs: Vec<(usize, usize, usize, usize)> = Vec::new();
        let mut weights = vec![0.0f32; late_len];
        for (t, weight) in weights.iter_mut().enumerate() {
            let x = t as f32 / bin_samples - 0.5;
            let i0 = x.floor().max(0.0) as usize;
            let (lo, hi) = (i0.min(bins - 1), (i0 + 1).min(bins - 1));
            *weight = (x - i0 as f32).clamp(0.0, 1.0);
            match runs.last_mut() {
                Some(run) if run.2 == lo && run.3 == hi => run.1 = t + 1,
                _ => runs.push((t, t + 1, lo, hi)),
            }
        }
        Interpolation {
            bin_s_bits: bin_s.to_bits(),
            bins,
            runs,
            weights,
        }
    }
}

thread_local! {
    static RENDER_BUFFERS: std::cell::RefCell<RenderBuffers> =
        std::cell::RefCell::new(RenderBuffers::default());
}

/// One discrete arrival, prepared for rendering at any heading.
struct ArrivalFilter {
    azimuth_rad: f32,
    elevation_rad: f32,
    /// Sample at which its short synthesis frame starts (its whole delay − [`PRE_DELAY`]).
    start: isize,
    /// Band gains (zero-phase) times the fractional delay, on the short FFT's bins.
    filter: Vec<Complex32>,
}

/// Renders binaural IRs from responses. Build once and share (`Sync`); FFT plans, HRTF spectra
/// and the noise bank are made once (the latter two lazily).
pub struct BinauralRenderer {
    table: Arc<HrirTable>,
    params: RenderParams,
    late_len: usize,
    ir_len: usize,
    long_len: usize,
    long_forward: Arc<dyn RealToComplex<f32>>,
    /// The long FFT for pairs of real signals (both ears of a heading, two sectors).
    long_pair: PairFft,
    long_inverse: Arc<dyn ComplexToReal<f32>>,
    short_inverse: Arc<dyn ComplexToReal<f32>>,
    short_spectra: Vec<Spectra>,
    /// Per short-FFT bin: the two bands and the weight of [`band_weights`].
    short_band_weights: Vec<(usize, usize, f32)>,
    /// Per HRIR direction, both ears' long-FFT spectra (split, for the late field).
    long_spectra: Vec<OnceLock<[SplitSpectrum; 2]>>,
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

/// The zero-phase band filter's amplitude at `f_hz` is `amp[lo]·(1 − w) + amp[hi]·w` with
/// `amp` = √gain per band (linear in log-frequency between band centres, flat outside):
/// returns `(lo, hi, w)`.
fn band_weights(f_hz: f32) -> (usize, usize, f32) {
    if f_hz <= BAND_CENTRES_HZ[0] {
        return (0, 0, 0.0);
    }
    if f_hz >= BAND_CENTRES_HZ[BAND_COUNT - 1] {
        return (BAND_COUNT - 1, BAND_COUNT - 1, 0.0);
    }
    let x = (f_hz / BAND_CENTRES_HZ[0]).log2();
    let i = (x.floor() as usize).min(BAND_COUNT - 2);
    (i, i + 1, x - i as f32)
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
        // Long enough for the late field's linear convolution with an HRIR, and for
        // overlap-save of one second through the IR.
        let long_len = (ir_len + table.taps())
            .max(BLOCK_LEN + ir_len - 1)
            .next_power_of_two();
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
            long_pair: PairFft::new(long_len),
            long_inverse: planner.plan_fft_inverse(long_len),
            short_inverse: planner.plan_fft_inverse(SHORT_FFT),
            table: Arc::new(table),
            params,
            late_len,
            ir_len,
            long_len,
            short_spectra,
            short_band_weights: (0..SHORT_FFT / 2 + 1)
                .map(|k| band_weights(k as f32 * SAMPLE_RATE_HZ as f32 / SHORT_FFT as f32))
                .collect(),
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

    fn long_spectrum(&self, direction: usize) -> &[SplitSpectrum; 2] {
        self.long_spectra[direction].get_or_init(|| {
            self.table.hrir(direction).map(|t| {
                SplitSpectrum::from_interleaved(&spectrum_of(self.long_forward.as_ref(), t))
            })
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

    /// Length of the FFT whose spectra [`Self::render_spectra`] returns: a power of two at
    /// least one second ([`BLOCK_LEN`]) plus the IR, so that multiplying by the spectrum of a
    /// window of that length and keeping its last second is exact linear convolution
    /// (overlap-save).
    pub fn fft_len(&self) -> usize {
        self.long_len
    }

    /// Renders the IR heard by a listener at the response's receiver facing `heading_rad`
    /// (scene frame, counter-clockwise from +x): the inverse FFT of
    /// [`Self::render_spectra`]'s spectrum, cut to [`Self::ir_len`].
    pub fn render(&self, response: &Response, heading_rad: f32) -> Result<BinauralIr> {
        let spectra = self.render_spectra(response, &[heading_rad])?;
        let mut channels = [vec![0.0f32; self.long_len], vec![0.0f32; self.long_len]];
        let scale = 1.0 / self.long_len as f32;
        for (mut spectrum, out) in spectra.into_iter().flatten().zip(channels.iter_mut()) {
            inverse_into(self.long_inverse.as_ref(), &mut spectrum, out);
            out.truncate(self.ir_len);
            out.iter_mut().for_each(|v| *v *= scale);
        }
        let [left, right] = channels;
        Ok(BinauralIr { left, right })
    }

    /// The spectra (`[left, right]`, [`Self::fft_len`]-point real FFT, unnormalised) of the
    /// IRs heard at the response's receiver facing each of `headings_rad`. The heading-
    /// independent work — the late field's sector noise and its FFTs, the arrivals' band and
    /// delay filters — is done once for all headings.
    pub fn render_spectra(
        &self,
        response: &Response,
        headings_rad: &[f32],
    ) -> Result<Vec<IrSpectra>> {
        let mut out = vec![[Vec::new(), Vec::new()]; headings_rad.len()];
        self.render_spectra_into(response, headings_rad, &mut out)?;
        Ok(out)
    }

    /// [`Self::render_spectra`] into `out`, one [`IrSpectra`] per heading (each spectrum is
    /// resized to `fft_len / 2 + 1` bins and overwritten: buffers from earlier renders can be
    /// reused, so that a render allocates no large buffer).
    pub fn render_spectra_into(
        &self,
        response: &Response,
        headings_rad: &[f32],
        out: &mut [IrSpectra],
    ) -> Result<()> {
        if out.len() != headings_rad.len() {
            return Err(AcousticsError::WrongLength {
                what: "spectra per heading",
                got: out.len(),
                expected: headings_rad.len(),
            });
        }
        for &heading_rad in headings_rad {
            if !heading_rad.is_finite() {
                return Err(AcousticsError::NotFinite {
                    what: "heading_rad",
                    value: f64::from(heading_rad),
                });
            }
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
        RENDER_BUFFERS
            .with_borrow_mut(|buffers| self.render_with(buffers, response, headings_rad, out));
        Ok(())
    }

    /// [`Self::render_spectra_into`] with valid input, in a thread's work buffers.
    fn render_with(
        &self,
        buffers: &mut RenderBuffers,
        response: &Response,
        headings_rad: &[f32],
        out: &mut [IrSpectra],
    ) {
        let sounding = self.late_sector_spectra(response, buffers);
        let RenderBuffers {
            a,
            b,
            pair,
            sector_spectra,
            ..
        } = buffers;
        let sectors: Vec<(usize, &SplitSpectrum)> =
            sounding.into_iter().zip(sector_spectra.iter()).collect();
        let filters = self.arrival_filters(response);
        let bins = self.long_len / 2 + 1;
        // The arrivals' spectrum per heading and ear, which the late field is then added to.
        for (&heading_rad, [left, right]) in headings_rad.iter().zip(out.iter_mut()) {
            if filters.is_empty() {
                for spectrum in [&mut *left, &mut *right] {
                    spectrum.clear();
                    spectrum.resize(bins, Complex32::ZERO);
                }
                continue;
            }
            for (ear, taps) in [(0, &mut *a), (1, &mut *b)] {
                taps.clear();
                taps.resize(self.ir_len, 0.0);
                self.add_arrivals(&filters, heading_rad, ear, taps);
            }
            self.long_pair.spectra(a, b, pair, left, right);
        }
        // Late field: per heading and ear, the sum over sectors of the sector's spectrum times
        // the HRTF of its direction relative to the heading.
        let hrtfs: Vec<Vec<&[SplitSpectrum; 2]>> = headings_rad
            .iter()
            .map(|&heading_rad| {
                sectors
                    .iter()
                    .map(|(sector, _)| {
                        let azimuth = late_azimuth_bin_centre_rad(*sector) - heading_rad;
                        self.long_spectrum(self.table.nearest_direction(azimuth, 0.0))
                    })
                    .collect()
            })
            .collect();
        let mut sums = Vec::with_capacity(2 * out.len());
        for (spectra, hrtfs) in out.iter_mut().zip(&hrtfs) {
            for (ear, acc) in spectra.iter_mut().enumerate() {
                let terms = sectors
                    .iter()
                    .zip(hrtfs)
                    .map(|(&(_, spectrum), hrtf)| (spectrum, &hrtf[ear]))
                    .collect();
                sums.push(ProductSum { acc, terms });
            }
        }
        add_product_sums(&mut sums);
    }

    /// Per arrival within the IR: its HRIR direction inputs, whole delay and heading-
    /// independent band × fractional-delay filter on the short FFT's bins.
    fn arrival_filters(&self, response: &Response) -> Vec<ArrivalFilter> {
        let bins = SHORT_FFT / 2 + 1;
        let mut filters = Vec::with_capacity(response.arrivals.len());
        for arrival in &response.arrivals {
            let delay = arrival.delay_s * SAMPLE_RATE_HZ as f32;
            let whole = delay.floor();
            let frac = delay - whole;
            let whole = whole as isize;
            if whole >= self.ir_len as isize {
                continue;
            }
            let amp = arrival.gain_per_band.map(|g| g.max(0.0).sqrt());
            let filter = (0..bins)
                .map(|k| {
                    let (lo, hi, w) = self.short_band_weights[k];
                    let phase = -std::f32::consts::TAU * k as f32 * (frac + PRE_DELAY as f32)
                        / SHORT_FFT as f32;
                    (amp[lo] * (1.0 - w) + amp[hi] * w) * Complex32::from_polar(1.0, phase)
                })
                .collect();
            filters.push(ArrivalFilter {
                azimuth_rad: arrival.azimuth_rad(),
                elevation_rad: arrival.elevation_rad(),
                start: whole - PRE_DELAY as isize,
                filter,
            });
        }
        filters
    }

    /// Adds every arrival's HRIR (direction relative to `heading_rad`) through its filter at its
    /// delay into one ear's taps.
    fn add_arrivals(
        &self,
        filters: &[ArrivalFilter],
        heading_rad: f32,
        ear: usize,
        out: &mut [f32],
    ) {
        let mut spectrum = vec![Complex32::ZERO; SHORT_FFT / 2 + 1];
        let mut taps = vec![0.0f32; SHORT_FFT];
        for arrival in filters {
            let direction = self
                .table
                .nearest_direction(arrival.azimuth_rad - heading_rad, arrival.elevation_rad);
            let hrtf = &self.short_spectra[direction][ear];
            for ((s, h), g) in spectrum.iter_mut().zip(hrtf).zip(&arrival.filter) {
                *s = h * g;
            }
            inverse_into(self.short_inverse.as_ref(), &mut spectrum, &mut taps);
            for (i, &t) in taps.iter().enumerate() {
                let at = arrival.start + i as isize;
                if at >= 0 && (at as usize) < out.len() {
                    out[at as usize] += t / SHORT_FFT as f32;
                }
            }
        }
    }

    /// The long spectrum of each late-field sector's mono noise tail, for the sectors with
    /// energy: returns those sectors, in order; their spectra are the first of
    /// `buffers.sector_spectra`.
    fn late_sector_spectra(&self, response: &Response, buffers: &mut RenderBuffers) -> Vec<usize> {
        let late = &response.late;
        let bins = late.bins();
        if bins == 0 || late.energy.iter().all(|&e| e <= 0.0) {
            return Vec::new();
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
        let RenderBuffers {
            a,
            b,
            pair,
            sector_spectra,
            interpolation,
        } = buffers;
        let Interpolation { runs, weights, .. } = match interpolation {
            Some(i) if i.bin_s_bits == late.bin_s.to_bits() && i.bins == bins => i,
            _ => interpolation.insert(Interpolation::new(late.bin_s, bins, self.late_len)),
        };
        let density = |sector: usize| -> Vec<[f32; BAND_COUNT]> {
            (0..bins)
                .map(|i| std::array::from_fn(|b| late.energy_at(i, sector, b) / bin_samples))
                .collect()
        };
        let sounding: Vec<(usize, Vec<[f32; BAND_COUNT]>)> = (0..LATE_AZIMUTH_BINS)
            .map(|sector| (sector, density(sector)))
            .filter(|(_, d)| d.iter().any(|d| d.iter().any(|&e| e > 0.0)))
            .collect();
        let shape = |sector: usize, density: &[[f32; BAND_COUNT]], signal: &mut Vec<f32>| {
            signal.clear();
            signal.resize(self.late_len, 0.0);
            pulp::Arch::new().dispatch(ShapeNoise {
                signal,
                noise: std::array::from_fn(|b| {
                    &noise[(sector * BAND_COUNT + b) * span + offset..][..self.late_len]
                }),
                runs,
                weights,
                density,
            });
        };
        // Two sectors per FFT.
        let pool = sounding.len().next_multiple_of(2);
        if sector_spectra.len() < pool {
            sector_spectra.resize_with(pool, SplitSpectrum::default);
        }
        let (pairs, _) = sector_spectra.as_chunks_mut::<2>();
        for (two, [first, second]) in sounding.chunks(2).zip(pairs) {
            shape(two[0].0, &two[0].1, a);
            b.clear();
            if let Some((sector, density)) = two.get(1) {
                shape(*sector, density, b);
            }
            self.long_pair.split_spectra(a, b, pair, first, second);
        }
        sounding.into_iter().map(|(sector, _)| sector).collect()
    }
}

/// Adds one late-field sector's octave bands of noise, each scaled sample by sample by the
/// square root of its energy density (interpolated linearly between histogram bin centres),
/// into `signal`: band by band, so that each sample sums its bands in order from zero. A pulp
/// operation, compiled for each instruction set (elementwise, so the same bits on any CPU).
struct ShapeNoise<'a> {
    signal: &'a mut [f32],
    /// Per band, the noise from the source's offset on.
    noise: [&'a [f32]; BAND_COUNT],
    /// `(start, end, lower bin, upper bin)`: runs of samples between the same two bin centres.
    runs: &'a [(usize, usize, usize, usize)],
    /// Per sample, the upper bin's interpolation weight.
    weights: &'a [f32],
    /// Per histogram bin, the energy density of each band.
    density: &'a [[f32; BAND_COUNT]],
}

impl pulp::WithSimd for ShapeNoise<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for (b, band) in self.noise.iter().enumerate() {
            for &(start, end, lo, hi) in self.runs {
                let (d0, d1) = (self.density[lo][b], self.density[hi][b]);
                if d0 <= 0.0 && d1 <= 0.0 {
                    continue;
                }
                for ((out, &w), &n) in self.signal[start..end]
                    .iter_mut()
                    .zip(&self.weights[start..end])
                    .zip(&band[start..end])
                {
                    let d = d0 * (1.0 - w) + d1 * w;
                    *out += d.max(0.0).sqrt() * n;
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
    fn headings_rendered_together_equal_headings_rendered_alone() {
        let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
        let mut r = response();
        // A late field in three sectors, so the shared sector spectra matter.
        let bins = r.late.bins();
        for (i, e) in r.late.energy.iter_mut().enumerate() {
            let (bin, sector) = (i / (LATE_AZIMUTH_BINS * BAND_COUNT), (i / BAND_COUNT) % 8);
            if [1, 4, 6].contains(&sector) {
                *e = 0.01 * (-(bin as f32) / bins as f32 * 8.0).exp();
            }
        }
        let headings = [0.0, 1.0, std::f32::consts::PI, -2.0];
        let together = renderer.render_spectra(&r, &headings).expect("renders");
        assert_eq!(together.len(), 4);
        for (&h, spectra) in headings.iter().zip(&together) {
            let alone = renderer.render_spectra(&r, &[h]).expect("renders");
            assert!(alone[0] == *spectra, "heading {h}");
            assert_eq!(spectra[0].len(), renderer.fft_len() / 2 + 1);
        }
        assert!(together[0] != together[2], "turning changes what is heard");
        assert!(renderer.fft_len() >= BLOCK_LEN + renderer.ir_len() - 1);
        assert!(renderer.render_spectra(&r, &[0.0, f32::NAN]).is_err());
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
