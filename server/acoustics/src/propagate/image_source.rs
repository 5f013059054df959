//! Specular early reflections by image sources of order 1 and 2.
//!
//! Candidate faces come from specular probe rays shot from the source on a Fibonacci sphere (the
//! faces, and face pairs, that specular paths from the source actually reach); each candidate
//! is then validated exactly per receiver: the reflection points must lie on the faces and every
//! leg must be free of boxes. Specular energy per reflection is (1 − α)(1 − s).

use super::response::Arrival;
use super::{PropagationParams, air_factor};
use crate::materials::Bands;
use crate::scene::{AcousticScene, Face, FacePlane, SURFACE_OFFSET_M, Vec3};

/// Image-source candidates of one source.
#[derive(Clone, Debug, Default)]
pub(crate) struct Candidates {
    first: Vec<Face>,
    second: Vec<(Face, Face)>,
}

/// Unit vector `i` of `n` on a Fibonacci sphere.
pub(crate) fn fibonacci_direction(i: u32, n: u32) -> Vec3 {
    let golden = std::f32::consts::PI * (3.0 - 5.0f32.sqrt());
    let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = golden * i as f32;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

impl Candidates {
    pub(crate) fn probe(scene: &AcousticScene, source: Vec3, params: &PropagationParams) -> Self {
        let mut out = Candidates::default();
        if params.max_image_order == 0 || scene.box_count() == 0 {
            return out;
        }
        let reach = params.duration_s * params.speed_of_sound_m_s;
        for i in 0..params.image_probe_rays {
            let dir = fibonacci_direction(i, params.image_probe_rays);
            let Some(h1) = scene.cast(source, dir, reach) else {
                continue;
            };
            let f1 = scene.face_at(h1.box_index, h1.point);
            out.first.push(f1);
            if params.max_image_order < 2 {
                continue;
            }
            let d2 = reflect(dir, h1.normal);
            let origin = h1.point + h1.normal * SURFACE_OFFSET_M;
            if let Some(h2) = scene.cast(origin, d2, reach) {
                out.second.push((f1, scene.face_at(h2.box_index, h2.point)));
            }
        }
        out.first.sort_unstable();
        out.first.dedup();
        out.second.sort_unstable();
        out.second.dedup();
        out
    }

    pub(crate) fn arrivals(
        &self,
        scene: &AcousticScene,
        source: Vec3,
        receiver: Vec3,
        params: &PropagationParams,
        air: &Bands,
        out: &mut Vec<Arrival>,
    ) {
        let specular = |face: Face| -> Bands {
            let b = &scene.boxes[face.box_index as usize];
            std::array::from_fn(|k| (1.0 - b.absorption[k]) * (1.0 - b.scattering[k]))
        };
        let emit = |image: Vec3,
                    last_point: Vec3,
                    reflectance: Bands,
                    order: u8,
                    out: &mut Vec<Arrival>| {
            let length = (image - receiver).length();
            let delay_s = length / params.speed_of_sound_m_s;
            if delay_s >= params.duration_s {
                return;
            }
            let air = air_factor(air, length);
            let spread = 1.0 / length.max(super::direct::MIN_DISTANCE_M).powi(2);
            let gain_per_band: Bands = std::array::from_fn(|k| reflectance[k] * air[k] * spread);
            let direction = (last_point - receiver).normalize_or(Vec3::X);
            out.push(Arrival {
                delay_s,
                gain_per_band,
                direction: direction.to_array(),
                order,
            });
        };
        let lift = |p: Vec3, plane: &FacePlane| p + plane.normal * SURFACE_OFFSET_M;

        for &face in &self.first {
            let plane = scene.face_plane(face);
            if plane.signed_distance(source) <= SURFACE_OFFSET_M
                || plane.signed_distance(receiver) <= SURFACE_OFFSET_M
            {
                continue;
            }
            let image = plane.mirror(source);
            let Some(p) = plane.segment_crossing(receiver, image) else {
                continue;
            };
            if !plane.contains_in_plane(p) {
                continue;
            }
            let q = lift(p, &plane);
            if scene.visible(source, q) && scene.visible(q, receiver) {
                emit(image, p, specular(face), 1, out);
            }
        }

        for &(f1, f2) in &self.second {
            if f1 == f2 {
                continue;
            }
            let (p1, p2) = (scene.face_plane(f1), scene.face_plane(f2));
            if p1.signed_distance(source) <= SURFACE_OFFSET_M
                || p2.signed_distance(receiver) <= SURFACE_OFFSET_M
            {
                continue;
            }
            let image1 = p1.mirror(source);
            if p2.signed_distance(image1) <= SURFACE_OFFSET_M {
                continue;
            }
            let image2 = p2.mirror(image1);
            let Some(x2) = p2.segment_crossing(receiver, image2) else {
                continue;
            };
            if !p2.contains_in_plane(x2) || p1.signed_distance(x2) <= SURFACE_OFFSET_M {
                continue;
            }
            let Some(x1) = p1.segment_crossing(x2, image1) else {
                continue;
            };
            if !p1.contains_in_plane(x1) {
                continue;
            }
            let (q1, q2) = (lift(x1, &p1), lift(x2, &p2));
            if scene.visible(source, q1) && scene.visible(q1, q2) && scene.visible(q2, receiver) {
                let (r1, r2) = (specular(f1), specular(f2));
                let reflectance: Bands = std::array::from_fn(|k| r1[k] * r2[k]);
                emit(image2, x2, reflectance, 2, out);
            }
        }
    }
}
