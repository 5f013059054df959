//! Head-related impulse responses: the MIT KEMAR table at 16 kHz (derived from the SOFA file by
//! `scripts/derive_hrir.py`, embedded), looked up by direction relative to the listener.
//!
//! Convention (the SOFA one): azimuth counter-clockwise from the listener's front, 90° = left;
//! elevation positive up. Ear 0 is the left ear, ear 1 the right ear.

use std::sync::OnceLock;

use crate::error::{AcousticsError, Result};

const KEMAR_TABLE: &[u8] = include_bytes!("../data/kemar_hrir_16k.bin");
const MAGIC: &[u8; 8] = b"CRHRIR01";

/// A table of HRIRs on an (elevation, azimuth) grid.
#[derive(Clone, Debug, PartialEq)]
pub struct HrirTable {
    sample_rate_hz: u32,
    elevations_deg: Vec<f32>,
    azimuth_count: usize,
    taps: usize,
    /// `[elevation][azimuth][ear][tap]`.
    data: Vec<f32>,
}

fn read_u32(bytes: &[u8], at: usize) -> Result<u32> {
    bytes
        .get(at..at + 4)
        .and_then(|b| b.try_into().ok())
        .map(u32::from_le_bytes)
        .ok_or_else(|| AcousticsError::HrirTable("truncated header".into()))
}

impl HrirTable {
    /// The embedded MIT KEMAR table (elevations −30°, 0°, 30°, 60°, 90°; azimuth every 5°;
    /// 128 taps at 16 kHz), parsed once.
    pub fn kemar() -> &'static HrirTable {
        static TABLE: OnceLock<HrirTable> = OnceLock::new();
        TABLE.get_or_init(|| {
            HrirTable::parse(KEMAR_TABLE)
                .expect("the embedded HRIR table is valid (checked by the crate's tests)")
        })
    }

    /// Parses a table in the `derive_hrir.py` layout (see that script's docstring).
    pub fn parse(bytes: &[u8]) -> Result<HrirTable> {
        if bytes.get(..8) != Some(MAGIC.as_slice()) {
            return Err(AcousticsError::HrirTable(
                "bad magic (expected CRHRIR01)".into(),
            ));
        }
        let sample_rate_hz = read_u32(bytes, 8)?;
        let [e, a, n] = [12, 16, 20].map(|at| read_u32(bytes, at).map(|v| v as usize));
        let (e, a, n) = (e?, a?, n?);
        if e == 0 || a == 0 || n == 0 || e > 1000 || a > 10_000 || n > 100_000 {
            return Err(AcousticsError::HrirTable(format!("bad sizes {e}×{a}×{n}")));
        }
        let floats: Vec<f32> = bytes[24..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if floats.len() != e + e * a * 2 * n || !(bytes.len() - 24).is_multiple_of(4) {
            return Err(AcousticsError::HrirTable(format!(
                "{} floats after the header; expected {}",
                floats.len(),
                e + e * a * 2 * n
            )));
        }
        Ok(HrirTable {
            sample_rate_hz,
            elevations_deg: floats[..e].to_vec(),
            azimuth_count: a,
            taps: n,
            data: floats[e..].to_vec(),
        })
    }

    /// Sample rate of the HRIRs, Hz.
    pub fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    /// Taps per HRIR.
    pub fn taps(&self) -> usize {
        self.taps
    }

    /// Number of table directions (elevations × azimuths).
    pub fn direction_count(&self) -> usize {
        self.elevations_deg.len() * self.azimuth_count
    }

    /// Index of the table direction nearest to (azimuth, elevation) relative to the listener,
    /// radians (azimuth counter-clockwise, 0 = front, π/2 = left).
    pub fn nearest_direction(&self, azimuth_rad: f32, elevation_rad: f32) -> usize {
        let elevation_deg = elevation_rad.to_degrees();
        let e = self
            .elevations_deg
            .iter()
            .enumerate()
            .min_by(|a, b| {
                (a.1 - elevation_deg)
                    .abs()
                    .total_cmp(&(b.1 - elevation_deg).abs())
            })
            .map_or(0, |(i, _)| i);
        let step = 360.0 / self.azimuth_count as f32;
        let a = (azimuth_rad.to_degrees() / step)
            .round()
            .rem_euclid(self.azimuth_count as f32) as usize;
        e * self.azimuth_count + a.min(self.azimuth_count - 1)
    }

    /// The HRIR pair `[left, right]` of table direction `index` (see [`Self::nearest_direction`]).
    pub fn hrir(&self, index: usize) -> [&[f32]; 2] {
        let index = index.min(self.direction_count() - 1);
        let base = index * 2 * self.taps;
        [
            &self.data[base..base + self.taps],
            &self.data[base + self.taps..base + 2 * self.taps],
        ]
    }

    /// The HRIR pair nearest to a direction (see [`Self::nearest_direction`]).
    pub fn hrir_towards(&self, azimuth_rad: f32, elevation_rad: f32) -> [&[f32]; 2] {
        self.hrir(self.nearest_direction(azimuth_rad, elevation_rad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn energy(x: &[f32]) -> f32 {
        x.iter().map(|v| v * v).sum()
    }

    #[test]
    fn kemar_table_parses_and_left_is_left() {
        let table = HrirTable::kemar();
        assert_eq!(table.sample_rate_hz(), 16_000);
        assert_eq!(table.direction_count(), 5 * 72);
        let [l, r] = table.hrir_towards(90f32.to_radians(), 0.0);
        assert!(
            energy(l) > 4.0 * energy(r),
            "a source at +90° is louder in the left ear"
        );
        let [l, r] = table.hrir_towards(-90f32.to_radians(), 0.0);
        assert!(
            energy(r) > 4.0 * energy(l),
            "a source at −90° is louder in the right ear"
        );
    }

    #[test]
    fn malformed_tables_are_errors() {
        assert!(HrirTable::parse(b"nope").is_err());
        assert!(HrirTable::parse(&KEMAR_TABLE[..100]).is_err());
    }
}
