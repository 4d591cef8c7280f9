//! Our blocked GEMM against matrixmultiply on the products a 256-wide layer makes at batch 128:
//! forward x W, the input gradient dy W^T, the weight gradient x^T dy, and the short inner
//! dimensions of first layers (state 4 + condition, latent inputs). `other_orientation_*` computes
//! the same C as C^T = B^T A^T (C stored through a transposed view), the orientation `gemm` picks
//! only for a C narrower than one tile panel.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hyar::nn::gemm::gemm;
use ndarray::Array2;
use ndarray::linalg::general_mat_mul;
use std::hint::black_box;

mod common;

fn fill(m: usize, n: usize, salt: usize) -> Array2<f32> {
    Array2::from_shape_fn((m, n), |(i, j)| ((i * 7 + j * 3 + salt) % 11) as f32 * 0.1 - 0.5)
}

fn products(c: &mut Criterion) {
    let mut group = c.benchmark_group("gemm");
    common::sgemm_baseline(&mut group);
    // (name, m, k, n, A transposed, B transposed)
    let cases = [
        ("forward_128x256x256", 128, 256, 256, false, false),
        ("input_grad_128x256x256", 128, 256, 256, false, true),
        ("weight_grad_256x128x256", 256, 128, 256, true, false),
        ("forward_128x16x256", 128, 16, 256, false, false),
        ("weight_grad_16x128x256", 16, 128, 256, true, false),
        ("forward_128x256x12", 128, 256, 12, false, false),
    ];
    for (name, m, k, n, ta, tb) in cases {
        let a = if ta { fill(k, m, 1) } else { fill(m, k, 1) };
        let b = if tb { fill(n, k, 2) } else { fill(k, n, 2) };
        let av = if ta { a.t() } else { a.view() };
        let bv = if tb { b.t() } else { b.view() };
        let mut out = Array2::<f32>::zeros((m, n));
        group.throughput(Throughput::Elements((2 * m * k * n) as u64));
        group.bench_function(format!("ours_{name}"), |bch| {
            bch.iter(|| {
                gemm(&av, &bv, 1.0, &mut out.view_mut());
                black_box(out[[0, 0]])
            })
        });
        group.bench_function(format!("other_orientation_{name}"), |bch| {
            bch.iter(|| {
                gemm(&bv.t(), &av.t(), 1.0, &mut out.view_mut().reversed_axes());
                black_box(out[[0, 0]])
            })
        });
        group.bench_function(format!("matrixmultiply_{name}"), |bch| {
            bch.iter(|| {
                general_mat_mul(1.0, &av, &bv, 1.0, &mut out);
                black_box(out[[0, 0]])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, products);
criterion_main!(benches);
