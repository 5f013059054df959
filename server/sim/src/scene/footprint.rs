//! Shapes on the floor plane: oriented rectangles (object footprints and their distances) and
//! the solid pieces of a wall between its doors.

/// An oriented rectangle on the floor plane (metres, yaw in radians counter-clockwise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    pub center_m: [f32; 2],
    pub half_m: [f32; 2],
    pub yaw_rad: f32,
}

impl Footprint {
    /// The footprint of a scene object.
    pub fn of(object: &super::Object) -> Footprint {
        Footprint {
            center_m: [object.center_m[0], object.center_m[1]],
            half_m: [object.size_m[0] / 2.0, object.size_m[1] / 2.0],
            yaw_rad: object.yaw_deg.to_radians(),
        }
    }

    /// The point of the rectangle (boundary or inside) closest to `p`.
    pub fn closest_point(&self, p: [f32; 2]) -> [f32; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (p[0] - self.center_m[0], p[1] - self.center_m[1]);
        // Into the rectangle's frame, clamp, and back.
        let lx = (c * dx + s * dy).clamp(-self.half_m[0], self.half_m[0]);
        let ly = (-s * dx + c * dy).clamp(-self.half_m[1], self.half_m[1]);
        [
            self.center_m[0] + c * lx - s * ly,
            self.center_m[1] + s * lx + c * ly,
        ]
    }

    /// Euclidean distance from `p` to the rectangle (0 inside).
    pub fn distance_m(&self, p: [f32; 2]) -> f32 {
        let q = self.closest_point(p);
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
    }

    /// The four corners, counter-clockwise.
    pub fn corners(&self) -> [[f32; 2]; 4] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [hx, hy] = self.half_m;
        [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]].map(|[x, y]| {
            [
                self.center_m[0] + c * x - s * y,
                self.center_m[1] + s * x + c * y,
            ]
        })
    }

    /// Whether two footprints overlap, grown by `margin_m` (separating-axis test).
    pub fn overlaps(&self, other: &Footprint, margin_m: f32) -> bool {
        let a = self.corners();
        let b = other.corners();
        for rect in [self, other] {
            let (s, c) = rect.yaw_rad.sin_cos();
            for axis in [[c, s], [-s, c]] {
                let project = |pts: &[[f32; 2]; 4]| {
                    pts.iter()
                        .map(|p| p[0] * axis[0] + p[1] * axis[1])
                        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
                            (lo.min(v), hi.max(v))
                        })
                };
                let (a0, a1) = project(&a);
                let (b0, b1) = project(&b);
                if a1 + margin_m <= b0 || b1 + margin_m <= a0 {
                    return false;
                }
            }
        }
        true
    }
}

/// Solid intervals `[start, end]` along a wall of `length_m` (metres from `from_m`, extended
/// by `extend_m` at both ends), with the door gaps removed.
pub fn wall_solid_intervals(length_m: f32, extend_m: f32, doors: &[super::Door]) -> Vec<[f32; 2]> {
    let mut gaps: Vec<[f32; 2]> = doors
        .iter()
        .map(|d| [d.offset_m - d.width_m / 2.0, d.offset_m + d.width_m / 2.0])
        .collect();
    gaps.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut solid = Vec::new();
    let mut start = -extend_m;
    for gap in gaps {
        if gap[0] > start {
            solid.push([start, gap[0]]);
        }
        start = start.max(gap[1]);
    }
    if length_m + extend_m > start {
        solid.push([start, length_m + extend_m]);
    }
    solid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_rotated_rectangle() {
        let f = Footprint {
            center_m: [0.0, 0.0],
            half_m: [1.0, 0.5],
            yaw_rad: std::f32::consts::FRAC_PI_2,
        };
        // Rotated 90°: extends 0.5 along x and 1.0 along y.
        assert!((f.distance_m([1.5, 0.0]) - 1.0).abs() < 1e-5);
        assert!((f.distance_m([0.0, 2.0]) - 1.0).abs() < 1e-5);
        assert_eq!(f.distance_m([0.1, 0.2]), 0.0);
    }

    #[test]
    fn overlap_respects_margin() {
        let a = Footprint {
            center_m: [0.0, 0.0],
            half_m: [0.5, 0.5],
            yaw_rad: 0.0,
        };
        let b = Footprint {
            center_m: [1.2, 0.0],
            ..a
        };
        assert!(!a.overlaps(&b, 0.1));
        assert!(a.overlaps(&b, 0.3));
    }
}
