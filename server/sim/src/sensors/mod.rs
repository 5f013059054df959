//! Sensors, per agent: `pose`, `depth`, `rgb`, `audio`, `instruction`. Choosing them per
//! agent is what makes a team heterogeneous; the paper's teams are [`TeamPreset`]s.

pub mod audio;
pub mod depth;

use serde::{Deserialize, Serialize};

/// One sensor an agent may carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sensor {
    /// (x m, y m, θ rad, t steps) in the scene frame.
    Pose,
    /// R×R planar depth in [0, 1].
    Depth,
    /// R×R×3 sRGB, flat-shaded by category.
    Rgb,
    /// Binaural 2×65×26 log spectrogram (crona-acoustics).
    Audio,
    /// The raw binaural waveform of the same second, 2×16000 at 16 kHz.
    AudioWave,
    /// The instruction text and its 384-d all-MiniLM-L6-v2 embedding (crona-lang).
    Instruction,
}

impl Sensor {
    /// Every sensor, in observation-key order.
    pub const ALL: [Sensor; 6] = [
        Sensor::Pose,
        Sensor::Depth,
        Sensor::Rgb,
        Sensor::Audio,
        Sensor::AudioWave,
        Sensor::Instruction,
    ];

    /// The observation key / file name.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Pose => "pose",
            Sensor::Depth => "depth",
            Sensor::Rgb => "rgb",
            Sensor::Audio => "audio",
            Sensor::AudioWave => "audio_wave",
            Sensor::Instruction => "instruction",
        }
    }

    /// Whether the sensor's observation changes only when an episode starts: the instruction
    /// embedding (the sim writes its rows only at an env's reset). A compact wire batch
    /// (`MakeRequest.compact_batches`) carries such observations only for the envs that started
    /// an episode, and a client keeps the other envs' rows.
    pub fn per_episode(self) -> bool {
        matches!(self, Sensor::Instruction)
    }

    /// Parses a sensor name (any case, as `--scene` is).
    pub fn from_name(name: &str) -> Option<Sensor> {
        let name = name.trim();
        Sensor::ALL
            .into_iter()
            .find(|s| s.name().eq_ignore_ascii_case(name))
    }

    fn bit(self) -> u8 {
        1 << (self as u8)
    }
}

/// A set of sensors.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct SensorSet(u8);

impl SensorSet {
    /// The set of the given sensors.
    pub fn of(sensors: &[Sensor]) -> SensorSet {
        SensorSet(sensors.iter().fold(0, |acc, s| acc | s.bit()))
    }

    /// Whether the set holds `sensor`.
    pub fn has(self, sensor: Sensor) -> bool {
        self.0 & sensor.bit() != 0
    }

    /// The sensors, in [`Sensor::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = Sensor> {
        Sensor::ALL.into_iter().filter(move |s| self.has(*s))
    }

    /// Whether the agent hears (audio spectrogram or waveform).
    pub fn has_hearing(self) -> bool {
        self.has(Sensor::Audio) || self.has(Sensor::AudioWave)
    }

    /// Whether the agent sees (depth or rgb).
    pub fn has_vision(self) -> bool {
        self.has(Sensor::Depth) || self.has(Sensor::Rgb)
    }

    /// Parses `depth+pose+instruction` (names joined by `+`).
    pub fn parse(text: &str) -> Result<SensorSet, String> {
        let mut sensors = Vec::new();
        for name in text.split('+').map(str::trim).filter(|s| !s.is_empty()) {
            match Sensor::from_name(name) {
                Some(s) => sensors.push(s),
                None => {
                    let allowed: Vec<&str> = Sensor::ALL.iter().map(|s| s.name()).collect();
                    return Err(format!(
                        "unknown sensor `{name}`; allowed: {}",
                        allowed.join(", ")
                    ));
                }
            }
        }
        Ok(SensorSet::of(&sensors))
    }
}

impl std::fmt::Display for SensorSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.iter().map(Sensor::name).collect();
        f.write_str(&names.join("+"))
    }
}

/// The paper's teams.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TeamPreset {
    /// One agent with audio, vision and language (the Single-Agent baseline).
    Single,
    /// Two vision-language agents (VLA-Collab).
    Vla,
    /// Two audio-language agents (ALA-Collab).
    Ala,
    /// Two audio-vision-language agents (AVLA-Collab).
    Avla,
    /// One audio agent and one vision agent (CRONA).
    Crona,
}

impl TeamPreset {
    /// Every preset.
    pub const ALL: [TeamPreset; 5] = [
        TeamPreset::Single,
        TeamPreset::Vla,
        TeamPreset::Ala,
        TeamPreset::Avla,
        TeamPreset::Crona,
    ];

    /// The preset's name.
    pub fn name(self) -> &'static str {
        match self {
            TeamPreset::Single => "single",
            TeamPreset::Vla => "vla",
            TeamPreset::Ala => "ala",
            TeamPreset::Avla => "avla",
            TeamPreset::Crona => "crona",
        }
    }

    /// Parses a preset name (any case: `VLA` and `Crona` are `vla` and `crona`).
    pub fn from_name(name: &str) -> Option<TeamPreset> {
        let name = name.trim();
        TeamPreset::ALL
            .into_iter()
            .find(|p| p.name().eq_ignore_ascii_case(name))
    }

    /// The sensors of each agent.
    pub fn agents(self) -> Vec<SensorSet> {
        use Sensor::*;
        let vision = SensorSet::of(&[Pose, Depth, Instruction]);
        let audio = SensorSet::of(&[Pose, Audio, Instruction]);
        let both = SensorSet::of(&[Pose, Depth, Audio, Instruction]);
        match self {
            TeamPreset::Single => vec![both],
            TeamPreset::Vla => vec![vision, vision],
            TeamPreset::Ala => vec![audio, audio],
            TeamPreset::Avla => vec![both, both],
            TeamPreset::Crona => vec![audio, vision],
        }
    }
}

/// Parses a team: a preset name, or agents' sensor sets separated by commas
/// (`depth+pose,depth+pose`).
pub fn parse_team(text: &str) -> Result<Vec<SensorSet>, String> {
    if let Some(preset) = TeamPreset::from_name(text) {
        return Ok(preset.agents());
    }
    if !text.contains('+') && !text.contains(',') && Sensor::from_name(text).is_none() {
        let presets: Vec<&str> = TeamPreset::ALL.iter().map(|p| p.name()).collect();
        return Err(format!(
            "unknown team `{text}`; use a preset ({}) or per-agent sensors like depth+pose,audio+pose",
            presets.join(", ")
        ));
    }
    let agents = text
        .split(',')
        .map(SensorSet::parse)
        .collect::<Result<Vec<_>, _>>()?;
    // An agent without sensors ("+", "depth,") has no wire form of its own: a lone one would
    // be written as the empty team, which means CRONA's.
    if let Some(i) = agents.iter().position(|a| a.iter().next().is_none()) {
        return Err(format!(
            "agent {i} of team `{text}` has no sensors; give every agent at least one, like depth+pose,audio+pose"
        ));
    }
    Ok(agents)
}

#[cfg(test)]
mod team_name_tests {
    use super::*;

    #[test]
    fn teams_and_sensors_parse_in_any_case() {
        assert_eq!(parse_team("VLA"), parse_team("vla"));
        assert_eq!(parse_team("Crona"), Ok(TeamPreset::Crona.agents()));
        assert_eq!(
            parse_team("Depth+POSE,audio+Pose"),
            parse_team("depth+pose,audio+pose")
        );
        assert!(parse_team("vlax").is_err());
    }
}
