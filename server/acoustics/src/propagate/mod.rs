//! Sound propagation from a source point to receiver points: direct path with transmission
//! loss, specular image-source reflections up to order 2, and a late field by stochastic ray
//! tracing with diffuse rain.
//!
//! The work splits in two:
//! - [`SourceTrace::new`] depends on the source only: it traces `rays` stochastic rays (specular
//!   or Lambertian reflection chosen per bounce with the surface's mean scattering, energy
//!   reduced by absorption per band) and keeps every bounce point, and it probes the faces seen
//!   by specular paths of order 1 and 2 (image-source candidates).
//! - [`SourceTrace::response_at`] evaluates one receiver: the direct path, the validated image
//!   sources (visibility checked), and the diffuse rain: a shadow ray from every bounce point to
//!   the receiver, each adding its Lambertian share to the histogram. Up to the transition order
//!   (the image-source order) a bounce rains only its scattered share (the specular share is the
//!   image sources' job) unless its ray has already scattered; past it the whole reflected
//!   energy rains (the late field is taken as diffuse, as ODEON's secondary sources do).
//!
//! Energy is relative to the free-field direct sound at 1 m; spreading is inverse-square, air
//! absorption (ISO 9613-1, 20 °C, 50 % RH) optional. Everything is deterministic for a seed:
//! ray `i` draws from ChaCha8(seed, stream i), rays are traced in fixed chunks and gathered in
//! order, whatever the thread count. Far bounce points (beyond
//! [`PropagationParams::rain_full_distance_m`]) play a deterministic Russian roulette for their
//! shadow ray, weighted so the estimate stays unbiased.
//!
//! Limits, by design: no diffraction (a source behind a corner is heard through reflections,
//! transmission and the diffuse field only); stochastic rays reflect or are absorbed but never
//! pass through boxes, and reflection paths must be free of boxes (only the direct path carries
//! transmission loss); the late field's direction is binned by azimuth only (8 sectors).

pub mod decay;
mod direct;
mod image_source;
pub mod response;
mod trace;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{AcousticsError, Result};
use crate::materials::{BAND_COUNT, Bands};
use crate::scene::{AcousticScene, Vec3};
use response::{LateField, Response};

/// Air absorption at 20 °C, 50 % relative humidity (ISO 9613-1), dB per km, per octave band.
pub const AIR_ABSORPTION_DB_PER_KM: Bands = [0.44, 1.31, 2.73, 4.66, 9.86, 29.4];

/// Energy attenuation coefficient `m` of air in 1/m per band (energy falls as `exp(−m·d)`),
/// from [`AIR_ABSORPTION_DB_PER_KM`].
pub fn air_attenuation_per_m() -> Bands {
    AIR_ABSORPTION_DB_PER_KM.map(|db| db / 1000.0 / (10.0 * std::f32::consts::LOG10_E))
}

/// Parameters of one propagation run. Every field is part of the cache key.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PropagationParams {
    /// Stochastic rays per source (cost is linear in it). Default 2000.
    pub rays: u32,
    /// Seed of the ray directions and scattering choices.
    pub seed: u64,
    /// Highest specular image-source order, 0..=2. Default 2.
    pub max_image_order: u8,
    /// Length of the response, seconds (late histogram span). Default 1.0.
    pub duration_s: f32,
    /// Late-histogram time bin, seconds. Default 0.02 (50 bins per second: ≈ 10 KB per response).
    pub late_bin_s: f32,
    /// Speed of sound, m/s. Default 343.
    pub speed_of_sound_m_s: f32,
    /// Whether air absorbs (per band, [`AIR_ABSORPTION_DB_PER_KM`]). Default true.
    pub air_absorption: bool,
    /// A ray stops when its energy in every band is this far below its start, dB (negative).
    /// Default −60.
    pub energy_floor_db: f32,
    /// A ray stops after this many reflections. Default 1000.
    pub max_bounces: u32,
    /// Image-source candidate probes: specular rays on a Fibonacci sphere. Default 2000.
    pub image_probe_rays: u32,
    /// Diffuse-rain Russian roulette: a bounce point `d` metres from the receiver casts its
    /// shadow ray with probability `min(1, (rain_full_distance_m / d)²)` and, if it does, counts
    /// with weight 1 / that probability (unbiased; far, mostly occluded bounces in large scenes
    /// cost less). 0 disables it. Default 6.
    pub rain_full_distance_m: f32,
}

impl Default for PropagationParams {
    fn default() -> Self {
        PropagationParams {
            rays: 2000,
            seed: 0,
            max_image_order: 2,
            duration_s: 1.0,
            late_bin_s: 0.02,
            speed_of_sound_m_s: 343.0,
            air_absorption: true,
            energy_floor_db: -60.0,
            max_bounces: 1000,
            image_probe_rays: 2000,
            rain_full_distance_m: 6.0,
        }
    }
}

