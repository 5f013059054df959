//! Stochastic ray tracing from the source, and diffuse rain onto a receiver.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::response::{LATE_AZIMUTH_BINS, LateField, late_azimuth_bin_of};
use super::{PropagationParams, air_factor};
use crate::materials::{BAND_COUNT, Bands};
use crate::scene::{AcousticScene, SURFACE_OFFSET_M, Vec3};

/// Rays per parallel work unit; fixed so the gathered order never depends on threads.
const RAYS_PER_CHUNK: u32 = 64;
/// Bounce points closer than this to the receiver rain as if this far (bounds the variance of
/// the 1/d² term).
const MIN_RAIN_DISTANCE_M: f32 = 0.3;

/// One reflection of one ray, ready to rain onto any receiver.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BouncePoint {
    pub point: Vec3,
    /// Surface normal facing the air the ray came from.
    pub normal: Vec3,
    /// Path length from the source to this point, metres.
    pub travelled_m: f32,
    /// Energy this bounce re-radiates diffusely, per band, already multiplied by 4 / rays
    /// (Lambertian radiance normalisation) and excluding air absorption.
    pub rain_energy: Bands,
}

fn uniform_sphere(rng: &mut ChaCha8Rng) -> Vec3 {
    let z: f32 = rng.random_range(-1.0..1.0);
    let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Cosine-weighted direction about unit normal `n`.
fn lambertian(rng: &mut ChaCha8Rng, n: Vec3) -> Vec3 {
    let u1: f32 = rng.random();
    let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
    let (r, z) = (u1.sqrt(), (1.0 - u1).max(0.0).sqrt());
    let t = n.any_orthonormal_vector();
    let b = n.cross(t);
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize_or(n)
}

fn trace_one(
    scene: &AcousticScene,
    source: Vec3,
    params: &PropagationParams,
    ray: u32,
    out: &mut Vec<BouncePoint>,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    rng.set_stream(u64::from(ray));
    let reach = params.duration_s * params.speed_of_sound_m_s;
    let floor = 10f32.powf(params.energy_floor_db / 10.0);
    let norm = 4.0 / params.rays as f32;
    let mut origin = source;
    let mut dir = uniform_sphere(&mut rng);
    let mut energy = [1.0f32; BAND_COUNT];
    let mut travelled = 0.0f32;
    let mut scattered = false;
    for order in 1..=params.max_bounces {
        let Some(hit) = scene.cast(origin, dir, reach - travelled) else {
            break;
        };
        travelled += hit.distance_m;
        let b = &scene.boxes[hit.box_index];
        for (e, a) in energy.iter_mut().zip(b.absorption) {
            *e *= 1.0 - a;
        }
        // Up to the transition order a purely specular path is the image sources' job: rain
        // only the scattered share. Past it, or once the path has scattered, rain it all.
        let all = scattered || order > u32::from(params.max_image_order);
        let rain_energy: Bands =
            std::array::from_fn(|k| energy[k] * if all { 1.0 } else { b.scattering[k] } * norm);
        out.push(BouncePoint {
            point: hit.point,
            normal: hit.normal,
            travelled_m: travelled,
            rain_energy,
        });
        if energy.iter().all(|&e| e < floor) || travelled >= reach {
            break;
        }
        let mean_scattering = b.scattering.iter().sum::<f32>() / BAND_COUNT as f32;
        dir = if rng.random::<f32>() < mean_scattering {
            scattered = true;
            lambertian(&mut rng, hit.normal)
        } else {
            dir - 2.0 * dir.dot(hit.normal) * hit.normal
        };
        origin = hit.point + hit.normal * SURFACE_OFFSET_M;
    }
}

/// Traces `params.rays` rays from `source`; bounce points in ray order.
pub(crate) fn trace_rays(
    scene: &AcousticScene,
    source: Vec3,
    params: &PropagationParams,
) -> Vec<BouncePoint> {
    if scene.box_count() == 0 {
        return Vec::new();
    }
    let chunks = params.rays.div_ceil(RAYS_PER_CHUNK);
    let parts: Vec<Vec<BouncePoint>> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            let end = ((c + 1) * RAYS_PER_CHUNK).min(params.rays);
            for ray in c * RAYS_PER_CHUNK..end {
                trace_one(scene, source, params, ray, &mut out);
            }
            out
        })
        .collect();
    parts.concat()
}

/// Adds every bounce point's Lambertian share at `receiver` to `late` (visible bounces only).
pub(crate) fn rain(
    scene: &AcousticScene,
    bounces: &[BouncePoint],
    receiver: Vec3,
    params: &PropagationParams,
    air: &Bands,
    late: &mut LateField,
) {
    let bins = late.bins();
    let inv_c = 1.0 / params.speed_of_sound_m_s;
    let inv_bin = 1.0 / late.bin_s;
    let min_d2 = MIN_RAIN_DISTANCE_M * MIN_RAIN_DISTANCE_M;
    let air_on = air.iter().any(|&m| m > 0.0);
    let full2 = params.rain_full_distance_m * params.rain_full_distance_m;
    let receiver_hash = receiver
        .to_array()
        .iter()
        .fold(params.seed, |h, v| splitmix64(h ^ u64::from(v.to_bits())));
    for (index, bp) in bounces.iter().enumerate() {
        let q = receiver - bp.point;
        let d2 = q.length_squared();
        let cos_theta = bp.normal.dot(q);
        if cos_theta <= 0.0 {
            continue;
        }
        let d = d2.sqrt();
        let total = bp.travelled_m + d;
        let bin = (total * inv_c * inv_bin) as usize;
        if bin >= bins {
            continue;
        }
        let mut roulette = 1.0;
        if full2 > 0.0 && d2 > full2 {
            let p = full2 / d2;
            let u = (splitmix64(receiver_hash ^ index as u64) >> 40) as f32 / (1u64 << 24) as f32;
            if u >= p {
                continue;
            }
            roulette = 1.0 / p;
        }
        if !scene.visible(bp.point + bp.normal * SURFACE_OFFSET_M, receiver) {
            continue;
        }
        let weight = roulette * (cos_theta / d) / d2.max(min_d2);
        let sector = late_azimuth_bin_of(-q.x, -q.y);
        let cell =
            &mut late.energy[(bin * LATE_AZIMUTH_BINS + sector) * BAND_COUNT..][..BAND_COUNT];
        if air_on {
            let air = air_factor(air, total);
            for ((c, e), a) in cell.iter_mut().zip(bp.rain_energy).zip(air) {
                *c += e * weight * a;
            }
        } else {
            for (c, e) in cell.iter_mut().zip(bp.rain_energy) {
                *c += e * weight;
            }
        }
    }
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
