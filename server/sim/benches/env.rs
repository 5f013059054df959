//! Criterion benches of the simulator's hot paths: a vectorized step with the depth sensor
//! (against copying the same observation bytes, the copy limit), the depth cache build, and
//! the navigation grid build.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::geometry::SceneGeometry;
use crona_sim::grid::NavGrid;
use crona_sim::policy::RandomPolicy;
use crona_sim::sensors::depth::{DepthConfig, render_depth};
use crona_sim::sensors::parse_team;
use crona_sim::world::benchmark_world;

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step_ranch_depth16");
    for envs in [1usize, 16, 64] {
        let config = EnvConfig::new(
            "ranch",
            envs,
            parse_team("depth+pose,depth+pose").expect("team"),
        );
        let mut env = SimVecEnv::new(&config).expect("env");
        env.reset(Some(0)).expect("reset");
        let mut policy = RandomPolicy::new(3);
        let mut actions: Vec<Vec<u8>> = vec![vec![0; envs * 2]; 64];
        for a in &mut actions {
            policy.act(a);
        }
        let bytes: usize = env
            .spec()
            .observations
            .iter()
            .map(|s| s.len() * s.dtype.size())
            .sum();
        group.throughput(Throughput::Elements((envs * 2) as u64));
        let mut k = 0;
        group.bench_function(format!("env/{envs}"), |b| {
            b.iter(|| {
                k = (k + 1) % actions.len();
                black_box(env.step(&actions[k]).expect("step").reward[0]);
            })
        });
        let src = vec![7u8; bytes];
        let mut dst = vec![0u8; bytes];
        group.bench_function(format!("copy_limit/{envs}"), |b| {
            b.iter(|| dst.copy_from_slice(black_box(&src)))
        });
    }
    group.finish();
}

fn sensors(c: &mut Criterion) {
    let world = benchmark_world("ranch").expect("ranch");
    let config = DepthConfig::default();
    let mut image = vec![0.0f32; config.pixels()];
    let mut group = c.benchmark_group("depth");
    group.throughput(Throughput::Elements(config.pixels() as u64));
    group.bench_function("image_16x16_rays", |b| {
        b.iter(|| {
            render_depth(
                &world,
                &config,
                world.grid().position_m(40),
                0.0,
                black_box(&mut image),
            )
        })
    });
    group.finish();
    let mut group = c.benchmark_group("build");
    group.sample_size(10);
    group.bench_function("ranch_geometry_and_grid", |b| {
        b.iter(|| {
            let geometry = SceneGeometry::build(world.scene().file());
            black_box(NavGrid::build(world.scene().file(), &geometry).len())
        })
    });
    group.finish();
}

criterion_group!(benches, step, sensors);
criterion_main!(benches);
