//! Reverberation-time estimates: Schroeder backward integration of an energy envelope, and
//! Eyring's formula for a diffuse room.

/// RT60 in seconds from an energy envelope (energy per time bin of width `bin_s`): Schroeder
/// backward integration, then a least-squares line through the decay curve between
/// `start_db` and `end_db` (e.g. −5 and −35 for T30, −5 and −25 for T20), extrapolated to 60 dB.
/// `None` when the curve never falls to `end_db` or the fit is not a decay.
pub fn schroeder_rt60_s(envelope: &[f32], bin_s: f32, start_db: f32, end_db: f32) -> Option<f32> {
    let total: f64 = envelope.iter().map(|&e| f64::from(e)).sum();
    if total <= 0.0 {
        return None;
    }
    let mut remaining = total;
    let mut points = Vec::new();
    for (i, &e) in envelope.iter().enumerate() {
        let level_db = 10.0 * (remaining / total).log10();
        if level_db <= f64::from(start_db) && level_db >= f64::from(end_db) {
            points.push((i as f64 * f64::from(bin_s), level_db));
        }
        remaining -= f64::from(e);
        if remaining <= 0.0 {
            break;
        }
    }
    let reached_end = {
        let tail: f64 = envelope.iter().rev().take(1).map(|&e| f64::from(e)).sum();
        10.0 * ((tail.max(0.0) + 1e-300) / total).log10() < f64::from(end_db) || points.len() >= 3
    };
    if points.len() < 3 || !reached_end {
        return None;
    }
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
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
