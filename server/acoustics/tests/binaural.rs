//! Binaural conventions: interaural time and level differences follow the source's side, and
//! turning the listener moves the source to the expected ear.

use crona_acoustics::{
    AcousticGeometry, AcousticScene, BinauralIr, BinauralRenderer, Materials, PropagationParams,
    RenderParams, propagate,
};

const SAMPLE_PERIOD_MS: f32 = 1000.0 / 16000.0;

fn free_field_ir(source: [f32; 3], heading_rad: f32) -> BinauralIr {
    let scene =
        AcousticScene::new(&AcousticGeometry::default(), Materials::builtin()).expect("free field");
    let response = propagate(
        &scene,
        source,
        [0.0, 0.0, 1.5],
        &PropagationParams::default(),
    )
    .expect("propagates");
    let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
    renderer.render(&response, heading_rad).expect("renders")
}

/// Lag of the right ear behind the left, ms (cross-correlation peak, parabolic refinement).
fn right_lag_ms(ir: &BinauralIr) -> f32 {
    let corr = |lag: i32| -> f32 {
        (0..ir.len() as i32)
            .filter_map(|n| {
                let m = n + lag;
                (m >= 0 && (m as usize) < ir.len())
                    .then(|| ir.left[n as usize] * ir.right[m as usize])
            })
            .sum()
    };
    let lags: Vec<(i32, f32)> = (-24..=24).map(|l| (l, corr(l))).collect();
    let (i, &(best, c0)) = lags
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .expect("lags");
    let (cm, cp) = (
        lags.get(i.wrapping_sub(1)).map_or(c0, |p| p.1),
        lags.get(i + 1).map_or(c0, |p| p.1),
    );
    let denom = cm - 2.0 * c0 + cp;
    let frac = if denom.abs() > 0.0 {
        0.5 * (cm - cp) / denom
    } else {
        0.0
    };
    (best as f32 + frac) * SAMPLE_PERIOD_MS
}

fn energy(x: &[f32]) -> f32 {
    x.iter().map(|v| v * v).sum()
}

#[test]
fn a_source_on_the_left_makes_the_right_ear_lag_and_quieter() {
    // Heading 0 looks along +x, so +y is on the left.
    let left = free_field_ir([0.0, 2.0, 1.5], 0.0);
    let lag = right_lag_ms(&left);
    println!(
        "source at +90°: right ear lags {lag:.3} ms, ILD {:.1} dB",
        10.0 * (energy(&left.left) / energy(&left.right)).log10()
    );
    assert!((0.6..=0.75).contains(&lag), "ITD {lag} ms");
    assert!(energy(&left.left) > 2.0 * energy(&left.right));

    let right = free_field_ir([0.0, -2.0, 1.5], 0.0);
    let lag = right_lag_ms(&right);
    assert!((-0.75..=-0.6).contains(&lag), "ITD {lag} ms");
    assert!(energy(&right.right) > 2.0 * energy(&right.left));
}

#[test]
fn turning_the_listener_moves_the_source_between_ears() {
    let source = [2.0, 0.0, 1.5];
    // Facing the source: no interaural lag.
    let front = free_field_ir(source, 0.0);
    assert!(right_lag_ms(&front).abs() < 0.1);
    // Turned left (+90°, facing +y): the source at +x is now on the right.
    let turned_left = free_field_ir(source, std::f32::consts::FRAC_PI_2);
    assert!(right_lag_ms(&turned_left) < -0.6);
    assert!(energy(&turned_left.right) > 2.0 * energy(&turned_left.left));
    // Turned right (−90°, facing −y): the source is on the left.
    let turned_right = free_field_ir(source, -std::f32::consts::FRAC_PI_2);
    assert!(right_lag_ms(&turned_right) > 0.6);
    assert!(energy(&turned_right.left) > 2.0 * energy(&turned_right.right));
}

#[test]
fn rendered_level_falls_6_db_per_doubling_in_free_field() {
    let energies: Vec<f32> = [1.0f32, 2.0, 4.0, 8.0]
        .iter()
        .map(|&d| {
            let ir = free_field_ir([d * 0.6, d * 0.8, 1.5], 0.0);
            energy(&ir.left) + energy(&ir.right)
        })
        .collect();
    for pair in energies.windows(2) {
        let ratio = pair[0] / pair[1];
        println!(
            "rendered energy ratio per doubling {ratio:.3} ({:.2} dB)",
            10.0 * ratio.log10()
        );
        assert!((ratio / 4.0 - 1.0).abs() < 0.15, "ratio {ratio}");
    }
}

/// Analysis band weight with raised-cosine edges a sixth of an octave wide (brick-wall masks
/// ring for long and smear early energy into the tail).
fn band_weight(f: f32, lo: f32, hi: f32) -> f32 {
    let edge = |x: f32| {
        // 0 below −1/12 octave, 1 above +1/12 octave, raised cosine between.
        let t = ((x * 6.0) + 0.5).clamp(0.0, 1.0);
        0.5 - 0.5 * (std::f32::consts::PI * t).cos()
    };
    let rise = if lo <= 0.0 {
        1.0
    } else {
        edge((f.max(1e-3) / lo).log2())
    };
    let fall = if hi >= 8000.0 {
        1.0
    } else {
        edge((hi / f.max(1e-3)).log2())
    };
    rise * fall
}

