//! Decoding latent actions (e, z) into hybrid actions (k, x_k): nearest-neighbour search over
//! K embeddings plus the decoder's reconstruction head, batch 1 (acting) and 128.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
#[path = "../tests/common/fixtures.rs"]
mod fixtures;
use fixtures::{DecodeFixture, Shape};
use std::hint::black_box;

mod common;

fn decode(c: &mut Criterion) {
    let mut group = c.benchmark_group("decode");
    common::sgemm_baseline(&mut group);
    for &k in &[3usize, 11, 16, 256, 1024] {
        for &batch in &[1usize, 128] {
            let shape = Shape::for_actions(k);
            let mut fx = DecodeFixture::<f32>::new(shape, batch, 0);
            group.throughput(Throughput::Elements(batch as u64));
            group.bench_function(format!("k{k}_b{batch}"), |b| b.iter(|| black_box(fx.decode())));
        }
    }
    group.finish();
}

criterion_group!(benches, decode);
criterion_main!(benches);
