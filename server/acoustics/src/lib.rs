//! # crona-acoustics
//!
//! **One responsibility:** turn a 2.5-D box scene, sound-source positions and a listener pose
//! into the binaural audio an agent hears: room acoustics (materials, propagation, cache),
//! HRTF rendering, source sounds, streaming mixing and the spectrogram observation. It depends
//! on no other crona crate; crona-sim builds its input and calls it.
//!
//! Frames: scene frame x, y on the floor in metres, z up; headings and azimuths
//! counter-clockwise from +x (a listener at heading 0 looks along +x and has +y on its left).
//! Everything renders at [`SAMPLE_RATE_HZ`] = 16 kHz; per-band quantities are
//! [`Bands`] = `[f32; 6]` over the octave bands [`BAND_CENTRES_HZ`] (125 Hz – 4 kHz).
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
//! | binaural | [`BinauralRenderer::new`]`(RenderParams)`, [`BinauralRenderer::render`]`(&response, heading_rad)` → [`BinauralIr`], [`BinauralRenderer::render_spectra`]`(&response, &headings_rad)` → [`IrSpectra`] per heading (the IRs' [`BinauralRenderer::fft_len`]-point spectra, ready for overlap-save of one second; several headings share the work), [`BinauralRenderer::render_spectra_into`] (into reused buffers); [`HrirTable::kemar`] (MIT KEMAR, 16 kHz) |
//! | IR caches | [`HalfSpectrum::pack`] / [`HalfSpectrum::pack_from`] (a spectrum at half precision, exactly scaled: half the memory), [`HalfSpectrum::unpack`], [`add_binaural_products`] / [`write_binaural_products`] (overlap-save multiply-adds of both ears into the spectrum of left + i·right, for one complex inverse FFT) |
//! | sounds | [`Sound`] (7, snake_case names), [`Sound::for_category`], [`Sound::synthesize`]`(seed)` → [`SoundClip`], [`SoundClip::from_wav`] |
//! | mixing | [`SourceStream`] (clip + [`StreamingConvolver`]: FFT overlap-add carrying tails), [`mix_step`]`(&mut streams, step)` → [`BinauralBlock`] (2 × 16 000), [`mix_step_into`] (no allocation) |
//! | observation | [`spectrogram()`]`(&wave_2x16000)` → 2 × 65 × 26 ([`SPECTROGRAM_SHAPE`]), [`Spectrogrammer::compute_into`] (no allocation) |
//! | files | [`write_wav`], [`write_spectrogram_png`] |
//!
//! Errors are one enum, [`AcousticsError`]; bad input (unknown names, points inside solids,
//! wrong lengths, bad parameters, damaged cache files) is an error, never a panic. Results are
//! deterministic for a seed, bit for bit, whatever the thread count.
//!
//! ## One observation step
//!
//! ```
//! use std::sync::Arc;
//! use crona_acoustics::*;
//!
//! # fn main() -> Result<()> {
//! let materials = Materials::builtin();
//! let mut geometry = AcousticGeometry::default();
//! geometry.push_shoebox([0.0, 0.0, 0.0], [5.0, 4.0, 2.7], 0.15, materials.by_label("wall")?);
//! let scene = AcousticScene::new(&geometry, materials)?;
//! let params = PropagationParams { rays: 200, ..PropagationParams::default() };
//! let (source, listener) = ([4.0, 3.0, 1.0], [1.0, 1.0, 1.25]);
//! let response = SourceTrace::new(&scene, source, &params)?.response_at(&scene, listener)?;
//! let renderer = BinauralRenderer::new(RenderParams::default())?;
//! let ir = renderer.render(&response, 0.0)?; // heading 0: facing +x
//! let clip = Arc::new(Sound::for_category("sink")?.synthesize(0));
//! let mut streams = vec![SourceStream::new(clip, renderer.ir_len())?];
//! streams[0].set_ir(&ir)?;
//! let block = mix_step(&mut streams, 0)?; // step t plays second t mod clip length
//! let wave: Vec<f32> = block.iter().flatten().copied().collect();
//! let observation = spectrogram(&wave)?;
//! assert_eq!(observation.len(), 2 * 65 * 26);
//! # Ok(())
//! # }
//! ```

pub mod binaural;
pub mod cache;
pub mod convolve;
pub mod error;
pub mod geometry;
pub mod half_spectrum;
pub mod hrtf;
pub mod materials;
mod pair_fft;
pub mod plot;
pub mod propagate;
pub mod scene;
pub mod sounds;
pub mod spectrogram;
mod split_spectrum;

pub use binaural::{BinauralIr, BinauralRenderer, IrSpectra, RenderParams, SAMPLE_RATE_HZ};
pub use cache::{CacheKey, ResponseCache, build_responses};
pub use convolve::{
    BLOCK_LEN, BinauralBlock, SourceStream, StreamingConvolver, mix_step, mix_step_into,
};
pub use error::{AcousticsError, Result};
pub use geometry::{AcousticBox, AcousticGeometry};
pub use half_spectrum::{HalfSpectrum, add_binaural_products, write_binaural_products};
pub use hrtf::HrirTable;
pub use materials::{BAND_CENTRES_HZ, BAND_COUNT, Bands, Material, MaterialId, Materials};
pub use plot::write_spectrogram_png;
pub use propagate::response::{Arrival, LATE_AZIMUTH_BINS, LateField, Response};
pub use propagate::{PropagationParams, SourceTrace, propagate};
pub use scene::AcousticScene;
pub use sounds::{Sound, SoundClip, write_wav};
pub use spectrogram::{SPECTROGRAM_LEN, SPECTROGRAM_SHAPE, Spectrogrammer, spectrogram};