/// The rendered late tail keeps the traced decay: per band, T30 of the rendered IR (both ears,
/// band-split by FFT masks) matches T20 of the response's energy envelope (within 10 %, 15 % in
/// the two lowest bands), and its band energy matches the response's within the HRTF's
/// colouration (0.4–1.6).
#[test]
fn the_rendered_tail_keeps_the_traced_reverberation_time() {
    use crona_acoustics::dsp::fft::real_fft_pair;
    use crona_acoustics::propagate::decay::schroeder_rt60_s;
    use crona_acoustics::{AcousticBox, BAND_CENTRES_HZ, BAND_COUNT};

    let m = Materials::builtin();
    let mut geometry = AcousticGeometry::default();
    geometry.push_shoebox(
        [0.0, 0.0, 0.0],
        [6.0, 5.0, 3.0],
        0.2,
        m.by_name("default").expect("known"),
    );
    geometry.boxes.push(AcousticBox::new(
        [2.0, 3.0, 0.5],
        [0.5, 0.5, 0.5],
        0.2,
        m.by_name("default").expect("known"),
    ));
    let scene = AcousticScene::new(&geometry, m).expect("valid");
    let params = PropagationParams {
        rays: 3000,
        ..PropagationParams::default()
    };
    let response =
        propagate(&scene, [1.2, 1.0, 1.2], [4.5, 3.9, 1.5], &params).expect("propagates");
    let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
    let ir = renderer.render(&response, 0.3).expect("renders");

    let n = ir.len().next_power_of_two() * 2;
    let (fwd, inv) = real_fft_pair(n);
    let bin = (params.late_bin_s * 16000.0) as usize;
    let mut envelopes = vec![vec![0.0f32; ir.len().div_ceil(bin)]; BAND_COUNT];
    for channel in ir.channels() {
        let mut x = fwd.make_input_vec();
        x[..channel.len()].copy_from_slice(channel);
        let mut spec = fwd.make_output_vec();
        fwd.process(&mut x, &mut spec).expect("fft");
        for (band, env) in envelopes.iter_mut().enumerate() {
            let lo = if band == 0 {
                0.0
            } else {
                (BAND_CENTRES_HZ[band - 1] * BAND_CENTRES_HZ[band]).sqrt()
            };
            let hi = if band + 1 == BAND_COUNT {
                8001.0
            } else {
                (BAND_CENTRES_HZ[band] * BAND_CENTRES_HZ[band + 1]).sqrt()
            };
            let mut masked: Vec<_> = spec
                .iter()
                .enumerate()
                .map(|(k, &c)| {
                    let f = k as f32 * 16000.0 / n as f32;
                    c * band_weight(f, lo, hi)
                })
                .collect();
            masked[0].im = 0.0;
            if let Some(last) = masked.last_mut() {
                last.im = 0.0;
            }
            let mut y = inv.make_output_vec();
            inv.process(&mut masked, &mut y).expect("ifft");
            for (i, v) in y.iter().take(ir.len()).enumerate() {
                env[i / bin] += (v / n as f32).powi(2);
            }
        }
    }
    let traced_total = response.total_energy_per_band();
    for band in 0..BAND_COUNT {
        let traced = schroeder_rt60_s(
            &response.energy_envelope(band),
            params.late_bin_s,
            -5.0,
            -25.0,
        )
        .expect("decays");
        let rendered =
            schroeder_rt60_s(&envelopes[band], params.late_bin_s, -5.0, -25.0).expect("decays");
        // Rendered energy per ear, averaged over the two ears (HRIRs have unit mean energy).
        let rendered_energy = envelopes[band].iter().sum::<f32>() / 2.0;
        println!(
            "band {band}: T20 traced {traced:.3} s, rendered {rendered:.3} s; energy traced {:.4}, rendered {rendered_energy:.4}",
            traced_total[band]
        );
        let lo = if band == 0 {
            0.0
        } else {
            (BAND_CENTRES_HZ[band - 1] * BAND_CENTRES_HZ[band]).sqrt()
        };
        let hi = if band + 1 == BAND_COUNT {
            8000.0
        } else {
            (BAND_CENTRES_HZ[band] * BAND_CENTRES_HZ[band + 1]).sqrt()
        };
        // A white (flat-gain) band carries its bandwidth's share of the energy.
        let ratio = rendered_energy / (traced_total[band] * (hi - lo) / 8000.0);
        println!("  rendered / traced band energy {ratio:.3}");
        // The two lowest bands hold few noise degrees of freedom: their T20 scatters more.
        let tolerance = if band < 2 { 0.15 } else { 0.10 };
        assert!(
            (rendered / traced - 1.0).abs() < tolerance,
            "band {band}: T20 {rendered} vs {traced}"
        );
        assert!(
            (0.4..1.6).contains(&ratio),
            "band {band}: energy ratio {ratio}"
        );
    }
}
