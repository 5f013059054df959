//! The geometry input: a 2.5-D scene as a list of oriented boxes, each with a material.
//!
//! Frames: scene frame, x and y on the floor plane in metres, z up. Yaw is counter-clockwise about
//! +z in radians. Walls, floor and ceiling slabs, furniture and fixtures are all boxes. crona-sim
//! fills this from its scenes; nothing here knows about scenes.

use serde::{Deserialize, Serialize};

use crate::materials::MaterialId;

/// One oriented cuboid: a solid of one material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AcousticBox {
    /// Centre in the scene frame, metres.
    pub centre_m: [f32; 3],
    /// Half extents along the box's own x, y, z axes, metres (all > 0).
    pub half_extents_m: [f32; 3],
    /// Rotation of the box about +z, counter-clockwise, radians.
    pub yaw_rad: f32,
    /// Material of every face of the box.
    pub material: MaterialId,
}

impl AcousticBox {
    /// A box from its centre, half extents and yaw.
    pub fn new(
        centre_m: [f32; 3],
        half_extents_m: [f32; 3],
        yaw_rad: f32,
        material: MaterialId,
    ) -> Self {
        AcousticBox {
            centre_m,
            half_extents_m,
            yaw_rad,
            material,
        }
    }

    /// An axis-aligned box between two corners (any order), metres.
    pub fn from_corners(a_m: [f32; 3], b_m: [f32; 3], material: MaterialId) -> Self {
        let centre_m = [0, 1, 2].map(|k| 0.5 * (a_m[k] + b_m[k]));
        let half_extents_m = [0, 1, 2].map(|k| 0.5 * (a_m[k] - b_m[k]).abs());
        AcousticBox {
            centre_m,
            half_extents_m,
            yaw_rad: 0.0,
            material,
        }
    }
}

/// The scene as the acoustics sees it: a list of boxes. An empty list is free field.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AcousticGeometry {
    /// The boxes; a box's index is its part index in the ray-casting compound.
    pub boxes: Vec<AcousticBox>,
}

impl AcousticGeometry {
    /// A geometry from boxes.
    pub fn new(boxes: Vec<AcousticBox>) -> Self {
        AcousticGeometry { boxes }
    }

    /// Appends the six slabs of a closed shoebox room with inner corners `min_m`..`max_m`, walls
    /// `thickness_m` thick, all of one material (a test and demo helper).
    pub fn push_shoebox(
        &mut self,
        min_m: [f32; 3],
        max_m: [f32; 3],
        thickness_m: f32,
        material: MaterialId,
    ) {
        let t = thickness_m;
        let [x0, y0, z0] = min_m;
        let [x1, y1, z1] = max_m;
        let slabs = [
            ([x0 - t, y0 - t, z0 - t], [x1 + t, y1 + t, z0]),
            ([x0 - t, y0 - t, z1], [x1 + t, y1 + t, z1 + t]),
            ([x0 - t, y0 - t, z0], [x0, y1 + t, z1]),
            ([x1, y0 - t, z0], [x1 + t, y1 + t, z1]),
            ([x0, y0 - t, z0], [x1, y0, z1]),
            ([x0, y1, z0], [x1, y1 + t, z1]),
        ];
        self.boxes.extend(
            slabs
                .into_iter()
                .map(|(a, b)| AcousticBox::from_corners(a, b, material)),
        );
    }

    /// A content hash of the geometry (blake3 over the boxes' little-endian fields), usable as
    /// the scene part of a cache key when the caller has no scene hash of its own.
    pub fn content_hash(&self) -> [u8; 32] {
        let mut hasher = blake3::Hasher::new();
        hasher.update(b"crona-acoustics geometry v1");
        for b in &self.boxes {
            for v in b
                .centre_m
                .iter()
                .chain(&b.half_extents_m)
                .chain(std::iter::once(&b.yaw_rad))
            {
                hasher.update(&v.to_le_bytes());
            }
            hasher.update(&b.material.0.to_le_bytes());
        }
        *hasher.finalize().as_bytes()
    }
}
