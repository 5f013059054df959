//! Streaming FFT convolution of a mono source with a binaural IR, one block (1 s) at a time,
//! carrying the tail of earlier blocks (overlap-add), and the per-step mix of several sources.
//!
//! This is not the observation agents hear (that is [`crate::observation`]): it plays a clip
//! once through IRs rendered in the time domain, at single precision, which is what writing
//! listenable audio wants (`crona audio render`), and it shares none of the observation's
//! code, which makes it the tests' oracle of the observation.

use std::sync::Arc;

use realfft::num_complex::Complex32;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use crate::binaural::BinauralIr;
use crate::error::{AcousticsError, Result};
use crate::signal::BLOCK_LEN;
use crate::sounds::SoundClip;

/// One second of binaural audio, `[left, right]`, each [`BLOCK_LEN`] samples.
pub type BinauralBlock = [Vec<f32>; 2];

/// Convolves successive blocks of one source with a binaural IR that may change between blocks
/// (the listener moved or turned): sound emitted earlier keeps ringing with the IR it was
/// emitted under, as the overlap-add tail carries it on.
pub struct StreamingConvolver {
    block_len: usize,
    ir_len: usize,
    fft_len: usize,
    forward: Arc<dyn RealToComplex<f32>>,
    inverse: Arc<dyn ComplexToReal<f32>>,
    ir_spectra: Option<[Vec<Complex32>; 2]>,
    tail: [Vec<f32>; 2],
    input: Vec<f32>,
    spectrum: Vec<Complex32>,
    product: Vec<Complex32>,
    output: Vec<f32>,
    scratch: Vec<Complex32>,
}

impl std::fmt::Debug for StreamingConvolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamingConvolver")
            .field("block_len", &self.block_len)
            .field("ir_len", &self.ir_len)
            .finish()
    }
}

impl StreamingConvolver {
    /// A convolver for blocks of `block_len` samples and IRs of at most `ir_len` samples.
    pub fn new(block_len: usize, ir_len: usize) -> Result<Self> {
        if block_len == 0 || ir_len == 0 || block_len > 1 << 22 || ir_len > 1 << 22 {
            return Err(AcousticsError::InvalidParameter {
                name: "block_len / ir_len",
                value: block_len.min(ir_len) as f64,
                allowed: "1 to 4 194 304 samples",
            });
        }
        let fft_len = (block_len + ir_len - 1).next_power_of_two();
        let mut planner = RealFftPlanner::<f32>::new();
        let forward = planner.plan_fft_forward(fft_len);
        let inverse = planner.plan_fft_inverse(fft_len);
        Ok(StreamingConvolver {
            block_len,
            ir_len,
            fft_len,
            input: forward.make_input_vec(),
            spectrum: forward.make_output_vec(),
            product: forward.make_output_vec(),
            output: inverse.make_output_vec(),
            scratch: vec![
                Complex32::ZERO;
                forward.get_scratch_len().max(inverse.get_scratch_len())
            ],
            forward,
            inverse,
            ir_spectra: None,
            tail: [vec![0.0; ir_len - 1], vec![0.0; ir_len - 1]],
        })
    }

    /// Sets the IR for the following blocks (longer IRs are an error, shorter ones are padded).
    pub fn set_ir(&mut self, ir: &BinauralIr) -> Result<()> {
        if ir.len() > self.ir_len || ir.right.len() != ir.left.len() {
            return Err(AcousticsError::WrongLength {
                what: "binaural IR",
                got: ir.len(),
                expected: self.ir_len,
            });
        }
        let mut spectra = [Vec::new(), Vec::new()];
        for (s, taps) in spectra.iter_mut().zip(ir.channels()) {
            self.input.iter_mut().for_each(|v| *v = 0.0);
            self.input[..taps.len()].copy_from_slice(taps);
            let mut out = self.forward.make_output_vec();
            self.forward
                .process(&mut self.input, &mut out)
                .expect("buffers made by the plan");
            *s = out;
        }
        self.ir_spectra = Some(spectra);
        Ok(())
    }

    /// Forgets the carried tail (a new episode).
    pub fn reset(&mut self) {
        self.tail
            .iter_mut()
            .for_each(|t| t.iter_mut().for_each(|v| *v = 0.0));
    }

