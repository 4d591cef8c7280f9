//! Env steps per second under the uniform random policy (the warm-up policy), one thread.
//! Each iteration is one agent step (a macro-action of many sub-steps on Platform and Goal),
//! resetting when an episode ends; the reset is part of the measured cost.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hyar::envs::{Env, EnvId, EnvOptions, HybridEnv};
use hyar::rng::Rng;
use std::hint::black_box;

fn envs(c: &mut Criterion) {
    let mut group = c.benchmark_group("env_step");
    group.throughput(Throughput::Elements(1));
    for id in [
        EnvId::Platform,
        EnvId::Goal,
        EnvId::HardGoal,
        EnvId::CatchPoint,
        EnvId::HardMove(4),
        EnvId::HardMove(10),
    ] {
        let mut env = Env::new(id, &EnvOptions::default(), 1).unwrap();
        let mut rng = Rng::new(2);
        let sizes = env.action_space().param_sizes.clone();
        let mut x = vec![0.0; env.action_space().max_params()];
        group.bench_function(id.to_string(), |b| {
            b.iter(|| {
                let k = rng.below(sizes.len());
                let x = &mut x[..sizes[k]];
                for v in x.iter_mut() {
                    *v = rng.uniform() * 2.0 - 1.0;
                }
                let s = env.step(k, x).unwrap();
                if s.done() {
                    env.reset();
                }
                black_box(s.reward)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, envs);
criterion_main!(benches);
