//! crona-acoustics (work in progress).

pub mod error;
pub mod geometry;
pub mod materials;
pub mod propagate;
pub mod scene;

pub use error::{AcousticsError, Result};
pub use geometry::{AcousticBox, AcousticGeometry};
pub use materials::{BAND_CENTRES_HZ, BAND_COUNT, Bands, Material, MaterialId, Materials};
pub use propagate::response::{Arrival, LATE_AZIMUTH_BINS, LateField, Response};
pub use propagate::{PropagationParams, SourceTrace, propagate};
pub use scene::AcousticScene;
pub mod binaural;
pub mod hrtf;
pub use binaural::{BinauralIr, BinauralRenderer, RenderParams, SAMPLE_RATE_HZ};
pub use hrtf::HrirTable;
pub mod convolve;
pub mod sounds;
pub mod spectrogram;
pub use convolve::{BLOCK_LEN, BinauralBlock, SourceStream, StreamingConvolver, mix_step};
pub use sounds::{Sound, SoundClip, write_wav};
pub use spectrogram::{SPECTROGRAM_LEN, SPECTROGRAM_SHAPE, Spectrogrammer, spectrogram};
pub mod cache;
pub mod plot;
pub use cache::{CacheKey, ResponseCache, build_responses};
pub use plot::write_spectrogram_png;
