//! Acoustic materials: octave-band absorption, scattering and transmission, looked up by material
//! name or by semantic label.
//!
//! The built-in table is `data/acoustic_materials.toml` (SoundSpaces material map, CC-BY-4.0; see
//! `data/NOTICE.md`), embedded at compile time. Callers may load their own table with the same
//! layout through [`Materials::from_toml_str`].

use std::collections::BTreeMap;
use std::sync::OnceLock;

use serde::Deserialize;

use crate::error::{AcousticsError, Result};

/// Number of octave bands every per-band quantity of this crate has.
pub const BAND_COUNT: usize = 6;

/// Octave-band centre frequencies in Hz, the order of every `[f32; BAND_COUNT]` in this crate.
pub const BAND_CENTRES_HZ: [f32; BAND_COUNT] = [125.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0];

/// One value per octave band ([`BAND_CENTRES_HZ`] order).
pub type Bands = [f32; BAND_COUNT];

const BUILTIN_TOML: &str = include_str!("../data/acoustic_materials.toml");

/// Index of a material in a [`Materials`] table (materials are ordered by name).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct MaterialId(pub u16);

/// One acoustic material. All coefficients are energy fractions in [0, 1], per octave band.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Material name, e.g. `gypsum_board`.
    pub name: String,
    /// Semantic labels mapped to this material, e.g. `["wall"]`.
    pub labels: Vec<String>,
    /// Fraction of incident energy not reflected (absorbed or transmitted).
    pub absorption: Bands,
    /// Fraction of reflected energy scattered diffusely (Lambertian) instead of specularly.
    pub scattering: Bands,
    /// Fraction of incident energy passing through one layer of the material (τ; the
    /// transmission loss is −10·log10 τ dB).
    pub transmission: Bands,
}

/// A table of acoustic materials with a label → material map.
#[derive(Clone, Debug, PartialEq)]
pub struct Materials {
    materials: Vec<Material>,
    labels: BTreeMap<String, MaterialId>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TableFile {
    bands_hz: Vec<f32>,
    materials: BTreeMap<String, MaterialEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialEntry {
    labels: Vec<String>,
    absorption: Vec<f32>,
    scattering: Vec<f32>,
    transmission: Vec<f32>,
}

fn to_bands(material: &str, what: &str, values: &[f32]) -> Result<Bands> {
    let bands: Bands = values.try_into().map_err(|_| {
        AcousticsError::InvalidMaterials(format!(
            "material {material:?}: {what} has {} values; expected {BAND_COUNT} (one per octave band)",
            values.len()
        ))
    })?;
    if let Some(bad) = bands.iter().find(|v| !(0.0..=1.0).contains(*v)) {
        return Err(AcousticsError::InvalidMaterials(format!(
            "material {material:?}: {what} value {bad} outside [0, 1]"
        )));
    }
    Ok(bands)
}

impl Materials {
    /// The built-in table (the benchmark's 10 materials), parsed once.
    pub fn builtin() -> &'static Materials {
        static TABLE: OnceLock<Materials> = OnceLock::new();
        TABLE.get_or_init(|| {
            Materials::from_toml_str(BUILTIN_TOML)
                .expect("the embedded material table is valid (checked by the crate's tests)")
        })
    }

    /// Parses a material table with the layout of `data/acoustic_materials.toml`: `bands_hz`
    /// (must be 125, 250, 500, 1000, 2000, 4000) and one `[materials.NAME]` table per material
    /// with `labels`, `absorption`, `scattering` and `transmission` (6 values each, in [0, 1]).
    /// A label may belong to one material only.
    pub fn from_toml_str(text: &str) -> Result<Materials> {
        let file: TableFile =
            toml::from_str(text).map_err(|e| AcousticsError::InvalidMaterials(e.to_string()))?;
        if file.bands_hz != BAND_CENTRES_HZ {
            return Err(AcousticsError::InvalidMaterials(format!(
                "bands_hz is {:?}; expected {BAND_CENTRES_HZ:?}",
                file.bands_hz
            )));
        }
        if file.materials.is_empty() || file.materials.len() > usize::from(u16::MAX) {
            return Err(AcousticsError::InvalidMaterials(format!(
                "{} materials; expected 1 to {}",
                file.materials.len(),
                u16::MAX
            )));
        }
        let mut materials = Vec::with_capacity(file.materials.len());
        let mut labels = BTreeMap::new();
        for (index, (name, entry)) in file.materials.into_iter().enumerate() {
            let id = MaterialId(u16::try_from(index).unwrap_or(u16::MAX));
            for label in &entry.labels {
                if labels.insert(label.clone(), id).is_some() {
                    return Err(AcousticsError::InvalidMaterials(format!(
                        "label {label:?} is mapped to more than one material"
                    )));
                }
            }
            materials.push(Material {
                absorption: to_bands(&name, "absorption", &entry.absorption)?,
                scattering: to_bands(&name, "scattering", &entry.scattering)?,
                transmission: to_bands(&name, "transmission", &entry.transmission)?,
                labels: entry.labels,
                name,
            });
        }
        Ok(Materials { materials, labels })
    }

    /// The material called `name` (e.g. `"gypsum_board"`).
    pub fn by_name(&self, name: &str) -> Result<MaterialId> {
        self.materials
            .iter()
            .position(|m| m.name == name)
            .and_then(|i| u16::try_from(i).ok())
            .map(MaterialId)
            .ok_or_else(|| AcousticsError::UnknownMaterial {
                name: name.to_owned(),
                allowed: self.names().collect::<Vec<_>>().join(", "),
            })
    }

    /// The material a semantic label maps to (e.g. `"wall"` → `gypsum_board`).
    pub fn by_label(&self, label: &str) -> Result<MaterialId> {
        self.labels
            .get(label)
            .copied()
            .ok_or_else(|| AcousticsError::UnknownLabel {
                label: label.to_owned(),
                allowed: self.labels.keys().cloned().collect::<Vec<_>>().join(", "),
            })
    }

    /// The material a semantic label maps to, or the `default` material (the table's
    /// `default` label) for a label the table does not list (e.g. `door`, `toilet`): the
    /// benchmark's fallback. Errors only when the table has no `default` label either.
    pub fn by_label_or_default(&self, label: &str) -> Result<MaterialId> {
        self.by_label(label).or_else(|_| self.by_label("default"))
    }

    /// The material with this id.
    pub fn get(&self, id: MaterialId) -> Result<&Material> {
        self.materials
            .get(usize::from(id.0))
            .ok_or(AcousticsError::MaterialIndexOutOfRange {
                index: usize::from(id.0),
                count: self.materials.len(),
            })
    }

    /// Material names in id order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.materials.iter().map(|m| m.name.as_str())
    }

