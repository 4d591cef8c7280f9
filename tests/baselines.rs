//! Each baseline learns: a reduced-budget Platform run clearly beats the uniform random
//! policy's 0.155 mean return (environments spec 8). Broken updates stay near (or below) it.

use hyar::envs::EnvId;
use hyar::experiment::run_dir::{FinalScore, Quiet, RunDir};
use hyar::experiment::{Algo, RunConfig};
use std::path::Path;

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs");

fn platform_score(algo: Algo, steps: u64, seed: u64) -> f64 {
    platform_run(algo, steps, seed).score
}

fn platform_run(algo: Algo, steps: u64, seed: u64) -> FinalScore {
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
    fin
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

#[test]
fn pdqn_family_learns_platform() {
    for algo in [Algo::Pdqn, Algo::PdqnTd3, Algo::Mpdqn] {
        let s = platform_score(algo, 5000, 0);
        assert!(s > 0.3, "{algo} Platform score {s} (random 0.155)");
    }
}

#[test]
fn pdqn_on_goal_starts_from_the_hand_made_passthrough_policy() {
    // Goal's passthrough (MP-DQN's hand-made kick-to / shoot parameters) keeps the ball in play
    // on a kick-to (1.17 steps per episode over the first 400 steps, seed 0); parameters near 0
    // kick it out of the pitch, ending every episode at once.
    let mean_length = |extra: &[&str]| {
        let mut set = vec![
            "train.total_steps=400".to_string(),
            "train.eval_every=200".to_string(),
            "train.final_evals=1".to_string(),
            "train.eval_episodes=5".to_string(),
            "train.checkpoint_secs=0".to_string(),
        ];
        set.extend(extra.iter().map(|s| s.to_string()));
        let cfg = RunConfig::load(Path::new(CONFIGS), EnvId::Goal, Algo::Pdqn, 0, &set).unwrap();
        let dir = std::env::temp_dir().join(format!("hyar-goal-pdqn-{}-{}", std::process::id(), extra.len()));
        let _ = std::fs::remove_dir_all(&dir);
        RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
        let p = std::fs::read_to_string(dir.join("progress.csv")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let lengths: Vec<f64> = p
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect();
        lengths.iter().sum::<f64>() / lengths.len() as f64
    };
    let hand_made = mean_length(&[]);
    let zero = mean_length(&["pdqn.initial_params=[]", "pdqn.initial_weights=[]"]);
    assert!(
        hand_made > 1.1,
        "mean episode length {hand_made} with the hand-made passthrough"
    );
    assert_eq!(zero, 1.0, "mean episode length {zero} with a zero passthrough");
}

#[test]
fn release_bug_flags_change_behaviour() {
    // The release's `rnd < 1.0` test makes PDQN a random policy during training, so its
    // greedy evaluations follow an untrained parameter net's initial behaviour.
    let run = |algo: Algo, flag: &str| {
        let set = vec![
            "train.total_steps=1500".to_string(),
            "train.final_evals=1".to_string(),
            "train.checkpoint_secs=0".to_string(),
            format!("pdqn.{flag}=true"),
        ];
        let cfg = RunConfig::load(Path::new(CONFIGS), EnvId::Platform, algo, 0, &set).unwrap();
        let dir = std::env::temp_dir().join(format!("hyar-bug-{}-{algo}-{flag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
        let p = std::fs::read_to_string(dir.join("progress.csv")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        p.lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string())
            .collect::<Vec<_>>()
    };
    let fixed = run(Algo::Pdqn, "release_bug_shared_q2_head"); // no effect without a Q2
    let bug = run(Algo::Pdqn, "release_bug_always_random");
    assert_ne!(fixed, bug);
    let twin = run(Algo::PdqnTd3, "release_bug_always_random");
    let shared = run(Algo::PdqnTd3, "release_bug_shared_q2_head");
    assert_ne!(twin, shared);
}

#[test]
fn hhqn_family_learns_platform() {
    for algo in [Algo::Hhqn, Algo::HhqnTd3] {
        let s = platform_score(algo, 5000, 0);
        assert!(s > 0.25, "{algo} Platform score {s} (random 0.155)");
    }
}

#[test]
fn hppo_learns_platform() {
    let fin = platform_run(Algo::Hppo, 20_000, 0);
    assert!(fin.score > 0.25, "HPPO Platform score {} (random 0.155)", fin.score);
    // HPPO is evaluated with its sampling policy (the CODE's), and final.json says so.
    assert!(fin.how.contains("sampled-policy"), "{}", fin.how);
}
