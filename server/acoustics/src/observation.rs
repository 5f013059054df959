//! The audio observation: what a listener hears during one step's second, as the 2×65×26
//! spectrogram (and, on request, the binaural second it is made from).
//!
//! A [`Soundscape`] is what every listener of one scene shares: the responses from each
//! source to each receiver, the spectra of each looped clip's windows, the renderer and two
//! in-memory caches. [`Ears`] are one listener's work buffers; [`Ears::hear`] is the whole
//! observation step for one listener, given its receiver, heading and the sources that sound
//! with their clip seconds ([`Sounding`]).
//!
//! What is heard is the steady state of the looped clips: for each sounding source, its clip's
//! second (looped) through the binaural IR of the listener's receiver and heading, with the
//! tail of the earlier seconds through the same IR; the sources are summed. It is computed by
//! overlap-save in the frequency domain, exactly the linear convolution with the IR (the
//! window, [`BinauralRenderer::fft_len`] samples, is longer than the IR plus one second):
//!
//! - the FFT of the window of each looped clip ending at each of its seconds, once per source
//!   ([`Soundscape::new`]);
//! - the IR spectra straight from the renderer, which works in the frequency domain, for the
//!   four headings of a (source, receiver) at once (they share the late field's noise spectra
//!   and the arrivals' filters), packed at half precision ([`HalfSpectrum`]: 11 significant
//!   bits per bin, so a cache of the same memory holds twice the sets) — every render is
//!   packed, cached or not, so what is heard never depends on the cache;
//! - one complex multiply-add per source and ear into the spectrum of left + i·right
//!   ([`crate::dsp::add_binaural_products`]), one complex inverse FFT for both ears, and the
//!   spectrogram of its last second.
//!
//! Both caches evict the least recently used entry: IR spectra per (source, receiver)
//! (`ir_cache_mb`), whose evicted sets become the buffers of the next renders, so that the
//! cache's memory is allocated once; and whole observations, keyed by exactly what determines
//! them (receiver, heading, each sounding source and its clip second), so a hit returns the
//! bytes the computation would.

use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use lru::LruCache;
use realfft::num_complex::Complex32;
use realfft::{RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};

use crate::binaural::{BinauralRenderer, IrSpectra, RenderParams};
use crate::dsp::{HalfSpectrum, add_binaural_products, write_binaural_products};
use crate::error::{AcousticsError, Result};
use crate::propagate::response::Response;
use crate::signal::BLOCK_LEN;
use crate::sounds::SoundClip;
use crate::spectrogram::{SPECTROGRAM_LEN, Spectrogrammer};

/// Default memory for the cache of (source, receiver) IR spectra sets (four headings at half
/// precision, 512 KB each), MB: 1024 sets.
pub const DEFAULT_IR_CACHE_MB: usize = 512;
/// Most memory the IR-spectra cache may be given, MB (1 TB).
pub const MAX_IR_CACHE_MB: usize = 1 << 20;
/// Most sources one observation may hear at once.
pub const MAX_SOUNDING: usize = 3;
/// Observations (13.5 KB each) the in-memory cache keeps (about 270 MB).
const OBSERVATION_CACHE_ENTRIES: NonZeroUsize = NonZeroUsize::new(20_000).expect("not zero");

/// One source that sounds in an observation, and the second of its (looped) clip it plays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Sounding {
    /// Index into the soundscape's sources.
    pub source: u32,
    /// Second of the source's clip, below [`Soundscape::seconds`].
    pub second: u32,
}

/// Everything an observation depends on: the listener's receiver and heading, and per
/// sounding source (sorted) its index + 1 and clip second (0, 0 = no source).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct ObservationKey {
    receiver: u32,
    heading: u8,
    sources: [(u32, u32); MAX_SOUNDING],
}

/// The IR spectra `[left, right]` of a (source, receiver) for headings 0°, 90°, 180°, 270°, at
/// half precision.
type HeadingIrs = [[HalfSpectrum; 2]; 4];

