//! The same-run matrix-multiply baseline every benchmark group includes.

use criterion::{BenchmarkGroup, Throughput, measurement::WallTime};
use ndarray::Array2;
use ndarray::linalg::general_mat_mul;
use std::hint::black_box;

/// FLOPs of the 128 x 256 x 256 sgemm baseline.
pub const SGEMM_FLOPS: u64 = 2 * 128 * 256 * 256;

pub fn sgemm_baseline(group: &mut BenchmarkGroup<'_, WallTime>) {
    let a = Array2::<f32>::from_shape_fn((128, 256), |(i, j)| ((i * 7 + j * 3) % 11) as f32 * 0.1);
    let b = Array2::<f32>::from_shape_fn((256, 256), |(i, j)| ((i * 5 + j) % 13) as f32 * 0.1);
    let mut c = Array2::<f32>::zeros((128, 256));
    group.throughput(Throughput::Elements(SGEMM_FLOPS));
    group.bench_function("sgemm_128x256x256", |bch| {
        bch.iter(|| {
            general_mat_mul(1.0, &a, &b, 0.0, &mut c);
            black_box(c[[0, 0]])
        })
    });
}
