//! WAV input (hound; resampled to 16 kHz with rubato) and output (32-bit float).

use std::path::Path;

use rubato::audioadapter_buffers::direct::InterleavedSlice;
use rubato::{Async, FixedAsync, Resampler, SincInterpolationParameters, WindowFunction};

use crate::error::{AcousticsError, Result};
use crate::signal::SAMPLE_RATE_HZ;

pub(crate) fn read_mono_16k(path: &Path) -> Result<Vec<f32>> {
    let wav_err = |reason: String| AcousticsError::Wav {
        path: path.to_owned(),
        reason,
    };
    let mut reader = hound::WavReader::open(path).map_err(|e| wav_err(e.to_string()))?;
    let spec = reader.spec();
    let channels = usize::from(spec.channels.max(1));
    let interleaved: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Float => reader
            .samples::<f32>()
            .collect::<std::result::Result<_, _>>()
            .map_err(|e| wav_err(e.to_string()))?,
        hound::SampleFormat::Int => {
            let scale = 1.0 / (1u64 << (spec.bits_per_sample.clamp(1, 32) - 1)) as f32;
            reader
                .samples::<i32>()
                .map(|s| s.map(|v| v as f32 * scale))
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| wav_err(e.to_string()))?
        }
    };
    if interleaved.is_empty() {
        return Err(wav_err("no samples".into()));
    }
    let mono: Vec<f32> = interleaved
        .chunks(channels)
        .map(|frame| frame.iter().sum::<f32>() / channels as f32)
        .collect();
    if spec.sample_rate == SAMPLE_RATE_HZ {
        return Ok(mono);
    }
    resample(&mono, spec.sample_rate)
}

fn resample(mono: &[f32], rate_hz: u32) -> Result<Vec<f32>> {
    let err = |e: &dyn std::fmt::Display| AcousticsError::Resample(e.to_string());
    let ratio = f64::from(SAMPLE_RATE_HZ) / f64::from(rate_hz);
    let params = SincInterpolationParameters::new(128, WindowFunction::BlackmanHarris2);
    let mut resampler = Async::<f32>::new_sinc(ratio, 1.0, &params, 1024, 1, FixedAsync::Input)
        .map_err(|e| err(&e))?;
    let input = InterleavedSlice::new(mono, 1, mono.len()).map_err(|e| err(&e))?;
    let mut out = vec![0.0f32; resampler.process_all_needed_output_len(mono.len())];
    let frames = out.len();
    let mut output = InterleavedSlice::new_mut(&mut out, 1, frames).map_err(|e| err(&e))?;
    let (_, written) = resampler
        .process_all_into_buffer(&input, &mut output, mono.len(), None)
        .map_err(|e| err(&e))?;
    out.truncate(written);
    Ok(out)
}

/// Writes channels of equal length as a 32-bit float WAV file at 16 kHz.
pub fn write_wav(path: impl AsRef<Path>, channels: &[&[f32]]) -> Result<()> {
    let path = path.as_ref();
    let wav_err = |reason: String| AcousticsError::Wav {
        path: path.to_owned(),
        reason,
    };
    let len = channels.first().map_or(0, |c| c.len());
    if channels.is_empty() || channels.len() > 16 || channels.iter().any(|c| c.len() != len) {
        return Err(wav_err(format!(
            "need 1 to 16 channels of equal length, got {}",
            channels.len()
        )));
    }
    let spec = hound::WavSpec {
        channels: u16::try_from(channels.len()).unwrap_or(1),
        sample_rate: SAMPLE_RATE_HZ,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut writer = hound::WavWriter::create(path, spec).map_err(|e| wav_err(e.to_string()))?;
    for i in 0..len {
        for c in channels {
            writer
                .write_sample(c[i])
                .map_err(|e| wav_err(e.to_string()))?;
        }
    }
    writer.finalize().map_err(|e| wav_err(e.to_string()))
}
