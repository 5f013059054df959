//! [`AcousticScene`]: an [`AcousticGeometry`] prepared for ray casting (a parry3d `Compound` of
//! `Cuboid`s) with each box's material coefficients resolved.

use parry3d::math::{Pose, Vector};
use parry3d::partitioning::TraversalAction;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Compound, Cuboid, SharedShape};

use crate::error::{AcousticsError, Result, check_finite};
use crate::geometry::AcousticGeometry;
use crate::materials::{BAND_COUNT, Bands, Materials};

pub(crate) type Vec3 = Vector;

/// How far inside a box (metres) a point must be to count as inside it.
const INSIDE_TOLERANCE_M: f32 = 1e-3;
/// Offset off a surface (metres) for rays leaving it.
pub(crate) const SURFACE_OFFSET_M: f32 = 1e-3;

#[derive(Clone, Debug)]
pub(crate) struct PreparedBox {
    pub centre: Vec3,
    pub half: Vec3,
    pub cos_yaw: f32,
    pub sin_yaw: f32,
    pub absorption: Bands,
    pub scattering: Bands,
    pub transmission: Bands,
}

impl PreparedBox {
    fn to_local(&self, p: Vec3) -> Vec3 {
        let d = p - self.centre;
        Vec3::new(
            self.cos_yaw * d.x + self.sin_yaw * d.y,
            -self.sin_yaw * d.x + self.cos_yaw * d.y,
            d.z,
        )
    }

    fn dir_to_local(&self, d: Vec3) -> Vec3 {
        Vec3::new(
            self.cos_yaw * d.x + self.sin_yaw * d.y,
            -self.sin_yaw * d.x + self.cos_yaw * d.y,
            d.z,
        )
    }

    /// World direction of the box's local axis `k`.
    pub fn axis(&self, k: usize) -> Vec3 {
        match k {
            0 => Vec3::new(self.cos_yaw, self.sin_yaw, 0.0),
            1 => Vec3::new(-self.sin_yaw, self.cos_yaw, 0.0),
            _ => Vec3::Z,
        }
    }

    /// Segment parameters (t_enter, t_exit) of `a + t (b - a)` inside the box, if any.
    fn segment_overlap(&self, a: Vec3, b: Vec3) -> Option<(f32, f32)> {
        let o = self.to_local(a);
        let d = self.dir_to_local(b - a);
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        for k in 0..3 {
            let (ok, dk, hk) = (o[k], d[k], self.half[k]);
            if dk.abs() < 1e-12 {
                if ok.abs() >= hk {
                    return None;
                }
            } else {
                let (mut lo, mut hi) = ((-hk - ok) / dk, (hk - ok) / dk);
                if lo > hi {
                    std::mem::swap(&mut lo, &mut hi);
                }
                t0 = t0.max(lo);
                t1 = t1.min(hi);
                if t0 >= t1 {
                    return None;
                }
            }
        }
        Some((t0, t1))
    }
}

/// A face of a box: box index, local axis (0 = x, 1 = y, 2 = z) and side (+1 / −1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) struct Face {
    pub box_index: u32,
    pub axis: u8,
    pub positive: bool,
}

/// A face as a rectangle in the scene frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FacePlane {
    pub centre: Vec3,
    /// Outward normal (into the air), unit.
    pub normal: Vec3,
    pub u: Vec3,
    pub v: Vec3,
    pub half_u: f32,
    pub half_v: f32,
}

impl FacePlane {
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        (p - self.centre).dot(self.normal)
    }

    pub fn mirror(&self, p: Vec3) -> Vec3 {
        p - 2.0 * self.signed_distance(p) * self.normal
    }

    pub fn contains_in_plane(&self, p: Vec3) -> bool {
        let d = p - self.centre;
        d.dot(self.u).abs() <= self.half_u && d.dot(self.v).abs() <= self.half_v
    }

    /// Where the segment a → b crosses the plane (a and b on opposite sides).
    pub fn segment_crossing(&self, a: Vec3, b: Vec3) -> Option<Vec3> {
        let (da, db) = (self.signed_distance(a), self.signed_distance(b));
        if da * db >= 0.0 {
            return None;
        }
        Some(a + (b - a) * (da / (da - db)))
    }
}

/// A ray hit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit {
    pub distance_m: f32,
    pub point: Vec3,
    /// Unit normal facing back towards the ray's origin.
    pub normal: Vec3,
    pub box_index: usize,
}

