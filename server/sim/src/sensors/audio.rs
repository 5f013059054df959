//! The binaural `audio` sensor: what each audio agent hears during the second of a step.
//!
//! Every sounding target of a scene's episodes is a source at its object's centre (lifted out
//! of the object's box). Responses from each source to every grid node (heading-independent,
//! crona-acoustics' propagation) are built once per scene and parameters, cached on disk, and
//! shared by every env of the process.
//!
//! What an agent hears at step t is the steady state of the looped clips at its current pose:
//! for each unfound target, its clip's second t (looped from a per-episode offset) convolved
//! with the binaural IR of the agent's node and heading, with the tail of the earlier seconds
//! (through the same IR); the sources are summed and turned into the 2×65×26 log spectrogram.
//! Found targets fall silent. The convolution is overlap-save in the frequency domain: the FFT
//! of the 32768-sample window of each looped clip ending at each of its seconds is computed
//! once per source; the IR spectra come straight from the renderer (which works in the
//! frequency domain), for the four headings of a (source, node) at once (they share the late
//! field's noise spectra and the arrivals' filters), and are cached at half precision (see
//! `crona_acoustics::half_spectrum`: 11 significant bits per bin, twice the sets per MB). An
//! observation is one complex multiply-add per source and ear, into the spectrum of
//! left + i·right, and one complex inverse FFT for both ears. The result is exactly the linear
//! convolution with the packed IR (the window is longer than the IR plus one second).
//!
//! The observation is therefore a function of exactly (node, heading, and for each sounding
//! source its clip second), which is its cache key: a hit returns the same bytes the
//! computation would.

use std::collections::HashMap;
use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use crona_acoustics::{
    AcousticsError, BLOCK_LEN, BinauralRenderer, HalfSpectrum, IrSpectra, PropagationParams,
    RenderParams, Response, ResponseCache, SPECTROGRAM_LEN, Spectrogrammer, add_binaural_products,
    build_responses, write_binaural_products,
};
use lru::LruCache;
use realfft::num_complex::Complex32;
use realfft::{RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};

use crate::acoustic::{EAR_HEIGHT_M, acoustic_scene, scene_hash_bytes, sound_of, source_point};
use crate::rng::stream_seed;
use crate::task::runner::{AgentPose, MAX_TARGETS};
use crate::world::World;

/// Spectrogram values per agent (2 × 65 × 26).
pub const AUDIO_LEN: usize = SPECTROGRAM_LEN;
/// Default memory for the in-memory cache of (source, node) IR spectra sets (four headings at
/// half precision, 512 KB each), MB: 1024 sets.
pub const DEFAULT_IR_CACHE_MB: usize = 512;
/// Most memory the IR-spectra cache may be given, MB (1 TB).
pub const MAX_IR_CACHE_MB: usize = 1 << 20;
/// Observations (13.5 KB each) the in-memory cache keeps (about 270 MB).
const HEARD_CACHE_ENTRIES: NonZeroUsize = NonZeroUsize::new(20_000).expect("not zero");

/// Audio sensor parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct AudioConfig {
    /// Stochastic rays per source for the late field.
    pub rays: u32,
    /// Seed of the ray tracing.
    pub propagation_seed: u64,
    /// Where responses are cached on disk (`None`: [`default_cache_dir`]).
    pub cache_dir: Option<PathBuf>,
    /// Memory for the in-memory IR-spectra cache, MB (the least recently used sets are
    /// evicted; 0..=[`MAX_IR_CACHE_MB`], 0 keeps one set). Only speed depends on it: on a scene
    /// with more (source, node) pairs than fit, more observations render their IRs
    /// (`crona bench env` reports the hit rate). Set by `crona serve --ir-cache-mb`, the Python env's `ir_cache_mb` and crona-train's
    /// `env.ir_cache_mb`.
    pub ir_cache_mb: usize,
}

impl Default for AudioConfig {
    fn default() -> Self {
        AudioConfig {
            rays: PropagationParams::default().rays,
            propagation_seed: PropagationParams::default().seed,
            cache_dir: None,
            ir_cache_mb: DEFAULT_IR_CACHE_MB,
        }
    }
}

