//! The binaural audio sensor in the env: shape, determinism across thread counts, left/right,
//! found targets falling silent.
#![allow(clippy::unwrap_used)]

use crona_sim::acoustic::acoustic_scene;
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::TeamPreset;
use crona_sim::sensors::audio::{
    AUDIO_LEN, AudioConfig, DEFAULT_IR_CACHE_MB, Listener, audio_world,
};
use crona_sim::task::runner::AgentPose;
use crona_sim::world::benchmark_world;

fn audio_bytes(threads: usize) -> Vec<u8> {
    let mut config = EnvConfig::new("studio", 6, TeamPreset::Crona.agents());
    config.seed = 17;
    config.threads = Some(threads);
    let mut env = SimVecEnv::new(&config).unwrap();
    let mut out = env
        .reset(None)
        .unwrap()
        .observation("audio")
        .unwrap()
        .as_bytes()
        .to_vec();
    let mut policy = RandomPolicy::new(2);
    let mut actions = vec![0u8; 12];
    for _ in 0..25 {
        policy.act(&mut actions);
        let b = env.step(&actions).unwrap();
        out.extend_from_slice(b.observation("audio").unwrap().as_bytes());
        let finals = b
            .final_observations
            .iter()
            .find(|t| t.spec.name == "audio")
            .unwrap();
        for i in 0..6 {
            if b.done(i) {
                out.extend_from_slice(
                    &finals.as_bytes()[i * AUDIO_LEN * 4..(i + 1) * AUDIO_LEN * 4],
                );
            }
        }
    }
    out
}

#[test]
fn audio_observations_are_spectrograms_identical_across_thread_counts() {
    let config = EnvConfig::new("studio", 6, TeamPreset::Crona.agents());
    let mut env = SimVecEnv::new(&config).unwrap();
    let batch = env.reset(None).unwrap();
    let audio = batch.observation("audio").unwrap();
    assert_eq!(
        audio.spec.shape,
        vec![6, 1, 2, 65, 26],
        "only agent 0 of a CRONA team hears"
    );
    assert_eq!(audio.spec.agents, Some(vec![0]));
    let values = audio.f32s().unwrap();
    assert!(values.iter().all(|v| v.is_finite() && *v >= 0.0));
    // Clips start at a per-episode offset and some seconds of a clip are quiet (the shutter
    // clicks once in two seconds), so check the team of envs, not each one.
    assert!(
        values.iter().sum::<f32>() > 1.0,
        "the envs hear their targets"
    );
    let one = audio_bytes(1);
    assert!(one == audio_bytes(2), "1 vs 2 threads differ");
    assert!(one == audio_bytes(1), "two runs differ");
}

/// A picture of the studio (its camera-shutter clip is two seconds long).
fn picture_of(world: &crona_sim::World) -> usize {
    world
        .target_objects()
        .iter()
        .find(|t| t.category == crona_sim::scene::Category::Picture)
        .unwrap()
        .object
}

/// Energy of the left and right halves of a spectrogram.
fn ears(spectrogram: &[f32]) -> (f32, f32) {
    let (l, r) = spectrogram.split_at(AUDIO_LEN / 2);
    (l.iter().sum(), r.iter().sum())
}

#[test]
fn a_source_on_the_left_is_louder_in_the_left_ear_and_turning_swaps_the_ears() {
    let world = benchmark_world("studio").unwrap();
    let picture = picture_of(&world);
    let audio = audio_world(&world, &[picture], &AudioConfig::default()).unwrap();
    let source =
        crona_sim::acoustic::source_point(&acoustic_scene(&world).unwrap(), &world, picture);
    // The node and heading that put the picture most squarely on the listener's left, 1.5–3 m
    // away (farther, in a 5 × 6 m room, reflections from the wall beside the listener can
    // balance the ears).
    let mut best = (0u32, 0u8, f32::NEG_INFINITY);
    for node in 0..world.grid().len() as u32 {
        let [x, y] = world.grid().position_m(node);
        let (dx, dy) = (source[0] - x, source[1] - y);
        let d = (dx * dx + dy * dy).sqrt();
        for h in 0..4u8 {
            let theta = h as f32 * std::f32::consts::FRAC_PI_2;
            // Left component in the agent frame: (−sin θ, cos θ) · (dx, dy), per metre.
            let left = (-theta.sin() * dx + theta.cos() * dy) / d;
            if (1.5..3.0).contains(&d) && left > best.2 {
                best = (node, h, left);
            }
        }
    }
    let (node, heading, _) = best;
    let hear = |heading: u8| {
        let mut listener = Listener::default();
        listener.reset(&audio, &[picture], 0);
        let mut out = vec![0.0; AUDIO_LEN];
        // Two seconds, so the second one has its tail carried in.
        for t in 0..2 {
            listener.observe(&audio, AgentPose { node, heading }, t, &[false], &mut out);
        }
        ears(&out)
    };
    let (l, r) = hear(heading);
    assert!(l > r * 1.05, "source on the left: left {l} right {r}");
    let (l2, r2) = hear((heading + 2) & 3);
    assert!(r2 > l2 * 1.05, "turned around: left {l2} right {r2}");
}

