//! Choosing an agent's instruction: by modality, deterministically per (episode seed, agent).

use std::fmt;
use std::str::FromStr;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};

use crate::category::{Category, Targets};
use crate::error::{LangError, Result};
use crate::table::{Embedding, EmbeddingTable};
use crate::templates::{Family, Template};

/// The sensing modalities of an agent, which decide the template families it draws from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Modality {
    /// Audio only: the audio family.
    Audio,
    /// Vision only: the vision family.
    Vision,
    /// Audio and vision: all three families (general, audio, vision).
    AudioVision,
}

impl Modality {
    /// The three modalities.
    pub const ALL: [Modality; 3] = [Modality::Audio, Modality::Vision, Modality::AudioVision];

    /// `audio`, `vision` or `audio_vision`.
    pub const fn name(self) -> &'static str {
        match self {
            Modality::Audio => "audio",
            Modality::Vision => "vision",
            Modality::AudioVision => "audio_vision",
        }
    }

    /// The modality of an agent with the given sensors.
    pub const fn from_sensors(audio: bool, vision: bool) -> Option<Modality> {
        match (audio, vision) {
            (true, false) => Some(Modality::Audio),
            (false, true) => Some(Modality::Vision),
            (true, true) => Some(Modality::AudioVision),
            (false, false) => None,
        }
    }

    /// The template families this modality samples from (the paper: audio agents use the audio
    /// templates, vision agents the vision templates, agents with both may also use the general
    /// ones).
    pub const fn families(self) -> &'static [Family] {
        match self {
            Modality::Audio => &[Family::Audio],
            Modality::Vision => &[Family::Vision],
            Modality::AudioVision => &[Family::General, Family::Audio, Family::Vision],
        }
    }

    fn templates(self) -> impl Iterator<Item = &'static Template> {
        self.families().iter().flat_map(|f| f.templates())
    }
}

impl fmt::Display for Modality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Modality {
    type Err = LangError;

    /// Parses `audio`, `vision` or `audio_vision` (also `audio-vision`, `audiovision`, `av`),
    /// ignoring ASCII case.
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "audio" => Ok(Modality::Audio),
            "vision" => Ok(Modality::Vision),
            "audio_vision" | "audio-vision" | "audiovision" | "av" => Ok(Modality::AudioVision),
            _ => Err(LangError::UnknownModality {
                given: s.to_owned(),
            }),
        }
    }
}

/// A rendered instruction and where it came from.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Instruction {
    /// The instruction text.
    pub text: String,
    /// The template family it was drawn from.
    pub family: Family,
    /// The template's number within its family (1–8, as listed in the paper).
    pub template: u8,
    /// For a template that names a single target: that target.
    pub target: Option<Category>,
}

impl Instruction {
    /// The text's embedding from the committed benchmark table. Every instruction for a
    /// [`crate::BENCHMARK_SCENES`] target list is there; for other target lists use
    /// [`crate::Embedder`], which falls back to the encoder.
    pub fn embedding(&self) -> Result<&'static Embedding> {
        EmbeddingTable::benchmark().lookup(&self.text)
    }
}

/// Every instruction an agent of `modality` can receive for `targets`, in a fixed order
/// (family, then template number, then target order for single-target templates). These are
/// exactly the texts [`sample`] can return; all are distinct.
pub fn enumerate(targets: &Targets, modality: Modality) -> Vec<Instruction> {
    modality
        .templates()
        .flat_map(|t| (0..t.variants(targets)).filter_map(move |v| instruction(t, targets, v)))
        .collect()
}

/// The instruction of agent `agent_index` in the episode with seed `episode_seed`:
/// deterministic in all four arguments.
///
/// A template is drawn uniformly from the modality's families (8 or 24 templates), then, for a
/// template that names a single target, the target uniformly. The random numbers come from
/// ChaCha8 (`rand_chacha`, whose output is fixed by the ChaCha specification) keyed by the
/// episode seed and a constant tag that separates this stream from any other use of the episode
/// seed, on stream `agent_index`; a draw in `0..n` is `(u64 · n) >> 64` (bias below 2⁻⁵⁸ for
/// n ≤ 64), so the choice does not depend on `rand`'s range-sampling algorithm.
pub fn sample(
    targets: &Targets,
    modality: Modality,
    episode_seed: u64,
    agent_index: usize,
) -> Instruction {
    let mut rng = instruction_rng(episode_seed, agent_index);
    let pool: Vec<&Template> = modality.templates().collect();
    let template = pool[draw(&mut rng, pool.len())];
    let variant = draw(&mut rng, template.variants(targets));
    // The variant is in range by construction, and every template renders in-range variants.
    instruction(template, targets, variant).unwrap_or_else(|| Instruction {
        text: String::new(),
        family: template.family(),
        template: template.number(),
        target: None,
    })
}