/// `$CRONA_CACHE_DIR`, else `$XDG_CACHE_HOME/crona`, else `~/.cache/crona`.
pub fn default_cache_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("CRONA_CACHE_DIR") {
        return PathBuf::from(dir);
    }
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(dir).join("crona");
    }
    std::env::var_os("HOME")
        .map(|h| PathBuf::from(h).join(".cache").join("crona"))
        .unwrap_or_else(|| PathBuf::from(".crona-cache"))
}

/// Everything an audio observation depends on: the listener's node and heading, and per
/// sounding source (sorted by source) its index + 1 and clip second (0, 0 = no source).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct HearKey {
    pub node: u32,
    pub heading: u8,
    pub sources: [(u32, u32); MAX_TARGETS],
}

/// The IR spectra `[left, right]` of a (source, node) for headings 0°, 90°, 180°, 270°, at
/// half precision (every render is packed, cached or not, so what is heard does not depend on
/// the cache).
type NodeIrs = [[HalfSpectrum; 2]; 4];

thread_local! {
    /// A render's single-precision spectra, before they are packed into a [`NodeIrs`].
    static RENDERED: std::cell::RefCell<[IrSpectra; 4]> = std::cell::RefCell::default();
}

/// A scene's acoustics: sources, responses to every node, the renderer, clip spectra, caches.
pub struct AudioWorld {
    /// Scene object index of each source.
    objects: Vec<usize>,
    /// `[source][node]`.
    responses: Vec<Vec<Response>>,
    /// `[source][second]`: spectrum of the looped clip's window ending with that second.
    windows: Vec<Vec<Vec<Complex32>>>,
    renderer: BinauralRenderer,
    spectrogrammer: Spectrogrammer,
    forward: Arc<dyn RealToComplex<f32>>,
    /// Complex, for both ears at once.
    inverse: Arc<dyn Fft<f32>>,
    irs: Mutex<LruCache<(u32, u32), Arc<NodeIrs>>>,
    /// IR-spectra sets the cache evicted that no listener holds any more: the buffers of the
    /// next renders, so that the cache's memory is allocated once, not per render.
    spare_irs: Mutex<Vec<NodeIrs>>,
    heard: Mutex<LruCache<HearKey, Arc<[f32]>>>,
    /// Lookups of each cache: `[IR hits, IR misses, observation hits, observation misses]`.
    lookups: [AtomicU64; 4],
}

/// How often the in-memory caches of an [`AudioWorld`] answered, since it was built.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheLookups {
    /// (source, node) IR spectra: found, rendered.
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
const HEARD_HIT: usize = 2;
const HEARD_MISS: usize = 3;