#[test]
fn a_found_target_falls_silent_and_cached_hearing_equals_computed() {
    let world = benchmark_world("studio").unwrap();
    let picture = picture_of(&world);
    // An acoustics instance of its own (its own disk cache), so no other test fills its
    // observation cache meanwhile.
    let config = AudioConfig {
        cache_dir: Some(
            std::env::temp_dir().join(format!("crona-audio-test-{}", std::process::id())),
        ),
        ..AudioConfig::default()
    };
    let audio = audio_world(&world, &[picture], &config).unwrap();
    let pose = AgentPose {
        node: 3,
        heading: 1,
    };
    let mut listener = Listener::default();
    listener.reset(&audio, &[picture], 0);
    let mut computed = [vec![0.0; AUDIO_LEN], vec![0.0; AUDIO_LEN]];
    audio.clear_caches();
    let start = audio.cache_lookups();
    // The whole two-second clip, computed (the node's IRs rendered once, then found).
    for (t, out) in computed.iter_mut().enumerate() {
        listener.observe(&audio, pose, t as u32, &[false], out);
    }
    let lookups = audio.cache_lookups().since(&start);
    assert_eq!((lookups.ir_misses, lookups.ir_hits), (1, 1));
    assert_eq!(
        (lookups.observation_misses, lookups.observation_hits),
        (2, 0)
    );
    let heard: f32 = computed.iter().flatten().sum();
    assert!(heard > 1.0, "heard {heard}");
    assert_eq!(audio.cached_observations(), 2);
    // The same (pose, clip second) again: from the cache, the same bytes; the clip loops.
    let mut again = vec![0.0; AUDIO_LEN];
    for t in 0..4u32 {
        listener.observe(&audio, pose, t, &[false], &mut again);
        assert_eq!(again, computed[t as usize % 2], "step {t}");
    }
    assert_eq!(audio.cached_observations(), 2);
    let lookups = audio.cache_lookups().since(&start);
    assert_eq!(
        (lookups.observation_misses, lookups.observation_hits),
        (2, 4)
    );
    assert_eq!(lookups.observation_hit_rate(), Some(4.0 / 6.0));
    // Found: silence.
    listener.observe(&audio, pose, 4, &[true], &mut again);
    assert!(
        again.iter().all(|&v| v == 0.0),
        "a found target falls silent"
    );
}

/// An IR cache of two sets (1 MB) visited over three nodes evicts on every render, and renders
/// into the buffers of the sets it evicted: what is heard must not change.
#[test]
fn renders_into_recycled_ir_buffers_hear_the_same() {
    let world = benchmark_world("studio").unwrap();
    let picture = picture_of(&world);
    let dir = std::env::temp_dir().join(format!("crona-audio-recycle-{}", std::process::id()));
    let config = |ir_cache_mb| AudioConfig {
        cache_dir: Some(dir.clone()),
        ir_cache_mb,
        ..AudioConfig::default()
    };
    let tiny = audio_world(&world, &[picture], &config(1)).unwrap();
    let roomy = audio_world(&world, &[picture], &config(DEFAULT_IR_CACHE_MB)).unwrap();
    let mut listeners = [Listener::default(), Listener::default()];
    for (listener, audio) in listeners.iter_mut().zip([&tiny, &roomy]) {
        listener.reset(audio, &[picture], 7);
    }
    let start = tiny.cache_lookups();
    let (mut a, mut b) = (vec![0.0; AUDIO_LEN], vec![0.0; AUDIO_LEN]);
    for t in 0..12u32 {
        // Back and forth over three nodes, so sets are evicted and rendered again.
        let pose = AgentPose {
            node: [0, 5, 9][t as usize % 3],
            heading: (t % 4) as u8,
        };
        tiny.clear_observations();
        roomy.clear_observations();
        listeners[0].observe(&tiny, pose, t, &[false], &mut a);
        listeners[1].observe(&roomy, pose, t, &[false], &mut b);
        assert_eq!(a, b, "step {t}");
    }
    let lookups = tiny.cache_lookups().since(&start);
    assert!(
        lookups.ir_misses > 3,
        "evicted and rendered again: {lookups:?}"
    );
}