fn instruction(template: &Template, targets: &Targets, variant: usize) -> Option<Instruction> {
    Some(Instruction {
        text: template.render_variant(targets, variant)?,
        family: template.family(),
        template: template.number(),
        target: template.variant_target(targets, variant),
    })
}

/// Domain-separation tag: the last 24 bytes of the ChaCha key.
const SEED_TAG: &[u8; 24] = b"crona-lang/instruction/1";

fn instruction_rng(episode_seed: u64, agent_index: usize) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&episode_seed.to_le_bytes());
    key[8..].copy_from_slice(SEED_TAG);
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(agent_index as u64);
    rng
}

/// Uniform draw in `0..n` (`n >= 1`); returns 0 for `n == 0`.
fn draw(rng: &mut ChaCha8Rng, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use std::collections::{BTreeSet, HashSet};

    use super::*;

    fn targets(ids: &[&str]) -> Targets {
        Targets::parse(ids).unwrap()
    }

    #[test]
    fn modality_parses_and_lists_families() {
        assert_eq!(
            "Audio_Vision".parse::<Modality>().unwrap(),
            Modality::AudioVision
        );
        assert!(matches!(
            "smell".parse::<Modality>(),
            Err(LangError::UnknownModality { .. })
        ));
        assert_eq!(Modality::from_sensors(true, false), Some(Modality::Audio));
        assert_eq!(Modality::from_sensors(false, false), None);
        assert_eq!(Modality::AudioVision.families().len(), 3);
    }

    #[test]
    fn enumerate_counts_and_distinct() {
        let t = targets(&["chair", "table", "chest_of_drawers"]);
        // Audio: 5 multi-target templates + 3 single-target ones × 3 targets.
        assert_eq!(enumerate(&t, Modality::Audio).len(), 5 + 3 * 3);
        assert_eq!(enumerate(&t, Modality::Vision).len(), 7 + 3);
        let all = enumerate(&t, Modality::AudioVision);
        assert_eq!(all.len(), 8 + 14 + 10);
        let distinct: HashSet<_> = all.iter().map(|i| &i.text).collect();
        assert_eq!(distinct.len(), all.len());
    }

    #[test]
    fn samples_follow_modality_and_are_enumerated() {
        let t = targets(&["bed", "counter"]);
        for modality in Modality::ALL {
            let allowed: HashSet<String> = enumerate(&t, modality)
                .into_iter()
                .map(|i| i.text)
                .collect();
            let mut seen = HashSet::new();
            for seed in 0..400 {
                for agent in 0..2 {
                    let i = sample(&t, modality, seed, agent);
                    assert!(modality.families().contains(&i.family), "{modality}: {i:?}");
                    assert!(allowed.contains(&i.text), "{modality}: {}", i.text);
                    seen.insert(i.text);
                }
            }
            // 800 draws over at most 28 texts: every one shows up.
            assert_eq!(seen, allowed, "{modality}");
        }
    }

    #[test]
    fn sampling_is_deterministic_and_seeded_per_agent() {
        let t = targets(&["picture", "table"]);
        let a = sample(&t, Modality::AudioVision, 7, 0);
        assert_eq!(a, sample(&t, Modality::AudioVision, 7, 0));
        // Different agents and different seeds draw different texts (not always, but over many
        // seeds they must differ most of the time).
        let differing_agents = (0..100)
            .filter(|&s| {
                sample(&t, Modality::AudioVision, s, 0) != sample(&t, Modality::AudioVision, s, 1)
            })
            .count();
        assert!(differing_agents > 80, "{differing_agents}");
        let per_seed: BTreeSet<String> = (0..50)
            .map(|s| sample(&t, Modality::AudioVision, s, 0).text)
            .collect();
        assert!(per_seed.len() > 15, "{per_seed:?}");
    }

    #[test]
    fn sampling_golden_values() {
        // Pins the seeding scheme: changing it changes every benchmark episode's instructions.
        let t = targets(&["bed", "counter"]);
        let got: Vec<String> = [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (3, 1)]
            .into_iter()
            .map(|(seed, agent)| sample(&t, Modality::AudioVision, seed, agent).text)
            .collect();
        assert_eq!(got, GOLDEN);
    }

    const GOLDEN: [&str; 6] = [
        "The counter produces a coin dropping sound. Please locate it using the sound cue.",
        "Look for the bed and counter in the scene.",
        "The environment contains sounds from creaking and coin dropping. \
         Please locate both sound-emitting objects.",
        "Find the objects that are making creaking and coin dropping sounds.",
        "Please help me locate the bed and counter.",
        "Find the objects that are making creaking and coin dropping sounds.",
    ];

    #[test]
    fn draw_is_in_range() {
        let mut rng = instruction_rng(1, 2);
        for n in 1..40 {
            for _ in 0..50 {
                assert!(draw(&mut rng, n) < n);
            }
        }
        assert_eq!(draw(&mut rng, 0), 0);
    }
}