thread_local! {
    /// A render's single-precision spectra, before they are packed into a [`HeadingIrs`].
    static RENDERED: std::cell::RefCell<[IrSpectra; 4]> = std::cell::RefCell::default();
}

/// What every listener of one scene shares: responses, clip spectra, the renderer, caches.
pub struct Soundscape {
    /// `[source][receiver]`.
    responses: Vec<Vec<Response>>,
    /// `[source][second]`: spectrum of the looped clip's window ending with that second.
    windows: Vec<Vec<Vec<Complex32>>>,
    renderer: BinauralRenderer,
    spectrogrammer: Spectrogrammer,
    /// Complex, for both ears at once.
    inverse: Arc<dyn Fft<f32>>,
    irs: Mutex<LruCache<(u32, u32), Arc<HeadingIrs>>>,
    /// IR-spectra sets the cache evicted that no listener holds any more: the buffers of the
    /// next renders.
    spare_irs: Mutex<Vec<HeadingIrs>>,
    observations: Mutex<LruCache<ObservationKey, Arc<[f32]>>>,
    /// Lookups of each cache: `[IR hits, IR misses, observation hits, observation misses]`.
    lookups: [AtomicU64; 4],
}

/// How often the in-memory caches of a [`Soundscape`] answered, since it was built.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheLookups {
    /// (source, receiver) IR spectra: found, rendered.
    pub ir_hits: u64,
    pub ir_misses: u64,
    /// Whole observations: found, computed (waveform requests bypass this cache).
    pub observation_hits: u64,
    pub observation_misses: u64,
}

impl CacheLookups {
    /// The lookups between `earlier` and `self`.
    pub fn since(&self, earlier: &CacheLookups) -> CacheLookups {
        CacheLookups {
            ir_hits: self.ir_hits - earlier.ir_hits,
            ir_misses: self.ir_misses - earlier.ir_misses,
            observation_hits: self.observation_hits - earlier.observation_hits,
            observation_misses: self.observation_misses - earlier.observation_misses,
        }
    }

    /// Hits over lookups of the IR cache (`None` without lookups).
    pub fn ir_hit_rate(&self) -> Option<f64> {
        rate(self.ir_hits, self.ir_misses)
    }

    /// Hits over lookups of the observation cache (`None` without lookups).
    pub fn observation_hit_rate(&self) -> Option<f64> {
        rate(self.observation_hits, self.observation_misses)
    }
}

fn rate(hits: u64, misses: u64) -> Option<f64> {
    let all = hits + misses;
    (all > 0).then(|| hits as f64 / all as f64)
}

const IR_HIT: usize = 0;
const IR_MISS: usize = 1;
const OBSERVATION_HIT: usize = 2;
const OBSERVATION_MISS: usize = 3;

