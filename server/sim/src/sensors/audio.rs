//! The binaural `audio` sensor: what each audio agent hears during the second of a step.
//!
//! Every sounding target of a scene's episodes is a source at its object's centre (lifted out
//! of the object's box). Responses from each source to every grid node (heading-independent,
//! crona-acoustics' propagation) are built once per scene and parameters, cached on disk, and
//! shared by every env of the process.
//!
//! What an agent hears at step t is the steady state of the looped clips at its current pose:
//! for each unfound target, its clip's second t (looped from a per-episode offset) convolved
//! with the binaural IR of the agent's node and heading by FFT overlap-add, carrying the tail
//! of the previous second (convolved with the same IR); the sources are summed and turned into
//! the 2×65×26 log spectrogram. (The IR is a little over a second long; the tail of the second
//! before the previous one reaches only its first ~130 samples and is left out.) Found targets
//! fall silent. The observation is therefore a function of exactly (node, heading, and for each
//! sounding source its clip second), which is its cache key: a hit returns the same bytes the
//! computation would.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use crona_acoustics::{
    AcousticsError, BinauralIr, BinauralRenderer, PropagationParams, RenderParams, Response,
    ResponseCache, SPECTROGRAM_LEN, SoundClip, SourceStream, Spectrogrammer, build_responses,
};

use crate::acoustic::{EAR_HEIGHT_M, acoustic_scene, scene_hash_bytes, sound_of, source_point};
use crate::rng::stream_seed;
use crate::task::runner::{AgentPose, MAX_TARGETS};
use crate::world::World;

/// Spectrogram values per agent (2 × 65 × 26).
pub const AUDIO_LEN: usize = SPECTROGRAM_LEN;
/// Rendered IRs kept in memory per scene (each ≈ 130 KB); evicted wholesale when full.
const IR_CACHE_ENTRIES: usize = 2048;

/// Audio sensor parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct AudioConfig {
    /// Stochastic rays per source for the late field.
    pub rays: u32,
    /// Seed of the ray tracing.
    pub propagation_seed: u64,
    /// Where responses are cached on disk (`None`: [`default_cache_dir`]).
    pub cache_dir: Option<PathBuf>,
}

impl Default for AudioConfig {
    fn default() -> Self {
        AudioConfig {
            rays: PropagationParams::default().rays,
            propagation_seed: PropagationParams::default().seed,
            cache_dir: None,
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

/// A scene's acoustics: sources, responses to every node, the renderer, clips, IR cache.
pub struct AudioWorld {
    /// Scene object index of each source.
    objects: Vec<usize>,
    /// `[source][node]`.
    responses: Vec<Vec<Response>>,
    clips: Vec<Arc<SoundClip>>,
    renderer: BinauralRenderer,
    spectrogrammer: Spectrogrammer,
    irs: Mutex<HashMap<(u32, u32, u8), Arc<BinauralIr>>>,
    heard: Mutex<HashMap<HearKey, Arc<[f32]>>>,
}

/// Everything an audio observation depends on: the listener's node and heading, and per
/// sounding source (sorted by source) its index + 1 and clip second (0, 0 = no source).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct HearKey {
    pub node: u32,
    pub heading: u8,
    pub sources: [(u32, u32); MAX_TARGETS],
}

/// Observations kept in memory per scene (each 13.5 KB: about 270 MB when full); evicted
/// wholesale when full.
const HEARD_CACHE_ENTRIES: usize = 20_000;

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
        let clips = objects
            .iter()
            .map(|&o| {
                Ok(Arc::new(
                    sound_of(world.scene().file().objects[o].category)?.synthesize(0),
                ))
            })
            .collect::<Result<Vec<_>, AcousticsError>>()?;
        Ok(AudioWorld {
            objects: objects.to_vec(),
            responses,
            clips,
            renderer: BinauralRenderer::new(RenderParams::default())?,
            spectrogrammer: Spectrogrammer::new(),
            irs: Mutex::new(HashMap::new()),
            heard: Mutex::new(HashMap::new()),
        })
    }