/// An [`AcousticGeometry`] ready for propagation: validated boxes, resolved materials and a
/// parry3d compound for ray casts. Building one is cheap (a BVH over the boxes); build it once
/// per scene and share it (it is `Sync`).
#[derive(Clone)]
pub struct AcousticScene {
    pub(crate) boxes: Vec<PreparedBox>,
    compound: Option<Compound>,
}

impl std::fmt::Debug for AcousticScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AcousticScene")
            .field("boxes", &self.boxes.len())
            .finish()
    }
}

impl AcousticScene {
    /// Validates `geometry` (finite fields, positive half extents, material ids in `materials`)
    /// and prepares it. An empty geometry is free field.
    pub fn new(geometry: &AcousticGeometry, materials: &Materials) -> Result<Self> {
        let mut boxes = Vec::with_capacity(geometry.boxes.len());
        let mut parts = Vec::with_capacity(geometry.boxes.len());
        for (index, b) in geometry.boxes.iter().enumerate() {
            let invalid = |reason: String| AcousticsError::InvalidBox { index, reason };
            let fields = b
                .centre_m
                .iter()
                .chain(&b.half_extents_m)
                .chain([&b.yaw_rad]);
            if fields.clone().any(|v| !v.is_finite()) {
                return Err(invalid(format!("non-finite field in {b:?}")));
            }
            if b.half_extents_m.iter().any(|&h| h <= 0.0) {
                return Err(invalid(format!(
                    "half extents must be > 0 m, got {:?}",
                    b.half_extents_m
                )));
            }
            let material = materials
                .get(b.material)
                .map_err(|e| invalid(e.to_string()))?;
            let centre = Vec3::from(b.centre_m);
            let half = Vec3::from(b.half_extents_m);
            parts.push((
                Pose::new(centre, Vec3::new(0.0, 0.0, b.yaw_rad)),
                SharedShape::new(Cuboid::new(half)),
            ));
            boxes.push(PreparedBox {
                centre,
                half,
                cos_yaw: b.yaw_rad.cos(),
                sin_yaw: b.yaw_rad.sin(),
                absorption: material.absorption,
                scattering: material.scattering,
                transmission: material.transmission,
            });
        }
        let compound = (!parts.is_empty()).then(|| Compound::new(parts));
        Ok(AcousticScene { boxes, compound })
    }

    /// Number of boxes.
    pub fn box_count(&self) -> usize {
        self.boxes.len()
    }

    /// The first box that contains `point_m` (more than 1 mm inside), if any.
    pub fn box_containing(&self, point_m: [f32; 3]) -> Option<usize> {
        let p = Vec3::from(point_m);
        self.boxes.iter().position(|b| {
            let l = b.to_local(p);
            (0..3).all(|k| l[k].abs() < b.half[k] - INSIDE_TOLERANCE_M)
        })
    }

    /// Moves a point that lies inside a box into the air next to it: 5 cm above the box's top
    /// (a sounding object emits from its top surface) or, when that spot is solid too (a box
    /// that reaches the ceiling, an object under a shelf), 5 cm out through the nearest of its
    /// four sides. Points already in the air are returned unchanged; if no exit is free the top
    /// spot is returned (and propagation will report the point as inside a solid).
    pub fn lift_out_of_solids(&self, point_m: [f32; 3]) -> [f32; 3] {
        const CLEARANCE_M: f32 = 0.05;
        let Some(i) = self.box_containing(point_m) else {
            return point_m;
        };
        let b = &self.boxes[i];
        let p = Vec3::from(point_m);
        let local = b.to_local(p);
        let top = Vec3::new(p.x, p.y, b.centre.z + b.half.z + CLEARANCE_M);
        // Side exits, nearest first: (distance to the face, exit point).
        let mut sides: Vec<(f32, Vec3)> = (0..2)
            .flat_map(|k| {
                [1.0f32, -1.0].map(|sign| {
                    let depth = b.half[k] - sign * local[k];
                    (depth, p + b.axis(k) * (sign * (depth + CLEARANCE_M)))
                })
            })
            .collect();
        sides.sort_by(|a, b| a.0.total_cmp(&b.0));
        std::iter::once(top)
            .chain(sides.into_iter().map(|(_, q)| q))
            .map(|q| q.to_array())
            .find(|&q| self.box_containing(q).is_none())
            .unwrap_or(top.to_array())
    }

