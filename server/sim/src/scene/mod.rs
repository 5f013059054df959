//! Scenes: the v1 file format, its validation, the generator and the five benchmark scenes.

pub mod benchmark;
mod error;
pub mod footprint;
mod format;
pub mod generate;
mod validate;
mod vocab;

pub use error::SceneError;
pub use format::{
    Door, Object, Provenance, Room, SCENE_FORMAT, SCENE_FORMAT_VERSION, SceneFile, SoundSource,
    Wall,
};
pub use validate::{MIN_DOOR_WIDTH_M, objects_of, wall_length_m};
pub use vocab::{Category, Material, RoomKind, TARGET_CATEGORIES};

/// A structurally valid scene file and its content hash.
#[derive(Clone, Debug)]
pub struct Scene {
    file: SceneFile,
    hash: String,
}

impl Scene {
    /// Validates a scene file.
    pub fn new(file: SceneFile) -> Result<Scene, SceneError> {
        validate::validate(&file)?;
        let hash = content_hash(&file);
        Ok(Scene { file, hash })
    }

    /// Parses and validates JSON text.
    pub fn from_json(text: &str) -> Result<Scene, SceneError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let file: SceneFile =
            serde_path_to_error::deserialize(de).map_err(|e| SceneError::Parse {
                path: match e.path().to_string() {
                    p if p == "." => "(root)".to_string(),
                    p => p,
                },
                message: e.inner().to_string(),
            })?;
        Scene::new(file)
    }

    /// Reads, parses and validates a scene file.
    pub fn from_path(path: &std::path::Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Scene::from_json(&text)
    }

    /// The file contents.
    pub fn file(&self) -> &SceneFile {
        &self.file
    }

    /// Scene name.
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// Hex blake3 hash of the canonical JSON: identifies the scene version.
    pub fn content_hash(&self) -> &str {
        &self.hash
    }

    /// Pretty JSON as stored in files.
    pub fn to_json_pretty(&self) -> String {
        // A SceneFile always serialises (no maps with non-string keys, no non-finite floats
        // after validation).
        serde_json::to_string_pretty(&self.file).unwrap_or_default() + "\n"
    }
}

/// Hex blake3 of the canonical (compact) JSON of a scene file.
pub fn content_hash(file: &SceneFile) -> String {
    let canonical = serde_json::to_vec(file).unwrap_or_default();
    blake3::hash(&canonical).to_hex().to_string()
}
