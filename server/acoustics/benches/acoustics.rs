//! Propagation per (source, receiver) pair and per-step audio cost.
//!
//! `cargo bench -p crona-acoustics`. The scene is a Maze-sized grid of 4 m × 4 m rooms
//! (10 × 10 rooms, ≈ 1600 m²) with 1 m doors, carpet floors, acoustic-tile ceilings, gypsum
//! walls and a table per room.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use crona_acoustics::{
    AcousticBox, AcousticGeometry, AcousticScene, BinauralRenderer, Materials, PropagationParams,
    RenderParams, Sound, SourceStream, SourceTrace, Spectrogrammer, mix_step,
};

const ROOM_M: f32 = 4.0;
const ROOMS: usize = 10;
const HEIGHT_M: f32 = 2.7;

fn grid_scene() -> AcousticScene {
    let m = Materials::builtin();
    let (wall, floor, ceiling, table) = (
        m.by_label("wall").expect("known"),
        m.by_label("floor").expect("known"),
        m.by_label("ceiling").expect("known"),
        m.by_label("table").expect("known"),
    );
    let size = ROOM_M * ROOMS as f32;
    let mut boxes = vec![
        AcousticBox::from_corners([-0.1, -0.1, -0.2], [size + 0.1, size + 0.1, 0.0], floor),
        AcousticBox::from_corners(
            [-0.1, -0.1, HEIGHT_M],
            [size + 0.1, size + 0.1, HEIGHT_M + 0.2],
            ceiling,
        ),
    ];
    let t = 0.05;
    for i in 0..=ROOMS {
        let c = i as f32 * ROOM_M;
        for j in 0..ROOMS {
            let (a, b) = (j as f32 * ROOM_M, (j + 1) as f32 * ROOM_M);
            let door = i > 0 && i < ROOMS;
            let (d0, d1) = (a + 1.5, a + 2.5);
            // Walls along y at x = c, and along x at y = c, each with a door gap inside the grid.
            for (lo, hi) in if door {
                vec![(a, d0), (d1, b)]
            } else {
                vec![(a, b)]
            } {
                boxes.push(AcousticBox::from_corners(
                    [c - t, lo, 0.0],
                    [c + t, hi, HEIGHT_M],
                    wall,
                ));
                boxes.push(AcousticBox::from_corners(
                    [lo, c - t, 0.0],
                    [hi, c + t, HEIGHT_M],
                    wall,
                ));
            }
        }
    }
    for i in 0..ROOMS {
        for j in 0..ROOMS {
            let (x, y) = (i as f32 * ROOM_M + 2.8, j as f32 * ROOM_M + 1.2);
            boxes.push(AcousticBox::new(
                [x, y, 0.375],
                [0.6, 0.4, 0.375],
                0.3,
                table,
            ));
        }
    }
    AcousticScene::new(&AcousticGeometry::new(boxes), m).expect("valid scene")
}

fn receivers() -> Vec<[f32; 3]> {
    // Two nodes per room on a 1 m lattice offset, ear height 1.25 m.
    (0..ROOMS * ROOMS)
        .flat_map(|r| {
            let (x, y) = ((r % ROOMS) as f32 * ROOM_M, (r / ROOMS) as f32 * ROOM_M);
            [[x + 1.0, y + 2.5, 1.25], [x + 3.0, y + 3.0, 1.25]]
        })
        .collect()
}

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
    let mut streams: Vec<SourceStream> =
        [Sound::DraggingChair, Sound::Silverware, Sound::DrawerPull]
            .iter()
            .zip(&responses)
            .map(|(s, r)| {
                let mut stream = SourceStream::new(Arc::new(s.synthesize(0)), renderer.ir_len())
                    .expect("stream");
                stream
                    .set_ir(&renderer.render(r, 0.0).expect("renders"))
                    .expect("fits");
                stream
            })
            .collect();
    let spectrogrammer = Spectrogrammer::new();
    let mut step = 0u64;
    group.bench_function("step_3_sources_convolve_and_spectrogram", |b| {
        b.iter(|| {
            step += 1;
            let block = mix_step(&mut streams, step).expect("mixes");
            let wave: Vec<f32> = block.iter().flatten().copied().collect();
            spectrogrammer.compute(&wave).expect("spectrogram")
        })
    });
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
