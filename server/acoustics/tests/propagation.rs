//! Physical checks of propagation: reverberation time, spreading, transmission, reciprocity,
//! determinism.

use crona_acoustics::propagate::air_attenuation_per_m;
use crona_acoustics::propagate::decay::{eyring_rt60_s, schroeder_rt60_s};
use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, BAND_COUNT, Materials, PropagationParams,
    SourceTrace, propagate,
};

const ABSORPTION: [f32; BAND_COUNT] = [0.08, 0.12, 0.16, 0.22, 0.3, 0.4];

fn uniform_materials() -> Materials {
    let a = ABSORPTION.map(|v| v.to_string()).join(", ");
    Materials::from_toml_str(&format!(
        "bands_hz = [125, 250, 500, 1000, 2000, 4000]\n[materials.uniform]\nlabels = [\"wall\"]\n\
         absorption = [{a}]\nscattering = [0.7, 0.7, 0.7, 0.7, 0.7, 0.7]\n\
         transmission = [0, 0, 0, 0, 0, 0]\n"
    ))
    .expect("valid table")
}

#[test]
fn shoebox_rt60_matches_eyring_per_band() {
    let materials = uniform_materials();
    let id = materials.by_name("uniform").expect("known");
    let (lx, ly, lz) = (7.0f32, 5.0f32, 3.0f32);
    let mut geometry = AcousticGeometry::default();
    geometry.push_shoebox([0.0, 0.0, 0.0], [lx, ly, lz], 0.2, id);
    let scene = AcousticScene::new(&geometry, &materials).expect("valid scene");
    let params = PropagationParams {
        rays: 4000,
        duration_s: 2.0,
        ..PropagationParams::default()
    };
    let response =
        propagate(&scene, [1.5, 1.2, 1.4], [5.1, 3.3, 1.6], &params).expect("propagates");
    let (volume, surface) = (lx * ly * lz, 2.0 * (lx * ly + lx * lz + ly * lz));
    let air = air_attenuation_per_m();
    for band in 0..BAND_COUNT {
        let expected = eyring_rt60_s(volume, surface, ABSORPTION[band], air[band], 343.0);
        let envelope = response.energy_envelope(band);
        let t30 =
            schroeder_rt60_s(&envelope, params.late_bin_s, -5.0, -35.0).expect("decays 35 dB");
        let error = (t30 - expected) / expected;
        println!(
            "band {band}: T30 {t30:.3} s, Eyring {expected:.3} s, error {:+.1} %",
            100.0 * error
        );
        assert!(
            error.abs() < 0.10,
            "band {band}: T30 {t30} s vs Eyring {expected} s"
        );
    }
}

fn free_field() -> AcousticScene {
    AcousticScene::new(&AcousticGeometry::default(), Materials::builtin()).expect("free field")
}

#[test]
fn direct_path_falls_6_db_per_doubling() {
    let scene = free_field();
    let distances = [1.0f32, 2.0, 4.0, 8.0, 16.0];
    let gains = |air_absorption| -> Vec<[f32; BAND_COUNT]> {
        let params = PropagationParams {
            air_absorption,
            ..PropagationParams::default()
        };
        distances
            .iter()
            .map(|&d| {
                let r =
                    propagate(&scene, [0.0, 0.0, 1.5], [d, 0.0, 1.5], &params).expect("propagates");
                assert!(
                    r.late.total_per_band().iter().all(|&e| e == 0.0),
                    "free field has no late field"
                );
                r.direct().expect("direct path").gain_per_band
            })
            .collect()
    };
    let (dry, with_air) = (gains(false), gains(true));
    let air_db_per_km = crona_acoustics::propagate::AIR_ABSORPTION_DB_PER_KM;
    for (i, pair) in dry.windows(2).enumerate() {
        for band in 0..BAND_COUNT {
            let drop_db = 10.0 * (pair[0][band] / pair[1][band]).log10();
            assert!(
                (drop_db - 6.0).abs() <= 0.2,
                "band {band}: {drop_db} dB per doubling"
            );
            // Air adds its ISO 9613-1 attenuation over the extra distance.
            let air_drop_db = 10.0 * (with_air[i][band] / with_air[i + 1][band]).log10() - drop_db;
            let expected = air_db_per_km[band] * (distances[i + 1] - distances[i]) / 1000.0;
            assert!(
                (air_drop_db - expected).abs() < 1e-3,
                "band {band}: air {air_drop_db} dB vs {expected}"
            );
        }
    }
}

