//! Real FFT plans for callers outside the crate (its tests, its examples), so that they need not
//! name realfft's planner: the planner is generic, and every crate that names it compiles all of
//! its algorithms again (tens of seconds per test binary when optimised).

use std::sync::Arc;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

/// A forward and an inverse real FFT of length `n` (unnormalised, as realfft's).
pub fn real_fft_pair(n: usize) -> (Arc<dyn RealToComplex<f32>>, Arc<dyn ComplexToReal<f32>>) {
    let mut planner = RealFftPlanner::<f32>::new();
    (planner.plan_fft_forward(n), planner.plan_fft_inverse(n))
}
