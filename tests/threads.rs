//! A run's training work on several threads (`--threads`, `Run::set_threads`) gives the same
//! numbers as on one: every algorithm's curves row for row and its trained agent bit for bit,
//! for 2 threads and for 3 (uneven splits of the batch).

use hyar::envs::EnvId;
use hyar::experiment::run::Run;
use hyar::experiment::run_dir::{Quiet, RunDir};
use hyar::experiment::{Algo, RunConfig};
use std::path::{Path, PathBuf};

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs");

/// A short run at the paper's batch sizes with 64-wide networks, so the products are large
/// enough to be split (`nn::par::MIN_MULADDS`) and Adam's larger tensors too.
fn config(env: EnvId, algo: Algo, steps: u64) -> RunConfig {
    let set: Vec<String> = [
        "hyar.warmup_episodes=60",
        "repr.pretrain_steps=60",
        "repr.lsc_samples=300",
        &format!("train.total_steps={steps}"),
        "train.eval_every=200",
        "train.eval_episodes=5",
        "train.checkpoint_secs=0",
        "train.checkpoint_episodes=1000000",
        "hyar.embed_buffer=5000",
        "td3.hidden=64",
        "ddpg.hidden=64",
        "repr.hidden=64",
        "repr.update_start_episode=20",
        "pdqn.learning_starts=100",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    RunConfig::load(Path::new(CONFIGS), env, algo, 0, &set).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hyar-threads-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A CSV's rows without the trailing wall-clock column.
fn rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').map(|(a, _)| a.to_string()).unwrap_or_default())
        .collect()
}

/// (eval.csv rows, progress.csv rows, the trained agent's bytes) of one run on `threads`.
fn train(cfg: &RunConfig, threads: usize) -> (Vec<String>, Vec<String>, Vec<u8>) {
    let dir = tmp(&format!("{}-{}-{threads}", cfg.env, cfg.algo));
    RunDir::new(&dir)
        .with_threads(threads)
        .unwrap()
        .train(cfg.clone(), &mut Quiet)
        .unwrap();
    let (run, ..) = RunDir::new(&dir).load_checkpoint(None).unwrap();
    let agent = postcard::to_allocvec(run.agent()).unwrap();
    let out = (rows(&dir.join("eval.csv")), rows(&dir.join("progress.csv")), agent);
    let _ = std::fs::remove_dir_all(&dir);
    out
}

#[test]
fn every_algorithm_trains_to_the_same_bits_on_1_2_and_3_threads() {
    for algo in Algo::ALL {
        let steps = if algo == Algo::Hppo { 1200 } else { 600 };
        let cfg = config(EnvId::Platform, algo, steps);
        let one = train(&cfg, 1);
        assert!(one.1.len() > 10, "{algo}: the run played episodes");
        for threads in [2, 3] {
            let many = train(&cfg, threads);
            assert_eq!(one.0, many.0, "{algo}: eval.csv on {threads} threads");
            assert_eq!(one.1, many.1, "{algo}: progress.csv on {threads} threads");
            assert!(
                one.2 == many.2,
                "{algo}: the trained agent differs on {threads} threads"
            );
        }
    }
}

/// HyAR-TD3 at its full network width on Hard Move 10 (K = 1024: the widest embedding table),
/// where every product of the update is split.
#[test]
fn hyar_at_full_width_is_the_same_on_2_threads() {
    let mut cfg = config(EnvId::HardMove(10), Algo::HyarTd3, 400);
    cfg = RunConfig::load(
        Path::new(CONFIGS),
        cfg.env,
        cfg.algo,
        3,
        &[
            "hyar.warmup_episodes=30".to_string(),
            "repr.pretrain_steps=30".to_string(),
            "repr.lsc_samples=300".to_string(),
            "train.total_steps=400".to_string(),
            "train.eval_every=200".to_string(),
            "train.eval_episodes=3".to_string(),
            "repr.update_start_episode=5".to_string(),
        ],
    )
    .unwrap();
    assert_eq!(cfg.td3.hidden, 256);
    let one = train(&cfg, 1);
    let two = train(&cfg, 2);
    assert_eq!(one.0, two.0);
    assert_eq!(one.1, two.1);
    assert!(one.2 == two.2, "the trained agent differs on 2 threads");
}

#[test]
fn a_run_reports_its_threads_and_zero_is_refused() {
    let cfg = config(EnvId::Platform, Algo::Pdqn, 600);
    let mut run = Run::new(cfg).unwrap();
    assert_eq!(run.threads(), 1);
    run.set_threads(3).unwrap();
    assert_eq!(run.threads(), 3);
    let err = run.set_threads(0).unwrap_err().to_string();
    assert!(err.contains("threads") && err.contains("got 0"), "{err}");
    let err = RunDir::new(tmp("zero")).with_threads(0).err().unwrap().to_string();
    assert!(err.contains("threads"), "{err}");
    assert!(!tmp("zero").exists(), "nothing is written for a refused thread count");
}