    /// Convolves the next block and adds the result (this block's first `block_len` output
    /// samples plus the carried tail) into `out`. Without an IR the source is silent but the
    /// tail still plays out. Allocates nothing.
    pub fn process_add(&mut self, block: &[f32], out: &mut BinauralBlock) -> Result<()> {
        if block.len() != self.block_len {
            return Err(AcousticsError::WrongLength {
                what: "source block",
                got: block.len(),
                expected: self.block_len,
            });
        }
        for o in out.iter() {
            if o.len() != self.block_len {
                return Err(AcousticsError::WrongLength {
                    what: "output block",
                    got: o.len(),
                    expected: self.block_len,
                });
            }
        }
        let scale = 1.0 / self.fft_len as f32;
        let have_ir = self.ir_spectra.is_some();
        if have_ir {
            self.input.iter_mut().for_each(|v| *v = 0.0);
            self.input[..self.block_len].copy_from_slice(block);
            self.forward
                .process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
                .expect("buffers made by the plan");
        }
        let n_tail = self.ir_len - 1;
        for ear in 0..2 {
            if let Some(spectra) = &self.ir_spectra {
                for ((p, s), h) in self
                    .product
                    .iter_mut()
                    .zip(&self.spectrum)
                    .zip(&spectra[ear])
                {
                    *p = s * h;
                }
                self.inverse
                    .process_with_scratch(&mut self.product, &mut self.output, &mut self.scratch)
                    .expect("buffers made by the plan");
                self.output.iter_mut().for_each(|v| *v *= scale);
            } else {
                self.output.iter_mut().for_each(|v| *v = 0.0);
            }
            // y = this block's convolution + carried tail; emit the first block_len samples.
            let tail = &mut self.tail[ear];
            for (y, t) in self.output.iter_mut().zip(tail.iter()) {
                *y += t;
            }
            for (o, y) in out[ear].iter_mut().zip(&self.output) {
                *o += y;
            }
            let carried = self.block_len + n_tail;
            for (i, t) in tail.iter_mut().enumerate() {
                let at = self.block_len + i;
                *t = if at < carried { self.output[at] } else { 0.0 };
            }
        }
        Ok(())
    }
}

/// One sounding source of a listener: its clip and its convolver state.
#[derive(Debug)]
pub struct SourceStream {
    clip: Arc<SoundClip>,
    convolver: StreamingConvolver,
    silent: bool,
}

impl SourceStream {
    /// A stream of `clip` (1 s blocks) for IRs of at most `ir_len` samples.
    pub fn new(clip: Arc<SoundClip>, ir_len: usize) -> Result<Self> {
        Ok(SourceStream {
            clip,
            convolver: StreamingConvolver::new(BLOCK_LEN, ir_len)?,
            silent: false,
        })
    }

    /// Sets the IR for the current listener state (call when the listener moves or turns).
    pub fn set_ir(&mut self, ir: &BinauralIr) -> Result<()> {
        self.convolver.set_ir(ir)
    }

    /// Silences the source from the next step on (a found target); its tail still rings out.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Forgets the carried tail (new episode).
    pub fn reset(&mut self) {
        self.convolver.reset();
        self.silent = false;
    }

    /// Plays another clip from now on, forgetting the tail (a new episode with another source);
    /// keeps the convolver's FFT plans and buffers.
    pub fn set_clip(&mut self, clip: Arc<SoundClip>) {
        self.clip = clip;
        self.reset();
    }

    /// Adds step `step`'s second of this source (second `step mod clip seconds`) into `out`
    /// (allocates nothing).
    pub fn render_step_add(&mut self, step: u64, out: &mut BinauralBlock) -> Result<()> {
        if self.silent {
            static SILENCE: [f32; BLOCK_LEN] = [0.0; BLOCK_LEN];
            return self.convolver.process_add(&SILENCE, out);
        }
        let clip = Arc::clone(&self.clip);
        self.convolver.process_add(clip.second(step), out)
    }
}

/// Mixes several sources for one listener step: the sum of each source's convolved second.
pub fn mix_step(streams: &mut [SourceStream], step: u64) -> Result<BinauralBlock> {
    let mut out = [vec![0.0; BLOCK_LEN], vec![0.0; BLOCK_LEN]];
    mix_step_into(streams, step, &mut out)?;
    Ok(out)
}

/// [`mix_step`] into a caller-owned block (overwritten; allocates nothing).
pub fn mix_step_into(
    streams: &mut [SourceStream],
    step: u64,
    out: &mut BinauralBlock,
) -> Result<()> {
    out.iter_mut()
        .for_each(|c| c.iter_mut().for_each(|v| *v = 0.0));
    for s in streams {
        s.render_step_add(step, out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streaming_equals_direct_convolution_across_blocks() {
        let block = 64;
        let ir = BinauralIr {
            left: (0..150).map(|i| (i as f32 * 0.37).sin()).collect(),
            right: (0..150).map(|i| if i == 3 { 1.0 } else { 0.0 }).collect(),
        };
        let signal: Vec<f32> = (0..block * 5)
            .map(|i| ((i * 7919) % 13) as f32 - 6.0)
            .collect();
        let mut conv = StreamingConvolver::new(block, 150).expect("valid sizes");
        conv.set_ir(&ir).expect("fits");
        let mut streamed: [Vec<f32>; 2] = [Vec::new(), Vec::new()];
        for chunk in signal.chunks(block) {
            let mut out = [vec![0.0; block], vec![0.0; block]];
            conv.process_add(chunk, &mut out).expect("right lengths");
            streamed[0].extend(&out[0]);
            streamed[1].extend(&out[1]);
        }
        for (ear, taps) in ir.channels().into_iter().enumerate() {
            for n in 0..signal.len() {
                let expected: f32 = (0..taps.len())
                    .filter(|&k| k <= n)
                    .map(|k| taps[k] * signal[n - k])
                    .sum();
                assert!(
                    (streamed[ear][n] - expected).abs() < 1e-3,
                    "ear {ear} sample {n}"
                );
            }
        }
        let mut out = [vec![0.0; block], vec![0.0; block]];
        assert!(conv.process_add(&[0.0; 3], &mut out).is_err());
    }
}
