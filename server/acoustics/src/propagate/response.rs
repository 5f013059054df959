//! The compact, heading-independent result of propagation for one (source, receiver) pair.

use serde::{Deserialize, Serialize};

use crate::materials::{BAND_COUNT, Bands};

/// Number of azimuth sectors of the late-field histogram. Sector `k` is centred on azimuth
/// `k · 360° / LATE_AZIMUTH_BINS` (scene frame, counter-clockwise from +x) and spans ± half a
/// sector.
pub const LATE_AZIMUTH_BINS: usize = 8;

/// Centre azimuth (scene frame, radians, counter-clockwise from +x) of late-field sector `bin`.
pub fn late_azimuth_bin_centre_rad(bin: usize) -> f32 {
    bin as f32 * std::f32::consts::TAU / LATE_AZIMUTH_BINS as f32
}

/// The late-field sector an arrival azimuth (scene frame, radians) falls in.
pub fn late_azimuth_bin(azimuth_rad: f32) -> usize {
    let sector = std::f32::consts::TAU / LATE_AZIMUTH_BINS as f32;
    let k = (azimuth_rad / sector)
        .round()
        .rem_euclid(LATE_AZIMUTH_BINS as f32);
    (k as usize).min(LATE_AZIMUTH_BINS - 1)
}

/// The late-field sector of the horizontal direction `(x, y)` (scene frame), as
/// [`late_azimuth_bin`] of its azimuth but without the arc tangent: sector boundaries lie at
/// odd multiples of 22.5°, so comparing |y| and |x| against tan 22.5° decides it.
pub fn late_azimuth_bin_of(x: f32, y: f32) -> usize {
    const TAN_22_5: f32 = std::f32::consts::SQRT_2 - 1.0;
    debug_assert_eq!(LATE_AZIMUTH_BINS, 8);
    let (ax, ay) = (x.abs(), y.abs());
    if ay <= TAN_22_5 * ax {
        if x >= 0.0 { 0 } else { 4 }
    } else if ax <= TAN_22_5 * ay {
        if y >= 0.0 { 2 } else { 6 }
    } else {
        match (x >= 0.0, y >= 0.0) {
            (true, true) => 1,
            (false, true) => 3,
            (false, false) => 5,
            (true, false) => 7,
        }
    }
}

/// One discrete arrival: the direct path (order 0) or a specular reflection path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Arrival {
    /// Propagation delay from emission, seconds.
    pub delay_s: f32,
    /// Energy gain per octave band, relative to the free-field direct sound at 1 m (so a direct
    /// path of r metres without obstacles has 1/r², times air absorption). Includes
    /// spreading, reflection and transmission losses.
    pub gain_per_band: Bands,
    /// Unit vector in the scene frame from the receiver towards where the sound arrives from.
    pub direction: [f32; 3],
    /// Reflection order: 0 = direct path (possibly through walls), 1 or 2 = specular reflections.
    pub order: u8,
}

impl Arrival {
    /// Arrival azimuth in the scene frame, radians, counter-clockwise from +x.
    pub fn azimuth_rad(&self) -> f32 {
        self.direction[1].atan2(self.direction[0])
    }

    /// Arrival elevation, radians, positive above the horizontal.
    pub fn elevation_rad(&self) -> f32 {
        self.direction[2].clamp(-1.0, 1.0).asin()
    }
}

/// Late (diffuse) field: an energy histogram over time × azimuth sector × octave band.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LateField {
    /// Width of one time bin, seconds. Bin `i` covers `[i·bin_s, (i+1)·bin_s)` after emission.
    pub bin_s: f32,
    /// Energy, same unit as [`Arrival::gain_per_band`], laid out `[time bin][azimuth sector][band]`.
    pub energy: Vec<f32>,
}

impl LateField {
    /// An empty histogram of `bins` time bins.
    pub fn zeros(bin_s: f32, bins: usize) -> Self {
        LateField {
            bin_s,
            energy: vec![0.0; bins * LATE_AZIMUTH_BINS * BAND_COUNT],
        }
    }

    /// Number of time bins.
    pub fn bins(&self) -> usize {
        self.energy.len() / (LATE_AZIMUTH_BINS * BAND_COUNT)
    }

    /// Energy of (time bin, azimuth sector, band).
    pub fn energy_at(&self, bin: usize, sector: usize, band: usize) -> f32 {
        self.energy
            .get((bin * LATE_AZIMUTH_BINS + sector) * BAND_COUNT + band)
            .copied()
            .unwrap_or(0.0)
    }

    /// Energy per time bin for one band, summed over sectors.
    pub fn decay_for_band(&self, band: usize) -> Vec<f32> {
        (0..self.bins())
            .map(|i| {
                (0..LATE_AZIMUTH_BINS)
                    .map(|s| self.energy_at(i, s, band))
                    .sum()
            })
            .collect()
    }

    /// Total energy per band.
    pub fn total_per_band(&self) -> Bands {
        let mut total = [0.0f32; BAND_COUNT];
        for cell in self.energy.chunks_exact(BAND_COUNT) {
            for (t, e) in total.iter_mut().zip(cell) {
                *t += e;
            }
        }
        total
    }
}

/// What a listener at `receiver_m` hears from a unit source at `source_m`, independent of the
/// listener's heading: discrete arrivals and the late field.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Response {
    /// Source point, scene frame, metres.
    pub source_m: [f32; 3],
    /// Receiver (ear-height) point, scene frame, metres.
    pub receiver_m: [f32; 3],
    /// Direct path (if any energy passes) and specular reflections of order 1 and 2, sorted by
    /// delay.
    pub arrivals: Vec<Arrival>,
    /// Diffuse and higher-order energy by stochastic ray tracing with diffuse rain.
    pub late: LateField,
}

impl Response {
    /// The direct-path arrival, if any energy passes (it is absent when every crossed box
    /// transmits nothing).
    pub fn direct(&self) -> Option<&Arrival> {
        self.arrivals.iter().find(|a| a.order == 0)
    }

    /// Total energy per band: arrivals plus late field.
    pub fn total_energy_per_band(&self) -> Bands {
        let mut total = self.late.total_per_band();
        for a in &self.arrivals {
            for (t, g) in total.iter_mut().zip(a.gain_per_band) {
                *t += g;
            }
        }
        total
    }

    /// Energy per late time bin for one band including the discrete arrivals (each in the bin of
    /// its delay): the impulse response's energy envelope.
    pub fn energy_envelope(&self, band: usize) -> Vec<f32> {
        let mut env = self.late.decay_for_band(band);
        for a in &self.arrivals {
            let bin = (a.delay_s / self.late.bin_s) as usize;
            if let (Some(e), Some(g)) = (env.get_mut(bin), a.gain_per_band.get(band)) {
                *e += g;
            }
        }
        env
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sector_of_a_direction_is_the_sector_of_its_azimuth() {
        let sector = std::f32::consts::TAU / LATE_AZIMUTH_BINS as f32;
        for i in 0..3600 {
            let azimuth = (i as f32 + 0.37) * std::f32::consts::TAU / 3600.0;
            // Away from the boundaries (the two may round differently right on one).
            let from_boundary = ((azimuth / sector + 0.5).fract() - 0.5).abs();
            if from_boundary < 1e-3 {
                continue;
            }
            for r in [0.01f32, 1.0, 250.0] {
                let (x, y) = (r * azimuth.cos(), r * azimuth.sin());
                assert_eq!(
                    late_azimuth_bin_of(x, y),
                    late_azimuth_bin(azimuth),
                    "azimuth {azimuth}"
                );
            }
        }
    }
}
