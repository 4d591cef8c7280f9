//! Heap allocations per update and per decode once the buffers have seen their batch sizes,
//! counted per thread by a global allocator that wraps the system one.
//!
//! Nothing allocates after warm-up: the layers reuse their buffers and the GEMM packs into
//! storage its thread keeps; every agent acts, stores and trains in buffers it keeps.

#[path = "common/fixtures.rs"]
mod fixtures;
use fixtures::{DecodeFixture, Shape, UpdateFixture};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Mutex;

struct Counting;

// Per thread: the test harness allocates on its own threads while a test runs.
std::thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
/// Keeps the measured sections apart from each other's set-up.
static SERIAL: Mutex<()> = Mutex::new(());

fn note() {
    // try_with: the thread-locals may already be gone while a thread shuts down.
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Heap allocations made by `f` on this thread.
fn count(mut f: impl FnMut()) -> usize {
    ALLOCS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCS.with(|a| a.get())
}

#[test]
fn hyar_td3_update_allocates_nothing_after_warm_up() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
        let mut fx = UpdateFixture::<f32>::new(shape, 128, 3);
        // Two calls: one critic-only and one with the actor step, so every buffer is sized.
        fx.step();
        fx.step();
        let n = count(|| {
            for _ in 0..6 {
                fx.step();
            }
        });
        assert_eq!(n, 0, "{}: {n} allocations in 6 training calls", shape.name);
        assert_eq!(fx.agent.nets.iterations, 8);
    }
}

/// Heap allocations made by `f` run on `pool` (`nn::par::install`), on the calling thread and
/// on every worker of the pool.
fn count_on_pool(pool: &rayon::ThreadPool, mut f: impl FnMut() + Send) -> usize {
    pool.broadcast(|_| {
        ALLOCS.with(|a| a.set(0));
        COUNTING.with(|c| c.set(true));
    });
    let here = count(|| hyar::nn::par::install(pool, &mut f));
    let workers: Vec<usize> = pool.broadcast(|_| {
        COUNTING.with(|c| c.set(false));
        ALLOCS.with(|a| a.get())
    });
    here + workers.iter().sum::<usize>()
}

/// On a pool of 2 threads (`--threads 2`) the split products, Adam and the soft updates
/// allocate nothing either, on any thread.
#[test]
fn hyar_td3_update_on_2_threads_allocates_nothing_after_warm_up() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let pool = hyar::nn::par::pool(2).unwrap();
    for shape in [Shape::PLATFORM, Shape::HARD_MOVE_10] {
        let mut fx = UpdateFixture::<f32>::new(shape, 128, 3);
        hyar::nn::par::install(&pool, || {
            fx.step();
            fx.step();
        });
        let n = count_on_pool(&pool, || {
            for _ in 0..6 {
                fx.step();
            }
        });
        assert_eq!(n, 0, "{}: {n} allocations in 6 training calls on 2 threads", shape.name);
        assert_eq!(fx.agent.nets.iterations, 8);
    }
}

#[test]
fn vae_step_allocates_nothing_after_warm_up() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut fx = UpdateFixture::<f32>::new(Shape::PLATFORM, 64, 4);
    fx.vae_step();
    let n = count(|| {
        for _ in 0..4 {
            fx.vae_step();
        }
    });
    assert_eq!(n, 0, "{n} allocations in 4 VAE steps");
}

#[test]
fn decode_allocates_nothing_after_warm_up() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for batch in [1, 128] {
        let mut fx = DecodeFixture::<f32>::new(Shape::for_actions(1024), batch, 5);
        fx.decode();
        let n = count(|| {
            for _ in 0..10 {
                fx.decode();
            }
        });
        assert_eq!(n, 0, "batch {batch}: {n} allocations in 10 decodes");
    }
}

