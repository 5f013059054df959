//! The seven procedural sounds: names, determinism, loopability, and distinctness (a nearest-
//! centroid classifier on spectrogram features tells them apart on unseen seeds).

use crona_acoustics::spectrogram::Spectrogrammer;
use crona_acoustics::{BLOCK_LEN, SPECTROGRAM_SHAPE, Sound, SoundClip};

#[test]
fn names_and_categories_round_trip() {
    for sound in Sound::ALL {
        assert_eq!(Sound::from_name(sound.name()).expect("known"), sound);
        assert_eq!(Sound::for_category(sound.category()).expect("known"), sound);
    }
    assert_eq!(
        Sound::for_category("chest_of_drawers").expect("known"),
        Sound::DrawerPull
    );
    let err = Sound::for_category("piano")
        .expect_err("unknown")
        .to_string();
    assert!(
        err.contains("piano") && err.contains("chest_of_drawers"),
        "{err}"
    );
    assert!(Sound::from_name("meow").is_err());
}

#[test]
fn clips_are_deterministic_whole_seconds_and_quiet_at_the_loop_point() {
    for sound in Sound::ALL {
        let clip = sound.synthesize(3);
        assert_eq!(
            clip,
            sound.synthesize(3),
            "{sound}: same seed, same samples"
        );
        assert_ne!(clip, sound.synthesize(4), "{sound}: the seed matters");
        assert_eq!(clip.samples().len(), sound.seconds() * BLOCK_LEN);
        assert!((2..=4).contains(&clip.seconds()));
        let peak = clip.samples().iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(peak > 0.05 && peak <= 0.95, "{sound}: peak {peak}");
        // Seamless loop: both ends are (near) silent.
        let edge = |s: &[f32]| s.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let s = clip.samples();
        assert!(
            edge(&s[..160]) < 0.02 * peak.max(1e-6) + 1e-4,
            "{sound}: start"
        );
        assert!(
            edge(&s[s.len() - 160..]) < 0.02 * peak.max(1e-6) + 1e-4,
            "{sound}: end"
        );
        assert_eq!(
            clip.second(clip.seconds() as u64),
            clip.second(0),
            "step t plays second t mod length"
        );
    }
}

/// Per-clip feature: mean and standard deviation over frames of every pooled frequency row of
/// the (left-channel) spectrogram, averaged over the clip's seconds, each half normalised.
fn features(clip: &SoundClip, spec: &Spectrogrammer) -> Vec<f32> {
    let [_, rows, cols] = SPECTROGRAM_SHAPE;
    let mut acc = vec![0.0f32; 2 * rows];
    for second in 0..clip.seconds() {
        let mono = clip.second(second as u64);
        let wave: Vec<f32> = mono.iter().chain(mono).copied().collect();
        let s = spec.compute(&wave).expect("right length");
        for r in 0..rows {
            let row = &s[r * cols..(r + 1) * cols];
            let mean = row.iter().sum::<f32>() / cols as f32;
            let var = row.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / cols as f32;
            acc[r] += mean / clip.seconds() as f32;
            acc[rows + r] += var.sqrt() / clip.seconds() as f32;
        }
    }
    // Shape, not loudness: each half scaled to unit length.
    for half in acc.chunks_mut(rows) {
        let norm = half.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
        half.iter_mut().for_each(|v| *v /= norm);
    }
    acc
}

#[test]
fn a_nearest_centroid_classifier_tells_the_seven_apart() {
    let spec = Spectrogrammer::new();
    let train_seeds = 0..4u64;
    let centroids: Vec<Vec<f32>> = Sound::ALL
        .iter()
        .map(|s| {
            let feats: Vec<Vec<f32>> = train_seeds
                .clone()
                .map(|seed| features(&s.synthesize(seed), &spec))
                .collect();
            (0..feats[0].len())
                .map(|i| feats.iter().map(|f| f[i]).sum::<f32>() / feats.len() as f32)
                .collect()
        })
        .collect();
    let mut correct = 0;
    let mut total = 0;
    for (truth, sound) in Sound::ALL.iter().enumerate() {
        for seed in 100..104u64 {
            let f = features(&sound.synthesize(seed), &spec);
            let predicted = centroids
                .iter()
                .map(|c| c.iter().zip(&f).map(|(a, b)| (a - b).powi(2)).sum::<f32>())
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|p| p.0);
            total += 1;
            if predicted == Some(truth) {
                correct += 1;
            } else {
                println!(
                    "{sound} seed {seed} classified as {:?}",
                    predicted.map(|p| Sound::ALL[p])
                );
            }
        }
    }
    println!("{correct}/{total} correct");
    assert_eq!(correct, total);
}

#[test]
fn wav_files_round_trip_and_resample() {
    let dir = tempfile::tempdir().expect("temp dir");
    let clip = Sound::CoinDrop.synthesize(1);
    let path = dir.path().join("coin.wav");
    crona_acoustics::write_wav(&path, &[clip.samples()]).expect("writes");
    assert_eq!(SoundClip::from_wav(&path).expect("reads"), clip);
    // A 44.1 kHz stereo 16-bit file: 1 kHz tone, 0.5 s → padded to one second at 16 kHz.
    let path = dir.path().join("tone.wav");
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 44_100,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&path, spec).expect("create");
    for n in 0..22_050 {
        let v =
            (0.5 * (std::f32::consts::TAU * 1000.0 * n as f32 / 44_100.0).sin() * 32767.0) as i16;
        w.write_sample(v).expect("write");
        w.write_sample(v).expect("write");
    }
    w.finalize().expect("finalize");
    let tone = SoundClip::from_wav(&path).expect("reads");
    assert_eq!(tone.seconds(), 1);
    let s = &tone.samples()[2000..6000];
    let rms = (s.iter().map(|v| v * v).sum::<f32>() / s.len() as f32).sqrt();
    assert!((rms - 0.5 / 2f32.sqrt()).abs() < 0.02, "rms {rms}");
    // Zero crossings of a 1 kHz tone at 16 kHz: 2 per ms.
    let crossings = s.windows(2).filter(|w| w[0] <= 0.0 && w[1] > 0.0).count();
    assert!((248..=252).contains(&crossings), "{crossings}");
    let missing = SoundClip::from_wav(dir.path().join("missing.wav"))
        .expect_err("missing file")
        .to_string();
    assert!(missing.contains("missing.wav"));
}
