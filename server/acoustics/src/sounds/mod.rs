//! Source sounds: the paper's seven, synthesised procedurally and deterministically from a seed
//! (16 kHz mono, whole seconds, loopable), or a user's WAV file.
//!
//! | [`Sound`] | category | synthesis |
//! | --- | --- | --- |
//! | `dragging_chair` | `chair` | band-passed noise with stick-slip scrape chatter, in drags with pauses |
//! | `silverware` | `table` | modal synthesis: clusters of impacts of several metal pieces |
//! | `camera_shutter` | `picture` | click transients (shutter open/close pairs) with a short body ring |
//! | `dripping_sink` | `sink` | resonant bubbles with rising pitch (drop → bubble chirp), irregular timing |
//! | `coin_drop` | `counter` | modal coin bouncing with shrinking intervals, then a spinning settle |
//! | `drawer_pull` | `chest_of_drawers` | low-passed sliding noise plus rumble, end thump |
//! | `creaking_bed` | `bed` | stick-slip pulse trains of varying rate through wood resonances |

mod procedural;
mod wav;

use crate::error::{AcousticsError, Result};
use crate::signal::{BLOCK_LEN, SAMPLE_RATE_HZ};

pub use wav::write_wav;

/// The benchmark's seven source sounds.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Sound {
    /// A chair dragged over the floor (category `chair`).
    DraggingChair,
    /// Silverware dropped on a table (category `table`).
    Silverware,
    /// The shutter of a camera taking a picture (category `picture`).
    CameraShutter,
    /// A dripping sink (category `sink`).
    DrippingSink,
    /// A coin dropped on a counter (category `counter`).
    CoinDrop,
    /// A chest of drawers being pulled open (category `chest_of_drawers`).
    DrawerPull,
    /// A creaking bed (category `bed`).
    CreakingBed,
}

impl Sound {
    /// All seven, in a fixed order.
    pub const ALL: [Sound; 7] = [
        Sound::DraggingChair,
        Sound::Silverware,
        Sound::CameraShutter,
        Sound::DrippingSink,
        Sound::CoinDrop,
        Sound::DrawerPull,
        Sound::CreakingBed,
    ];

    /// The snake_case name, e.g. `dragging_chair`.
    pub fn name(self) -> &'static str {
        match self {
            Sound::DraggingChair => "dragging_chair",
            Sound::Silverware => "silverware",
            Sound::CameraShutter => "camera_shutter",
            Sound::DrippingSink => "dripping_sink",
            Sound::CoinDrop => "coin_drop",
            Sound::DrawerPull => "drawer_pull",
            Sound::CreakingBed => "creaking_bed",
        }
    }

    /// The object category that makes this sound, e.g. `chair`.
    pub fn category(self) -> &'static str {
        match self {
            Sound::DraggingChair => "chair",
            Sound::Silverware => "table",
            Sound::CameraShutter => "picture",
            Sound::DrippingSink => "sink",
            Sound::CoinDrop => "counter",
            Sound::DrawerPull => "chest_of_drawers",
            Sound::CreakingBed => "bed",
        }
    }

    /// The sound of a snake_case name.
    pub fn from_name(name: &str) -> Result<Sound> {
        Sound::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| AcousticsError::UnknownSound {
                kind: "sound",
                name: name.to_owned(),
                allowed: Sound::ALL.map(Sound::name).join(", "),
            })
    }

    /// The sound of an object category (`chair`, `table`, `picture`, `sink`, `counter`,
    /// `chest_of_drawers`, `bed`).
    pub fn for_category(category: &str) -> Result<Sound> {
        Sound::ALL
            .into_iter()
            .find(|s| s.category() == category)
            .ok_or_else(|| AcousticsError::UnknownSound {
                kind: "category",
                name: category.to_owned(),
                allowed: Sound::ALL.map(Sound::category).join(", "),
            })
    }

    /// Clip length in whole seconds.
    pub fn seconds(self) -> usize {
        match self {
            Sound::CameraShutter => 2,
            Sound::Silverware | Sound::DrippingSink | Sound::CoinDrop => 3,
            Sound::DraggingChair | Sound::DrawerPull | Sound::CreakingBed => 4,
        }
    }

    /// Synthesises the clip for `seed` (same seed → same samples, bit for bit).
    pub fn synthesize(self, seed: u64) -> SoundClip {
        let samples = procedural::synthesize(self, seed, self.seconds() * BLOCK_LEN);
        SoundClip { samples }
    }
}

impl std::fmt::Display for Sound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A mono source clip at 16 kHz, a whole number of seconds long (at least one), played in a
/// loop one second per step.
#[derive(Clone, Debug, PartialEq)]
pub struct SoundClip {
    samples: Vec<f32>,
}

impl SoundClip {
    /// A clip from 16 kHz samples; zero-padded to whole seconds (an empty input is one second of
    /// silence).
    pub fn from_samples(mut samples: Vec<f32>) -> Result<SoundClip> {
        if let Some(bad) = samples.iter().find(|v| !v.is_finite()) {
            return Err(AcousticsError::NotFinite {
                what: "clip sample",
                value: f64::from(*bad),
            });
        }
        let len = samples.len().div_ceil(BLOCK_LEN).max(1) * BLOCK_LEN;
        samples.resize(len, 0.0);
        Ok(SoundClip { samples })
    }

    /// Reads a WAV file (any channel count, mixed to mono; integer or float samples; any rate,
    /// resampled to 16 kHz).
    pub fn from_wav(path: impl AsRef<std::path::Path>) -> Result<SoundClip> {
        let samples = wav::read_mono_16k(path.as_ref())?;
        SoundClip::from_samples(samples)
    }

    /// All samples.
    pub fn samples(&self) -> &[f32] {
        &self.samples
    }

    /// Length in whole seconds.
    pub fn seconds(&self) -> usize {
        self.samples.len() / BLOCK_LEN
    }

    /// The second played at `step`: second `step mod seconds`, [`BLOCK_LEN`] samples.
    pub fn second(&self, step: u64) -> &[f32] {
        let seconds = self.seconds().max(1) as u64;
        let i = (step % seconds) as usize;
        &self.samples[i * BLOCK_LEN..(i + 1) * BLOCK_LEN]
    }

    /// Sample rate, Hz (always 16 000).
    pub fn sample_rate_hz(&self) -> u32 {
        SAMPLE_RATE_HZ
    }
}
