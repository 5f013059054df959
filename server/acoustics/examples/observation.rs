//! Audio observations end to end, as crona-sim makes them: boxes → scene → responses (cached)
//! → a soundscape of two sources → what a listener facing +y hears in steps 0..3; writes each
//! step's wave (WAV) and spectrogram (PNG), and the binaural IR of the first source (WAV).
//!
//! `cargo run -p crona-acoustics --example observation -- OUT_DIR`

use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, BinauralRenderer, DEFAULT_IR_CACHE_MB, Ears,
    Materials, PropagationParams, RenderParams, ResponseCache, Sound, Sounding, Soundscape,
    build_responses, write_spectrogram_png, write_wav,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "observation".into()),
    );
    std::fs::create_dir_all(&out)?;
    let materials = Materials::builtin();
    // A 5 m × 4 m × 2.7 m room with gypsum walls and a wooden table.
    let mut geometry = AcousticGeometry::default();
    geometry.push_shoebox(
        [0.0, 0.0, 0.0],
        [5.0, 4.0, 2.7],
        0.15,
        materials.by_label("wall")?,
    );
    geometry.boxes.push(AcousticBox::new(
        [3.5, 1.0, 0.4],
        [0.6, 0.4, 0.4],
        0.3,
        materials.by_label("table")?,
    ));
    let scene = AcousticScene::new(&geometry, materials)?;

    let sources = [scene.lift_out_of_solids([3.5, 1.0, 0.4]), [4.2, 3.3, 1.0]];
    let listener = [1.0, 1.0, 1.25];
    let heading_rad = std::f32::consts::FRAC_PI_2;
    let cache = ResponseCache::new(out.join("cache"))?;
    let params = PropagationParams::default();
    let responses = build_responses(
        &scene,
        &geometry.content_hash(),
        &sources,
        &[listener],
        &params,
        Some(&cache),
        true,
    )?;

    let renderer = BinauralRenderer::new(RenderParams::default())?;
    let ir = renderer.render(&responses[0][0], heading_rad)?;
    write_wav(out.join("ir.wav"), &ir.channels())?;

    let clips = [Sound::Silverware, Sound::DrippingSink].map(|s| s.synthesize(0));
    let scape = Soundscape::new(responses, &clips, DEFAULT_IR_CACHE_MB)?;
    let mut ears = Ears::default();
    for step in 0..3u32 {
        // Each source plays second `step` of its looped clip.
        let sounding: Vec<Sounding> = (0..2)
            .map(|source| Sounding {
                source,
                second: step % scape.seconds(source as usize) as u32,
            })
            .collect();
        // Receiver 0 (the one listener), heading 1 (a quarter turn: facing +y).
        ears.hear_wave(&scape, 0, 1, &sounding)?;
        let (left, right) = ears.waveform().split_at(crona_acoustics::BLOCK_LEN);
        write_wav(out.join(format!("step{step}.wav")), &[left, right])?;
        write_spectrogram_png(out.join(format!("step{step}.png")), ears.spectrogram(), 6)?;
    }
    println!("wrote {}", out.display());
    Ok(())
}
