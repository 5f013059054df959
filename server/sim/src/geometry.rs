//! Scene geometry as a parry3d [`Compound`] of cuboids, with what each part is.
//!
//! Every wall piece, lintel, floor and ceiling slab and object becomes one cuboid part; the
//! part index a ray hits tells its [`PartInfo`] (kind, category, material). Walls extend by
//! half their thickness past both ends so that corners close.

use parry3d::math::{Pose, Rot3, Vector};
use parry3d::query::{Ray, intersection_test};
use parry3d::shape::{CompositeShapeRef, Compound, Cuboid, Cylinder, SharedShape};

pub use crate::scene::footprint::wall_solid_intervals;
use crate::scene::{Category, Material, SceneFile};

/// Thickness of the floor and ceiling slabs, metres.
pub const SLAB_THICKNESS_M: f32 = 0.1;

/// What a geometry part is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PartKind {
    /// A solid piece of `walls[i]`.
    Wall(usize),
    /// The piece of `walls[i]` above one of its doors.
    Lintel(usize),
    Floor,
    Ceiling,
    /// `objects[i]`.
    Object(usize),
}

/// Description of one part of the compound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartInfo {
    pub kind: PartKind,
    pub material: Material,
    /// The semantic category, for objects.
    pub category: Option<Category>,
    /// Centre (x, y, z), metres.
    pub center_m: [f32; 3],
    /// Half extents along the part's own axes, metres.
    pub half_extents_m: [f32; 3],
    /// Rotation about +z, radians counter-clockwise.
    pub yaw_rad: f32,
}

/// A ray hit: which part, at which distance along the ray (in units of the ray direction's
/// length) and with which outward normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub part: usize,
    pub toi: f32,
    pub normal: [f32; 3],
}

/// The scene as cuboids.
pub struct SceneGeometry {
    compound: Compound,
    walls_only: Option<Compound>,
    parts: Vec<PartInfo>,
}

impl SceneGeometry {
    /// Builds the geometry of a scene file (assumed structurally valid).
    pub fn build(scene: &SceneFile) -> SceneGeometry {
        let mut parts = Vec::new();
        push_walls(scene, &mut parts);
        push_slabs(scene, &mut parts);
        for (i, object) in scene.objects.iter().enumerate() {
            parts.push(PartInfo {
                kind: PartKind::Object(i),
                material: object.material(),
                category: Some(object.category),
                center_m: object.center_m,
                half_extents_m: object.size_m.map(|s| s / 2.0),
                yaw_rad: object.yaw_deg.to_radians(),
            });
        }
        let compound = compound_of(parts.iter());
        let wall_parts: Vec<&PartInfo> = parts
            .iter()
            .filter(|p| matches!(p.kind, PartKind::Wall(_) | PartKind::Lintel(_)))
            .collect();
        let walls_only = (!wall_parts.is_empty()).then(|| compound_of(wall_parts.into_iter()));
        SceneGeometry {
            compound,
            walls_only,
            parts,
        }
    }

    /// All parts, indexed as [`Hit::part`].
    pub fn parts(&self) -> &[PartInfo] {
        &self.parts
    }

    /// Casts a ray; `max_toi` is in units of `dir`'s length.
    pub fn cast_ray(&self, origin: [f32; 3], dir: [f32; 3], max_toi: f32) -> Option<Hit> {
        let ray = Ray::new(Vector::from(origin), Vector::from(dir));
        CompositeShapeRef(&self.compound)
            .cast_local_ray_and_get_normal(&ray, max_toi, true)
            .map(|(part, hit)| Hit {
                part: part as usize,
                toi: hit.time_of_impact,
                normal: hit.normal.into(),
            })
    }

    /// Whether the segment `from`–`to` (both at height `z_m`) crosses a wall or lintel.
    pub fn wall_between(&self, from: [f32; 2], to: [f32; 2], z_m: f32) -> bool {
        let Some(walls) = &self.walls_only else {
            return false;
        };
        let dir = [to[0] - from[0], to[1] - from[1], 0.0];
        let ray = Ray::new(Vector::new(from[0], from[1], z_m), Vector::from(dir));
        CompositeShapeRef(walls)
            .cast_local_ray(&ray, 1.0, true)
            .is_some()
    }

    /// Whether a vertical cylinder standing at (x, y) between heights `z_min_m` and `z_max_m`
    /// touches any part.
    pub fn cylinder_blocked(
        &self,
        xy: [f32; 2],
        radius_m: f32,
        z_min_m: f32,
        z_max_m: f32,
    ) -> bool {
        let half_height = (z_max_m - z_min_m) / 2.0;
        // parry's cylinder axis is +y: rotate it onto +z.
        let pose = Pose::from_parts(
            Vector::new(xy[0], xy[1], z_min_m + half_height),
            Rot3::from_rotation_x(std::f32::consts::FRAC_PI_2),
        );
        self.touches(&pose, &Cylinder::new(half_height, radius_m))
    }

