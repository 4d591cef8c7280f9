//! What a run's logs cost per training episode: the TensorBoard record of one progress.csv row
//! (parse, tags, protobuf, two CRC-32Cs) written to memory, against formatting the CSV row itself
//! (the cost the loop already paid before the event file), in the same run.

use criterion::{Criterion, criterion_group, criterion_main};
use hyar::experiment::tensorboard::{EventWriter, crc32c};
use std::hint::black_box;
use std::io::Write;

const HEADER: &str = "episode,total_steps,length,return,success,updates,critic_loss,actor_loss,rsc_discrete,rsc_continuous,repr_loss,wall_s\n";

fn logs(c: &mut Criterion) {
    let mut group = c.benchmark_group("episode_log");
    let mut csv = Vec::with_capacity(1 << 20);
    let mut episode = 0u64;
    group.bench_function("csv_row", |b| {
        b.iter(|| {
            episode += 1;
            csv.clear();
            let repr_loss: Option<f64> = black_box(None);
            writeln!(
                csv,
                "{},{},{},{:.6},{},{},{:.6},{:.6},{:.6},{:.6},{},{:.1}",
                episode,
                episode * 25,
                25,
                -12.345678,
                0,
                26,
                0.987654,
                -13.5,
                0.0123,
                0.0456,
                repr_loss.map(|v| v.to_string()).unwrap_or_default(),
                1234.5
            )
            .unwrap();
            black_box(csv.len())
        })
    });
    let line = "13692,340004,25,-29.433521,0,26,0.987654,-13.500000,0.000300,0.030349,,1512.9\n";
    let mut tb = EventWriter::new(Vec::with_capacity(1 << 20), 0.0).unwrap();
    let mut n = 0;
    group.bench_function("tensorboard_row", |b| {
        b.iter(|| {
            n += 1;
            if n % 4096 == 0 {
                tb = EventWriter::new(Vec::with_capacity(1 << 20), 0.0).unwrap();
            }
            tb.row("train", HEADER, black_box(line), 1.7e9).unwrap();
        })
    });
    let data = vec![0xa5u8; 256];
    group.bench_function("crc32c_256_bytes", |b| b.iter(|| black_box(crc32c(black_box(&data)))));
    group.finish();
}

criterion_group!(benches, logs);
criterion_main!(benches);
