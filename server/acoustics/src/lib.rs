//! # crona-acoustics
//!
//! **One responsibility:** turn a 2.5-D box scene, sound-source positions and a listener pose
//! into the binaural audio an agent hears: room acoustics (materials, propagation, cache),
//! HRTF rendering, source sounds, and the observation (what a listener hears in one step, as a
//! spectrogram). It depends on no other crona crate; crona-sim builds its input and calls it.
//!
//! Frames: scene frame x, y on the floor in metres, z up; headings and azimuths
//! counter-clockwise from +x (a listener at heading 0 looks along +x and has +y on its left).
//! Everything renders at [`SAMPLE_RATE_HZ`] = 16 kHz, a step is one second ([`BLOCK_LEN`]
//! samples); per-band quantities are [`Bands`] = `[f32; 6]` over the octave bands
//! [`BAND_CENTRES_HZ`] (125 Hz – 4 kHz).
//!
//! ## Modules
//!
//! What is computed: [`materials`], [`geometry`] and [`scene`] (the input), [`propagate`] and
//! [`cache`] (responses per (source, receiver), on disk), [`hrtf`] and [`binaural`] (binaural
//! IRs and their spectra), [`sounds`], [`spectrogram`], and [`observation`], the step crona-sim
//! runs per listener. How fast: [`dsp`] (half-precision spectra for the IR cache, split-complex
//! SIMD products, paired FFTs), each the same bits as the plain loop. Beside the observation:
//! [`convolve`], a streaming convolver of clips through fixed IRs, for listenable audio
//! (`crona audio render`) and as the tests' independent oracle of the observation.
//!
//! ## Public API, in pipeline order
//!
//! | step | items |
//! | --- | --- |
//! | materials | [`Materials::builtin`] (the 10 benchmark materials, SoundSpaces, CC-BY-4.0), [`Materials::from_toml_str`], [`Materials::by_name`], [`Materials::by_label`], [`Materials::by_label_or_default`] → [`MaterialId`], [`Material`] |
//! | geometry (input) | [`AcousticGeometry`] `{ boxes: Vec<AcousticBox> }`, [`AcousticBox::new`]`(centre_m, half_extents_m, yaw_rad, material)`, [`AcousticBox::from_corners`], [`AcousticGeometry::content_hash`] |
//! | prepared scene | [`AcousticScene::new`]`(&geometry, &materials)` (parry3d compound), [`AcousticScene::lift_out_of_solids`] |
//! | propagation | [`PropagationParams`], [`SourceTrace::new`]`(&scene, source_m, &params)` then [`SourceTrace::response_at`] / [`SourceTrace::responses_at`], or [`propagate()`]; result [`Response`] = [`Arrival`]s (direct + specular order ≤ 2) + [`LateField`] histogram (time × [`LATE_AZIMUTH_BINS`] sectors × band) |
//! | batch + cache | [`build_responses`]`(&scene, &scene_hash, sources, receivers, &params, Some(&cache), progress)` → `[source][receiver]`, [`ResponseCache`], [`CacheKey`] |
//! | sounds | [`Sound`] (7, snake_case names), [`Sound::for_category`], [`Sound::synthesize`]`(seed)` → [`SoundClip`], [`SoundClip::from_wav`] |
//! | observation | [`Soundscape::new`]`(responses, &clips, ir_cache_mb)` (shared by every listener of a scene), [`Ears::hear`]`(&soundscape, receiver, heading, &[Sounding])` → [`Ears::spectrogram`] 2 × 65 × 26 ([`SPECTROGRAM_SHAPE`]), [`Ears::hear_wave`] (and [`Ears::waveform`], 2 × 16 000), [`CacheLookups`] |
//! | binaural | [`BinauralRenderer::new`]`(RenderParams)`, [`BinauralRenderer::render`]`(&response, heading_rad)` → [`BinauralIr`], [`BinauralRenderer::render_spectra`] / [`BinauralRenderer::render_spectra_into`] → [`IrSpectra`] per heading (what the observation uses); [`HrirTable::kemar`] (MIT KEMAR, 16 kHz) |
//! | spectrogram | [`spectrogram()`]`(&wave_2x16000)`, [`Spectrogrammer::compute_into`] (no allocation) |
//! | listening | [`SourceStream`] (clip + [`StreamingConvolver`]: FFT overlap-add carrying tails), [`mix_step`]`(&mut streams, step)` → [`BinauralBlock`], [`write_wav`], [`write_spectrogram_png`] |
//!
//! Errors are one enum, [`AcousticsError`]; bad input (unknown names, points inside solids,
//! wrong lengths, bad parameters, damaged cache files) is an error, never a panic. Results are
//! deterministic for a seed, bit for bit, whatever the thread count.
//!
//! ## One observation step
//!
//! ```
//! use crona_acoustics::*;
//!
//! # fn main() -> Result<()> {
//! let materials = Materials::builtin();
//! let mut geometry = AcousticGeometry::default();
//! geometry.push_shoebox([0.0, 0.0, 0.0], [5.0, 4.0, 2.7], 0.15, materials.by_label("wall")?);
//! let scene = AcousticScene::new(&geometry, materials)?;
//! let params = PropagationParams { rays: 200, ..PropagationParams::default() };
//! let (source, listener) = ([4.0, 3.0, 1.0], [1.0, 1.0, 1.25]);
//! let responses = build_responses(
//!     &scene, &geometry.content_hash(), &[source], &[listener], &params, None, false,
//! )?;
//! let clips = [Sound::for_category("sink")?.synthesize(0)];
//! let soundscape = Soundscape::new(responses, &clips, DEFAULT_IR_CACHE_MB)?;
//! let mut ears = Ears::default();
//! // Receiver 0 facing +x (heading 0 quarter turns) hears second 0 of source 0's looped clip.
//! ears.hear(&soundscape, 0, 0, &[Sounding { source: 0, second: 0 }])?;
//! assert_eq!(ears.spectrogram().len(), 2 * 65 * 26);
//! # Ok(())
//! # }
//! ```

pub mod binaural;
pub mod cache;
pub mod convolve;
pub mod dsp;
pub mod error;
pub mod geometry;
pub mod hrtf;
pub mod materials;
pub mod observation;
pub mod plot;
pub mod propagate;
pub mod scene;
pub mod signal;
pub mod sounds;
pub mod spectrogram;

pub use binaural::{BinauralIr, BinauralRenderer, IrSpectra, RenderParams};
pub use cache::{CacheKey, ResponseCache, build_responses};
pub use convolve::{BinauralBlock, SourceStream, StreamingConvolver, mix_step, mix_step_into};
pub use error::{AcousticsError, Result};
pub use geometry::{AcousticBox, AcousticGeometry};
pub use hrtf::HrirTable;
pub use materials::{BAND_CENTRES_HZ, BAND_COUNT, Bands, Material, MaterialId, Materials};
pub use observation::{
    CacheLookups, DEFAULT_IR_CACHE_MB, Ears, MAX_IR_CACHE_MB, MAX_SOUNDING, Sounding, Soundscape,
};
pub use plot::write_spectrogram_png;
pub use propagate::response::{Arrival, LATE_AZIMUTH_BINS, LateField, Response};
pub use propagate::{PropagationParams, SourceTrace, propagate};
pub use scene::AcousticScene;
pub use signal::{BLOCK_LEN, SAMPLE_RATE_HZ};
pub use sounds::{Sound, SoundClip, write_wav};
pub use spectrogram::{SPECTROGRAM_LEN, SPECTROGRAM_SHAPE, Spectrogrammer, spectrogram};