/// A poisoned lock only means another thread panicked mid-insert of a whole value.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Soundscape {
    /// A soundscape of `clips.len()` sources: `responses[source][receiver]` (every source with
    /// the same receivers), each source looping its clip; an IR cache of `ir_cache_mb` MB
    /// (0..=[`MAX_IR_CACHE_MB`]; 0 keeps one set). Only speed depends on the cache's size.
    pub fn new(
        responses: Vec<Vec<Response>>,
        clips: &[SoundClip],
        ir_cache_mb: usize,
    ) -> Result<Soundscape> {
        if responses.len() != clips.len() {
            return Err(AcousticsError::WrongLength {
                what: "responses per source",
                got: responses.len(),
                expected: clips.len(),
            });
        }
        let receivers = responses.first().map_or(0, Vec::len);
        if let Some(other) = responses.iter().find(|r| r.len() != receivers) {
            return Err(AcousticsError::WrongLength {
                what: "responses of a source",
                got: other.len(),
                expected: receivers,
            });
        }
        if ir_cache_mb > MAX_IR_CACHE_MB {
            return Err(AcousticsError::InvalidParameter {
                name: "ir_cache_mb",
                value: ir_cache_mb as f64,
                allowed: "0 to 1 048 576 MB",
            });
        }
        let renderer = BinauralRenderer::new(RenderParams::default())?;
        // The renderer's spectra are of a window of at least one second plus the IR.
        let n = renderer.fft_len();
        let forward = RealFftPlanner::<f32>::new().plan_fft_forward(n);
        let inverse = FftPlanner::<f32>::new().plan_fft_inverse(n);
        let windows = clips
            .iter()
            .map(|clip| clip_windows(clip, forward.as_ref()))
            .collect::<Result<Vec<_>>>()?;
        // No more sets than (source, receiver) pairs: the map is allocated at its capacity.
        let pairs = NonZeroUsize::new(clips.len() * receivers).unwrap_or(NonZeroUsize::MIN);
        Ok(Soundscape {
            responses,
            windows,
            renderer,
            spectrogrammer: Spectrogrammer::new(),
            inverse,
            irs: Mutex::new(LruCache::new(ir_cache_sets(ir_cache_mb, n).min(pairs))),
            spare_irs: Mutex::new(Vec::new()),
            observations: Mutex::new(LruCache::new(OBSERVATION_CACHE_ENTRIES)),
            lookups: Default::default(),
        })
    }

    /// Sources.
    pub fn sources(&self) -> usize {
        self.responses.len()
    }

    /// Receivers (the same for every source).
    pub fn receivers(&self) -> usize {
        self.responses.first().map_or(0, Vec::len)
    }

    /// Seconds in source `source`'s clip (at least 1).
    pub fn seconds(&self, source: usize) -> usize {
        self.windows[source].len()
    }

    /// How often the in-memory caches answered since this soundscape was built.
    pub fn cache_lookups(&self) -> CacheLookups {
        let get = |i: usize| self.lookups[i].load(Ordering::Relaxed);
        CacheLookups {
            ir_hits: get(IR_HIT),
            ir_misses: get(IR_MISS),
            observation_hits: get(OBSERVATION_HIT),
            observation_misses: get(OBSERVATION_MISS),
        }
    }

    /// Entries in the observation cache (for benchmarks).
    pub fn cached_observations(&self) -> usize {
        lock(&self.observations).len()
    }

    /// Empties the in-memory caches (IRs and observations), e.g. to measure cold costs.
    pub fn clear_caches(&self) {
        self.clear_irs();
        self.clear_observations();
    }

    /// Empties the IR-spectrum cache.
    pub fn clear_irs(&self) {
        lock(&self.irs).clear();
        lock(&self.spare_irs).clear();
    }

    /// Empties the observation cache.
    pub fn clear_observations(&self) {
        lock(&self.observations).clear();
    }

    fn count(&self, what: usize) {
        self.lookups[what].fetch_add(1, Ordering::Relaxed);
    }

    /// The ears' spectra of the IRs from `source` to `receiver`, per heading.
    fn ir_spectra(&self, source: u32, receiver: u32) -> Result<Arc<HeadingIrs>> {
        let key = (source, receiver);
        let hit = lock(&self.irs).get(&key).cloned();
        if let Some(irs) = hit {
            self.count(IR_HIT);
            return Ok(irs);
        }
        self.count(IR_MISS);
        let headings = [0u8, 1, 2, 3].map(|h| h as f32 * std::f32::consts::FRAC_PI_2);
        let mut irs = lock(&self.spare_irs).pop().unwrap_or_default();
        RENDERED.with_borrow_mut(|rendered| {
            self.renderer.render_spectra_into(
                &self.responses[source as usize][receiver as usize],
                &headings,
                rendered,
            )?;
            for (packed, spectra) in irs.iter_mut().zip(rendered.iter()) {
                for (packed, spectrum) in packed.iter_mut().zip(spectra) {
                    packed.pack_from(spectrum);
                }
            }
            Ok::<(), AcousticsError>(())
        })?;
        let irs = Arc::new(irs);
        // The least recently used set, or the one another thread rendered for the same key.
        let evicted = lock(&self.irs).push(key, irs.clone());
        // A set a listener still holds is simply freed later.
        if let Some(spare) = evicted.and_then(|(_, irs)| Arc::try_unwrap(irs).ok()) {
            lock(&self.spare_irs).push(spare);
        }
        Ok(irs)
    }

    /// A cached observation.
    fn cached(&self, key: &ObservationKey) -> Option<Arc<[f32]>> {
        let hit = lock(&self.observations).get(key).cloned();
        self.count(if hit.is_some() {
            OBSERVATION_HIT
        } else {
            OBSERVATION_MISS
        });
        hit
    }

    /// Caches an observation.
    fn remember(&self, key: ObservationKey, spectrogram: &[f32]) {
        let _ = lock(&self.observations).push(key, Arc::from(spectrogram));
    }
}

