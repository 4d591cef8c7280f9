//! One Adam step over 331k f32 parameters (the size of PDQN's Q and parameter networks on Hard
//! Move 8), with half the gradients zero, as behind ReLU units that rarely fire. Against it, the
//! plain IEEE loop (the same update with no flushing) on the same state, once with ordinary
//! moments and once with the zero-gradient half's m at subnormal magnitude, where that run's m
//! were before `nn::adam` flushed them: the cost a subnormal moment carries. And the step with
//! weight decay (HHQN's critic), against the step without.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use hyar::nn::{Adam, Param};
use ndarray::{Array2, ArrayView2};
use std::hint::black_box;

mod common;

const N: usize = 331_264;

/// Half the gradients zero (every other element), the rest of order 1e-2.
fn gradients() -> Vec<f32> {
    (0..N)
        .map(|i| {
            if i % 2 == 0 {
                0.0
            } else {
                ((i % 97) as f32 - 48.0) * 2e-4
            }
        })
        .collect()
}

/// The plain loop: Adam at t = 10000, lr 1e-3, betas (0.9, 0.999), eps 1e-8.
fn plain_step(w: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
    let (b1, b2) = (0.9f32, 0.999f32);
    let step = 1e-3f32;
    let inv_sqrt_bc2 = (1.0 / (1.0 - 0.999f64.powi(10_000)).sqrt()) as f32;
    assert!(g.len() == w.len() && m.len() == w.len() && v.len() == w.len());
    for j in 0..w.len() {
        m[j] = b1 * m[j] + (1.0 - b1) * g[j];
        v[j] = b2 * v[j] + (1.0 - b2) * g[j] * g[j];
        w[j] -= step * m[j] / (v[j].sqrt() * inv_sqrt_bc2 + 1e-8);
    }
}

/// A 1 x N tensor at `w` with gradient `g`, and a fresh Adam (lr 1e-3) for it.
fn adam_on(w: &[f32], g: &[f32]) -> (Param<f32>, Adam<f32>) {
    let mut p = Param::new("p", Array2::from_shape_vec((1, N), w.to_vec()).expect("shape"));
    p.grad.assign(&ArrayView2::from_shape((1, N), g).expect("shape"));
    (p, Adam::new(1e-3).expect("valid"))
}

fn adam(c: &mut Criterion) {
    let mut group = c.benchmark_group("adam");
    common::sgemm_baseline(&mut group);
    let g = gradients();
    let w0: Vec<f32> = (0..N).map(|i| ((i % 89) as f32 - 44.0) * 1e-3).collect();
    let v0: Vec<f32> = (0..N).map(|i| if i % 2 == 0 { 1e-9 } else { 1e-6 }).collect();
    for (name, m_dead) in [
        ("plain_loop_normal_moments", 1e-7f32),
        ("plain_loop_subnormal_m", f32::MIN_POSITIVE / 8.0),
    ] {
        let m0: Vec<f32> = (0..N).map(|i| if i % 2 == 0 { m_dead } else { 1e-4 }).collect();
        group.bench_function(name, |b| {
            b.iter_batched_ref(
                || (w0.clone(), m0.clone(), v0.clone()),
                |(w, m, v)| {
                    plain_step(w, &g, m, v);
                    black_box(w[1])
                },
                BatchSize::LargeInput,
            )
        });
    }
    // Dense gradients keep the plain loop's state normal at every step: the two updates' cost
    // on the same state in steady state (the flushes' selects against none).
    let dense: Vec<f32> = (0..N).map(|i| ((i % 97) as f32 - 48.5) * 2e-4).collect();
    let (mut w, mut m, mut v) = (w0.clone(), vec![1e-4f32; N], v0.clone());
    group.bench_function("plain_loop_dense_gradients", |b| {
        b.iter(|| {
            plain_step(&mut w, &dense, &mut m, &mut v);
            black_box(w[1])
        })
    });
    let (mut p, mut opt) = adam_on(&w0, &dense);
    group.bench_function("adam_step_dense_gradients", |b| {
        b.iter(|| {
            opt.step(&mut p);
            black_box(p.value[[0, 1]])
        })
    });
    // HHQN's critic update: the same step on g + 3e-4 w, with the weight floor.
    let (mut p, mut opt) = adam_on(&w0, &dense);
    group.bench_function("adam_step_weight_decay_dense_gradients", |b| {
        b.iter(|| {
            opt.step_with_weight_decay(&mut p, 3e-4);
            black_box(p.value[[0, 1]])
        })
    });
    let (mut p, mut opt) = adam_on(&w0, &g);
    for _ in 0..200 {
        opt.step(&mut p); // the zero-gradient half's m decays to 0 on the way
    }
    group.bench_function("adam_step", |b| {
        b.iter(|| {
            opt.step(&mut p);
            black_box(p.value[[0, 1]])
        })
    });
    group.finish();
}

criterion_group!(benches, adam);
criterion_main!(benches);
