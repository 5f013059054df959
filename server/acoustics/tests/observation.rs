//! One observation end to end: scene → responses (cached) → soundscape → what a listener
//! hears of two sources, checked for shape, determinism, a golden checksum, the caches'
//! behaviour, and against the streaming convolver (`convolve`, the independent oracle).

use std::sync::Arc;

use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, BinauralRenderer, CacheKey, DEFAULT_IR_CACHE_MB,
    Ears, Materials, PropagationParams, RenderParams, Response, ResponseCache, SPECTROGRAM_SHAPE,
    Sound, Sounding, Soundscape, SourceStream, build_responses, mix_step, spectrogram,
};

fn room() -> (AcousticScene, [u8; 32]) {
    let m = Materials::builtin();
    let mut geometry = AcousticGeometry::default();
    geometry.push_shoebox(
        [0.0, 0.0, 0.0],
        [5.0, 4.0, 2.7],
        0.15,
        m.by_label("wall").expect("known"),
    );
    geometry.boxes.push(AcousticBox::new(
        [3.5, 1.0, 0.4],
        [0.6, 0.4, 0.4],
        0.3,
        m.by_label("table").expect("known"),
    ));
    let hash = geometry.content_hash();
    (AcousticScene::new(&geometry, m).expect("valid"), hash)
}

const SOUNDS: [Sound; 2] = [Sound::Silverware, Sound::DrippingSink];
/// The third step: by then the tail of the earlier seconds is in, as in the steady state.
const STEP: u64 = 2;

/// Responses of the two sources at the one listener, (1, 1, 1.25).
fn responses(cache: Option<&ResponseCache>) -> Vec<Vec<Response>> {
    let (scene, hash) = room();
    let params = PropagationParams {
        rays: 500,
        seed: 11,
        ..PropagationParams::default()
    };
    let sources = [[3.5, 1.0, 0.85], [4.2, 3.3, 1.0]];
    let listener = [1.0, 1.0, 1.25];
    build_responses(&scene, &hash, &sources, &[listener], &params, cache, false).expect("responses")
}

/// What the listener hears facing +y (heading 1) at step [`STEP`]: wave and spectrogram.
fn observe(cache: Option<&ResponseCache>) -> (Vec<f32>, Vec<f32>) {
    let clips = SOUNDS.map(|s| s.synthesize(5));
    let scape = Soundscape::new(responses(cache), &clips, DEFAULT_IR_CACHE_MB).expect("builds");
    let sounding: Vec<Sounding> = (0..2)
        .map(|source| Sounding {
            source,
            second: (STEP % scape.seconds(source as usize) as u64) as u32,
        })
        .collect();
    let mut ears = Ears::default();
    ears.hear_wave(&scape, 0, 1, &sounding).expect("hears");
    let heard = (ears.waveform().to_vec(), ears.spectrogram().to_vec());
    // Again, from the observation cache, in another order: the same bytes.
    let reversed: Vec<Sounding> = sounding.iter().rev().copied().collect();
    ears.hear(&scape, 0, 5, &reversed).expect("hears");
    assert_eq!(ears.spectrogram(), &heard.1[..]);
    assert_eq!(scape.cache_lookups().observation_hits, 1);
    heard
}

/// The same by the streaming convolver: steps 0..=STEP of both clips through the IRs rendered
/// in the time domain, at single precision.
fn observe_by_streaming(cache: Option<&ResponseCache>) -> (Vec<f32>, Vec<f32>) {
    let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
    let heading = std::f32::consts::FRAC_PI_2;
    let mut streams: Vec<SourceStream> = SOUNDS
        .iter()
        .zip(&responses(cache))
        .map(|(sound, per_receiver)| {
            let mut stream = SourceStream::new(Arc::new(sound.synthesize(5)), renderer.ir_len())
                .expect("stream");
            stream
                .set_ir(&renderer.render(&per_receiver[0], heading).expect("renders"))
                .expect("fits");
            stream
        })
        .collect();
    let mut last = None;
    for step in 0..=STEP {
        last = Some(mix_step(&mut streams, step).expect("mixes"));
    }
    let block = last.expect("three steps");
    let wave: Vec<f32> = block.iter().flatten().copied().collect();
    let spec = spectrogram(&wave).expect("2 × 16000");
    (wave, spec)
}

fn checksum(values: &[f32]) -> String {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    blake3::hash(&bytes).to_hex()[..16].to_owned()
}

