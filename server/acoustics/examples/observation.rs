//! One audio observation end to end, as crona-sim will do it: boxes → scene → responses (cached)
//! → binaural IRs for the listener's heading → one step of streaming convolution of two sources
//! → spectrogram; writes the wave (WAV), the spectrogram (PNG) and the binaural IR (WAV).
//!
//! `cargo run -p crona-acoustics --example observation -- OUT_DIR`

use std::sync::Arc;

use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, BinauralRenderer, Materials, PropagationParams,
    RenderParams, ResponseCache, Sound, SourceStream, build_responses, mix_step, spectrogram,
    write_spectrogram_png, write_wav,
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
    let mut streams = Vec::new();
    for (sound, per_receiver) in [Sound::Silverware, Sound::DrippingSink]
        .into_iter()
        .zip(&responses)
    {
        let ir = renderer.render(&per_receiver[0], heading_rad)?;
        if streams.is_empty() {
            write_wav(out.join("ir.wav"), &ir.channels())?;
        }
        let mut stream = SourceStream::new(Arc::new(sound.synthesize(0)), renderer.ir_len())?;
        stream.set_ir(&ir)?;
        streams.push(stream);
    }
    for step in 0..3 {
        let block = mix_step(&mut streams, step)?;
        let wave: Vec<f32> = block.iter().flatten().copied().collect();
        let spec = spectrogram(&wave)?;
        write_wav(out.join(format!("step{step}.wav")), &[&block[0], &block[1]])?;
        write_spectrogram_png(out.join(format!("step{step}.png")), &spec, 6)?;
    }
    println!("wrote {}", out.display());
    Ok(())
}
