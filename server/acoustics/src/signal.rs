//! The two numbers every part of the audio path agrees on: the sample rate and the length of
//! one step's second. A leaf module, so that sounds, rendering, convolution and spectrograms
//! share them without depending on each other.

/// Sample rate of everything this crate renders, Hz.
pub const SAMPLE_RATE_HZ: u32 = 16_000;

/// Samples per step: one second at [`SAMPLE_RATE_HZ`].
pub const BLOCK_LEN: usize = SAMPLE_RATE_HZ as usize;
