//! The binaural `audio` sensor: which sources each audio agent hears, and when.
//!
//! Every sounding target of a scene's episodes is a source at its object's centre (lifted out
//! of the object's box). Responses from each source to every grid node (heading-independent,
//! crona-acoustics' propagation) are built once per scene and parameters, cached on disk, and
//! shared by every env of the process, with the rest of the observation's shared state, in a
//! [`Soundscape`] (crona-acoustics' `observation` module explains what is heard and how it is
//! computed and cached). Here: the grid's nodes are its receivers, an episode's targets its
//! sources, each looped from a per-episode offset, and found targets fall silent.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};

use crona_acoustics::{
    AcousticsError, Ears, MAX_SOUNDING, PropagationParams, ResponseCache, SPECTROGRAM_LEN,
    SoundClip, Sounding, Soundscape, build_responses,
};
pub use crona_acoustics::{CacheLookups, DEFAULT_IR_CACHE_MB, MAX_IR_CACHE_MB};

use crate::acoustic::{EAR_HEIGHT_M, acoustic_scene, scene_hash_bytes, sound_of, source_point};
use crate::rng::stream_seed;
use crate::task::runner::{AgentPose, MAX_TARGETS};
use crate::world::World;

/// Spectrogram values per agent (2 × 65 × 26).
pub const AUDIO_LEN: usize = SPECTROGRAM_LEN;

// Every target of an episode can sound at once.
const _: () = assert!(MAX_TARGETS <= MAX_SOUNDING);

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

/// A scene's acoustics for a set of sources: which scene object each source is, and the
/// [`Soundscape`] every listener of the process shares.
pub struct AudioWorld {
    /// Scene object index of each source.
    objects: Vec<usize>,
    soundscape: Soundscape,
}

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
            .map(|&o| Ok(sound_of(world.scene().file().objects[o].category)?.synthesize(0)))
            .collect::<Result<Vec<SoundClip>, AcousticsError>>()?;
        Ok(AudioWorld {
            objects: objects.to_vec(),
            soundscape: Soundscape::new(responses, &clips, config.ir_cache_mb)?,
        })
    }

    /// The source index of scene object `object`, if it is one.
    pub fn source_of(&self, object: usize) -> Option<usize> {
        self.objects.iter().position(|&o| o == object)
    }

    /// What the listeners share: responses, clip spectra, caches.
    pub fn soundscape(&self) -> &Soundscape {
        &self.soundscape
    }

    /// How often the in-memory caches answered since this world was built (it is shared by
    /// every env of the process that hears the same sources).
    pub fn cache_lookups(&self) -> CacheLookups {
        self.soundscape.cache_lookups()
    }

    /// Entries in the observation cache (for benchmarks).
    pub fn cached_observations(&self) -> usize {
        self.soundscape.cached_observations()
    }

    /// Empties the in-memory caches (IRs and observations), e.g. to measure cold costs.
    pub fn clear_caches(&self) {
        self.soundscape.clear_caches();
    }

    /// Empties the IR-spectrum cache.
    pub fn clear_irs(&self) {
        self.soundscape.clear_irs();
    }

    /// Empties the observation cache.
    pub fn clear_observations(&self) {
        self.soundscape.clear_observations();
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

/// One audio agent's ears: which source sounds in each target slot, from which clip offset.
#[derive(Default)]
pub struct Listener {
    sources: [usize; MAX_TARGETS],
    /// Whether each slot holds a target this episode.
    active: [bool; MAX_TARGETS],
    /// Clip offset of each slot, seconds.
    offsets: [u64; MAX_TARGETS],
    ears: Ears,
}

impl Listener {
    /// Starts an episode: the sources of the target objects; clip offsets from `episode_seed`.
    pub fn reset(&mut self, audio: &AudioWorld, target_objects: &[usize], episode_seed: u64) {
        for k in 0..MAX_TARGETS {
            match target_objects.get(k).and_then(|&o| audio.source_of(o)) {
                Some(source) => {
                    self.sources[k] = source;
                    self.active[k] = true;
                    self.offsets[k] = stream_seed(episode_seed, k as u64)
                        % audio.soundscape.seconds(source) as u64;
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
        out.copy_from_slice(self.ears.spectrogram());
    }

    /// The last step's spectrogram (2×65×26).
    pub fn spectrogram(&self) -> &[f32] {
        self.ears.spectrogram()
    }

    /// The last step's binaural waveform `[left 16000, right 16000]` (valid after a step
    /// that asked for it).
    pub fn waveform(&self) -> &[f32] {
        self.ears.waveform()
    }

    /// Hears step `t`: fills [`Self::spectrogram`], and [`Self::waveform`] when `wave`.
    pub fn step(
        &mut self,
        audio: &AudioWorld,
        pose: AgentPose,
        t: u32,
        found: &[bool],
        wave: bool,
    ) {
        let scape = &audio.soundscape;
        let mut sounding = [Sounding {
            source: 0,
            second: 0,
        }; MAX_TARGETS];
        let mut n = 0;
        for k in 0..MAX_TARGETS {
            if self.active[k] && !found.get(k).copied().unwrap_or(false) {
                let seconds = scape.seconds(self.sources[k]) as u64;
                sounding[n] = Sounding {
                    source: self.sources[k] as u32,
                    second: ((t as u64 + self.offsets[k]) % seconds) as u32,
                };
                n += 1;
            }
        }
        let hear = if wave { Ears::hear_wave } else { Ears::hear };
        // Sources and seconds are the soundscape's and nodes its receivers, so this does not
        // fail; if it did, the agent would hear silence this step.
        let _ = hear(
            &mut self.ears,
            scape,
            pose.node,
            pose.heading,
            &sounding[..n],
        );
    }
}
