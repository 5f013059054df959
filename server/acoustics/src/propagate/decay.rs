//! Reverberation-time estimates: Schroeder backward integration of an energy envelope, and
//! Eyring's formula for a diffuse room.

/// RT60 in seconds from an energy envelope (energy per time bin of width `bin_s`): Schroeder
/// backward integration, then a least-squares line through the decay curve between
/// `start_db` and `end_db` (e.g. −5 and −35 for T30, −5 and −25 for T20), extrapolated to 60 dB.
/// `None` when the curve never falls to `end_db`, has fewer than 3 points in the range, or the
/// fit is not a decay.
pub fn schroeder_rt60_s(envelope: &[f32], bin_s: f32, start_db: f32, end_db: f32) -> Option<f32> {
    let total: f64 = envelope.iter().map(|&e| f64::from(e)).sum();
    if total <= 0.0 || bin_s.is_nan() || bin_s <= 0.0 {
        return None;
    }
    let mut remaining = total;
    let mut points = Vec::new();
    let mut reached_end = false;
    for (i, &e) in envelope.iter().enumerate() {
        let level_db = 10.0 * (remaining.max(0.0) / total).log10();
        if level_db < f64::from(end_db) {
            reached_end = true;
            break;
        }
        if level_db <= f64::from(start_db) {
            points.push((i as f64 * f64::from(bin_s), level_db));
        }
        remaining -= f64::from(e);
    }
    if !reached_end || points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(a, b), &(x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    let slope = sxy / sxx;
    (slope < 0.0).then(|| (-60.0 / slope) as f32)
}

/// Eyring's reverberation time in seconds of a room of `volume_m3` and surface `surface_m2`
/// with mean absorption `absorption`, air attenuation `air_per_m` (energy, 1/m) and speed of
/// sound `c_m_s`: `T = 24·ln(10)·V / (c·(−S·ln(1−α) + 4·m·V))`.
pub fn eyring_rt60_s(
    volume_m3: f32,
    surface_m2: f32,
    absorption: f32,
    air_per_m: f32,
    c_m_s: f32,
) -> f32 {
    let a = -surface_m2 * (1.0 - absorption).ln() + 4.0 * air_per_m * volume_m3;
    24.0 * std::f32::consts::LN_10 * volume_m3 / (c_m_s * a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exponential_decay_gives_its_rt60() {
        let (rt60, bin) = (0.8f32, 0.01f32);
        let envelope: Vec<f32> = (0..300)
            .map(|i| 10f32.powf(-6.0 * i as f32 * bin / rt60))
            .collect();
        let t30 = schroeder_rt60_s(&envelope, bin, -5.0, -35.0).expect("decays");
        assert!((t30 / rt60 - 1.0).abs() < 0.01, "{t30}");
        // Too short to fall 35 dB: no estimate.
        assert_eq!(schroeder_rt60_s(&envelope[..20], bin, -5.0, -35.0), None);
        assert_eq!(schroeder_rt60_s(&[0.0; 10], bin, -5.0, -35.0), None);
    }

    #[test]
    fn eyring_matches_sabine_for_small_absorption() {
        // Sabine: T = 0.161 V / (S α) at c = 343 m/s.
        let t = eyring_rt60_s(100.0, 130.0, 0.01, 0.0, 343.0);
        let sabine = 0.161 * 100.0 / (130.0 * 0.01);
        assert!((t / sabine - 1.0).abs() < 0.01, "{t} vs {sabine}");
    }
}
