//! The procedural synthesisers. Each draws from ChaCha8(seed, stream = sound index), writes a
//! whole-seconds clip, starts from silence and fades out its last 50 ms (so loops are seamless) and is normalised to
//! an RMS of 0.1 (peaks at most 0.95).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Sound;
use crate::signal::SAMPLE_RATE_HZ;

const FS: f32 = SAMPLE_RATE_HZ as f32;
const NYQUIST_GUARD_HZ: f32 = 7600.0;
const TARGET_RMS: f32 = 0.1;
const MAX_PEAK: f32 = 0.95;

/// RBJ-cookbook biquad, direct form I.
#[derive(Clone, Copy)]
struct Biquad {
    b: [f32; 3],
    a: [f32; 2],
    x: [f32; 2],
    y: [f32; 2],
}

impl Biquad {
    fn new(b: [f32; 3], a0: f32, a: [f32; 2]) -> Self {
        Biquad {
            b: b.map(|v| v / a0),
            a: a.map(|v| v / a0),
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    fn coefficients(f_hz: f32, q: f32) -> (f32, f32) {
        let w = std::f32::consts::TAU * f_hz.clamp(10.0, NYQUIST_GUARD_HZ) / FS;
        (w.cos(), w.sin() / (2.0 * q))
    }

    fn band_pass(f_hz: f32, q: f32) -> Self {
        let (c, alpha) = Self::coefficients(f_hz, q);
        Biquad::new([alpha, 0.0, -alpha], 1.0 + alpha, [-2.0 * c, 1.0 - alpha])
    }

    fn low_pass(f_hz: f32, q: f32) -> Self {
        let (c, alpha) = Self::coefficients(f_hz, q);
        Biquad::new(
            [(1.0 - c) / 2.0, 1.0 - c, (1.0 - c) / 2.0],
            1.0 + alpha,
            [-2.0 * c, 1.0 - alpha],
        )
    }

    fn high_pass(f_hz: f32, q: f32) -> Self {
        let (c, alpha) = Self::coefficients(f_hz, q);
        Biquad::new(
            [(1.0 + c) / 2.0, -(1.0 + c), (1.0 + c) / 2.0],
            1.0 + alpha,
            [-2.0 * c, 1.0 - alpha],
        )
    }

    fn process(&mut self, x: f32) -> f32 {
        let y = self.b[0] * x + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

struct Synth {
    rng: ChaCha8Rng,
    out: Vec<f32>,
}

impl Synth {
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        self.rng.random_range(lo..hi)
    }

    fn noise(&mut self) -> f32 {
        self.rng.random_range(-1.0f32..1.0)
    }

    fn index(t_s: f32) -> usize {
        (t_s.max(0.0) * FS) as usize
    }

    /// Adds a damped sinusoid starting at `t_s`.
    fn mode(&mut self, t_s: f32, freq_hz: f32, decay_s: f32, amp: f32) {
        if freq_hz >= NYQUIST_GUARD_HZ {
            return;
        }
        let phase0 = self.range(0.0, std::f32::consts::TAU);
        let start = Self::index(t_s);
        let len = ((decay_s * 7.0 * FS) as usize).min(self.out.len().saturating_sub(start));
        let w = std::f32::consts::TAU * freq_hz / FS;
        let k = (-1.0 / (decay_s * FS)).exp();
        let mut env = amp;
        for (i, o) in self.out[start..start + len].iter_mut().enumerate() {
            *o += env * (w * i as f32 + phase0).sin();
            env *= k;
        }
    }

    /// Adds an exponentially decaying noise burst through `filter`.
    fn burst(&mut self, t_s: f32, decay_s: f32, amp: f32, mut filter: Biquad) {
        let start = Self::index(t_s);
        let len = ((decay_s * 7.0 * FS) as usize).min(self.out.len().saturating_sub(start));
        let k = (-1.0 / (decay_s * FS)).exp();
        let mut env = amp;
        for i in 0..len {
            let x = self.noise();
            self.out[start + i] += env * filter.process(x);
            env *= k;
        }
    }

    fn finish(mut self) -> Vec<f32> {
        // Whatever still rings at the end fades out over 50 ms, so the loop point is seamless.
        let fade = Synth::index(0.05).min(self.out.len());
        let n = self.out.len();
        for (i, v) in self.out[n - fade..].iter_mut().enumerate() {
            *v *= 0.5 + 0.5 * (std::f32::consts::PI * (i + 1) as f32 / fade as f32).cos();
        }
        let rms =
            (self.out.iter().map(|v| v * v).sum::<f32>() / self.out.len().max(1) as f32).sqrt();
        let peak = self.out.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        if rms > 0.0 {
            let gain = (TARGET_RMS / rms).min(MAX_PEAK / peak.max(f32::MIN_POSITIVE));
            self.out.iter_mut().for_each(|v| *v *= gain);
        }
        self.out
    }
}

/// Raised-cosine attack/release envelope of a segment of `len` samples.
fn segment_envelope(i: usize, len: usize, ramp: usize) -> f32 {
    let ramp = ramp.min(len / 2).max(1);
    let x = if i < ramp {
        i as f32 / ramp as f32
    } else if i + ramp > len {
        (len - i) as f32 / ramp as f32
    } else {
        1.0
    };
    0.5 - 0.5 * (std::f32::consts::PI * x).cos()
}

fn dragging_chair(s: &mut Synth) {
    let end = s.out.len() as f32 / FS - 0.15;
    let mut t = s.range(0.05, 0.3);
    while t + 0.4 < end {
        let dur = s.range(0.5, 1.1).min(end - t);
        let centre = s.range(500.0, 900.0);
        let rate = s.range(18.0, 35.0);
        let (mut body, mut squeal, mut rumble) = (
            Biquad::band_pass(centre, 0.8),
            Biquad::band_pass(2.1 * centre, 3.0),
            Biquad::low_pass(120.0, 0.7),
        );
        let (start, len) = (Synth::index(t), Synth::index(dur));
        let mut phase = 0.0f32;
        for i in 0..len.min(s.out.len() - start) {
            phase += rate * (1.0 + 0.3 * s.noise()) / FS;
            let chatter = 0.25 + 0.75 * (std::f32::consts::PI * phase).sin().abs().powi(3);
            let x = s.noise();
            let v = body.process(x) + 0.5 * squeal.process(x) + 2.0 * rumble.process(x);
            s.out[start + i] += chatter * segment_envelope(i, len, 800) * v;
        }
        t += dur + s.range(0.2, 0.6);
    }
}

fn silverware(s: &mut Synth) {
    let clusters = 2 + (s.range(0.0, 2.0) as usize);
    for _ in 0..clusters {
        let t0 = s.range(0.05, 1.6);
        let impacts = 3 + (s.range(0.0, 4.0) as usize);
        for j in 0..impacts {
            let t = t0 + s.range(0.0, 0.25);
            let base = s.range(2400.0, 3600.0);
            let amp = s.range(0.4, 1.0) * 0.8f32.powi(j as i32);
            for (ratio, decay) in [(1.0, 0.25), (2.76, 0.12), (5.40, 0.06)] {
                let f = base * ratio * (1.0 + 0.03 * s.noise());
                let d = decay * s.range(0.6, 1.2);
                s.mode(t, f, d, amp);
            }
            s.burst(t, 0.004, 2.0 * amp, Biquad::high_pass(3000.0, 0.7));
        }
    }
}

fn camera_shutter(s: &mut Synth) {
    let shots = 1 + (s.range(0.0, 2.0) as usize);
    for k in 0..shots {
        let t = 0.2 + 0.7 * k as f32 + s.range(0.0, 0.4);
        let gap = s.range(0.06, 0.11);
        for (dt, amp) in [(0.0, 1.0), (gap, 0.8)] {
            s.burst(t + dt, 0.0015, 6.0 * amp, Biquad::high_pass(2000.0, 0.7));
            let ring = s.range(700.0, 1000.0);
            s.mode(t + dt, ring, 0.012, 0.5 * amp);
            let click = s.range(3500.0, 4500.0);
            s.mode(t + dt + 0.004, click, 0.006, 0.3 * amp);
        }
    }
}

fn dripping_sink(s: &mut Synth) {
    let end = s.out.len() as f32 / FS - 0.2;
    let mut t = s.range(0.1, 0.3);
    while t < end {
        s.burst(t, 0.0007, 1.0, Biquad::low_pass(4000.0, 0.7));
        // Bubble: pitch rises by ~60 % over its life (van den Doel's bubble model).
        let f0 = s.range(700.0, 1400.0);
        let decay = s.range(0.015, 0.04);
        let (start, len) = (Synth::index(t + 0.002), Synth::index(decay * 6.0));
        let mut phase = 0.0f32;
        for i in 0..len.min(s.out.len().saturating_sub(start)) {
            let time = i as f32 / FS;
            let f = f0 * (1.0 + 0.6 * time / (decay * 6.0));
            phase += std::f32::consts::TAU * f / FS;
            s.out[start + i] += 0.8 * (-time / decay).exp() * phase.sin();
        }
        t += s.range(0.35, 0.7);
    }
}

fn coin_drop(s: &mut Synth) {
    let base = s.range(1750.0, 1850.0);
    let ratios = [1.0, 1.6, 2.3, 3.3];
    let decays = [0.5, 0.35, 0.25, 0.15];
    let mut t = s.range(0.1, 0.3);
    let mut interval = s.range(0.18, 0.26);
    let shrink = s.range(0.6, 0.75);
    let mut amp = 1.0f32;
    while interval > 0.008 && t < 2.0 {
        for ((r, d), w) in ratios.iter().zip(decays).zip([1.0, 0.6, 0.4, 0.25]) {
            let a = amp * w * s.range(0.7, 1.0);
            s.mode(t, base * r, d, a);
        }
        s.burst(t, 0.001, 0.3 * amp, Biquad::high_pass(2500.0, 0.7));
        t += interval;
        interval *= shrink;
        amp *= 0.8;
    }
    // Settling spin: clicks at an accelerating rate, fading out.
    let spin = s.range(0.3, 0.5);
    let mut rate = 25.0f32;
    let t_end = t + spin;
    while t < t_end {
        let fade = (t_end - t) / spin;
        s.mode(t, base, 0.03, 0.3 * amp * fade);
        t += 1.0 / rate;
        rate *= 1.08;
    }
}

fn drawer_pull(s: &mut Synth) {
    let mut t = s.range(0.2, 0.5);
    let strokes = [(s.range(1.0, 1.6), 1.0f32), (s.range(0.6, 0.9), 0.7)];
    for (dur, gain) in strokes {
        let (mut slide, mut rumble) = (Biquad::low_pass(600.0, 0.7), Biquad::low_pass(100.0, 0.7));
        let mut judder = Biquad::band_pass(300.0, 4.0);
        let wobble = s.range(3.0, 6.0);
        let (start, len) = (Synth::index(t), Synth::index(dur));
        for i in 0..len.min(s.out.len() - start) {
            let time = i as f32 / FS;
            let x = s.noise();
            let pulse = if s.range(0.0, 1.0) < 10.0 / FS {
                30.0
            } else {
                0.0
            };
            let env = segment_envelope(i, len, 1600)
                * (0.7 + 0.3 * (std::f32::consts::TAU * wobble * time).sin());
            s.out[start + i] +=
                gain * env * (slide.process(x) + 3.0 * rumble.process(x) + judder.process(pulse));
        }
        let thump = t + dur;
        for (f, d) in [(80.0, 0.1), (160.0, 0.06), (240.0, 0.04)] {
            s.mode(thump, f, d, 0.6 * gain);
        }
        s.burst(thump, 0.003, 0.5 * gain, Biquad::low_pass(1500.0, 0.7));
        t = thump + s.range(0.4, 0.7);
    }
}

fn creaking_bed(s: &mut Synth) {
    let end = s.out.len() as f32 / FS - 0.2;
    let mut t = s.range(0.1, 0.4);
    while t + 0.4 < end {
        let dur = s.range(0.4, 0.9).min(end - t);
        let mut resonators = [
            Biquad::band_pass(s.range(450.0, 600.0), 10.0),
            Biquad::band_pass(s.range(1000.0, 1300.0), 10.0),
            Biquad::band_pass(s.range(1900.0, 2300.0), 8.0),
        ];
        let (r0, r1, r2) = (
            s.range(40.0, 60.0),
            s.range(90.0, 130.0),
            s.range(40.0, 70.0),
        );
        let (start, len) = (Synth::index(t), Synth::index(dur));
        let mut next_pulse = 0.0f32;
        for i in 0..len.min(s.out.len() - start) {
            let x = i as f32 / len as f32;
            // Stick-slip rate: rises then falls along the creak, with 10 % jitter per pulse.
            let rate = if x < 0.5 {
                r0 + (r1 - r0) * 2.0 * x
            } else {
                r1 + (r2 - r1) * (2.0 * x - 1.0)
            };
            let mut excitation = 0.0;
            if i as f32 >= next_pulse {
                excitation = s.range(0.6, 1.0) * 40.0;
                next_pulse += FS / (rate * (1.0 + 0.1 * s.noise()));
            }
            let v: f32 = resonators.iter_mut().map(|r| r.process(excitation)).sum();
            s.out[start + i] += segment_envelope(i, len, 400) * v;
        }
        t += dur + s.range(0.15, 0.5);
    }
}

pub(super) fn synthesize(sound: Sound, seed: u64, len: usize) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(Sound::ALL.iter().position(|&s| s == sound).unwrap_or(0) as u64);
    let mut synth = Synth {
        rng,
        out: vec![0.0; len],
    };
    match sound {
        Sound::DraggingChair => dragging_chair(&mut synth),
        Sound::Silverware => silverware(&mut synth),
        Sound::CameraShutter => camera_shutter(&mut synth),
        Sound::DrippingSink => dripping_sink(&mut synth),
        Sound::CoinDrop => coin_drop(&mut synth),
        Sound::DrawerPull => drawer_pull(&mut synth),
        Sound::CreakingBed => creaking_bed(&mut synth),
    }
    synth.finish()
}