    /// All materials in id order.
    pub fn iter(&self) -> impl Iterator<Item = (MaterialId, &Material)> {
        self.materials
            .iter()
            .enumerate()
            .map(|(i, m)| (MaterialId(u16::try_from(i).unwrap_or(u16::MAX)), m))
    }

    /// Number of materials.
    pub fn len(&self) -> usize {
        self.materials.len()
    }

    /// Whether the table is empty (never, for a parsed table).
    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_table_has_the_ten_materials() {
        let table = Materials::builtin();
        assert_eq!(table.len(), 10);
        let gypsum = table
            .get(table.by_name("gypsum_board").expect("known"))
            .expect("in range");
        assert_eq!(gypsum.absorption, [0.29, 0.10, 0.05, 0.04, 0.07, 0.09]);
        assert_eq!(
            table.by_label("wall").expect("known"),
            table.by_name("gypsum_board").expect("known")
        );
        assert_eq!(
            table.by_label("bed").expect("known"),
            table.by_name("curtain").expect("known")
        );
        assert_eq!(
            table.by_label("floor").expect("known"),
            table.by_name("carpet").expect("known")
        );
    }

    #[test]
    fn unknown_names_list_what_is_allowed() {
        let table = Materials::builtin();
        let err = table.by_name("marble").expect_err("unknown").to_string();
        assert!(
            err.contains("marble") && err.contains("gypsum_board"),
            "{err}"
        );
        let err = table.by_label("piano").expect_err("unknown").to_string();
        assert!(err.contains("piano") && err.contains("wall"), "{err}");
    }

    #[test]
    fn bad_tables_are_typed_errors() {
        let bad_bands = BUILTIN_TOML.replace("4000]", "8000]");
        assert!(matches!(
            Materials::from_toml_str(&bad_bands),
            Err(AcousticsError::InvalidMaterials(_))
        ));
        let short = "bands_hz = [125, 250, 500, 1000, 2000, 4000]\n[materials.x]\nlabels = []\n\
                     absorption = [0.1]\nscattering = [0.1]\ntransmission = [0.1]\n";
        let err = Materials::from_toml_str(short)
            .expect_err("short arrays")
            .to_string();
        assert!(err.contains("absorption has 1 values"), "{err}");
        assert!(Materials::from_toml_str("not toml [").is_err());
    }
}