impl PropagationParams {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<()> {
        let bad = |name, value: f64, allowed| {
            Err(AcousticsError::InvalidParameter {
                name,
                value,
                allowed,
            })
        };
        if self.rays == 0 || self.rays > 10_000_000 {
            return bad("rays", f64::from(self.rays), "1 to 10 000 000");
        }
        if self.max_image_order > 2 {
            return bad(
                "max_image_order",
                f64::from(self.max_image_order),
                "0, 1 or 2",
            );
        }
        if !(self.duration_s > 0.0 && self.duration_s <= 10.0) {
            return bad("duration_s", f64::from(self.duration_s), "(0, 10] s");
        }
        if !(self.late_bin_s >= 1e-4 && self.late_bin_s <= self.duration_s) {
            return bad(
                "late_bin_s",
                f64::from(self.late_bin_s),
                "[0.0001 s, duration_s]",
            );
        }
        if !(self.speed_of_sound_m_s >= 100.0 && self.speed_of_sound_m_s <= 2000.0) {
            return bad(
                "speed_of_sound_m_s",
                f64::from(self.speed_of_sound_m_s),
                "[100, 2000] m/s",
            );
        }
        if !(self.energy_floor_db < 0.0 && self.energy_floor_db >= -200.0) {
            return bad(
                "energy_floor_db",
                f64::from(self.energy_floor_db),
                "[-200, 0) dB",
            );
        }
        if self.max_bounces == 0 {
            return bad("max_bounces", f64::from(self.max_bounces), "at least 1");
        }
        if self.image_probe_rays > 10_000_000 {
            return bad(
                "image_probe_rays",
                f64::from(self.image_probe_rays),
                "0 to 10 000 000",
            );
        }
        if !(self.rain_full_distance_m >= 0.0 && self.rain_full_distance_m <= 1e6) {
            return bad(
                "rain_full_distance_m",
                f64::from(self.rain_full_distance_m),
                "[0, 1e6] m (0 = off)",
            );
        }
        Ok(())
    }

    pub(crate) fn bins(&self) -> usize {
        ((self.duration_s / self.late_bin_s).ceil() as usize).max(1)
    }

    pub(crate) fn air(&self) -> Bands {
        if self.air_absorption {
            air_attenuation_per_m()
        } else {
            [0.0; BAND_COUNT]
        }
    }
}

pub(crate) fn air_factor(air: &Bands, distance_m: f32) -> Bands {
    air.map(|m| (-m * distance_m).exp())
}

/// The source-dependent half of propagation (see the module docs): bounce points of the
/// stochastic rays and the image-source candidates. Evaluate receivers with
/// [`SourceTrace::response_at`] or [`SourceTrace::responses_at`].
#[derive(Clone, Debug)]
pub struct SourceTrace {
    source: Vec3,
    params: PropagationParams,
    bounces: Vec<trace::BouncePoint>,
    candidates: image_source::Candidates,
}

impl SourceTrace {
    /// Traces the rays of one source. Fails on bad parameters or a source inside a box.
    pub fn new(
        scene: &AcousticScene,
        source_m: [f32; 3],
        params: &PropagationParams,
    ) -> Result<Self> {
        params.validate()?;
        let source = scene.check_point("source", source_m)?;
        let bounces = trace::trace_rays(scene, source, params);
        let candidates = image_source::Candidates::probe(scene, source, params);
        Ok(SourceTrace {
            source,
            params: params.clone(),
            bounces,
            candidates,
        })
    }

    /// Source point, scene frame, metres.
    pub fn source_m(&self) -> [f32; 3] {
        self.source.to_array()
    }

    /// The parameters it was traced with.
    pub fn params(&self) -> &PropagationParams {
        &self.params
    }

    /// Number of stored bounce points (each costs one shadow ray per receiver).
    pub fn bounce_count(&self) -> usize {
        self.bounces.len()
    }

    /// The response at one receiver (single-threaded; see [`Self::responses_at`] for many).
    pub fn response_at(&self, scene: &AcousticScene, receiver_m: [f32; 3]) -> Result<Response> {
        let receiver = scene.check_point("receiver", receiver_m)?;
        let air = self.params.air();
        let mut arrivals = Vec::new();
        if let Some(direct) =
            direct::direct_arrival(scene, self.source, receiver, &self.params, &air)
        {
            arrivals.push(direct);
        }
        self.candidates.arrivals(
            scene,
            self.source,
            receiver,
            &self.params,
            &air,
            &mut arrivals,
        );
        arrivals.sort_by(|a, b| a.delay_s.total_cmp(&b.delay_s).then(a.order.cmp(&b.order)));
        let mut late = LateField::zeros(self.params.late_bin_s, self.params.bins());
        trace::rain(
            scene,
            &self.bounces,
            receiver,
            &self.params,
            &air,
            &mut late,
        );
        Ok(Response {
            source_m: self.source.to_array(),
            receiver_m,
            arrivals,
            late,
        })
    }

    /// Responses at many receivers, in parallel over receivers, in input order.
    pub fn responses_at(
        &self,
        scene: &AcousticScene,
        receivers_m: &[[f32; 3]],
    ) -> Result<Vec<Response>> {
        receivers_m
            .par_iter()
            .map(|&r| self.response_at(scene, r))
            .collect()
    }
}

/// Convenience: trace `source_m` and evaluate one receiver.
pub fn propagate(
    scene: &AcousticScene,
    source_m: [f32; 3],
    receiver_m: [f32; 3],
    params: &PropagationParams,
) -> Result<Response> {
    SourceTrace::new(scene, source_m, params)?.response_at(scene, receiver_m)
}
