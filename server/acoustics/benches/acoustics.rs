//! Propagation per (source, receiver) pair and per-step audio cost.
//!
//! `cargo bench -p crona-acoustics`. The scene is a Maze-sized grid of 4 m × 4 m rooms
//! (10 × 10 rooms, ≈ 1600 m²) with 1 m doors, carpet floors, acoustic-tile ceilings, gypsum
//! walls and a table per room.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use crona_acoustics::dsp::{HalfSpectrum, write_binaural_products};
use crona_acoustics::{
    BinauralRenderer, DEFAULT_IR_CACHE_MB, Ears, PropagationParams, RenderParams, Sound, Sounding,
    Soundscape, SourceTrace, Spectrogrammer,
};

#[path = "support/grid_scene.rs"]
mod grid_scene;
use grid_scene::{grid_scene, receivers};

fn propagation(c: &mut Criterion) {
    let scene = grid_scene();
    let params = PropagationParams::default();
    let source = [4.0 * 4.0 + 2.0, 4.0 * 4.0 + 2.0, 1.0];
    let mut group = c.benchmark_group("propagation");
    group.sample_size(10);
    group.bench_function("trace_source_2000_rays", |b| {
        b.iter(|| SourceTrace::new(&scene, black_box(source), &params).expect("traces"))
    });
    let trace = SourceTrace::new(&scene, source, &params).expect("traces");
    let receivers = receivers();
    let mut i = 0;
    group.bench_function("response_per_receiver", |b| {
        b.iter(|| {
            i = (i + 1) % receivers.len();
            trace
                .response_at(&scene, black_box(receivers[i]))
                .expect("response")
        })
    });
    let near = [source[0] + 1.0, source[1] + 0.5, 1.25];
    group.bench_function("response_same_room", |b| {
        b.iter(|| {
            trace
                .response_at(&scene, black_box(near))
                .expect("response")
        })
    });
    group.finish();
}

fn audio(c: &mut Criterion) {
    let scene = grid_scene();
    let params = PropagationParams::default();
    let listener = [17.0, 18.5, 1.25];
    let sources = [[18.8, 17.2, 0.8], [21.0, 19.0, 1.0], [14.5, 15.0, 1.0]];
    let responses: Vec<_> = sources
        .iter()
        .map(|&s| crona_acoustics::propagate(&scene, s, listener, &params).expect("response"))
        .collect();
    let renderer = BinauralRenderer::new(RenderParams::default()).expect("renderer");
    let mut group = c.benchmark_group("audio");
    group.bench_function("render_binaural_ir", |b| {
        b.iter(|| {
            renderer
                .render(black_box(&responses[0]), 0.7)
                .expect("renders")
        })
    });
    // What a hearing agent's IR-cache miss costs: a (source, node)'s four headings at once.
    let headings = [0.0, 1.0, 2.0, 3.0].map(|h: f32| h * std::f32::consts::FRAC_PI_2);
    let mut spectra = vec![[Vec::new(), Vec::new()]; 4];
    group.bench_function("render_spectra_4_headings", |b| {
        b.iter(|| {
            renderer
                .render_spectra_into(black_box(&responses[0]), &headings, &mut spectra)
                .expect("renders")
        })
    });
    // What packing a miss's eight spectra for the IR cache costs.
    renderer
        .render_spectra_into(&responses[0], &headings, &mut spectra)
        .expect("renders");
    let mut packed: Vec<HalfSpectrum> = spectra
        .iter()
        .flatten()
        .map(|s| HalfSpectrum::pack(s))
        .collect();
    group.bench_function("pack_8_half_spectra", |b| {
        b.iter(|| {
            for (packed, spectrum) in packed.iter_mut().zip(spectra.iter().flatten()) {
                packed.pack_from(black_box(spectrum));
            }
        })
    });
    // One source's products for both ears, as an observation adds them.
    let x = spectra[1][0].clone();
    let mut pair = vec![Default::default(); renderer.fft_len()];
    group.bench_function("binaural_products_one_source", |b| {
        b.iter(|| {
            write_binaural_products(black_box(&x), [&packed[0], &packed[1]], &mut pair)
                .expect("same lengths")
        })
    });
    // One observation of three sources with their IRs cached (the observation cache
    // bypassed, as for an agent that also carries `audio_wave`).
    let clips =
        [Sound::DraggingChair, Sound::Silverware, Sound::DrawerPull].map(|s| s.synthesize(0));
    let scape = Soundscape::new(
        responses.iter().map(|r| vec![r.clone()]).collect(),
        &clips,
        DEFAULT_IR_CACHE_MB,
    )
    .expect("soundscape");
    let mut ears = Ears::default();
    let mut step = 0u32;
    group.bench_function("observation_3_sources_irs_cached", |b| {
        b.iter(|| {
            step += 1;
            let sounding: Vec<Sounding> = (0..3)
                .map(|source| Sounding {
                    source,
                    second: step % scape.seconds(source as usize) as u32,
                })
                .collect();
            ears.hear_wave(&scape, 0, 0, black_box(&sounding))
                .expect("hears");
        })
    });
    let spectrogrammer = Spectrogrammer::new();
    let wave = vec![0.1f32; 32_000];
    group.bench_function("spectrogram_only", |b| {
        b.iter(|| {
            spectrogrammer
                .compute(black_box(&wave))
                .expect("spectrogram")
        })
    });
    group.finish();
}

criterion_group!(benches, propagation, audio);
criterion_main!(benches);
