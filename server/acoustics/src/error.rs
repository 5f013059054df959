//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in crona-acoustics. Each variant names what was wrong and, where
/// there is a closed set, what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum AcousticsError {
    /// A material name that is not in the table.
    #[error("unknown acoustic material {name:?}; allowed: {allowed}")]
    UnknownMaterial {
        /// The name asked for.
        name: String,
        /// The material names in the table, comma-separated.
        allowed: String,
    },
    /// A semantic label that no material lists.
    #[error("unknown semantic label {label:?}; labels with a material: {allowed}")]
    UnknownLabel {
        /// The label asked for.
        label: String,
        /// Every label the table maps, comma-separated.
        allowed: String,
    },
    /// A material table that does not parse or breaks a rule.
    #[error("invalid material table: {0}")]
    InvalidMaterials(String),
    /// A box of the geometry with a bad field.
    #[error("acoustic box {index}: {reason}")]
    InvalidBox {
        /// Index of the box in `AcousticGeometry::boxes`.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A material id that points past the end of the material table.
    #[error("material index {index} out of range: the table has {count} materials")]
    MaterialIndexOutOfRange {
        /// The index asked for.
        index: usize,
        /// How many materials the table has.
        count: usize,
    },
    /// A source or receiver point inside a solid box.
    #[error(
        "{what} point {point_m:?} m lies inside acoustic box {box_index}; move it into the air \
         (see AcousticScene::lift_out_of_solids)"
    )]
    PointInsideSolid {
        /// "source" or "receiver".
        what: &'static str,
        /// The point, scene frame, metres.
        point_m: [f32; 3],
        /// The box it is in.
        box_index: usize,
    },
    /// A non-finite coordinate or parameter.
    #[error("{what} must be finite, got {value}")]
    NotFinite {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A parameter outside its allowed range.
    #[error("parameter {name} = {value} out of range: {allowed}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A buffer of the wrong length.
    #[error("{what} has {got} samples; expected {expected}")]
    WrongLength {
        /// Which buffer.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The length required.
        expected: usize,
    },
    /// A sound or object category without a sound.
    #[error("unknown {kind} {name:?}; allowed: {allowed}")]
    UnknownSound {
        /// "sound" or "category".
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// The allowed names, comma-separated.
        allowed: String,
    },
    /// A WAV file that cannot be read or has no samples.
    #[error("WAV file {path}: {reason}")]
    Wav {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// Resampling a WAV file to 16 kHz failed.
    #[error("resampling to 16 kHz failed: {0}")]
    Resample(String),
    /// A cache file that exists but is not a valid cache file for the key asked for.
    #[error("response cache file {path}: {reason}")]
    CorruptCache {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The embedded HRIR table is malformed (a build defect, never user input).
    #[error("HRIR table: {0}")]
    HrirTable(String),
    /// An I/O error on a named file.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Encoding a PNG failed.
    #[error("PNG {path}: {reason}")]
    Png {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// Result alias for this crate.
pub type Result<T, E = AcousticsError> = std::result::Result<T, E>;

pub(crate) fn io_error(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> AcousticsError {
    let path = path.into();
    move |source| AcousticsError::Io { path, source }
}

pub(crate) fn check_finite(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(AcousticsError::NotFinite { what, value })
    }
}
