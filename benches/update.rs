//! One HyAR-TD3 training call at batch 128 (critic step on RSC-relabelled latents; the actor
//! and target updates every second call), one VAE step at batch 64, and the LSC pass over
//! 5000 samples (after every representation update) at its chunk size against the whole batch
//! at once. Each `pair` iteration runs two training calls, i.e. one critic-only and one critic +
//! actor call.

use criterion::{Criterion, criterion_group, criterion_main};
use hyar::agents::LatentBatch;
#[path = "../tests/common/fixtures.rs"]
mod fixtures;
use fixtures::{Shape, UpdateFixture};
use hyar::repr::ReprBatch;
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
                black_box(fx.agent.nets.iterations)
            })
        });
    }
    for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
        let mut fx = UpdateFixture::<f32>::new(shape, 64, 1);
        group.bench_function(format!("vae_step_b64_{}", shape.name), |b| {
            b.iter(|| black_box(fx.vae_step()))
        });
    }
    for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
        let mut fx = UpdateFixture::<f32>::new(shape, 128, 2);
        let mut big = LatentBatch::zeros(5000, shape.dims());
        fx.replay.sample(&mut fx.rng, &mut big).expect("non-empty");
        for chunk in [5000, 256, 128] {
            group.bench_function(format!("lsc_pass_5000_chunk{chunk}_{}", shape.name), |b| {
                b.iter(|| {
                    let batch = ReprBatch {
                        s: big.s.view(),
                        k: &big.k,
                        x: big.x.view(),
                        delta: big.delta.view(),
                    };
                    let r = fx.repr.latent_bounds_in_chunks(batch, 96.0, &mut fx.rng, chunk);
                    black_box(r.expect("finite").1)
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, update);
criterion_main!(benches);
