//! One HyAR-TD3 training call at batch 128 (critic step on RSC-relabelled latents; the actor
//! and target updates every second call), one VAE step at batch 64, and the LSC pass over
//! 5000 samples (after every representation update) at its chunk size against the whole batch
//! at once. Each `pair` iteration runs two training calls, i.e. one critic-only and one critic +
//! actor call.
//!
//! On 1 and 2 threads (a rayon pool, as `hyar train --threads`): the HyAR-TD3 pair, and a
//! Platform HyAR-TD3 run's training loop (env steps, acting, updates, episode hooks) timed per
//! 100 env steps after the CODE's warm-up and pre-training.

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
    for threads in [1, 2] {
        let pool = hyar::nn::par::pool(threads).unwrap();
        for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
            let mut fx = UpdateFixture::<f32>::new(shape, 128, 0);
            fx.step();
            fx.step();
            group.bench_function(format!("hyar_td3_pair_{}_threads{threads}", shape.name), |b| {
                b.iter(|| {
                    hyar::nn::par::install(&pool, || {
                        fx.step();
                        fx.step();
                    });
                    black_box(fx.agent.nets.iterations)
                })
            });
        }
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

/// A Platform HyAR-TD3 run at the CODE's settings, prepared (5000 warm-up episodes, the
/// representation pre-trained) and trained past its learning start, timed per 100 env steps of
/// its training loop on 1 and 2 threads.
fn run_loop(c: &mut Criterion) {
    use hyar::envs::EnvId;
    use hyar::experiment::run::Run;
    use hyar::experiment::{Algo, RunConfig};
    let mut group = c.benchmark_group("run");
    common::sgemm_baseline(&mut group);
    // About 0.3 s per iteration: flat sampling, 20 samples.
    group.sampling_mode(criterion::SamplingMode::Flat).sample_size(20);
    group.throughput(criterion::Throughput::Elements(100));
    let set = [
        "train.total_steps=100000000".to_string(),
        "train.eval_every=100000000".to_string(),
    ];
    let cfg = RunConfig::load_from(None, EnvId::Platform, Algo::HyarTd3, 0, &set).expect("config");
    let mut run = Run::new(cfg).expect("run");
    run.prepare(&mut |_, _, _| ()).expect("warm-up");
    while run.total_steps < 2000 {
        run.train_episode().expect("episode");
    }
    // Each thread count starts from the same state (a clone), so both time the same steps.
    let base = run;
    for threads in [1, 2] {
        let mut run = base.clone();
        run.set_threads(threads).expect("pool");
        group.bench_function(format!("platform_hyar_td3_100_steps_threads{threads}"), |b| {
            b.iter_custom(|iters| {
                // Whole episodes, so the time is scaled to exactly 100 steps per iteration.
                let (t0, start) = (run.total_steps, std::time::Instant::now());
                while run.total_steps < t0 + 100 * iters {
                    run.train_episode().expect("episode");
                }
                let steps = (run.total_steps - t0) as f64;
                start.elapsed().mul_f64(100.0 * iters as f64 / steps)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, update, run_loop);
criterion_main!(benches);