impl AudioWorld {
    /// Builds (or loads from the disk cache) the responses of every object in `objects`.
    pub fn build(
        world: &World,
        objects: &[usize],
        config: &AudioConfig,
    ) -> Result<AudioWorld, AcousticsError> {
        let scene = acoustic_scene(world)?;
        let sources: Vec<[f32; 3]> = objects
            .iter()
            .map(|&o| source_point(&scene, world, o))
            .collect();
        let receivers: Vec<[f32; 3]> = (0..world.grid().len() as u32)
            .map(|n| {
                let [x, y] = world.grid().position_m(n);
                [x, y, EAR_HEIGHT_M]
            })
            .collect();
        let params = PropagationParams {
            rays: config.rays,
            seed: config.propagation_seed,
            ..PropagationParams::default()
        };
        let dir = config
            .cache_dir
            .clone()
            .unwrap_or_else(default_cache_dir)
            .join("responses")
            .join(world.scene().name());
        let cache = ResponseCache::new(dir)?;
        let responses = build_responses(
            &scene,
            &scene_hash_bytes(world),
            &sources,
            &receivers,
            &params,
            Some(&cache),
            true,
        )?;
        let renderer = BinauralRenderer::new(RenderParams::default())?;
        // The renderer's spectra are of a window of at least one second plus the IR.
        let n = renderer.fft_len();
        let mut planner = RealFftPlanner::<f32>::new();
        let forward = planner.plan_fft_forward(n);
        let inverse = FftPlanner::<f32>::new().plan_fft_inverse(n);
        let mut windows = Vec::with_capacity(objects.len());
        for &o in objects {
            let clip = sound_of(world.scene().file().objects[o].category)?.synthesize(0);
            let samples = clip.samples();
            let len = samples.len();
            let per_second = (0..clip.seconds().max(1))
                .map(|second| {
                    // The n samples ending with this second, from the looped clip.
                    let end = (second + 1) * BLOCK_LEN;
                    let mut window: Vec<f32> = (0..n)
                        .map(|i| samples[(end + len * n - n + i) % len])
                        .collect();
                    let mut spectrum = forward.make_output_vec();
                    forward
                        .process(&mut window, &mut spectrum)
                        .map_err(|e| fft_error(&e))?;
                    Ok(spectrum)
                })
                .collect::<Result<Vec<_>, AcousticsError>>()?;
            windows.push(per_second);
        }
        Ok(AudioWorld {
            objects: objects.to_vec(),
            responses,
            windows,
            renderer,
            spectrogrammer: Spectrogrammer::new(),
            forward,
            inverse,
            // No more sets than (source, node) pairs: the map is allocated at its capacity.
            irs: Mutex::new(LruCache::new(ir_cache_sets(config.ir_cache_mb, n).min(
                NonZeroUsize::new(objects.len() * world.grid().len()).unwrap_or(NonZeroUsize::MIN),
            ))),
            spare_irs: Mutex::new(Vec::new()),
            heard: Mutex::new(LruCache::new(HEARD_CACHE_ENTRIES)),
            lookups: Default::default(),
        })
    }

    /// The source index of scene object `object`, if it is one.
    pub fn source_of(&self, object: usize) -> Option<usize> {
        self.objects.iter().position(|&o| o == object)
    }

    /// Seconds in source `source`'s clip.
    fn seconds(&self, source: usize) -> usize {
        self.windows[source].len()
    }

