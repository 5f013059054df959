//! Writes every procedural sound (WAV, 16 kHz mono) and the spectrogram of its first second
//! (PNG) to a folder: `cargo run -p crona-acoustics --example sounds -- OUT_DIR [SEED]`.

use crona_acoustics::{Sound, spectrogram, write_spectrogram_png, write_wav};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().unwrap_or_else(|| "sounds".into()));
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0);
    std::fs::create_dir_all(&out)?;
    for sound in Sound::ALL {
        let clip = sound.synthesize(seed);
        write_wav(out.join(format!("{sound}.wav")), &[clip.samples()])?;
        for second in 0..clip.seconds() {
            let mono = clip.second(second as u64);
            let wave: Vec<f32> = mono.iter().chain(mono).copied().collect();
            let spec = spectrogram(&wave)?;
            write_spectrogram_png(out.join(format!("{sound}_{second}.png")), &spec, 4)?;
        }
        println!("{sound}: {} s", clip.seconds());
    }
    Ok(())
}
