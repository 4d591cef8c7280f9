//! Each baseline learns: a reduced-budget Platform run clearly beats the uniform random
//! policy's 0.155 mean return (spec 8). Broken updates stay near (or below) it.

use hyar::envs::EnvId;
use hyar::experiment::run_dir::{Quiet, RunDir};
use hyar::experiment::{Algo, RunConfig};
use std::path::Path;

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs");

fn platform_score(algo: Algo, steps: u64, seed: u64) -> f64 {
    let set = vec![
        format!("train.total_steps={steps}"),
        "train.final_evals=3".to_string(),
        "train.checkpoint_secs=0".to_string(),
    ];
    let cfg = RunConfig::load(Path::new(CONFIGS), EnvId::Platform, algo, seed, &set).unwrap();
    let dir = std::env::temp_dir().join(format!("hyar-baseline-{}-{algo}-{seed}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let fin = RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{algo} seed {seed}: Platform {:.3} after {steps} steps", fin.score);
    fin.score
}

#[test]
fn patd3_learns_platform() {
    let s = platform_score(Algo::Patd3, 5000, 0);
    assert!(s > 0.25, "PATD3 Platform score {s} (random 0.155)");
}

#[test]
fn paddpg_learns_platform() {
    let s = platform_score(Algo::Paddpg, 5000, 0);
    assert!(s > 0.25, "PADDPG Platform score {s} (random 0.155)");
}