    pub(crate) fn check_point(&self, what: &'static str, point_m: [f32; 3]) -> Result<Vec3> {
        for v in point_m {
            check_finite(what, f64::from(v))?;
        }
        if let Some(box_index) = self.box_containing(point_m) {
            return Err(AcousticsError::PointInsideSolid {
                what,
                point_m,
                box_index,
            });
        }
        Ok(Vec3::from(point_m))
    }

    /// Closest hit along a unit direction within `max_m`.
    pub(crate) fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<Hit> {
        let compound = self.compound.as_ref()?;
        let ray = Ray::new(origin, dir);
        let hit = compound.cast_local_ray_and_get_normal(&ray, max_m, true)?;
        let normal = if hit.normal.dot(dir) > 0.0 {
            -hit.normal
        } else {
            hit.normal
        };
        Some(Hit {
            distance_m: hit.time_of_impact,
            point: ray.point_at(hit.time_of_impact),
            normal,
            box_index: usize::try_from(hit.subshape).unwrap_or(usize::MAX),
        })
    }

    /// Whether the straight segment a → b is free of boxes.
    pub(crate) fn visible(&self, a: Vec3, b: Vec3) -> bool {
        let Some(compound) = self.compound.as_ref() else {
            return true;
        };
        let d = b - a;
        let len = d.length();
        if len <= 2.0 * SURFACE_OFFSET_M {
            return true;
        }
        let ray = Ray::new(a, d / len);
        let max = len - SURFACE_OFFSET_M;
        // Any hit will do: a depth-first walk that stops at the first box hit (parry's
        // `intersects_local_ray` on a compound searches for the nearest hit instead).
        // The node test is a slab test with the inverse direction made once; it only prunes
        // (so it may keep too much, with a margin for rounding and no 0·∞ NaNs: a zero
        // component gets a huge finite inverse); the exact answer comes from the boxes.
        let inv = ray
            .dir
            .to_array()
            .map(|v| if v == 0.0 { 1e30 } else { 1.0 / v });
        let inv = Vec3::from(inv);
        let mut blocked = false;
        compound.bvh().traverse(|node| {
            let t1 = (node.mins() - a) * inv;
            let t2 = (node.maxs() - a) * inv;
            let enter = t1.min(t2).max_element().max(0.0);
            let leave = t1.max(t2).min_element().min(max);
            if enter > leave + 1e-4 {
                return TraversalAction::Prune;
            }
            if let Some(part) = node.leaf_data() {
                let (pose, shape) = &compound.shapes()[part as usize];
                if shape.cast_ray(pose, &ray, max, true).is_some() {
                    blocked = true;
                    return TraversalAction::EarlyExit;
                }
            }
            TraversalAction::Continue
        });
        !blocked
    }

    /// Product of the transmission coefficients of every box the segment a → b passes through
    /// (one factor per box crossed), per band.
    pub(crate) fn transmission_between(&self, a: Vec3, b: Vec3) -> Bands {
        let mut tau = [1.0f32; BAND_COUNT];
        let len = (b - a).length();
        for pb in &self.boxes {
            if let Some((t0, t1)) = pb.segment_overlap(a, b)
                && (t1 - t0) * len > SURFACE_OFFSET_M
            {
                for (t, m) in tau.iter_mut().zip(pb.transmission) {
                    *t *= m;
                }
            }
        }
        tau
    }

    /// The face of box `box_index` that `point` lies on.
    pub(crate) fn face_at(&self, box_index: usize, point: Vec3) -> Face {
        let b = &self.boxes[box_index];
        let l = b.to_local(point);
        let mut best = (0usize, f32::NEG_INFINITY);
        for k in 0..3 {
            let r = l[k].abs() / b.half[k];
            if r > best.1 {
                best = (k, r);
            }
        }
        Face {
            box_index: u32::try_from(box_index).unwrap_or(u32::MAX),
            axis: u8::try_from(best.0).unwrap_or(2),
            positive: l[best.0] >= 0.0,
        }
    }

