//! One rendered observation end to end: scene → responses (cached) → binaural IRs → streaming
//! convolution of two sources → spectrogram, checked for shape, determinism, a golden checksum,
//! and the cache's behaviour.

use std::sync::Arc;

use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, BinauralRenderer, CacheKey, Materials,
    PropagationParams, RenderParams, ResponseCache, SPECTROGRAM_SHAPE, Sound, SourceStream,
    build_responses, mix_step, spectrogram,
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

/// Renders steps 0..3 for two sources heard at (1, 1, 1.25) facing +y; returns the last
/// step's wave and spectrogram.
fn observe(cache: Option<&ResponseCache>) -> (Vec<f32>, Vec<f32>) {
    let (scene, hash) = room();
    let params = PropagationParams {
        rays: 500,
        seed: 11,
        ..PropagationParams::default()
    };
    let sources = [[3.5, 1.0, 0.85], [4.2, 3.3, 1.0]];
    let listener = [1.0, 1.0, 1.25];
    let responses = build_responses(&scene, &hash, &sources, &[listener], &params, cache, false)
        .expect("responses");
    let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
    let heading = std::f32::consts::FRAC_PI_2;
    let clips = [Sound::Silverware, Sound::DrippingSink].map(|s| Arc::new(s.synthesize(5)));
    let mut streams: Vec<SourceStream> = clips
        .iter()
        .zip(&responses)
        .map(|(clip, per_receiver)| {
            let mut stream =
                SourceStream::new(Arc::clone(clip), renderer.ir_len()).expect("stream");
            stream
                .set_ir(&renderer.render(&per_receiver[0], heading).expect("renders"))
                .expect("fits");
            stream
        })
        .collect();
    let mut last = None;
    for step in 0..3 {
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
    // PROPAGATION_MODEL_VERSION when the propagation model does). Last re-blessed when the
    // renderer's real FFTs became pair FFTs (the same spectra to rounding; responses unchanged).
    assert_eq!(checksum(&spec), GOLDEN_SPECTROGRAM);
}

const GOLDEN_SPECTROGRAM: &str = "f7634817bf2e3c75";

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
    owned::<SourceStream>();
}
