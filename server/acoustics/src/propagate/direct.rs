//! The direct path: inverse-square spreading, air absorption, and one transmission factor τ per
//! box the straight line crosses.

use super::response::Arrival;
use super::{PropagationParams, air_factor};
use crate::materials::Bands;
use crate::scene::{AcousticScene, Vec3};

/// Distances below this are clamped (the 1/r² law has no meaning inside the source).
pub(crate) const MIN_DISTANCE_M: f32 = 0.1;

pub(crate) fn direct_arrival(
    scene: &AcousticScene,
    source: Vec3,
    receiver: Vec3,
    params: &PropagationParams,
    air: &Bands,
) -> Option<Arrival> {
    let offset = source - receiver;
    let r = offset.length();
    let tau = scene.transmission_between(source, receiver);
    let air = air_factor(air, r);
    let spread = 1.0 / r.max(MIN_DISTANCE_M).powi(2);
    let gain_per_band: Bands = std::array::from_fn(|b| tau[b] * air[b] * spread);
    if gain_per_band.iter().all(|&g| g <= 0.0) {
        return None;
    }
    let direction = if r > 0.0 { offset / r } else { Vec3::X };
    Some(Arrival {
        delay_s: r / params.speed_of_sound_m_s,
        gain_per_band,
        direction: direction.to_array(),
        order: 0,
    })
}