    /// The ears' spectra of the IRs from `source` to a listener at `node`, per heading.
    fn ir_spectra(&self, source: usize, node: u32) -> Result<Arc<NodeIrs>, AcousticsError> {
        let key = (source as u32, node);
        // A poisoned lock only means another thread panicked mid-insert of a whole value.
        let hit = self
            .irs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&key)
            .cloned();
        if let Some(irs) = hit {
            self.count(IR_HIT);
            return Ok(irs);
        }
        self.count(IR_MISS);
        let headings = [0u8, 1, 2, 3].map(|h| h as f32 * std::f32::consts::FRAC_PI_2);
        let mut irs = self
            .spare_irs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pop()
            .unwrap_or_default();
        RENDERED.with_borrow_mut(|rendered| {
            self.renderer.render_spectra_into(
                &self.responses[source][node as usize],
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
        let evicted = self
            .irs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(key, irs.clone());
        // A set a listener still holds is simply freed later.
        if let Some(spare) = evicted.and_then(|(_, irs)| Arc::try_unwrap(irs).ok()) {
            self.spare_irs
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(spare);
        }
        Ok(irs)
    }

    /// A cached observation.
    fn heard(&self, key: &HearKey) -> Option<Arc<[f32]>> {
        let hit = self
            .heard
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(key)
            .cloned();
        self.count(if hit.is_some() { HEARD_HIT } else { HEARD_MISS });
        hit
    }

    fn count(&self, what: usize) {
        self.lookups[what].fetch_add(1, Ordering::Relaxed);
    }

    /// How often the in-memory caches answered since this world was built (it is shared by
    /// every env of the process that hears the same sources).
    pub fn cache_lookups(&self) -> CacheLookups {
        let get = |i: usize| self.lookups[i].load(Ordering::Relaxed);
        CacheLookups {
            ir_hits: get(IR_HIT),
            ir_misses: get(IR_MISS),
            observation_hits: get(HEARD_HIT),
            observation_misses: get(HEARD_MISS),
        }
    }

    /// Caches an observation.
    fn remember(&self, key: HearKey, spectrogram: &[f32]) {
        let _ = self
            .heard
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(key, Arc::from(spectrogram));
    }

    /// Entries in the observation cache (for benchmarks).
    pub fn cached_observations(&self) -> usize {
        self.heard.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Empties the in-memory caches (IRs and observations), e.g. to measure cold costs.
    pub fn clear_caches(&self) {
        self.clear_irs();
        self.clear_observations();
    }

    /// Empties the IR-spectrum cache.
    pub fn clear_irs(&self) {
        self.irs.lock().unwrap_or_else(|e| e.into_inner()).clear();
        self.spare_irs
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clear();
    }

    /// Empties the observation cache.
    pub fn clear_observations(&self) {
        self.heard.lock().unwrap_or_else(|e| e.into_inner()).clear();
    }
}

/// IR-spectra sets in `mb` of memory (at least one): each set four headings × two ears × the
/// `fft_len`-point real FFT's bins, two f16 parts each.
fn ir_cache_sets(mb: usize, fft_len: usize) -> NonZeroUsize {
    let set_bytes = 4 * 2 * (fft_len / 2 + 1) * 2 * std::mem::size_of::<u16>();
    NonZeroUsize::new((mb << 20) / set_bytes.max(1)).unwrap_or(NonZeroUsize::MIN)
}

/// An FFT call refused its buffers. They are all made by the plans themselves, so this is
/// an internal error, reported rather than panicking.
fn fft_error(_: &dyn std::fmt::Display) -> AcousticsError {
    AcousticsError::InvalidParameter {
        name: "fft buffers",
        value: f64::NAN,
        allowed: "buffers of the plan's lengths",
    }
}

/// The process-wide acoustics of a scene for a set of sources and parameters (kept for the
/// life of the process, like the benchmark worlds: rebuilding means re-reading responses and
/// re-rendering IRs).
pub fn audio_world(
    world: &World,
    objects: &[usize],
    config: &AudioConfig,
) -> Result<Arc<AudioWorld>, AcousticsError> {
    type Key = (String, Vec<usize>, u32, u64, Option<PathBuf>, usize);
    static WORLDS: OnceLock<Mutex<HashMap<Key, Arc<AudioWorld>>>> = OnceLock::new();
    let key = (
        world.scene().content_hash().to_string(),
        objects.to_vec(),
        config.rays,
        config.propagation_seed,
        config.cache_dir.clone(),
        config.ir_cache_mb,
    );
    let map = WORLDS.get_or_init(|| Mutex::new(HashMap::new()));
    let mut map = map.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(existing) = map.get(&key) {
        return Ok(existing.clone());
    }
    let made = Arc::new(AudioWorld::build(world, objects, config)?);
    map.insert(key, made.clone());
    Ok(made)
}

/// One audio agent's ears: which source sounds in each target slot, and work buffers.
pub struct Listener {
    sources: [usize; MAX_TARGETS],
    /// Whether each slot holds a target this episode.
    active: [bool; MAX_TARGETS],
    /// Clip offset of each slot, seconds.
    offsets: [u64; MAX_TARGETS],
    /// The summed spectrum of `left + i·right` (both ears through one complex inverse FFT),
    /// then its inverse.
    pair: Vec<Complex32>,
    /// The binaural second `[left, right]`.
    wave: Vec<f32>,
    spectrogram: Vec<f32>,
    scratch: Vec<Complex32>,
}

impl Default for Listener {
    fn default() -> Self {
        Listener::empty()
    }
}

impl Listener {
    /// A listener; its buffers are sized on the first [`Self::reset`].
    pub fn empty() -> Listener {
        Listener {
            sources: [0; MAX_TARGETS],
            active: [false; MAX_TARGETS],
            offsets: [0; MAX_TARGETS],
            pair: Vec::new(),
            wave: Vec::new(),
            spectrogram: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Starts an episode: the sources of the target objects; clip offsets from `episode_seed`.
    pub fn reset(&mut self, audio: &AudioWorld, target_objects: &[usize], episode_seed: u64) {
        let n = audio.forward.len();
        if self.pair.len() != n {
            self.pair = vec![Complex32::ZERO; n];
            self.wave = vec![0.0; 2 * BLOCK_LEN];
            self.spectrogram = vec![0.0; AUDIO_LEN];
            self.scratch = vec![Complex32::ZERO; audio.inverse.get_inplace_scratch_len()];
        }
        for k in 0..MAX_TARGETS {
            match target_objects.get(k).and_then(|&o| audio.source_of(o)) {
                Some(source) => {
                    self.sources[k] = source;
                    self.active[k] = true;
                    self.offsets[k] =
                        stream_seed(episode_seed, k as u64) % audio.seconds(source) as u64;
                }
                None => self.active[k] = false,
            }
        }
    }

    /// Hears step `t` at `pose` with targets `found` silenced; writes the spectrogram.
    pub fn observe(
        &mut self,
        audio: &AudioWorld,
        pose: AgentPose,
        t: u32,
        found: &[bool],
        out: &mut [f32],
    ) {
        self.step(audio, pose, t, found, false);
        out.copy_from_slice(&self.spectrogram);
    }

    /// The last step's spectrogram (2×65×26).
    pub fn spectrogram(&self) -> &[f32] {
        &self.spectrogram
    }

    /// The last step's binaural waveform `[left 16000, right 16000]` (valid after a step
    /// that asked for it).
    pub fn waveform(&self) -> &[f32] {
        &self.wave
    }

    /// Hears step `t`: fills [`Self::spectrogram`], and [`Self::waveform`] when `wave` (the
    /// spectrogram cache cannot give the waveform, so then it is always computed).
    pub fn step(
        &mut self,
        audio: &AudioWorld,
        pose: AgentPose,
        t: u32,
        found: &[bool],
        wave: bool,
    ) {
        // The sounding slots, in source order (so that sums, and keys, are canonical).
        let mut slots: [(u32, u32); MAX_TARGETS] = [(u32::MAX, 0); MAX_TARGETS];
        let mut n = 0;
        for k in 0..MAX_TARGETS {
            if self.active[k] && !found.get(k).copied().unwrap_or(false) {
                let seconds = audio.seconds(self.sources[k]) as u64;
                slots[n] = (
                    self.sources[k] as u32,
                    ((t as u64 + self.offsets[k]) % seconds) as u32,
                );
                n += 1;
            }
        }
        slots[..n].sort_unstable();
        let mut key = HearKey {
            node: pose.node,
            heading: pose.heading & 3,
            sources: [(0, 0); MAX_TARGETS],
        };
        for (entry, &(source, second)) in key.sources.iter_mut().zip(&slots[..n]) {
            *entry = (source + 1, second);
        }
        if !wave && let Some(hit) = audio.heard(&key) {
            self.spectrogram.copy_from_slice(&hit);
            return;
        }
        if self.hear(audio, pose, &slots[..n]).is_err()
            || audio
                .spectrogrammer
                .compute_into(&self.wave, &mut self.spectrogram)
                .is_err()
        {
            // Buffers are sized at reset and IRs fit the FFT, so this does not happen; if it
            // did, the agent would hear silence this step, and nothing is cached.
            self.wave.fill(0.0);
            self.spectrogram.fill(0.0);
            return;
        }
        audio.remember(key, &self.spectrogram);
    }

    /// Renders the binaural second of `slots` ((source, clip second), sorted) into `wave`.
    fn hear(
        &mut self,
        audio: &AudioWorld,
        pose: AgentPose,
        slots: &[(u32, u32)],
    ) -> Result<(), AcousticsError> {
        if slots.is_empty() {
            self.pair.fill(Complex32::ZERO);
        }
        for (i, &(source, second)) in slots.iter().enumerate() {
            let irs = audio.ir_spectra(source as usize, pose.node)?;
            let x = &audio.windows[source as usize][second as usize];
            let [left, right] = &irs[(pose.heading & 3) as usize];
            // The first source overwrites the last step's spectrum.
            let products = if i == 0 {
                write_binaural_products
            } else {
                add_binaural_products
            };
            products(x, [left, right], &mut self.pair)?;
        }
        audio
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