/// The spectra of the `fft_len`-sample windows of the looped clip ending with each of its
/// seconds.
fn clip_windows(clip: &SoundClip, forward: &dyn RealToComplex<f32>) -> Result<Vec<Vec<Complex32>>> {
    let n = forward.len();
    let samples = clip.samples();
    let len = samples.len();
    (0..clip.seconds().max(1))
        .map(|second| {
            // The n samples ending with this second, from the looped clip.
            let end = (second + 1) * BLOCK_LEN;
            let mut window: Vec<f32> = (0..n)
                .map(|i| samples[(end + len * n - n + i) % len])
                .collect();
            let mut spectrum = forward.make_output_vec();
            forward
                .process(&mut window, &mut spectrum)
                .map_err(|_| fft_error())?;
            Ok(spectrum)
        })
        .collect()
}

/// IR-spectra sets in `mb` of memory (at least one): each set four headings × two ears × the
/// `fft_len`-point real FFT's bins, two f16 parts each.
fn ir_cache_sets(mb: usize, fft_len: usize) -> NonZeroUsize {
    let set_bytes = 4 * 2 * (fft_len / 2 + 1) * 2 * std::mem::size_of::<u16>();
    NonZeroUsize::new((mb << 20) / set_bytes.max(1)).unwrap_or(NonZeroUsize::MIN)
}

/// An FFT call refused its buffers. They are all made by the plans themselves, so this is
/// an internal error, reported rather than panicking.
fn fft_error() -> AcousticsError {
    AcousticsError::InvalidParameter {
        name: "fft buffers",
        value: f64::NAN,
        allowed: "buffers of the plan's lengths",
    }
}

/// One listener's work buffers: the pair spectrum, the binaural second, the spectrogram.
/// Sized on the first [`Ears::hear`]; after that, hearing allocates nothing but what the
/// caches keep.
#[derive(Default)]
pub struct Ears {
    /// The summed spectrum of `left + i·right` (both ears through one complex inverse FFT),
    /// then its inverse.
    pair: Vec<Complex32>,
    /// The binaural second `[left, right]`.
    wave: Vec<f32>,
    spectrogram: Vec<f32>,
    scratch: Vec<Complex32>,
}

impl Ears {
    /// Hears one step at `receiver` facing `heading` (quarter turns counter-clockwise from +x,
    /// taken mod 4) with `sounding` sources (any order, at most [`MAX_SOUNDING`]): fills
    /// [`Self::spectrogram`], from the observation cache when it has it. On an error (an
    /// index out of range, too many sources) the ears hold silence and nothing is cached.
    pub fn hear(
        &mut self,
        scape: &Soundscape,
        receiver: u32,
        heading: u8,
        sounding: &[Sounding],
    ) -> Result<()> {
        self.listen(scape, receiver, heading, sounding, false)
    }

    /// [`Self::hear`], and [`Self::waveform`] too: always computed, since the cache keeps
    /// spectrograms only.
    pub fn hear_wave(
        &mut self,
        scape: &Soundscape,
        receiver: u32,
        heading: u8,
        sounding: &[Sounding],
    ) -> Result<()> {
        self.listen(scape, receiver, heading, sounding, true)
    }

    /// The last step's spectrogram (2×65×26).
    pub fn spectrogram(&self) -> &[f32] {
        &self.spectrogram
    }

    /// The last step's binaural waveform `[left 16000, right 16000]` (valid after
    /// [`Self::hear_wave`]).
    pub fn waveform(&self) -> &[f32] {
        &self.wave
    }