/// A wall of gypsum (x ∈ [−0.05, 0.05]) across the whole field, with an optional door gap
/// (1 m wide, y ∈ [−0.5, 0.5], 2.1 m high) and a carpet floor.
fn wall_scene(door: bool) -> AcousticScene {
    let m = Materials::builtin();
    let gypsum = m.by_name("gypsum_board").expect("known");
    let carpet = m.by_name("carpet").expect("known");
    let mut boxes = vec![AcousticBox::from_corners(
        [-20.0, -20.0, -0.2],
        [20.0, 20.0, 0.0],
        carpet,
    )];
    if door {
        boxes.push(AcousticBox::from_corners(
            [-0.05, -20.0, 0.0],
            [0.05, -0.5, 3.0],
            gypsum,
        ));
        boxes.push(AcousticBox::from_corners(
            [-0.05, 0.5, 0.0],
            [0.05, 20.0, 3.0],
            gypsum,
        ));
        boxes.push(AcousticBox::from_corners(
            [-0.05, -0.5, 2.1],
            [0.05, 0.5, 3.0],
            gypsum,
        ));
    } else {
        boxes.push(AcousticBox::from_corners(
            [-0.05, -20.0, 0.0],
            [0.05, 20.0, 3.0],
            gypsum,
        ));
    }
    AcousticScene::new(&AcousticGeometry::new(boxes), m).expect("valid scene")
}

#[test]
fn a_gypsum_wall_costs_its_transmission_loss_and_a_door_beats_it() {
    let params = PropagationParams::default();
    let (source, receiver) = ([-2.0, 0.2, 1.2], [2.5, -0.3, 1.5]);
    let open = propagate(&free_field(), source, receiver, &params).expect("propagates");
    let walled = propagate(&wall_scene(false), source, receiver, &params).expect("propagates");
    let door = propagate(&wall_scene(true), source, receiver, &params).expect("propagates");
    let tau = Materials::builtin()
        .get(Materials::builtin().by_name("gypsum_board").expect("known"))
        .expect("in range")
        .transmission;
    let (g_open, g_wall) = (
        open.direct().expect("direct").gain_per_band,
        walled.direct().expect("through the wall").gain_per_band,
    );
    let (e_wall, e_door) = (walled.total_energy_per_band(), door.total_energy_per_band());
    for band in 0..BAND_COUNT {
        let loss_db = 10.0 * (g_open[band] / g_wall[band]).log10();
        let expected_db = -10.0 * tau[band].log10();
        println!(
            "band {band}: wall TL {loss_db:.2} dB (τ says {expected_db:.2}); door/wall energy {:.1} dB",
            10.0 * (e_door[band] / e_wall[band]).log10()
        );
        assert!((loss_db - expected_db).abs() < 0.01, "band {band}");
        assert!(
            e_door[band] > 10.0 * e_wall[band],
            "band {band}: the door lets far more through"
        );
    }
}

fn furnished_room() -> AcousticScene {
    let m = Materials::builtin();
    let mut geometry = AcousticGeometry::default();
    geometry.push_shoebox(
        [0.0, 0.0, 0.0],
        [6.0, 4.5, 2.8],
        0.15,
        m.by_label("wall").expect("known"),
    );
    geometry.boxes.push(AcousticBox::new(
        [3.0, 2.0, 0.4],
        [0.8, 0.5, 0.4],
        0.4,
        m.by_label("table").expect("known"),
    ));
    geometry.boxes.push(AcousticBox::new(
        [1.0, 3.8, 0.3],
        [0.9, 0.5, 0.3],
        0.0,
        m.by_label("bed").expect("known"),
    ));
    AcousticScene::new(&geometry, m).expect("valid scene")
}

