//! tanh over one batch of a wide tanh head: 128 rows x 512 outputs (PADDPG's actor on Hard Move
//! 8, K + P = 512), libm's scalar `tanhf` against ours (`hyar::tanh`, vectorised).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

mod common;

fn tanh(c: &mut Criterion) {
    let mut group = c.benchmark_group("tanh");
    common::sgemm_baseline(&mut group);
    let xs: Vec<f32> = (0..128 * 512)
        .map(|i| ((i * 7919) % 4001) as f32 * 1e-3 - 2.0)
        .collect();
    let mut buf = xs.clone();
    group.bench_function("libm_tanhf_128x512", |b| {
        b.iter(|| {
            buf.copy_from_slice(&xs);
            buf.iter_mut().for_each(|v| *v = v.tanh());
            black_box(buf[7])
        })
    });
    group.bench_function("ours_128x512", |b| {
        b.iter(|| {
            buf.copy_from_slice(&xs);
            hyar::tanh::tanh_in_place(&mut buf);
            black_box(buf[7])
        })
    });
    group.finish();
}

criterion_group!(benches, tanh);
criterion_main!(benches);
