//! The benchmark's scenes and their target sets, and every instruction they can produce.

use std::collections::BTreeSet;

use crate::category::{Category, Targets};
use crate::sample::{Modality, enumerate};

/// A benchmark scene and its target categories, in the order instructions name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BenchmarkScene {
    /// The scene's name as the paper writes it (`Studio`, `Corridor`, ...).
    pub name: &'static str,
    /// Its targets, in order.
    pub targets: &'static [Category],
}

impl BenchmarkScene {
    /// The targets as a validated [`Targets`].
    pub fn targets(&self) -> Targets {
        // The constant lists below are non-empty and distinct (checked by a unit test).
        Targets::from_validated(self.targets.to_vec())
    }
}

/// The five benchmark scenes (paper, figure "Additional evaluation"). The embedding table holds
/// every instruction for these target lists in this order; the simulator checks its scene
/// registry against this constant.
pub const BENCHMARK_SCENES: [BenchmarkScene; 5] = [
    BenchmarkScene {
        name: "Studio",
        targets: &[Category::Picture],
    },
    BenchmarkScene {
        name: "Corridor",
        targets: &[Category::Sink],
    },
    BenchmarkScene {
        name: "Apartment",
        targets: &[Category::Bed, Category::Counter],
    },
    BenchmarkScene {
        name: "Ranch",
        targets: &[Category::Picture, Category::Table],
    },
    BenchmarkScene {
        name: "Maze",
        targets: &[Category::Chair, Category::Table, Category::ChestOfDrawers],
    },
];

/// The benchmark scene with this name (ASCII case ignored).
pub fn benchmark_scene(name: &str) -> Option<&'static BenchmarkScene> {
    BENCHMARK_SCENES
        .iter()
        .find(|s| s.name.eq_ignore_ascii_case(name))
}

/// Every instruction text the sampler can emit for the benchmark scenes, over all modalities:
/// the contents of the committed embedding table. Sorted and distinct.
pub fn benchmark_texts() -> Vec<String> {
    let mut texts = BTreeSet::new();
    for scene in &BENCHMARK_SCENES {
        // Audio-vision draws from all three families, so it covers the other two modalities.
        for i in enumerate(&scene.targets(), Modality::AudioVision) {
            texts.insert(i.text);
        }
    }
    texts.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenes_are_valid_target_lists() {
        for s in &BENCHMARK_SCENES {
            assert!(
                Targets::new(s.targets.iter().copied()).is_ok(),
                "{}",
                s.name
            );
            assert_eq!(s.targets().as_slice(), s.targets);
        }
        assert_eq!(benchmark_scene("maze").map(|s| s.targets.len()), Some(3));
        assert!(benchmark_scene("Garage").is_none());
    }

    #[test]
    fn audio_vision_covers_the_other_modalities() {
        let texts = benchmark_texts();
        for s in &BENCHMARK_SCENES {
            for m in Modality::ALL {
                for i in enumerate(&s.targets(), m) {
                    assert!(texts.binary_search(&i.text).is_ok(), "{}", i.text);
                }
            }
        }
    }
}
