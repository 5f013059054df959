//! `crona audio sounds|render`: listen to the benchmark's sounds and to what an agent hears.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::{Args, Subcommand};
use crona_acoustics::{
    AcousticGeometry, AcousticScene, BinauralRenderer, Materials, PropagationParams, RenderParams,
    SPECTROGRAM_SHAPE, Sound, SoundClip, SourceStream, mix_step, spectrogram, write_wav,
};
use crona_sim::acoustic::{EAR_HEIGHT_M, acoustic_scene};
use crona_sim::world::benchmark_world;

#[derive(Debug, Subcommand)]
pub enum AudioCommand {
    /// Write the seven benchmark sounds as WAV (16 kHz) and their spectrograms as PNG.
    Sounds {
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Synthesis seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Render what a listener hears from one source: binaural WAV and spectrogram picture.
    Render(RenderArgs),
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Benchmark scene (ignored with --free-field).
    #[arg(long, default_value = "ranch")]
    scene: String,
    /// Listener X,Y,HEADING_DEG (metres; degrees counter-clockwise from +x: at 0, +y is left).
    #[arg(long, allow_hyphen_values = true)]
    listener: String,
    /// Source X,Y (metres), at --source-height.
    #[arg(long, allow_hyphen_values = true)]
    source: String,
    /// Source height, metres.
    #[arg(long, default_value_t = 1.0)]
    source_height: f32,
    /// A built-in sound (dragging_chair, silverware, camera_shutter, dripping_sink, coin_drop,
    /// drawer_pull, creaking_bed) or a WAV file.
    #[arg(long, default_value = "camera_shutter")]
    sound: String,
    /// Output WAV (stereo, 16 kHz).
    #[arg(long)]
    out: PathBuf,
    /// Also draw the first second's 2×65×26 spectrogram.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Render without the scene (direct path only, for checks).
    #[arg(long)]
    free_field: bool,
}

pub fn run(command: AudioCommand) -> anyhow::Result<()> {
    match command {
        AudioCommand::Sounds { out, seed } => sounds(&out, seed),
        AudioCommand::Render(a) => render(a),
    }
}

fn sounds(out: &PathBuf, seed: u64) -> anyhow::Result<()> {
    if out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        anyhow::bail!(
            "--out {}: crona audio sounds writes seven WAV and PNG files into a folder; give a folder (e.g. out/sounds)",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for sound in Sound::ALL {
        let clip = sound.synthesize(seed);
        let samples = clip.samples();
        let wav = out.join(format!("{}.wav", sound.name()));
        write_wav(&wav, &[samples])?;
        let second = &samples[..16_000.min(samples.len())];
        let mut both = second.to_vec();
        both.extend_from_slice(second);
        let png = out.join(format!("{}.png", sound.name()));
        let [_, rows, cols] = SPECTROGRAM_SHAPE;
        let mono = &spectrogram(&both)?[..rows * cols];
        let title = format!("{}: spectrogram of the first second (mono)", sound.name());
        write_spectrogram_figure(&png, mono, &title, &["sound"])?;
        println!(
            "{:<15} {} s  {}  {}",
            sound.name(),
            clip.seconds(),
            wav.display(),
            png.display()
        );
    }
    Ok(())
}

/// Writes one or two channels of a pooled 65 × 26 spectrogram (`crona_acoustics::spectrogram`)
/// as a figure with a title, named panels, kHz and seconds axes and a colour bar.
fn write_spectrogram_figure(
    path: &std::path::Path,
    values: &[f32],
    title: &str,
    channel_names: &[&str],
) -> anyhow::Result<()> {
    use crona_acoustics::spectrogram::{HOP, N_FFT, POOL};
    let [_, rows, cols] = SPECTROGRAM_SHAPE;
    let rate = crona_acoustics::SAMPLE_RATE_HZ as f32;
    let axes = crona_render::SpectrogramAxes {
        title,
        channel_names,
        max_hz: (rows * POOL) as f32 * rate / N_FFT as f32,
        seconds: (cols * POOL * HOP) as f32 / rate,
        value_label: "log(1 + |STFT|)",
    };
    let png = crona_render::spectrogram_figure(values, channel_names.len(), rows, cols, 6, &axes)?;
    std::fs::write(path, png).with_context(|| format!("writing {}", path.display()))
}

fn parse_floats<const N: usize>(text: &str, what: &str) -> anyhow::Result<[f32; N]> {
    let values: Vec<f32> = text
        .split(',')
        .map(|v| v.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what} `{text}`: expected {N} comma-separated numbers"))?;
    anyhow::ensure!(
        values.len() == N && values.iter().all(|v| v.is_finite()),
        "{what} `{text}`: expected {N} comma-separated finite numbers"
    );
    Ok(std::array::from_fn(|i| values[i]))
}

/// Says on stderr when a point lies off the scene's floor (farther than a grid step from
/// every navigable node): sound rendered there comes through walls or from outside the
/// building, which is rarely what was meant.
fn warn_if_outside(world: &crona_sim::world::World, scene: &str, flag: &str, xy: [f32; 2]) {
    let grid = world.grid();
    let nearest = (0..grid.len() as u32)
        .map(|n| {
            let p = grid.position_m(n);
            ((p[0] - xy[0]).powi(2) + (p[1] - xy[1]).powi(2)).sqrt()
        })
        .fold(f32::INFINITY, f32::min);
    if nearest > 1.0 {
        eprintln!(
            "crona audio render: warning: {flag} {},{} is {nearest:.1} m from the nearest navigable point of {scene}: it is outside the scene or inside a wall or object (`crona scenes render {scene} --out out/{scene}.png` shows the floor)",
            xy[0], xy[1]
        );
    }
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    let [lx, ly, heading_deg] = parse_floats::<3>(&args.listener, "--listener")?;
    let [sx, sy] = parse_floats::<2>(&args.source, "--source")?;
    let wav_ext = args.out.extension().and_then(|e| e.to_str());
    if !wav_ext.is_some_and(|e| e.eq_ignore_ascii_case("wav")) {
        anyhow::bail!(
            "--out {}: crona audio render writes WAV; give a file name ending in .wav (e.g. {})",
            args.out.display(),
            args.out.with_extension("wav").display()
        );
    }
    super::create_parent(&args.out)?;
    if let Some(png) = &args.png {
        super::require_png(png, "--png")?;
    }
    let clip = match Sound::from_name(&args.sound) {
        Ok(sound) => sound.synthesize(0),
        Err(_) if std::path::Path::new(&args.sound).exists() => SoundClip::from_wav(&args.sound)?,
        Err(e) => anyhow::bail!("--sound: {e} (or give a WAV file path)"),
    };
    let scene = if args.free_field {
        AcousticScene::new(&AcousticGeometry::default(), Materials::builtin())?
    } else {
        let world = benchmark_world(&args.scene)?;
        for (flag, xy) in [("--listener", [lx, ly]), ("--source", [sx, sy])] {
            warn_if_outside(&world, &args.scene, flag, xy);
        }
        acoustic_scene(&world)?
    };
    let listener = [lx, ly, EAR_HEIGHT_M];
    let source = [sx, sy, args.source_height];
    let response =
        crona_acoustics::propagate(&scene, source, listener, &PropagationParams::default())?;
    let renderer = BinauralRenderer::new(RenderParams::default())?;
    let ir = renderer.render(&response, heading_deg.to_radians())?;
    let mut streams = vec![SourceStream::new(Arc::new(clip.clone()), ir.len())?];
    streams[0].set_ir(&ir)?;
    let (mut left, mut right) = (Vec::new(), Vec::new());
    let mut first = None;
    // The whole clip, plus one second for the tail to ring out.
    for step in 0..=clip.seconds() as u64 {
        if step == clip.seconds() as u64 {
            streams[0].set_silent(true);
        }
        let [l, r] = mix_step(&mut streams, step)?;
        if first.is_none() {
            let mut both = l.clone();
            both.extend_from_slice(&r);
            first = Some(both);
        }
        left.extend_from_slice(&l);
        right.extend_from_slice(&r);
    }
    write_wav(&args.out, &[&left, &right])?;
    let energy = |x: &[f32]| x.iter().map(|v| v * v).sum::<f32>();
    let (el, er) = (energy(&left), energy(&right));
    let db = |e: f32| 10.0 * (e.max(1e-20) / left.len() as f32).log10();
    println!(
        "wrote {} ({:.1} s stereo): {} arrivals, level left {:.1} dB, right {:.1} dB (re full scale), left/right level {:+.1} dB",
        args.out.display(),
        left.len() as f32 / 16_000.0,
        response.arrivals.len(),
        db(el),
        db(er),
        10.0 * (el.max(1e-20) / er.max(1e-20)).log10()
    );
    if let (Some(path), Some(wave)) = (&args.png, first) {
        let title = format!(
            "{}: listener at {} (x m, y m, heading°), source at {} m, first second",
            args.sound, args.listener, args.source
        );
        write_spectrogram_figure(
            path,
            &spectrogram(&wave)?,
            &title,
            &["left ear", "right ear"],
        )?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