    fn listen(
        &mut self,
        scape: &Soundscape,
        receiver: u32,
        heading: u8,
        sounding: &[Sounding],
        wave: bool,
    ) -> Result<()> {
        let n = scape.renderer.fft_len();
        if self.pair.len() != n {
            self.pair = vec![Complex32::ZERO; n];
            self.wave = vec![0.0; 2 * BLOCK_LEN];
            self.spectrogram = vec![0.0; SPECTROGRAM_LEN];
            self.scratch = vec![Complex32::ZERO; scape.inverse.get_inplace_scratch_len()];
        }
        let result = self.listen_sized(scape, receiver, heading, sounding, wave);
        if result.is_err() {
            self.wave.fill(0.0);
            self.spectrogram.fill(0.0);
        }
        result
    }

    fn listen_sized(
        &mut self,
        scape: &Soundscape,
        receiver: u32,
        heading: u8,
        sounding: &[Sounding],
        wave: bool,
    ) -> Result<()> {
        if sounding.len() > MAX_SOUNDING {
            return Err(AcousticsError::InvalidParameter {
                name: "sounding sources",
                value: sounding.len() as f64,
                allowed: "at most MAX_SOUNDING (3)",
            });
        }
        if receiver as usize >= scape.receivers() {
            return Err(AcousticsError::InvalidParameter {
                name: "receiver",
                value: receiver as f64,
                allowed: "below the soundscape's receivers",
            });
        }
        for s in sounding {
            if s.source as usize >= scape.sources()
                || s.second as usize >= scape.seconds(s.source as usize)
            {
                return Err(AcousticsError::InvalidParameter {
                    name: "sounding source or second",
                    value: s.source as f64,
                    allowed: "a source of the soundscape and a second of its clip",
                });
            }
        }
        // In source order, so that sums, and keys, are canonical.
        let mut sorted = [Sounding {
            source: u32::MAX,
            second: 0,
        }; MAX_SOUNDING];
        let sorted = &mut sorted[..sounding.len()];
        sorted.copy_from_slice(sounding);
        sorted.sort_unstable();
        let heading = heading & 3;
        let mut key = ObservationKey {
            receiver,
            heading,
            sources: [(0, 0); MAX_SOUNDING],
        };
        for (entry, s) in key.sources.iter_mut().zip(sorted.iter()) {
            *entry = (s.source + 1, s.second);
        }
        if !wave && let Some(hit) = scape.cached(&key) {
            self.spectrogram.copy_from_slice(&hit);
            return Ok(());
        }
        self.convolve(scape, receiver, heading, sorted)?;
        scape
            .spectrogrammer
            .compute_into(&self.wave, &mut self.spectrogram)?;
        scape.remember(key, &self.spectrogram);
        Ok(())
    }

    /// Renders the binaural second of `sounding` (sorted) into `wave`.
    fn convolve(
        &mut self,
        scape: &Soundscape,
        receiver: u32,
        heading: u8,
        sounding: &[Sounding],
    ) -> Result<()> {
        if sounding.is_empty() {
            self.pair.fill(Complex32::ZERO);
        }
        for (i, s) in sounding.iter().enumerate() {
            let irs = scape.ir_spectra(s.source, receiver)?;
            let x = &scape.windows[s.source as usize][s.second as usize];
            let [left, right] = &irs[heading as usize];
            // The first source overwrites the last step's spectrum.
            let products = if i == 0 {
                write_binaural_products
            } else {
                add_binaural_products
            };
            products(x, [left, right], &mut self.pair)?;
        }
        scape
            .inverse
            .process_with_scratch(&mut self.pair, &mut self.scratch);
        // The last second of the window: its samples are past the IR's reach of the window's
        // start, so the circular convolution equals the linear one there.
        let n = self.pair.len();
        let scale = 1.0 / n as f32;
        let (left, right) = self.wave.split_at_mut(BLOCK_LEN);
        for ((l, r), y) in left.iter_mut().zip(right).zip(&self.pair[n - BLOCK_LEN..]) {
            (*l, *r) = (y.re * scale, y.im * scale);
        }
        Ok(())
    }
}
