//! One HyAR-TD3 training call at batch 128 (critic step on RSC-relabelled latents; the actor
//! and target updates every second call) and one VAE step at batch 64. Each iteration runs two
//! training calls, i.e. one critic-only and one critic + actor call.

use criterion::{Criterion, criterion_group, criterion_main};
use hyar::fixtures::{Shape, UpdateFixture};
use std::hint::black_box;

mod common;

fn update(c: &mut Criterion) {
    let mut group = c.benchmark_group("update");
    common::sgemm_baseline(&mut group);
    for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
        let mut fx = UpdateFixture::<f32>::new(shape, 128, 0);
        fx.step();
        fx.step();
        group.bench_function(format!("hyar_td3_pair_{}", shape.name), |b| {
            b.iter(|| {
                fx.step();
                fx.step();
                black_box(fx.agent.iterations)
            })
        });
    }
    for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
        let mut fx = UpdateFixture::<f32>::new(shape, 64, 1);
        group.bench_function(format!("vae_step_b64_{}", shape.name), |b| {
            b.iter(|| black_box(fx.vae_step()))
        });
    }
    group.finish();
}

criterion_group!(benches, update);
criterion_main!(benches);