#[test]
fn responses_are_reciprocal_within_monte_carlo_noise() {
    let scene = furnished_room();
    let params = PropagationParams {
        rays: 4000,
        ..PropagationParams::default()
    };
    let (a, b) = ([1.2, 1.0, 1.3], [4.9, 3.1, 1.5]);
    let forward = propagate(&scene, a, b, &params).expect("propagates");
    let backward = propagate(&scene, b, a, &params).expect("propagates");
    let (ef, eb) = (
        forward.total_energy_per_band(),
        backward.total_energy_per_band(),
    );
    let (lf, lb) = (
        forward.late.total_per_band(),
        backward.late.total_per_band(),
    );
    for band in 0..BAND_COUNT {
        println!(
            "band {band}: total {:.4} vs {:.4}, late {:.4} vs {:.4}",
            ef[band], eb[band], lf[band], lb[band]
        );
        assert!(
            (ef[band] / eb[band] - 1.0).abs() < 0.05,
            "band {band}: total {} vs {}",
            ef[band],
            eb[band]
        );
        assert!(
            (lf[band] / lb[band] - 1.0).abs() < 0.10,
            "band {band}: late {} vs {}",
            lf[band],
            lb[band]
        );
    }
    let direct_f = forward.direct().expect("direct").gain_per_band;
    assert_eq!(direct_f, backward.direct().expect("direct").gain_per_band);
    let early = |r: &crona_acoustics::Response, order| {
        r.arrivals.iter().filter(|x| x.order == order).count()
    };
    assert_eq!(early(&forward, 1), early(&backward, 1));
    assert!(early(&forward, 1) >= 5, "walls, floor and ceiling reflect");
    assert!(early(&forward, 2) >= 10);
}

#[test]
fn same_seed_gives_identical_responses_whatever_the_thread_count() {
    let scene = furnished_room();
    let params = PropagationParams {
        rays: 1000,
        seed: 7,
        ..PropagationParams::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| {
                let trace = SourceTrace::new(&scene, [1.0, 1.0, 1.2], &params).expect("traces");
                trace
                    .responses_at(&scene, &[[4.0, 3.0, 1.5], [5.0, 1.0, 1.5]])
                    .expect("responses")
            })
    };
    let one = run(1);
    assert_eq!(one, run(3));
    let other_seed = propagate(
        &scene,
        [1.0, 1.0, 1.2],
        [4.0, 3.0, 1.5],
        &PropagationParams {
            seed: 8,
            ..params.clone()
        },
    )
    .expect("propagates");
    assert_ne!(one[0].late, other_seed.late, "the seed matters");
}

#[test]
fn bad_input_is_a_typed_error() {
    let scene = furnished_room();
    let params = PropagationParams::default();
    let inside_table = [3.0, 2.0, 0.4];
    assert!(matches!(
        propagate(&scene, inside_table, [1.0, 1.0, 1.5], &params),
        Err(crona_acoustics::AcousticsError::PointInsideSolid { what: "source", .. })
    ));
    let lifted = scene.lift_out_of_solids(inside_table);
    assert!(propagate(&scene, lifted, [1.0, 1.0, 1.5], &params).is_ok());
    let bad = PropagationParams {
        rays: 0,
        ..params.clone()
    };
    assert!(matches!(
        propagate(&scene, lifted, [1.0, 1.0, 1.5], &bad),
        Err(crona_acoustics::AcousticsError::InvalidParameter { name: "rays", .. })
    ));
    assert!(propagate(&scene, [f32::INFINITY, 0.0, 0.0], [1.0, 1.0, 1.5], &params).is_err());
}