#[test]
fn frequency_domain_hearing_equals_time_domain_streaming_convolution() {
    use std::sync::Arc;

    use crona_acoustics::{
        BinauralRenderer, PropagationParams, RenderParams, SourceStream, propagate, spectrogram,
    };

    let world = benchmark_world("studio").unwrap();
    // The bed's creak sounds in every second of its clip (the shutter's does not), so every
    // comparison below is between two loud seconds.
    let bed = world
        .target_objects()
        .iter()
        .find(|t| t.category == crona_sim::scene::Category::Bed)
        .unwrap()
        .object;
    let audio = audio_world(&world, &[bed], &AudioConfig::default()).unwrap();
    let scene = acoustic_scene(&world).unwrap();
    let source = crona_sim::acoustic::source_point(&scene, &world, bed);
    let pose = AgentPose {
        node: 7,
        heading: 2,
    };
    let [x, y] = world.grid().position_m(pose.node);
    let response = propagate(
        &scene,
        source,
        [x, y, crona_sim::acoustic::EAR_HEIGHT_M],
        &PropagationParams::default(),
    )
    .unwrap();
    let renderer = BinauralRenderer::new(RenderParams::default()).unwrap();
    let ir = renderer.render(&response, std::f32::consts::PI).unwrap();
    let clip = Arc::new(
        crona_sim::acoustic::sound_of(crona_sim::scene::Category::Bed)
            .unwrap()
            .synthesize(0),
    );
    let seconds = clip.seconds() as u64;
    let mut listener = Listener::default();
    listener.reset(&audio, &[bed], 0);
    for t in 0..seconds as u32 {
        let mut ours = vec![0.0; AUDIO_LEN];
        listener.observe(&audio, pose, t, &[false], &mut ours);
        assert!(ours.iter().sum::<f32>() > 1.0, "step {t} is heard");
        // The same second by streaming convolution of the looped clip from three seconds back;
        // the clip offset is the listener's, so compare against every second of the clip.
        let mut best = f32::INFINITY;
        for second in 0..seconds {
            let mut stream = SourceStream::new(clip.clone(), ir.len()).unwrap();
            stream.set_ir(&ir).unwrap();
            let mut scratch = [vec![0.0; 16_000], vec![0.0; 16_000]];
            for back in [3u64, 2, 1] {
                stream
                    .render_step_add(second + seconds * 4 - back, &mut scratch)
                    .unwrap();
            }
            let mut block = [vec![0.0; 16_000], vec![0.0; 16_000]];
            stream.render_step_add(second, &mut block).unwrap();
            let mut wave = block[0].clone();
            wave.extend_from_slice(&block[1]);
            let theirs = spectrogram(&wave).unwrap();
            let diff = ours
                .iter()
                .zip(&theirs)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            best = best.min(diff);
        }
        // The env hears through IR spectra cached at half precision (2⁻¹¹ relative per bin):
        // about 5e-4 here, against 6e-7 through single-precision spectra.
        assert!(best < 1e-3, "step {t}: largest difference {best}");
    }
}

#[test]
fn the_raw_waveform_is_the_second_the_spectrogram_was_made_from() {
    let team = crona_sim::sensors::parse_team("pose+audio+audio_wave,pose+depth").unwrap();
    let mut config = EnvConfig::new("studio", 3, team);
    config.seed = 4;
    let mut env = SimVecEnv::new(&config).unwrap();
    env.reset(None).unwrap();
    let mut policy = RandomPolicy::new(5);
    let mut actions = vec![0u8; 6];
    for step in 0..6 {
        policy.act(&mut actions);
        let b = env.step(&actions).unwrap();
        let wave = b.observation("audio_wave").unwrap();
        assert_eq!(wave.spec.shape, vec![3, 1, 2, 16_000]);
        let spec = b.observation("audio").unwrap().f32s().unwrap();
        for i in 0..3 {
            let w = &wave.f32s().unwrap()[i * 32_000..(i + 1) * 32_000];
            let again = crona_acoustics::spectrogram(w).unwrap();
            assert_eq!(
                &spec[i * AUDIO_LEN..(i + 1) * AUDIO_LEN],
                &again[..],
                "step {step}, env {i}"
            );
        }
    }
}
