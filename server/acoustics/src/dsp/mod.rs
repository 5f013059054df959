//! How the audio path is made fast, apart from what it computes: spectra stored at half
//! precision for the IR cache ([`half_spectrum`]), split-complex products with runtime SIMD
//! dispatch (`split_spectrum`), and two real FFTs through one complex one (`pair_fft`). Each
//! gives the same bits as the plain loop it replaces. [`fft`] plans real FFTs for callers outside
//! the crate.

pub mod fft;
pub mod half_spectrum;
pub(crate) mod pair_fft;
pub(crate) mod split_spectrum;

pub use half_spectrum::{HalfSpectrum, add_binaural_products, write_binaural_products};