    /// The source index of scene object `object`, if it is one.
    pub fn source_of(&self, object: usize) -> Option<usize> {
        self.objects.iter().position(|&o| o == object)
    }

    /// The binaural IR from `source` to a listener at `node` facing heading index `heading`.
    pub fn ir(
        &self,
        source: usize,
        node: u32,
        heading: u8,
    ) -> Result<Arc<BinauralIr>, AcousticsError> {
        let key = (source as u32, node, heading & 3);
        // A poisoned lock only means another thread panicked mid-insert of a whole value.
        if let Some(ir) = self.irs.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return Ok(ir.clone());
        }
        let theta = (heading & 3) as f32 * std::f32::consts::FRAC_PI_2;
        let ir = Arc::new(
            self.renderer
                .render(&self.responses[source][node as usize], theta)?,
        );
        let mut irs = self.irs.lock().unwrap_or_else(|e| e.into_inner());
        if irs.len() >= IR_CACHE_ENTRIES {
            irs.clear();
        }
        irs.insert(key, ir.clone());
        Ok(ir)
    }

    /// A cached observation.
    fn heard(&self, key: &HearKey) -> Option<Arc<[f32]>> {
        self.heard
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(key)
            .cloned()
    }

    /// Caches an observation.
    fn remember(&self, key: HearKey, spectrogram: &[f32]) {
        let mut heard = self.heard.lock().unwrap_or_else(|e| e.into_inner());
        if heard.len() >= HEARD_CACHE_ENTRIES {
            heard.clear();
        }
        heard.insert(key, Arc::from(spectrogram));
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

    /// Empties the rendered-IR cache.
    pub fn clear_irs(&self) {
        self.irs.lock().unwrap_or_else(|e| e.into_inner()).clear();
    }

    /// Empties the observation cache.
    pub fn clear_observations(&self) {
        self.heard.lock().unwrap_or_else(|e| e.into_inner()).clear();
    }

    /// IR length in samples.
    pub fn ir_len(&self) -> usize {
        self.renderer.ir_len()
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
    type Key = (String, Vec<usize>, u32, u64, Option<PathBuf>);
    static WORLDS: OnceLock<Mutex<HashMap<Key, Arc<AudioWorld>>>> = OnceLock::new();
    let key = (
        world.scene().content_hash().to_string(),
        objects.to_vec(),
        config.rays,
        config.propagation_seed,
        config.cache_dir.clone(),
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

/// One audio agent's ears: a stream per target slot.
pub struct Listener {
    streams: [Option<SourceStream>; MAX_TARGETS],
    sources: [usize; MAX_TARGETS],
    /// Whether each slot holds a target this episode.
    active: [bool; MAX_TARGETS],
    /// Clip offset of each slot, seconds.
    offsets: [u64; MAX_TARGETS],
    /// The (node, heading) each stream's IR was set for.
    posed: [Option<(u32, u8)>; MAX_TARGETS],
    block: [Vec<f32>; 2],
    scratch: [Vec<f32>; 2],
    wave: Vec<f32>,
}

impl Default for Listener {
    fn default() -> Self {
        Listener {
            streams: std::array::from_fn(|_| None),
            sources: [0; MAX_TARGETS],
            active: [false; MAX_TARGETS],
            offsets: [0; MAX_TARGETS],
            posed: [None; MAX_TARGETS],
            block: [
                vec![0.0; crona_acoustics::BLOCK_LEN],
                vec![0.0; crona_acoustics::BLOCK_LEN],
            ],
            scratch: [
                vec![0.0; crona_acoustics::BLOCK_LEN],
                vec![0.0; crona_acoustics::BLOCK_LEN],
            ],
            wave: vec![0.0; 2 * crona_acoustics::BLOCK_LEN],
        }
    }
}

impl Listener {
    /// A listener for an agent without ears (holds no buffers).
    pub fn empty() -> Listener {
        Listener {
            streams: std::array::from_fn(|_| None),
            sources: [0; MAX_TARGETS],
            active: [false; MAX_TARGETS],
            offsets: [0; MAX_TARGETS],
            posed: [None; MAX_TARGETS],
            block: [Vec::new(), Vec::new()],
            scratch: [Vec::new(), Vec::new()],
            wave: Vec::new(),
        }
    }

    /// Starts an episode: one fresh stream per target object; clip offsets from `episode_seed`.
    pub fn reset(&mut self, audio: &AudioWorld, target_objects: &[usize], episode_seed: u64) {
        for k in 0..MAX_TARGETS {
            self.posed[k] = None;
            let Some(source) = target_objects.get(k).and_then(|&o| audio.source_of(o)) else {
                // No target in this slot: keep the stream (and its FFT plans) for later.
                if let Some(stream) = self.streams[k].as_mut() {
                    stream.set_silent(true);
                }
                self.active[k] = false;
                continue;
            };
            self.sources[k] = source;
            self.active[k] = true;
            let clip = audio.clips[source].clone();
            let seconds = clip.seconds().max(1) as u64;
            self.offsets[k] = stream_seed(episode_seed, k as u64) % seconds;
            match self.streams[k].as_mut() {
                Some(stream) => stream.set_clip(clip),
                None => self.streams[k] = SourceStream::new(clip, audio.ir_len()).ok(),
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
        // The sounding slots, in source order (so that sums, and keys, are canonical).
        let mut slots: [(u32, u32, usize); MAX_TARGETS] = [(u32::MAX, 0, 0); MAX_TARGETS];
        let mut n = 0;
        for k in 0..MAX_TARGETS {
            if self.active[k]
                && self.streams[k].is_some()
                && !found.get(k).copied().unwrap_or(false)
            {
                let seconds = audio.clips[self.sources[k]].seconds().max(1) as u64;
                let second = ((t as u64 + self.offsets[k]) % seconds) as u32;
                slots[n] = (self.sources[k] as u32, second, k);
                n += 1;
            }
        }
        slots[..n].sort_unstable();
        let mut key = HearKey {
            node: pose.node,
            heading: pose.heading & 3,
            sources: [(0, 0); MAX_TARGETS],
        };
        for (entry, &(source, second, _)) in key.sources.iter_mut().zip(&slots[..n]) {
            *entry = (source + 1, second);
        }
        if let Some(hit) = audio.heard(&key) {
            out.copy_from_slice(&hit);
            return;
        }
        for c in &mut self.block {
            c.fill(0.0);
        }
        for &(source, second, k) in &slots[..n] {
            let Some(stream) = self.streams[k].as_mut() else {
                continue;
            };
            if self.posed[k] != Some((pose.node, pose.heading))
                && let Ok(ir) = audio.ir(source as usize, pose.node, pose.heading)
                && stream.set_ir(&ir).is_ok()
            {
                self.posed[k] = Some((pose.node, pose.heading));
            }
            // The previous second leaves the tail; this second is what is heard. Lengths are
            // fixed at construction, so these cannot fail.
            let seconds = audio.clips[source as usize].seconds().max(1) as u64;
            stream.reset();
            let _ =
                stream.render_step_add((second as u64 + seconds - 1) % seconds, &mut self.scratch);
            let _ = stream.render_step_add(second as u64, &mut self.block);
        }
        let (left, right) = self.wave.split_at_mut(crona_acoustics::BLOCK_LEN);
        left.copy_from_slice(&self.block[0]);
        right.copy_from_slice(&self.block[1]);
        if audio.spectrogrammer.compute_into(&self.wave, out).is_err() {
            out.fill(0.0);
        }
        audio.remember(key, out);
    }
}