    /// Whether the box swept by a cylinder of `radius_m` moving from `from` to `to` (between
    /// heights `z_min_m` and `z_max_m`) touches any part. The end caps are not included: test
    /// them with [`Self::cylinder_blocked`].
    pub fn sweep_blocked(
        &self,
        from: [f32; 2],
        to: [f32; 2],
        radius_m: f32,
        z_min_m: f32,
        z_max_m: f32,
    ) -> bool {
        let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
        let half_len = (dx * dx + dy * dy).sqrt() / 2.0;
        let half_height = (z_max_m - z_min_m) / 2.0;
        let pose = Pose::from_parts(
            Vector::new(
                (from[0] + to[0]) / 2.0,
                (from[1] + to[1]) / 2.0,
                z_min_m + half_height,
            ),
            Rot3::from_rotation_z(dy.atan2(dx)),
        );
        self.touches(
            &pose,
            &Cuboid::new(Vector::new(half_len, radius_m, half_height)),
        )
    }

    fn touches(&self, pose: &Pose, shape: &dyn parry3d::shape::Shape) -> bool {
        // The only failure is an unsupported shape pair; cuboids and cylinders against a
        // compound of cuboids are supported, so a failure means "blocked" conservatively.
        intersection_test(&Pose::identity(), &self.compound, pose, shape)
            .map(|hit| hit.intersecting)
            .unwrap_or(true)
    }
}

fn compound_of<'a>(parts: impl Iterator<Item = &'a PartInfo>) -> Compound {
    let shapes = parts
        .map(|p| {
            let pose = Pose::from_parts(Vector::from(p.center_m), Rot3::from_rotation_z(p.yaw_rad));
            let half = p.half_extents_m.map(|h| h.max(1e-4));
            (pose, SharedShape::cuboid(half[0], half[1], half[2]))
        })
        .collect();
    Compound::new(shapes)
}

fn push_walls(scene: &SceneFile, parts: &mut Vec<PartInfo>) {
    let height = scene.ceiling_height_m;
    for (i, wall) in scene.walls.iter().enumerate() {
        let (dx, dy) = (wall.to_m[0] - wall.from_m[0], wall.to_m[1] - wall.from_m[1]);
        let length = (dx * dx + dy * dy).sqrt();
        if length <= 0.0 {
            continue;
        }
        let (ux, uy) = (dx / length, dy / length);
        let yaw = dy.atan2(dx);
        let half_t = wall.thickness_m / 2.0;
        let piece = |a: f32, b: f32, z0: f32, z1: f32, kind| {
            let mid = (a + b) / 2.0;
            PartInfo {
                kind,
                material: wall.material,
                category: None,
                center_m: [
                    wall.from_m[0] + ux * mid,
                    wall.from_m[1] + uy * mid,
                    (z0 + z1) / 2.0,
                ],
                half_extents_m: [(b - a) / 2.0, half_t, (z1 - z0) / 2.0],
                yaw_rad: yaw,
            }
        };
        for [a, b] in wall_solid_intervals(length, half_t, &wall.doors) {
            parts.push(piece(a, b, 0.0, height, PartKind::Wall(i)));
        }
        for door in &wall.doors {
            if door.height_m < height {
                let (a, b) = (
                    door.offset_m - door.width_m / 2.0,
                    door.offset_m + door.width_m / 2.0,
                );
                parts.push(piece(a, b, door.height_m, height, PartKind::Lintel(i)));
            }
        }
    }
}

fn push_slabs(scene: &SceneFile, parts: &mut Vec<PartInfo>) {
    for room in &scene.rooms {
        let center = [
            (room.min_m[0] + room.max_m[0]) / 2.0,
            (room.min_m[1] + room.max_m[1]) / 2.0,
        ];
        let half = [
            (room.max_m[0] - room.min_m[0]) / 2.0,
            (room.max_m[1] - room.min_m[1]) / 2.0,
            SLAB_THICKNESS_M / 2.0,
        ];
        let slab = |z: f32, kind, material| PartInfo {
            kind,
            material,
            category: None,
            center_m: [center[0], center[1], z],
            half_extents_m: half,
            yaw_rad: 0.0,
        };
        parts.push(slab(
            -SLAB_THICKNESS_M / 2.0,
            PartKind::Floor,
            scene.floor_material,
        ));
        parts.push(slab(
            scene.ceiling_height_m + SLAB_THICKNESS_M / 2.0,
            PartKind::Ceiling,
            scene.ceiling_material,
        ));
    }
}