#[test]
fn env_steps_allocate_nothing() {
    use hyar::envs::{Env, EnvId, EnvOptions, HybridEnv};
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for id in EnvId::TABLE2 {
        let mut env = Env::new(id, &EnvOptions::default(), 3).unwrap();
        let mut rng = hyar::rng::Rng::new(4);
        let sizes = env.action_space().param_sizes.clone();
        let mut x = vec![0.0; env.action_space().max_params()];
        let mut substeps = 0u64;
        let allocs = count(|| {
            for _ in 0..2000 {
                let k = rng.below(sizes.len());
                let x = &mut x[..sizes[k]];
                for v in x.iter_mut() {
                    *v = rng.uniform() * 2.0 - 1.0;
                }
                let s = env.step(k, x).unwrap();
                substeps += u64::from(s.substeps);
                if s.done() {
                    env.reset();
                }
            }
        });
        assert!(substeps >= 2000);
        assert_eq!(
            allocs, 0,
            "{id}: {allocs} allocations over 2000 steps ({substeps} sub-steps)"
        );
    }
}

#[test]
fn every_agent_acts_without_allocating_after_warm_up() {
    use hyar::envs::{Env, EnvId, EnvOptions, HybridEnv};
    use hyar::experiment::{Algo, AnyAgent, RunConfig};
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let configs = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs"));
    let env = Env::new(EnvId::Platform, &EnvOptions::default(), 1).unwrap();
    let obs: Vec<f64> = env.obs().to_vec();
    let mut failures = Vec::new();
    for algo in Algo::ALL {
        let cfg = RunConfig::load(configs, EnvId::Platform, algo, 0, &[]).unwrap();
        let sizes = env.action_space().param_sizes.clone();
        let mut any = AnyAgent::new(&cfg.agent_context(env.obs_dim(), &sizes)).unwrap();
        let agent = any.inner();
        for explore in [true, false] {
            agent.act(&obs, explore).unwrap();
        }
        let n = count(|| {
            for i in 0..20 {
                agent.act(&obs, i % 2 == 0).unwrap();
            }
        });
        if n != 0 {
            failures.push(format!("{algo}: {n} allocations in 20 acts"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// Allocations of every baseline's training (act, store, update, episode hooks) on Platform,
/// driven as the training loop drives it, once its buffers have seen the batch sizes.
fn baseline_training_allocations(algo: hyar::experiment::Algo) -> usize {
    use hyar::agents::agent::Experience;
    use hyar::envs::{Env, EnvId, EnvOptions, HybridEnv};
    use hyar::experiment::{AnyAgent, RunConfig};
    let configs = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs"));
    let cfg = RunConfig::load(configs, EnvId::Platform, algo, 0, &[]).unwrap();
    let mut env = Env::new(EnvId::Platform, &EnvOptions::default(), 2).unwrap();
    let sizes = env.action_space().param_sizes.clone();
    let mut any = AnyAgent::new(&cfg.agent_context(env.obs_dim(), &sizes)).unwrap();
    let agent = any.inner();
    let (mut s, mut x) = (Vec::with_capacity(64), Vec::with_capacity(64));
    let (mut total, mut episodes) = (0u64, 0u64);
    let mut run = |steps: u64, agent: &mut dyn hyar::agents::HybridAgent| {
        for _ in 0..steps {
            if env.episode_over() || total == 0 {
                s.clear();
                s.extend_from_slice(env.reset());
                agent.episode_start(total).unwrap();
            }
            let (k, xa) = agent.act(&s, true).unwrap();
            x.clear();
            x.extend_from_slice(xa);
            let step = env.step(k, &x).unwrap();
            total += 1;
            agent
                .observe(&Experience {
                    s: &s,
                    k,
                    x: &x,
                    r: step.reward,
                    s_next: env.obs(),
                    terminal: step.terminated || step.truncated,
                    done: step.done(),
                })
                .unwrap();
            s.clear();
            s.extend_from_slice(env.obs());
            agent.update(total).unwrap();
            if step.done() {
                episodes += 1;
                agent.episode_end(episodes).unwrap();
            }
        }
    };
    // Past every baseline's learning start (PDQN: 500 steps) and two HPPO rollouts.
    run(700, agent);
    count(|| run(200, agent))
}

#[test]
fn every_baseline_trains_without_allocating_after_warm_up() {
    use hyar::experiment::Algo;
    let _guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut failures = Vec::new();
    for algo in Algo::ALL.into_iter().filter(|a| !a.is_hyar()) {
        let n = baseline_training_allocations(algo);
        if n != 0 {
            failures.push(format!("{algo}: {n} allocations in 200 training steps"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