#[test]
fn the_floor_reflection_arrives_from_below_at_the_image_source_delay() {
    let scene = furnished_room();
    let params = PropagationParams::default();
    let (source, receiver) = ([1.5, 1.0, 1.2], [4.5, 1.5, 1.5]);
    let response = propagate(&scene, source, receiver, &params).expect("propagates");
    // The floor's top face is z = 0: the image source is at z = −1.2.
    let image_distance = ((4.5f32 - 1.5).powi(2) + 0.5f32.powi(2) + (1.5f32 + 1.2).powi(2)).sqrt();
    let floor = response
        .arrivals
        .iter()
        .filter(|a| a.order == 1)
        .find(|a| (a.delay_s - image_distance / 343.0).abs() < 1e-6)
        .expect("a floor reflection");
    assert!(
        floor.elevation_rad() < -0.5,
        "from below: {}",
        floor.elevation_rad()
    );
    let direct = response.direct().expect("direct");
    assert!(floor.delay_s > direct.delay_s);
    // Specular gain: (1 − α)(1 − s) of gypsum over the image distance squared (and air).
    let gypsum = Materials::builtin()
        .get(Materials::builtin().by_label("wall").expect("known"))
        .expect("ok");
    for (band, air) in air_attenuation_per_m().iter().enumerate() {
        let expected = (1.0 - gypsum.absorption[band])
            * (1.0 - gypsum.scattering[band])
            * (-air * image_distance).exp()
            / image_distance.powi(2);
        assert!(
            (floor.gain_per_band[band] / expected - 1.0).abs() < 1e-4,
            "band {band}"
        );
    }
    assert!(
        response
            .arrivals
            .windows(2)
            .all(|w| w[0].delay_s <= w[1].delay_s),
        "sorted by delay"
    );
}

#[test]
fn late_energy_comes_from_the_side_of_the_reflective_wall() {
    // A dead room (α 0.9) whose −x wall is lined with a hard, diffusing panel (α 0.02, s 0.9).
    let materials = Materials::from_toml_str(
        "bands_hz = [125, 250, 500, 1000, 2000, 4000]\n\
         [materials.dead]\nlabels = [\"wall\"]\nabsorption = [0.9, 0.9, 0.9, 0.9, 0.9, 0.9]\n\
         scattering = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\ntransmission = [0, 0, 0, 0, 0, 0]\n\
         [materials.hard]\nlabels = [\"panel\"]\nabsorption = [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]\n\
         scattering = [0.9, 0.9, 0.9, 0.9, 0.9, 0.9]\ntransmission = [0, 0, 0, 0, 0, 0]\n",
    )
    .expect("valid table");
    let mut geometry = AcousticGeometry::default();
    geometry.push_shoebox(
        [0.0, 0.0, 0.0],
        [8.0, 6.0, 3.0],
        0.2,
        materials.by_name("dead").expect("known"),
    );
    geometry.boxes.push(AcousticBox::from_corners(
        [0.0, 0.0, 0.0],
        [0.1, 6.0, 3.0],
        materials.by_name("hard").expect("known"),
    ));
    let scene = AcousticScene::new(&geometry, &materials).expect("valid");
    // Source and receiver on a line parallel to the panel: the panel is at azimuth 180°.
    let response = propagate(
        &scene,
        [2.0, 1.5, 1.5],
        [2.0, 4.5, 1.5],
        &PropagationParams::default(),
    )
    .expect("propagates");
    let per_sector: Vec<f32> = (0..crona_acoustics::LATE_AZIMUTH_BINS)
        .map(|s| {
            (0..response.late.bins())
                .map(|i| response.late.energy_at(i, s, 2))
                .sum()
        })
        .collect();
    println!("late energy per sector (0° = +x, counter-clockwise): {per_sector:?}");
    let towards_panel = per_sector[3] + per_sector[4] + per_sector[5];
    let away = per_sector[7] + per_sector[0] + per_sector[1];
    assert!(towards_panel > 3.0 * away, "{towards_panel} vs {away}");
    // The brightest patch of the panel is opposite the source: seen from the receiver at about
    // atan2(−3, −1.9) ≈ 238°, i.e. sector 5 (225°), next to sector 4 (180°).
    let brightest = per_sector
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|p| p.0);
    assert!(matches!(brightest, Some(4 | 5)), "{brightest:?}");
}
