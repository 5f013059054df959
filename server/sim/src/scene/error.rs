//! Errors from reading and validating scenes.

use super::vocab::Category;

/// What was wrong with a scene, with the field path where one applies.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The JSON does not match the format (wrong type, unknown field or name, missing field).
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    /// A value is out of range or inconsistent.
    #[error("{path}: {problem}")]
    Field { path: String, problem: String },
    #[error(
        "version: scene format version {found} is not supported (this build reads version {supported})"
    )]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error("scene has no navigable point: every lattice point is off the floor or blocked")]
    NoNavigablePoint,
    #[error("targets: no object of category `{category}` in the scene")]
    TargetAbsent { category: Category },
    #[error(
        "targets: no object of category `{category}` is within reach of the largest navigable component"
    )]
    TargetUnreachable { category: Category },
    #[error("unknown scene `{name}`; known: {known}")]
    UnknownScene { name: String, known: String },
}