#[test]
fn observation_shape_determinism_and_golden_checksum() {
    let (wave, spec) = observe(None);
    assert_eq!(wave.len(), 2 * 16_000);
    assert_eq!(spec.len(), SPECTROGRAM_SHAPE.iter().product::<usize>());
    assert!(spec.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(spec.iter().any(|&v| v > 0.01), "the sources are audible");
    let (wave2, spec2) = observe(None);
    assert_eq!(wave, wave2, "same seed → identical bytes");
    assert_eq!(spec, spec2);
    println!("wave {} spectrogram {}", checksum(&wave), checksum(&spec));
    // Golden: regenerate deliberately when the output changes (and bump
    // PROPAGATION_MODEL_VERSION when the propagation model does).
    assert_eq!(checksum(&spec), GOLDEN_SPECTROGRAM);
    // The oracle's own golden, so that it cannot drift with what it checks. Last re-blessed
    // when the renderer's real FFTs became pair FFTs (the same spectra to rounding).
    assert_eq!(
        checksum(&observe_by_streaming(None).1),
        GOLDEN_STREAMING_SPECTROGRAM
    );
}

const GOLDEN_SPECTROGRAM: &str = "1fec8da9ebb25a20";
const GOLDEN_STREAMING_SPECTROGRAM: &str = "f7634817bf2e3c75";

#[test]
fn the_observation_equals_streaming_convolution() {
    let (wave, spec) = observe(None);
    let (theirs_wave, theirs) = observe_by_streaming(None);
    let largest = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max)
    };
    // The observation hears through IR spectra at half precision (2⁻¹¹ relative per bin);
    // the streaming convolver through single-precision IRs rendered in the time domain.
    let peak = theirs_wave.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(largest(&wave, &theirs_wave) < 2e-3 * peak.max(1e-6));
    assert!(
        largest(&spec, &theirs) < 3e-3,
        "{}",
        largest(&spec, &theirs)
    );
}

#[test]
fn the_cache_returns_what_was_built_and_rejects_damaged_files() {
    let dir = tempfile::tempdir().expect("temp dir");
    let cache = ResponseCache::new(dir.path()).expect("cache dir");
    let built = observe(Some(&cache));
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("dir").count(),
        2,
        "one file per source"
    );
    let cached = observe(Some(&cache));
    assert_eq!(
        built, cached,
        "cache hits reproduce the observation exactly"
    );

    let (_, hash) = room();
    let params = PropagationParams {
        rays: 500,
        seed: 11,
        ..PropagationParams::default()
    };
    let key = CacheKey::new(&hash, [3.5, 1.0, 0.85], &[[1.0, 1.0, 1.25]], &params);
    assert_ne!(
        key,
        CacheKey::new(
            &hash,
            [3.5, 1.0, 0.85],
            &[[1.0, 1.0, 1.25]],
            &PropagationParams {
                seed: 12,
                ..params.clone()
            }
        )
    );
    assert_ne!(
        key,
        CacheKey::new(&[0; 32], [3.5, 1.0, 0.85], &[[1.0, 1.0, 1.25]], &params)
    );
    assert!(cache.load(&key).expect("valid file").is_some());
    let path = cache.path_for(&key);
    let mut bytes = std::fs::read(&path).expect("file");
    let last = bytes.len() - 1;
    bytes[last] ^= 0xff;
    std::fs::write(&path, &bytes).expect("write");
    assert!(matches!(
        cache.load(&key),
        Err(crona_acoustics::AcousticsError::CorruptCache { .. })
    ));
    std::fs::write(&path, b"junk").expect("write");
    assert!(matches!(
        cache.load(&key),
        Err(crona_acoustics::AcousticsError::CorruptCache { .. })
    ));
    assert!(
        cache
            .load(&CacheKey([7; 32]))
            .expect("absent is fine")
            .is_none()
    );
}

#[test]
fn shared_types_are_send_and_sync() {
    fn shared<T: Send + Sync>() {}
    fn owned<T: Send>() {}
    shared::<AcousticScene>();
    shared::<Materials>();
    shared::<crona_acoustics::SourceTrace>();
    shared::<BinauralRenderer>();
    shared::<crona_acoustics::Spectrogrammer>();
    shared::<crona_acoustics::Response>();
    shared::<Soundscape>();
    owned::<Ears>();
    owned::<SourceStream>();
}
