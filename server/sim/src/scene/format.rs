//! Scene file format v1 (JSON). See `docs/scene-format.md` for the prose specification.
//!
//! A scene is 2.5-D: rectangular rooms give the floor, straight walls (boxes standing on the
//! floor, up to the ceiling) separate them and carry door gaps, and objects are oriented boxes
//! with a semantic category and an acoustic material. Units are metres and degrees; frame:
//! x, y on the floor plane, z up, yaw counter-clockwise from +x.

use serde::{Deserialize, Serialize};

use super::vocab::{Category, Material, RoomKind};

/// The `format` tag every scene file carries.
pub const SCENE_FORMAT: &str = "crona-scene";
/// The scene format version this crate reads and writes.
pub const SCENE_FORMAT_VERSION: u32 = 1;

/// A scene file, as stored. Load it through [`crate::scene::Scene::from_json`], which validates.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Always [`SCENE_FORMAT`].
    pub format: String,
    /// Always [`SCENE_FORMAT_VERSION`] for this reader.
    pub version: u32,
    /// Short lowercase identifier, e.g. `ranch`.
    pub name: String,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// Floor-to-ceiling height, metres. Walls reach the ceiling.
    pub ceiling_height_m: f32,
    #[serde(default = "default_floor_material")]
    pub floor_material: Material,
    #[serde(default = "default_ceiling_material")]
    pub ceiling_material: Material,
    /// Position of one navigation-grid node; the others follow at 1 m spacing.
    #[serde(default = "default_grid_origin")]
    pub grid_origin_m: [f32; 2],
    /// The target categories of this scene's task, in order (e.g. `["picture", "table"]`).
    pub targets: Vec<Category>,
    pub rooms: Vec<Room>,
    pub walls: Vec<Wall>,
    #[serde(default)]
    pub objects: Vec<Object>,
    /// Hand-placed sound sources. Empty: each episode's targets sound (the benchmark case).
    #[serde(default)]
    pub sound_sources: Vec<SoundSource>,
    /// Where the scene came from (generator and seed), if generated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

/// An axis-aligned rectangular floor region.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Room {
    pub name: String,
    pub kind: RoomKind,
    /// Lower-left corner (x, y), metres.
    pub min_m: [f32; 2],
    /// Upper-right corner (x, y), metres.
    pub max_m: [f32; 2],
}

/// A straight wall: a box of `thickness_m` centred on the segment `from_m`–`to_m`, from the
/// floor to the ceiling, with door gaps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    pub from_m: [f32; 2],
    pub to_m: [f32; 2],
    #[serde(default = "default_wall_thickness")]
    pub thickness_m: f32,
    #[serde(default = "default_wall_material")]
    pub material: Material,
    #[serde(default)]
    pub doors: Vec<Door>,
}

/// An opening in a wall, from the floor to `height_m` (the wall continues above as a lintel).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Door {
    /// Distance from the wall's `from_m` end to the door's centre, metres.
    pub offset_m: f32,
    /// Clear width, metres (at least 1 m, so a grid edge can pass).
    #[serde(default = "default_door_width")]
    pub width_m: f32,
    /// Clear height, metres.
    #[serde(default = "default_door_height")]
    pub height_m: f32,
}

/// A piece of furniture or a fixture: an oriented box.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    pub category: Category,
    /// Acoustic material; defaults to the category's material.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<Material>,
    /// Box centre (x, y, z), metres.
    pub center_m: [f32; 3],
    /// Full box size along its own axes (x, y, z), metres.
    pub size_m: [f32; 3],
    /// Rotation about +z, degrees counter-clockwise.
    #[serde(default)]
    pub yaw_deg: f32,
}

impl Object {
    /// The object's acoustic material (explicit or the category's default).
    pub fn material(&self) -> Material {
        self.material
            .unwrap_or_else(|| self.category.default_material())
    }
}

/// A hand-placed sound source attached to an object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoundSource {
    /// Index into `objects`.
    pub object: usize,
    /// A built-in sound name (e.g. `camera_shutter`) or a path to a WAV file.
    pub sound: String,
}

/// Generator provenance of a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub generator: String,
    pub seed: u64,
}

fn default_floor_material() -> Material {
    Material::Carpet
}
fn default_ceiling_material() -> Material {
    Material::AcousticTile
}
fn default_wall_material() -> Material {
    Material::GypsumBoard
}
fn default_grid_origin() -> [f32; 2] {
    [0.5, 0.5]
}
fn default_wall_thickness() -> f32 {
    0.1
}
fn default_door_width() -> f32 {
    1.0
}
fn default_door_height() -> f32 {
    2.1
}