    pub(crate) fn face_plane(&self, face: Face) -> FacePlane {
        let b = &self.boxes[face.box_index as usize];
        let k = usize::from(face.axis);
        let (ku, kv) = ((k + 1) % 3, (k + 2) % 3);
        let sign = if face.positive { 1.0 } else { -1.0 };
        let normal = b.axis(k) * sign;
        FacePlane {
            centre: b.centre + normal * b.half[k],
            normal,
            u: b.axis(ku),
            v: b.axis(kv),
            half_u: b.half[ku],
            half_v: b.half[kv],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::AcousticBox;

    fn wall_scene() -> AcousticScene {
        let materials = Materials::builtin();
        let gypsum = materials.by_name("gypsum_board").expect("known");
        let geometry = AcousticGeometry::new(vec![AcousticBox::new(
            [0.0, 0.0, 1.5],
            [0.05, 2.0, 1.5],
            0.3,
            gypsum,
        )]);
        AcousticScene::new(&geometry, materials).expect("valid")
    }

    #[test]
    fn casts_and_faces_follow_the_yawed_box() {
        let scene = wall_scene();
        let hit = scene
            .cast(Vec3::new(-3.0, 0.0, 1.0), Vec3::X, 10.0)
            .expect("hits the wall");
        assert_eq!(hit.box_index, 0);
        assert!(hit.normal.x < 0.0);
        let face = scene.face_at(0, hit.point);
        assert_eq!((face.axis, face.positive), (0, false));
        let plane = scene.face_plane(face);
        assert!(plane.signed_distance(hit.point).abs() < 1e-4);
        assert!(plane.contains_in_plane(hit.point));
        assert!(!scene.visible(Vec3::new(-3.0, 0.0, 1.0), Vec3::new(3.0, 0.0, 1.0)));
        assert!(scene.visible(Vec3::new(-3.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 1.0)));
        let tau = scene.transmission_between(Vec3::new(-3.0, 0.0, 1.0), Vec3::new(3.0, 0.0, 1.0));
        assert_eq!(
            tau,
            Materials::builtin()
                .get(Materials::builtin().by_name("gypsum_board").expect("known"))
                .expect("ok")
                .transmission
        );
    }

    #[test]
    fn points_inside_solids_are_reported_and_lifted() {
        let scene = wall_scene();
        assert_eq!(scene.box_containing([0.0, 0.0, 1.0]), Some(0));
        let lifted = scene.lift_out_of_solids([0.0, 0.0, 1.0]);
        assert!((lifted[2] - 3.05).abs() < 1e-5 && scene.box_containing(lifted).is_none());
        assert_eq!(
            scene.lift_out_of_solids([-1.0, 0.0, 1.0]),
            [-1.0, 0.0, 1.0],
            "air stays"
        );
        // A cabinet under a ceiling slab leaves through its nearest side instead.
        let m = Materials::builtin();
        let wood = m.by_name("wood_floor").expect("known");
        let geometry = AcousticGeometry::new(vec![
            AcousticBox::from_corners([0.0, 0.0, 0.0], [1.0, 0.6, 2.5], wood),
            AcousticBox::from_corners([-5.0, -5.0, 2.5], [5.0, 5.0, 2.7], wood),
        ]);
        let cabinet = AcousticScene::new(&geometry, m).expect("valid");
        let out = cabinet.lift_out_of_solids([0.5, 0.5, 1.0]);
        assert!(cabinet.box_containing(out).is_none());
        assert!((out[1] - 0.65).abs() < 1e-5 && out[2] == 1.0, "{out:?}");
        assert!(matches!(
            scene.check_point("source", [0.0, 0.0, 1.0]),
            Err(AcousticsError::PointInsideSolid { box_index: 0, .. })
        ));
        assert!(matches!(
            scene.check_point("source", [f32::NAN, 0.0, 1.0]),
            Err(AcousticsError::NotFinite { .. })
        ));
    }

    #[test]
    fn bad_boxes_are_typed_errors() {
        let materials = Materials::builtin();
        let bad = AcousticGeometry::new(vec![AcousticBox::new(
            [0.0; 3],
            [1.0, 0.0, 1.0],
            0.0,
            crate::MaterialId(0),
        )]);
        assert!(matches!(
            AcousticScene::new(&bad, materials),
            Err(AcousticsError::InvalidBox { index: 0, .. })
        ));
        let bad = AcousticGeometry::new(vec![AcousticBox::new(
            [0.0; 3],
            [1.0; 3],
            0.0,
            crate::MaterialId(99),
        )]);
        assert!(matches!(
            AcousticScene::new(&bad, materials),
            Err(AcousticsError::InvalidBox { index: 0, .. })
        ));
    }
}
