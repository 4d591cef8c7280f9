//! The training loop end to end at small scale: it learns, it is deterministic, a killed run
//! resumes to exactly the uninterrupted curve, and bad configs and checkpoints are clear errors.

use hyar::envs::{EnvId, HybridEnv};
use hyar::experiment::files;
use hyar::experiment::run_dir::{Quiet, RunDir};
use hyar::experiment::{Algo, RunConfig};
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs");

/// The overrides of a small, fast run, then `extra`.
fn small_set(extra: &[&str]) -> Vec<String> {
    let mut set: Vec<String> = [
        "hyar.warmup_episodes=60",
        "repr.pretrain_steps=60",
        "repr.lsc_samples=200",
        "train.total_steps=400",
        "train.eval_every=100",
        "train.eval_episodes=5",
        "train.checkpoint_secs=0",
        "train.checkpoint_episodes=25",
        "hyar.rl_buffer=5000",
        "hyar.rl_buffer_ddpg=5000",
        "hyar.embed_buffer=5000",
        "td3.hidden=32",
        "ddpg.hidden=32",
        "repr.hidden=32",
        "repr.update_start_episode=20",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    set.extend(extra.iter().map(|s| s.to_string()));
    set
}

fn small(env: EnvId, algo: Algo, seed: u64, extra: &[&str]) -> RunConfig {
    RunConfig::load(Path::new(CONFIGS), env, algo, seed, &small_set(extra)).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hyar-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// CSV rows without the trailing wall-clock column.
fn rows(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').map(|(a, _)| a.to_string()).unwrap_or_default())
        .collect()
}

/// The final scores of short Platform runs of `algo` (500 warm-up episodes, 300 pre-training
/// steps, `steps` env steps), one per seed: the mean of each run's last 6 evaluations.
fn short_platform_scores(algo: Algo, steps: u64, seeds: &[u64]) -> Vec<f64> {
    seeds
        .iter()
        .map(|&seed| {
            let set: Vec<String> = [
                "hyar.warmup_episodes=500".to_string(),
                "repr.pretrain_steps=300".to_string(),
                format!("train.total_steps={steps}"),
                "train.final_evals=6".to_string(),
                "train.checkpoint_secs=0".to_string(),
            ]
            .into();
            let cfg = RunConfig::load(Path::new(CONFIGS), EnvId::Platform, algo, seed, &set).unwrap();
            let dir = tmp(&format!("learn-{algo}-{seed}"));
            let fin = RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
            eprintln!("{algo} seed {seed}: final score {:.3}", fin.score);
            let _ = std::fs::remove_dir_all(&dir);
            fin.score
        })
        .collect()
}

#[test]
fn hyar_td3_learns_platform_on_a_reduced_budget() {
    // The uniform random policy's Platform return is 0.155 (environments spec 8); HyAR-TD3 must beat it
    // clearly after 8000 env steps, by the mean of its last 6 evaluations (5500-8000 steps).
    // Each evaluation of this early policy lands on a few levels (0.14, 0.25, 0.42, ...), so
    // fewer steps or evaluations sat on the threshold: at 5000 steps and 3 evaluations seeds 0
    // and 1 scored 0.27 and 0.36 with libm's tanhf, 0.28 and 0.26 with ours. Here: 0.49 and
    // 0.50 with libm's, 0.53 and 0.51 with ours, 0.14 with the actor frozen (actor_lr 1e-12).
    let scores = short_platform_scores(Algo::HyarTd3, 8000, &[0, 1]);
    let mean = scores.iter().sum::<f64>() / scores.len() as f64;
    assert!(
        mean > 0.3,
        "HyAR-TD3 Platform after 8000 steps: {scores:?} (random policy 0.155)"
    );
}

#[test]
fn same_seed_same_curve_other_seed_differs() {
    for algo in Algo::ALL {
        let run = |seed| {
            let dir = tmp(&format!("det-{algo}-{seed}"));
            RunDir::new(&dir)
                .train(small(EnvId::HardMove(4), algo, seed, &[]), &mut Quiet)
                .unwrap();
            let r = rows(&dir.join("eval.csv"));
            let p = rows(&dir.join("progress.csv"));
            let _ = std::fs::remove_dir_all(&dir);
            (r, p)
        };
        let a = run(3);
        assert!(a.0.len() >= 4, "{algo}: evaluations were written");
        assert_eq!(a, run(3), "{algo}: same seed, same curve");
        assert_ne!(a.1, run(4).1, "{algo}: another seed gives another run");
    }
}

#[test]
fn evaluation_does_not_perturb_training() {
    // Evaluations run greedily on their own env, so how often they happen must not change a
    // single training episode, for any algorithm (regression: a greedy act once overwrote the
    // stored latents of HyAR and the stored parameters of PDQN).
    for algo in Algo::ALL {
        let run = |every: &str| {
            let dir = tmp(&format!("evalfreq-{algo}-{every}"));
            let extra = [
                every,
                "train.final_evals=1",
                "pdqn.hidden=16",
                "hhqn.hidden=16",
                "hppo.hidden=16",
                "paddpg.hidden=16",
                "patd3.hidden=16",
                "pdqn.learning_starts=128",
            ];
            let cfg = small(EnvId::Platform, algo, 2, &extra);
            RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
            let p: Vec<String> = rows(&dir.join("progress.csv"))
                .into_iter()
                .map(|l| l.split(',').take(5).collect::<Vec<_>>().join(","))
                .collect();
            let _ = std::fs::remove_dir_all(&dir);
            p
        };
        let often = run("train.eval_every=7");
        assert!(often.len() > 50, "{algo}");
        assert_eq!(
            often,
            run("train.eval_every=400"),
            "{algo}: evaluation changed training"
        );
    }
}

#[test]
fn killed_run_resumes_to_the_uninterrupted_curve() {
    let bin = env!("CARGO_BIN_EXE_hyar");
    let args = |out: &Path, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["train", "--env", "goal", "--algo", "hyar-td3", "--seed", "5", "--quiet"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.push("--config-dir".into());
        v.push(CONFIGS.into());
        v.push("--out".into());
        v.push(out.display().to_string());
        for s in [
            "hyar.warmup_episodes=60",
            "repr.pretrain_steps=60",
            "repr.lsc_samples=200",
            "train.total_steps=1200",
            "train.eval_every=100",
            "train.eval_episodes=5",
            "train.checkpoint_secs=0",
            "train.checkpoint_episodes=40",
            "hyar.rl_buffer=5000",
            "hyar.embed_buffer=5000",
            "td3.hidden=32",
            "repr.hidden=32",
            "repr.update_start_episode=50",
        ]
        .iter()
        .chain(extra)
        {
            v.push("--set".into());
            v.push(s.to_string());
        }
        v
    };
    let whole = tmp("whole");
    let st = Command::new(bin).args(args(&whole, &[])).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));

    let killed = tmp("killed");
    let mut child = Command::new(bin).args(args(&killed, &[])).spawn().unwrap();
    // Kill it mid-run: after some progress rows exist beyond a checkpoint.
    let progress = killed.join("progress.csv");
    let t0 = std::time::Instant::now();
    loop {
        let n = std::fs::read_to_string(&progress)
            .map(|s| s.lines().count())
            .unwrap_or(0);
        if n > 150 || t0.elapsed().as_secs() > 120 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !killed.join("final.json").exists(),
        "the run was killed before it finished"
    );
    // Resumed under settings HyAR-TD3 never reads and another checkpoint cadence: the same run.
    let unread = ["pdqn.hidden=8", "train.checkpoint_episodes=30"];
    let st = Command::new(bin).args(args(&killed, &unread)).output().unwrap();
    assert!(
        st.status.success(),
        "resume failed: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    for f in ["eval.csv", "progress.csv"] {
        assert_eq!(rows(&whole.join(f)), rows(&killed.join(f)), "{f} differs after resume");
    }
    // The event file is the uninterrupted run's too: the rows the kill left past the
    // checkpoint are gone from it, not doubled.
    let (a, b) = (common::events(&whole), common::events(&killed));
    for tag in [
        "eval/score",
        "train/return",
        "train/critic_loss",
        "train/rsc_continuous",
        "train/repr_loss",
    ] {
        let (a, b) = (common::tagged(&a, tag), common::tagged(&b, tag));
        assert!(
            !a.is_empty() && common::close(&a, &b),
            "{tag}: {} and {} points",
            a.len(),
            b.len()
        );
    }
    let fa: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(whole.join("final.json")).unwrap()).unwrap();
    let fb: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(killed.join("final.json")).unwrap()).unwrap();
    assert_eq!(fa["score"], fb["score"]);
    let resumed = RunConfig::from_toml(&std::fs::read_to_string(killed.join("config.toml")).unwrap()).unwrap();
    assert_eq!((resumed.pdqn.hidden, resumed.train.checkpoint_episodes), (8, 30));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&killed);
}

#[test]
fn profiles_merge_the_algorithm_file_then_the_env_file_then_the_overrides() {
    let load = |env: EnvId, algo: Algo, set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        RunConfig::load(Path::new(CONFIGS), env, algo, 0, &set).unwrap()
    };
    let release = |env, algo| load(env, algo, &["profile=release"]);

    // PDQN's always-random bug only where the release's scripts had it, and the release's
    // shorter Goal budget.
    for env in [EnvId::Platform, EnvId::Goal, EnvId::HardGoal] {
        assert!(release(env, Algo::Pdqn).pdqn.release_bug_always_random, "{env}");
    }
    for env in [EnvId::CatchPoint, EnvId::HardMove(8)] {
        assert!(!release(env, Algo::Pdqn).pdqn.release_bug_always_random, "{env}");
    }
    assert_eq!(release(EnvId::Goal, Algo::Pdqn).train.total_steps, 200_000);
    assert_eq!(release(EnvId::Goal, Algo::Hppo).train.total_steps, 200_000);
    assert_eq!(release(EnvId::Platform, Algo::Pdqn).train.total_steps, 200_000);
    assert_eq!(release(EnvId::Goal, Algo::PdqnTd3).train.total_steps, 300_000);

    let td3 = release(EnvId::Platform, Algo::PdqnTd3).pdqn;
    assert!(td3.release_bug_shared_q2_head && !td3.release_bug_always_random);
    let h = release(EnvId::Platform, Algo::Hhqn).hhqn;
    assert!(h.release_bug_frozen_low_target && h.release_bug_next_state_actor_grad);
    assert!(!h.release_bug_identical_twins);
    assert!(release(EnvId::Platform, Algo::HhqnTd3).hhqn.release_bug_identical_twins);
    let p = release(EnvId::Platform, Algo::Hppo).hppo;
    assert!(p.release_bug_discrete_ratio && p.release_bug_terminal_bootstrap);
    // Algorithms without a release bug are unchanged.
    for algo in [Algo::Paddpg, Algo::Patd3, Algo::Mpdqn, Algo::HyarTd3] {
        assert_eq!(
            release(EnvId::Platform, algo).to_toml(),
            load(EnvId::Platform, algo, &[]).to_toml(),
            "{algo}"
        );
    }

    // A --set override wins over the profile; `paper` changes the paper's table values.
    let off = load(
        EnvId::Platform,
        Algo::Pdqn,
        &["profile=release", "pdqn.release_bug_always_random=false"],
    );
    assert!(!off.pdqn.release_bug_always_random);
    assert_eq!(load(EnvId::Platform, Algo::Pdqn, &[]).pdqn.gamma, 0.9);
    assert_eq!(load(EnvId::Platform, Algo::Pdqn, &["profile=paper"]).pdqn.gamma, 0.99);
    let e = RunConfig::load(
        Path::new(CONFIGS),
        EnvId::Platform,
        Algo::Pdqn,
        0,
        &["profile=nonesuch".to_string()],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("no profile"), "{e}");
}

#[test]
fn bad_configs_and_checkpoints_are_clear_errors() {
    let load = |set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        RunConfig::load(Path::new(CONFIGS), EnvId::Platform, Algo::HyarTd3, 0, &set)
    };
    assert!(load(&[]).is_ok());
    for bad in [
        "train.no_such_key=1",
        "train.total_steps=0",
        "td3.gamma=1.5",
        "repr.lsc_range_pct=0",
        "repr.fusion=sideways",
        "nonsense",
        "train.eval_every=-3",
    ] {
        let e = load(&[bad]).unwrap_err().to_string();
        assert!(!e.is_empty(), "{bad}");
    }
    assert!(
        load(&[
            "repr.fusion=concat",
            "repr.dynamics_head=parallel",
            "td3.rsc.enabled=false"
        ])
        .is_ok()
    );
    assert!("hyar-ppo".parse::<Algo>().is_err());

    // A corrupt checkpoint and a checkpoint of another configuration are refused.
    let dir = tmp("corrupt");
    let cfg = small(EnvId::CatchPoint, Algo::HyarTd3, 0, &[]);
    RunDir::new(&dir).train(cfg.clone(), &mut Quiet).unwrap();
    let other = small(EnvId::CatchPoint, Algo::HyarTd3, 0, &["td3.tau=0.01"]);
    let e = RunDir::new(&dir).train(other, &mut Quiet).unwrap_err().to_string();
    assert!(e.contains("different configuration (td3.tau differs)"), "{e}");
    // What HyAR-TD3 never reads (another algorithm's section, the checkpoint cadence) does
    // not make another run: the checkpoint loads and takes the requested config.
    let unread = small(
        EnvId::CatchPoint,
        Algo::HyarTd3,
        0,
        &[
            "pdqn.hidden=8",
            "hppo.gamma=0.5",
            "ddpg.tau_actor=0.5",
            "train.checkpoint_episodes=7",
        ],
    );
    assert_eq!(cfg.differences(&unread), Vec::<String>::new());
    let (run, ..) = RunDir::new(&dir).load_checkpoint(Some(&unread)).unwrap();
    assert_eq!(run.cfg, unread);
    let pdqn_a = small(EnvId::CatchPoint, Algo::Pdqn, 0, &[]);
    let pdqn_b = small(EnvId::CatchPoint, Algo::Pdqn, 0, &["pdqn.hidden=8", "td3.tau=0.01"]);
    assert_eq!(pdqn_a.differences(&pdqn_b), vec!["pdqn.hidden".to_string()]);
    let ck = dir.join("checkpoint.bin");
    // Older formats load where only another family's state changed since: format 11 changed
    // the DDPG learners' again (TD3's smoothing and delay as options), 10 the TD3 learners'
    // again (`clipped_double_q`), 9 the TD3 learners', 8 the DDPG learners', 6 and 7 HyAR's, 4
    // and 5 the PDQN family's, so HyAR-TD3's and PATD3's format-9 checkpoints are refused,
    // HyAR-DDPG's (single critic) and PADDPG's format-10 ones (a twin-critic HyAR-DDPG's, the
    // latent TD3's state, load), PDQN's load from 5 only, and the others' from 3 on. Formats 7
    // on are sealed; the older ones were written before checkpoints were: the payload alone,
    // its format name a postcard string (a length byte, then the name).
    let current = 11u8;
    let name = |format: u8| format!("hyar-checkpoint-{format}");
    let as_format = |path: &Path, from: u8, to: u8| {
        let file = std::fs::read(path).unwrap();
        let b = if files::is_sealed(&file) {
            files::unseal(&file).unwrap().to_vec()
        } else {
            file
        };
        let (old, new) = (name(from), name(to));
        let old = [&[old.len() as u8][..], old.as_bytes()].concat();
        let at = b.windows(old.len()).position(|w| w == &old[..]).unwrap();
        let b = [&b[..at], &[new.len() as u8][..], new.as_bytes(), &b[at + old.len()..]].concat();
        std::fs::write(path, if to >= 7 { files::seal(&b) } else { b }).unwrap();
    };
    let refused = |dir: &Path, cfg: &RunConfig, format: u8| {
        let e = RunDir::new(dir).load_checkpoint(Some(cfg)).unwrap_err().to_string();
        let want = format!("format \"{}\" ({})", name(format), cfg.algo);
        assert!(e.contains(&want), "{e}");
    };
    as_format(&ck, current, 9);
    refused(&dir, &cfg, 9);
    as_format(&ck, 9, current);
    assert!(RunDir::new(&dir).load_checkpoint(Some(&cfg)).is_ok());
    as_format(&ck, current, 8);
    refused(&dir, &cfg, 8);
    for (algo, set, loads_from) in [
        (Algo::Pdqn, "pdqn.hidden=16", 5),
        (Algo::Hppo, "pdqn.hidden=16", 3),
        (Algo::HyarDdpg, "pdqn.hidden=16", 11),
        (Algo::HyarDdpg, "ddpg.twin_critic=true", 10),
        (Algo::Paddpg, "pdqn.hidden=16", 11),
        (Algo::Patd3, "pdqn.hidden=16", 10),
    ] {
        let other_dir = tmp(&format!("format-{algo}-{set}"));
        let other = small(EnvId::CatchPoint, algo, 0, &[set]);
        RunDir::new(&other_dir).train(other.clone(), &mut Quiet).unwrap();
        let ck_other = other_dir.join("checkpoint.bin");
        for to in (3..current).rev() {
            as_format(&ck_other, to + 1, to);
            if to >= loads_from {
                assert!(
                    RunDir::new(&other_dir).load_checkpoint(Some(&other)).is_ok(),
                    "{algo} {set} {to}"
                );
            } else {
                refused(&other_dir, &other, to);
            }
        }
        if algo == Algo::Hppo {
            // An unsealed (older) checkpoint must parse to its last byte: cut or extended,
            // refused (HPPO's, readable in every older format).
            let legacy = std::fs::read(&ck_other).unwrap();
            assert!(!files::is_sealed(&legacy));
            for bad in [legacy[..legacy.len() / 2].to_vec(), [&legacy[..], &[0u8; 100]].concat()] {
                std::fs::write(&ck_other, &bad).unwrap();
                let e = RunDir::new(&other_dir)
                    .load_checkpoint(Some(&other))
                    .unwrap_err()
                    .to_string();
                assert!(e.contains("is damaged or not a hyar checkpoint"), "{e}");
            }
        }
        let _ = std::fs::remove_dir_all(&other_dir);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A checkpoint is sealed (header, length, checksum): damage anywhere in it, a cut or bytes
/// appended are refused by resume and by `eval` alike, naming the file, and resume writes
/// nothing; the intact file still resumes. (Every single-byte damage of a small sealed file:
/// the unit tests of `experiment::files`.)
#[test]
fn a_damaged_checkpoint_is_refused_and_never_trained_on() {
    let dir = tmp("damaged");
    let cfg = small(EnvId::Platform, Algo::Hhqn, 0, &["train.total_steps=300"]);
    RunDir::new(&dir).train(cfg.clone(), &mut Quiet).unwrap();
    let ck = dir.join("checkpoint.bin");
    let good = std::fs::read(&ck).unwrap();
    assert!(files::is_sealed(&good));
    let logs =
        |d: &Path| ["progress.csv", "eval.csv", "final.json", "config.toml"].map(|f| std::fs::read(d.join(f)).unwrap());
    let before = logs(&dir);
    // Header bytes, then positions spread over the payload (the replay buffer, the networks).
    let mut at: Vec<usize> = (0..files::HEADER_LEN + 8).collect();
    at.extend((0..64).map(|i| files::HEADER_LEN + 8 + i * (good.len() - files::HEADER_LEN - 9) / 63));
    let mut damaged: Vec<Vec<u8>> = at
        .iter()
        .map(|&i| {
            let mut b = good.clone();
            b[i] ^= 0x10;
            b
        })
        .collect();
    damaged.push(good[..good.len() - 1].to_vec());
    damaged.push([&good[..], b"trailing bytes"].concat());
    for (n, bad) in damaged.iter().enumerate() {
        std::fs::write(&ck, bad).unwrap();
        let e = RunDir::new(&dir).load_checkpoint(None).unwrap_err().to_string();
        assert!(
            e.contains("is damaged") && e.contains("checkpoint.bin"),
            "case {n}: {e}"
        );
        // Resuming from it is refused before anything is written.
        let e = RunDir::new(&dir)
            .train(cfg.clone(), &mut Quiet)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is damaged"), "case {n}: {e}");
        assert!(
            logs(&dir) == before,
            "case {n}: a refused resume changed the run's files"
        );
    }
    std::fs::write(&ck, &good).unwrap();
    let fin = RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
    assert_eq!(fin.total_steps, 300);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Each algorithm's run identity holds exactly the sections it reads: a change in one of them
/// makes another run, a change anywhere else does not.
#[test]
fn a_run_is_identified_by_the_sections_its_algorithm_reads() {
    let sections = [
        ("repr", "repr.hidden=64"),
        ("td3", "td3.hidden=64"),
        ("ddpg", "ddpg.hidden=64"),
        ("baseline", "baseline.noise_std=0.3"),
        ("paddpg", "paddpg.hidden=64"),
        ("patd3", "patd3.hidden=64"),
        ("pdqn", "pdqn.hidden=64"),
        ("hhqn", "hhqn.hidden=64"),
        ("hppo", "hppo.hidden=64"),
        ("train", "train.total_steps=123"),
        ("env_options", "env_options.max_steps=50"),
    ];
    let reads = |algo: Algo| -> Vec<&str> {
        let own: &[&str] = match algo {
            Algo::HyarTd3 => &["repr", "td3"],
            Algo::HyarDdpg => &["repr", "ddpg"],
            Algo::Paddpg => &["baseline", "paddpg"],
            Algo::Patd3 => &["baseline", "patd3"],
            Algo::Pdqn | Algo::PdqnTd3 | Algo::Mpdqn => &["pdqn"],
            Algo::Hhqn | Algo::HhqnTd3 => &["hhqn"],
            Algo::Hppo => &["hppo"],
        };
        own.iter().copied().chain(["train", "env_options"]).collect()
    };
    for algo in Algo::ALL {
        let base = small(EnvId::Platform, algo, 0, &[]);
        for (section, set) in sections {
            let changed = small(EnvId::Platform, algo, 0, &[set]);
            let diff = base.differences(&changed);
            if reads(algo).contains(&section) {
                assert_eq!(diff.len(), 1, "{algo}: {set} must make another run, got {diff:?}");
                assert!(diff[0].starts_with(section), "{algo}: {diff:?}");
            } else {
                assert!(diff.is_empty(), "{algo} never reads {section}, got {diff:?}");
            }
        }
        // A partly given section keeps the rest of its own defaults.
        let pa = small(EnvId::Platform, algo, 0, &["paddpg.hidden=64", "patd3.hidden=64"]);
        assert_eq!((pa.paddpg.actor_lr, pa.paddpg.tau_critic), (3e-4, 5e-3));
        assert_eq!(pa.patd3.policy_noise, 0.2);
        let cadence = small(EnvId::Platform, algo, 0, &["train.checkpoint_secs=7"]);
        assert!(base.differences(&cadence).is_empty(), "{algo}");
        assert_eq!(
            base.differences(&small(EnvId::Platform, algo, 1, &[])),
            vec!["seed".to_string()]
        );
    }
}

#[test]
fn the_warm_up_replayed_without_an_agent_takes_the_runs_own_env_steps() {
    use hyar::experiment::run::{Run, warmup_steps};
    for (env, algo, seed) in [
        (EnvId::Platform, Algo::HyarTd3, 0),
        (EnvId::Goal, Algo::HyarDdpg, 3),
        (EnvId::HardMove(4), Algo::HyarTd3, 1),
    ] {
        let cfg = small(env, algo, seed, &[]);
        let mut run = Run::new(cfg.clone()).unwrap();
        let played = run.prepare(&mut |_, _, _| ()).unwrap();
        assert!(played >= 60, "{env}: {played} steps for 60 episodes");
        assert_eq!(warmup_steps(&cfg).unwrap(), played, "{env} {algo} seed {seed}");
    }
    // Another seed plays other episodes; the baselines have no warm-up.
    let (a, b) = (
        small(EnvId::Platform, Algo::HyarTd3, 0, &[]),
        small(EnvId::Platform, Algo::HyarTd3, 1, &[]),
    );
    assert_ne!(warmup_steps(&a).unwrap(), warmup_steps(&b).unwrap());
    assert_eq!(warmup_steps(&small(EnvId::Platform, Algo::Pdqn, 0, &[])).unwrap(), 0);
}

#[test]
fn reproduce_grid_runs_in_parallel_skips_finished_runs_and_writes_results() {
    use hyar::experiment::reproduce::Grid;
    let root = tmp("grid");
    let overrides: Vec<String> = [
        "hyar.warmup_episodes=40",
        "repr.pretrain_steps=40",
        "repr.lsc_samples=100",
        "train.total_steps=300",
        "train.eval_every=100",
        "train.eval_episodes=5",
        "train.final_evals=2",
        "train.checkpoint_secs=0",
        "td3.hidden=16",
        "repr.hidden=16",
        "pdqn.hidden=16",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let grid = Grid {
        envs: vec![EnvId::Platform, EnvId::HardMove(4)],
        algos: vec![Algo::HyarTd3, Algo::Pdqn],
        seeds: vec![0, 1],
        overrides,
        steps: None,
        config_dir: Some(CONFIGS.into()),
        runs_dir: root.join("runs"),
        results_dir: root.join("results"),
        jobs: 2,
        every_cell: false,
        progress_every: std::time::Duration::ZERO,
    };
    let lines = std::sync::Mutex::new(Vec::new());
    let failed = grid.run(&|l| lines.lock().unwrap().push(l.to_string())).unwrap();
    assert_eq!(failed, 0, "{:?}", lines.lock().unwrap());
    assert_eq!(
        lines.lock().unwrap().iter().filter(|l| l.starts_with("done")).count(),
        8
    );
    // Progress lines (here after every episode) name the run, its steps and its budget.
    assert!(
        lines
            .lock()
            .unwrap()
            .iter()
            .any(|l| l.starts_with("progress platform pdqn seed 1: ") && l.contains(" / 300 steps, last evaluation ")),
        "{:?}",
        lines.lock().unwrap()
    );
    let again = std::sync::Mutex::new(Vec::new());
    grid.run(&|l| again.lock().unwrap().push(l.to_string())).unwrap();
    assert!(
        again.lock().unwrap().iter().all(|l| l.starts_with("skip")),
        "finished runs are skipped"
    );
    // --status: every run of the grid finished; a third seed not started, or started where a
    // run directory holds evaluations.
    use hyar::experiment::reproduce::Progress;
    let st = grid.status().unwrap();
    assert_eq!(st.len(), 8);
    assert!(
        st.iter().all(
            |(_, p)| matches!(p, Progress::Finished { score, differs } if score.is_finite() && differs.is_empty())
        )
    );
    // After a config change, finished runs are kept and said to be another config's, for the
    // algorithm that reads the changed key only.
    let mut moved = grid.clone();
    moved.overrides.push("pdqn.hidden=8".into());
    for (j, p) in moved.status().unwrap() {
        let Progress::Finished { differs, .. } = p else {
            panic!("{j:?} is finished")
        };
        let expect: Vec<String> = match j.algo {
            Algo::Pdqn => vec!["pdqn.hidden".into()],
            _ => vec![],
        };
        assert_eq!(differs, expect, "{j:?}");
    }
    let moved_log = std::sync::Mutex::new(Vec::new());
    moved.run(&|l| moved_log.lock().unwrap().push(l.to_string())).unwrap();
    let moved_log = moved_log.into_inner().unwrap();
    assert_eq!(
        moved_log
            .iter()
            .filter(|l| l.contains("under another config (pdqn.hidden differs): move it away to rerun"))
            .count(),
        4,
        "{moved_log:?}"
    );
    assert!(
        moved_log.iter().all(|l| l.starts_with("skip")),
        "finished runs are never overwritten"
    );
    // The table keeps their scores but says which cells mix in another config's runs.
    let moved_table = std::fs::read_to_string(moved.summarise().unwrap()).unwrap();
    assert_eq!(
        moved_table.matches("(2) (another config, see Runs)").count(),
        2,
        "the two PDQN cells:\n{moved_table}"
    );
    assert_eq!(
        moved_table
            .matches("under another config (pdqn.hidden differs)")
            .count(),
        4,
        "{moved_table}"
    );
    let wider = Grid {
        seeds: vec![0, 1, 2],
        ..grid.clone()
    };
    let started = root.join("runs/platform/pdqn/seed2");
    std::fs::create_dir_all(&started).unwrap();
    std::fs::write(
        started.join("eval.csv"),
        "total_steps,episode,score,wall_s\n100,30,0.1,4.0\n200,61,0.2,14.0\n250,80,0.3,19.0\n",
    )
    .unwrap();
    let st = wider.status().unwrap();
    let of = |env: EnvId, algo: Algo, seed: u64| {
        st.iter()
            .find(|(j, _)| (j.env, j.algo, j.seed) == (env, algo, seed))
            .map(|(_, p)| p.clone())
            .unwrap()
    };
    assert_eq!(
        of(EnvId::Platform, Algo::Pdqn, 2),
        Progress::Started {
            steps: 250,
            total: 300,
            running: None,
            steps_per_s: Some(10.0)
        }
    );
    assert_eq!(
        of(EnvId::HardMove(4), Algo::Pdqn, 2),
        Progress::NotStarted { total: 300 }
    );
    std::fs::remove_dir_all(&started).unwrap();
    let table = std::fs::read_to_string(grid.summarise().unwrap()).unwrap();
    assert!(table.contains("| platform | 300 |"), "{table}");
    assert!(
        table.contains("0.98 +- 0.01") && table.contains("0.93 +- 0.05"),
        "paper values beside ours:\n{table}"
    );
    assert!(
        table.contains("(2)<br>paper"),
        "two finished seeds per cell, the paper under ours:\n{table}"
    );
    assert!(!table.contains("another config"), "{table}");
    // Beside each score, the mean over the last tenth of training; HyAR's uncounted warm-up.
    assert!(table.contains("| hard-move-4 | hyar-td3 | 2 | "), "{table}");
    let warm_row = table
        .lines()
        .find(|l| l.starts_with("| platform | 40 | "))
        .unwrap_or_else(|| panic!("a warm-up row for Platform:\n{table}"));
    let per_seed: Vec<u64> = [0, 1]
        .iter()
        .map(|&seed| {
            hyar::experiment::run::warmup_steps(
                &grid
                    .config(&hyar::experiment::reproduce::Job {
                        env: EnvId::Platform,
                        algo: Algo::HyarTd3,
                        seed,
                    })
                    .unwrap(),
            )
            .unwrap()
        })
        .collect();
    let mean = (per_seed[0] + per_seed[1]) as f64 / 2.0;
    assert!(
        warm_row.starts_with(&format!("| platform | 40 | {mean:.0} +- ")),
        "{warm_row} vs {per_seed:?}"
    );
    for f in [
        "curves.png",
        "curves.svg",
        "curves/platform.png",
        "curves/platform.svg",
        "scaling.png",
        "scaling.svg",
    ] {
        assert!(
            std::fs::metadata(root.join("results").join(f)).unwrap().len() > 1000,
            "{f}"
        );
    }
    // The curves name each panel's seed count and the smoothing, and label steps readably.
    let curves = std::fs::read_to_string(root.join("results/curves.svg")).unwrap();
    for t in [
        "platform (2 seeds each)",
        "hard-move-4 (2 seeds each)",
        "eval return, mean of last 2 evals",
        "300",
    ] {
        assert!(curves.contains(&format!(">\n{t}\n</text>")), "{t} not in {curves}");
    }
    // A panel without runs says so instead of showing empty axes.
    let with_goal = Grid {
        envs: vec![EnvId::Goal, EnvId::Platform],
        results_dir: root.join("results-goal"),
        ..grid.clone()
    };
    with_goal.summarise().unwrap();
    let curves = std::fs::read_to_string(root.join("results-goal/curves.svg")).unwrap();
    assert_eq!(curves.matches(">\nno runs yet\n</text>").count(), 1, "{curves}");
    assert!(curves.contains(">\ngoal\n</text>"), "{curves}");
    // The scaling figure has the Hard Move line of each algorithm that ran there, with its seeds.
    let scaling = std::fs::read_to_string(root.join("results/scaling.svg")).unwrap();
    assert!(
        ["hyar-td3", "pdqn", "(2)"]
            .iter()
            .all(|t| scaling.contains(&format!(">\n{t}\n</text>"))),
        "{scaling}"
    );
    // A subset grid (one algorithm, one env, one seed) widened to the runs on disk finds all
    // of them again, in Table 2's env and column order; directories that are not runs are skipped.
    std::fs::create_dir_all(root.join("runs").join("bin")).unwrap();
    std::fs::create_dir_all(root.join("runs").join("platform").join("notes")).unwrap();
    let subset = Grid {
        envs: vec![EnvId::HardMove(4)],
        algos: vec![Algo::HyarTd3],
        seeds: vec![1],
        ..grid.clone()
    };
    // MP-DQN is left out where its K passes per state are impractical, unless asked for.
    let table_grid = Grid {
        envs: EnvId::TABLE2.to_vec(),
        algos: vec![Algo::Mpdqn, Algo::Pdqn],
        seeds: vec![0],
        ..grid.clone()
    };
    let cells = |g: &Grid| {
        g.jobs()
            .iter()
            .filter(|j| j.algo == Algo::Mpdqn)
            .map(|j| j.env)
            .collect::<Vec<_>>()
    };
    let small_k: Vec<EnvId> = EnvId::TABLE2
        .into_iter()
        .filter(|e| !matches!(e, EnvId::HardMove(n) if *n >= 6))
        .collect();
    assert_eq!(cells(&table_grid), small_k);
    assert_eq!(table_grid.jobs().iter().filter(|j| j.algo == Algo::Pdqn).count(), 8);
    let every = Grid {
        every_cell: true,
        ..table_grid.clone()
    };
    assert_eq!(cells(&every), EnvId::TABLE2.to_vec());
    for env in EnvId::TABLE2 {
        let built = hyar::envs::Env::new(env, &Default::default(), 0).unwrap();
        assert_eq!(
            env.discrete_actions().unwrap(),
            built.action_space().num_actions(),
            "{env}"
        );
    }

    let wide = subset.widened_to_runs_on_disk();
    assert_eq!(wide.envs, vec![EnvId::Platform, EnvId::HardMove(4)]);
    assert_eq!(wide.algos, vec![Algo::Pdqn, Algo::HyarTd3]);
    assert_eq!(wide.seeds, vec![0, 1]);
    let table_wide = std::fs::read_to_string(wide.summarise().unwrap()).unwrap();
    assert!(
        table_wide.contains("(2)<br>paper") && table_wide.contains("0.93 +- 0.05"),
        "{table_wide}"
    );
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_diverging_loss_stops_the_run_with_a_named_error_and_keeps_the_checkpoint() {
    let dir = tmp("nan");
    // A learning rate this large blows the critic up within a few updates.
    let cfg = small(
        EnvId::HardMove(4),
        Algo::HyarTd3,
        0,
        &["td3.critic_lr=1e30", "td3.actor_lr=1e30"],
    );
    let err = RunDir::new(&dir).train(cfg.clone(), &mut Quiet).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, hyar::Error::NonFinite { .. }),
        "expected a non-finite loss error, got {msg}"
    );
    assert!(msg.contains("loss") && msg.contains("at update"), "{msg}");
    // The checkpoint written before training (after warm-up) is intact and loadable.
    let (run, ..) = RunDir::new(&dir).load_checkpoint(Some(&cfg)).unwrap();
    assert!(run.prepared);
    assert!(!dir.join("final.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn hyar_ddpg_learns_platform_on_a_reduced_budget() {
    // As the HyAR-TD3 test, over 12000 steps: HyAR-DDPG learns more slowly and swings more.
    // Seeds 0 and 1 score 0.70 and 0.67 with libm's tanhf, 0.53 and 0.53 with ours; 0.14 with
    // the actor frozen (actor_lr 1e-12). One seed at 5000 steps sat on the threshold, and seeds
    // 2-5 at 12000 steps range from 0.18 to 0.94: a single seed is no test.
    let scores = short_platform_scores(Algo::HyarDdpg, 12000, &[0, 1]);
    let mean = scores.iter().sum::<f64>() / scores.len() as f64;
    assert!(
        mean > 0.3,
        "HyAR-DDPG Platform after 12000 steps: {scores:?} (random 0.155)"
    );
}

#[test]
fn paper_lsc_on_e_runs_deterministically_and_changes_the_run() {
    let run = |extra: &[&str]| {
        let dir = tmp(&format!("lsce-{}", extra.len()));
        RunDir::new(&dir)
            .train(small(EnvId::HardMove(4), Algo::HyarTd3, 1, extra), &mut Quiet)
            .unwrap();
        let p = rows(&dir.join("progress.csv"));
        let _ = std::fs::remove_dir_all(&dir);
        p
    };
    let with_e = run(&["repr.lsc_rescale_e=true"]);
    assert_eq!(with_e, run(&["repr.lsc_rescale_e=true"]));
    assert_ne!(with_e, run(&[]));
}

#[test]
fn every_algorithm_trains_on_after_loading_its_checkpoint() {
    for algo in Algo::ALL {
        let dir = tmp(&format!("restore-{algo}"));
        let extra = [
            "pdqn.hidden=16",
            "hhqn.hidden=16",
            "hppo.hidden=16",
            "paddpg.hidden=16",
            "patd3.hidden=16",
        ];
        let cfg = small(EnvId::Platform, algo, 0, &extra);
        RunDir::new(&dir).train(cfg.clone(), &mut Quiet).unwrap();
        let (mut run, ..) = RunDir::new(&dir).load_checkpoint(Some(&cfg)).unwrap();
        // Gradient buffers are rebuilt: updates run again after loading.
        for _ in 0..30 {
            run.train_episode().unwrap();
        }
        assert!(run.evaluate(false).unwrap().score.is_finite(), "{algo}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn reproduce_seeds_take_a_count_a_range_or_a_list() {
    let bin = env!("CARGO_BIN_EXE_hyar");
    let runs = tmp("seed-sets");
    let status = |seeds: &str| {
        let out = std::process::Command::new(bin)
            .args([
                "reproduce",
                "--status",
                "--algos",
                "pdqn",
                "--envs",
                "platform",
                "--seeds",
                seeds,
            ])
            .args(["--config-dir", CONFIGS, "--runs"])
            .arg(&runs)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        let seeds: Vec<String> = text
            .lines()
            .filter_map(|l| {
                l.strip_prefix("platform pdqn seed ")?
                    .split(':')
                    .next()
                    .map(String::from)
            })
            .collect();
        (out.status.success(), seeds, text)
    };
    assert_eq!(status("2").1, ["0", "1"]);
    assert_eq!(status("2..4").1, ["2", "3"]);
    assert_eq!(status("4,1").1, ["4", "1"]);
    for bad in ["1,1", "3..3", "x", "0"] {
        let (ok, seeds, text) = status(bad);
        assert!(!ok && seeds.is_empty() && text.contains("--seeds"), "{bad}: {text}");
    }
    let _ = std::fs::remove_dir_all(&runs);
}

/// A profile may give one algorithm a shorter budget than the env's (the release's 2e5-step Goal
/// runs of PDQN and HPPO): the table counts its runs against its own budget and says so.
#[test]
fn the_table_counts_each_run_against_its_own_algorithms_budget() {
    use hyar::experiment::reproduce::Grid;
    let root = tmp("own-budget");
    let configs = root.join("configs");
    std::fs::create_dir_all(configs.join("profiles/short")).unwrap();
    let platform = std::fs::read_to_string(Path::new(CONFIGS).join("platform.toml")).unwrap();
    std::fs::write(
        configs.join("platform.toml"),
        platform.replace("total_steps = 200_000", "total_steps = 300"),
    )
    .unwrap();
    std::fs::write(
        configs.join("profiles/short/pdqn.platform.toml"),
        "[train]\ntotal_steps = 200\n",
    )
    .unwrap();
    let grid = Grid {
        envs: vec![EnvId::Platform],
        algos: vec![Algo::Hppo, Algo::Pdqn],
        seeds: vec![0],
        overrides: [
            "profile=short",
            "train.eval_every=100",
            "train.eval_episodes=5",
            "train.final_evals=1",
            "train.checkpoint_secs=0",
            "pdqn.hidden=16",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        steps: None,
        config_dir: Some(configs),
        runs_dir: root.join("runs"),
        results_dir: root.join("results"),
        jobs: 2,
        every_cell: false,
        progress_every: std::time::Duration::ZERO,
    };
    assert_eq!(grid.run(&|_| {}).unwrap(), 0);
    let table = std::fs::read_to_string(grid.summarise().unwrap()).unwrap();
    let row = table.lines().find(|l| l.starts_with("| platform |")).unwrap();
    assert!(row.starts_with("| platform | 300 |"), "{row}");
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    assert!(cells[3].contains("(1)<br>"), "HPPO at the env's budget: {row}");
    assert!(cells[4].contains("(1) at 200 steps<br>"), "PDQN at its own: {row}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_run_directory_another_process_trains_in_is_left_alone() {
    use hyar::experiment::reproduce::{Grid, Progress};
    use hyar::experiment::run_lock::RunLock;
    let root = tmp("locked");
    let grid = Grid {
        envs: vec![EnvId::Platform],
        algos: vec![Algo::Pdqn],
        seeds: vec![0],
        overrides: [
            "train.total_steps=200",
            "train.eval_every=100",
            "train.eval_episodes=2",
            "pdqn.hidden=8",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
        steps: None,
        config_dir: Some(CONFIGS.into()),
        runs_dir: root.join("runs"),
        results_dir: root.join("results"),
        jobs: 1,
        every_cell: false,
        progress_every: std::time::Duration::ZERO,
    };
    let job = grid.jobs().remove(0);
    let dir = grid.run_dir(&job);
    std::fs::create_dir_all(&dir).unwrap();
    // Another handle stands for the other process: flock locks of two opens conflict.
    let other = RunLock::acquire(&dir).unwrap();
    let pid = std::process::id();
    let e = RunDir::new(&dir)
        .train(grid.config(&job).unwrap(), &mut Quiet)
        .unwrap_err();
    assert_eq!(
        e,
        hyar::Error::Busy {
            dir: dir.display().to_string(),
            pid: Some(pid)
        }
    );
    assert!(e.to_string().contains(&format!("pid {pid}")), "{e}");
    let files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|f| f.unwrap().file_name())
        .collect();
    assert_eq!(files, ["lock"], "nothing written beside the lock");
    let st = grid.status().unwrap();
    assert!(
        matches!(st[0].1, Progress::Started { steps: 0, running: Some(p), .. } if p == pid),
        "{st:?}"
    );
    // The grid skips the run instead of failing it, and trains it once the lock is released.
    let lines = std::sync::Mutex::new(Vec::new());
    assert_eq!(grid.run(&|l| lines.lock().unwrap().push(l.to_string())).unwrap(), 0);
    let lines = lines.into_inner().unwrap();
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("skip platform pdqn seed 0: ") && l.contains("another process")),
        "{lines:?}"
    );
    assert!(!dir.join("final.json").exists());
    drop(other);
    assert_eq!(grid.run(&|_| {}).unwrap(), 0);
    assert!(matches!(grid.status().unwrap()[0].1, Progress::Finished { .. }));
    assert_eq!(RunLock::holder(&dir), None, "released at the end of training");
    std::fs::remove_dir_all(&root).ok();
}

/// A configuration that cannot run is refused before the run directory exists: the corrected
/// command then starts cleanly instead of meeting "holds a different run".
#[test]
fn a_rejected_config_writes_nothing_and_the_corrected_one_runs() {
    let cases: [(EnvId, Algo, &str, &str); 8] = [
        (EnvId::Platform, Algo::HyarTd3, "repr.lr=-1", "lr"),
        (EnvId::Platform, Algo::HyarTd3, "repr.hidden=0", "hidden"),
        (
            EnvId::Platform,
            Algo::HyarTd3,
            "hyar.learning_starts=0",
            "hyar.learning_starts",
        ),
        (EnvId::Platform, Algo::Pdqn, "pdqn.hidden=0", "hidden"),
        (EnvId::Platform, Algo::Pdqn, "pdqn.q_lr=-1", "lr"),
        (
            EnvId::CatchPoint,
            Algo::Hhqn,
            "env_options.catch_chances=0",
            "catch_chances",
        ),
        (EnvId::Goal, Algo::Hppo, "env_options.max_steps=7", "max_steps"),
        (EnvId::Platform, Algo::Hppo, "train.eval_every=500", "train.eval_every"),
    ];
    for (env, algo, bad, want) in cases {
        let dir = tmp(&format!("rejected-{algo}"));
        let err = RunConfig::load(Path::new(CONFIGS), env, algo, 0, &small_set(&[bad]))
            .and_then(|cfg| RunDir::new(&dir).train(cfg, &mut Quiet))
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{bad}: {err}");
        assert!(!dir.exists(), "{bad}: the rejected command wrote {}", dir.display());
    }
    let dir = tmp("rejected-then-fixed");
    let bad = RunConfig::load(
        Path::new(CONFIGS),
        EnvId::Platform,
        Algo::Hhqn,
        0,
        &small_set(&["hhqn.hidden=0"]),
    );
    assert!(bad.and_then(|c| RunDir::new(&dir).train(c, &mut Quiet)).is_err());
    let fixed = small(EnvId::Platform, Algo::Hhqn, 0, &["train.total_steps=200"]);
    assert_eq!(RunDir::new(&dir).train(fixed, &mut Quiet).unwrap().total_steps, 200);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A log cut or replaced after the last checkpoint is refused on resume, naming it, and left
/// as it was; the old build padded it with NUL bytes and carried on.
#[test]
fn a_resume_refuses_logs_that_do_not_match_the_checkpoint() {
    let dir = tmp("logs");
    let cfg = small(EnvId::Platform, Algo::Hhqn, 0, &["train.total_steps=300"]);
    RunDir::new(&dir).train(cfg.clone(), &mut Quiet).unwrap();
    for (name, damage) in [
        ("eval.csv", "delete"),
        ("eval.csv", "cut"),
        ("progress.csv", "cut"),
        ("progress.csv", "rows of another run"),
        ("eval.csv", "header"),
    ] {
        let path = dir.join(name);
        let good = std::fs::read(&path).unwrap();
        match damage {
            "delete" => std::fs::remove_file(&path).unwrap(),
            "cut" => std::fs::write(&path, &good[..good.len() / 2]).unwrap(),
            "header" => std::fs::write(&path, [b"steps,score\n", &good[..]].concat()).unwrap(),
            _ => {
                let text = String::from_utf8(good.clone()).unwrap();
                let mut lines: Vec<&str> = text.lines().collect();
                lines.remove(1);
                std::fs::write(&path, lines.join("\n") + "\n").unwrap();
            }
        }
        let before = std::fs::read(&path).ok();
        let err = RunDir::new(&dir)
            .train(cfg.clone(), &mut Quiet)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(name) && err.contains("checkpoint expects"),
            "{name} {damage}: {err}"
        );
        assert_eq!(
            std::fs::read(&path).ok(),
            before,
            "{name} {damage}: the refused resume changed it"
        );
        std::fs::write(&path, &good).unwrap();
    }
    // Intact, it resumes (here: finishes at once) and rewrites nothing it should keep.
    let eval = std::fs::read(dir.join("eval.csv")).unwrap();
    RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
    assert_eq!(std::fs::read(dir.join("eval.csv")).unwrap(), eval);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A value of the wrong type names its dotted key and where it came from (`--set` or the file
/// that set it), not only serde's message.
#[test]
fn a_type_error_names_the_key_and_its_source() {
    let load = |dir: &Path, set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        RunConfig::load(dir, EnvId::Platform, Algo::Pdqn, 0, &set)
            .unwrap_err()
            .to_string()
    };
    let configs = Path::new(CONFIGS);
    let e = load(configs, &["train.eval_episodes=abc"]);
    assert!(
        e.contains("train.eval_episodes") && e.contains("(from --set train.eval_episodes=abc)"),
        "{e}"
    );
    let e = load(configs, &["td3.rsc.enabled=7"]);
    assert!(e.contains("td3.rsc.enabled") && e.contains("expected a boolean"), "{e}");
    let e = load(configs, &["td3.nokey=7"]);
    assert!(e.contains("td3.nokey") && e.contains("unknown field"), "{e}");
    let dir = tmp("typed-configs");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(configs.join("platform.toml")).unwrap();
    let mut in_pdqn = false;
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with('[') {
                in_pdqn = l == "[pdqn]";
            }
            if in_pdqn && l.starts_with("gamma =") {
                "gamma = \"high\"".to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(dir.join("platform.toml"), edited.join("\n")).unwrap();
    let e = load(&dir, &[]);
    assert!(e.contains("pdqn.gamma") && e.contains("platform.toml"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An env file that leaves keys out keeps the shipped values for them (an empty platform.toml
/// used to run PDQN with gamma 0.95, the generic default, instead of Platform's 0.9).
#[test]
fn a_partial_env_file_keeps_the_shipped_values() {
    let dir = tmp("partial-configs");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("platform.toml"), "").unwrap();
    for algo in Algo::ALL {
        let shipped = RunConfig::load(Path::new(CONFIGS), EnvId::Platform, algo, 0, &[]).unwrap();
        let empty = RunConfig::load(&dir, EnvId::Platform, algo, 0, &[]).unwrap();
        assert_eq!(empty, shipped, "{algo}");
    }
    std::fs::write(dir.join("platform.toml"), "[pdqn]\ngamma = 0.5\n").unwrap();
    let partial = RunConfig::load(&dir, EnvId::Platform, Algo::Pdqn, 0, &[]).unwrap();
    let shipped = RunConfig::load(Path::new(CONFIGS), EnvId::Platform, Algo::Pdqn, 0, &[]).unwrap();
    assert_eq!((partial.pdqn.gamma, shipped.pdqn.gamma), (0.5, 0.9));
    assert_eq!(partial.pdqn.batch_size, shipped.pdqn.batch_size);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `ddpg.twin_critic` (the `twin-critic` profile) makes HyAR-DDPG the latent TD3 with DDPG's
/// settings: a run equals the HyAR-TD3 run with `[td3]` = `DdpgConfig::as_twin_td3`, row for
/// row, and differs from the single-critic run. On the CODE's values that `[td3]` is the one
/// the full-budget "twin-min" runs of results/README.md were trained with (HyAR-TD3 with
/// policy_freq 1, no smoothing, DDPG's rates and clip).
#[test]
fn hyar_ddpg_twin_critic_is_the_latent_td3_with_ddpg_settings() {
    let twin = small(EnvId::CatchPoint, Algo::HyarDdpg, 3, &["ddpg.twin_critic=true"]);
    let mut td3 = small(EnvId::CatchPoint, Algo::HyarTd3, 3, &[]);
    td3.td3 = twin.ddpg.as_twin_td3();
    td3.hyar.rl_buffer = twin.hyar.rl_buffer_ddpg;
    let single = small(EnvId::CatchPoint, Algo::HyarDdpg, 3, &[]);
    let mut logs = Vec::new();
    for (name, cfg) in [("twin", twin), ("td3", td3), ("single", single)] {
        let dir = tmp(&format!("twin-critic-{name}"));
        RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
        logs.push([rows(&dir.join("progress.csv")), rows(&dir.join("eval.csv"))]);
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(logs[0][0].len() > 10);
    assert_eq!(logs[0], logs[1], "twin-critic HyAR-DDPG and its latent TD3 differ");
    assert_ne!(logs[0][0], logs[2][0], "twin-critic changed nothing");
    let profile =
        RunConfig::load_builtin(EnvId::HardMove(4), Algo::HyarDdpg, 0, &["profile=twin-critic".into()]).unwrap();
    assert!(profile.ddpg.twin_critic);
    let lanes = [
        "td3.policy_freq=1",
        "td3.policy_noise=0",
        "td3.actor_lr=0.0001",
        "td3.critic_lr=0.001",
        "td3.actor_clip_norm=1",
    ]
    .map(String::from);
    for env in [EnvId::HardMove(4), EnvId::CatchPoint, EnvId::Platform] {
        let ddpg = RunConfig::load_builtin(env, Algo::HyarDdpg, 0, &[]).unwrap().ddpg;
        let td3 = RunConfig::load_builtin(env, Algo::HyarTd3, 0, &lanes).unwrap().td3;
        assert_eq!(ddpg.as_twin_td3(), td3, "{env}");
    }
    // Goal's and Hard Goal's two CODE rates (actor 1e-4 and 1e-3, critic 1e-3 and 5e-3) carry
    // over: the critics' as TD3's tau, the actor's as its own tau_actor.
    for (env, actor, critic) in [(EnvId::Goal, 1e-4, 1e-3), (EnvId::HardGoal, 1e-3, 5e-3)] {
        let cfg = RunConfig::load_builtin(env, Algo::HyarDdpg, 0, &["profile=twin-critic".into()]).unwrap();
        assert_eq!((cfg.ddpg.tau_actor, cfg.ddpg.tau_critic), (actor, critic), "{env}");
        let td3 = cfg.ddpg.as_twin_td3();
        assert_eq!((td3.tau, td3.tau_actor), (critic, Some(actor)), "{env}");
    }
    // HyAR-DDPG's option alone.
    let e = RunConfig::load_builtin(EnvId::Platform, Algo::Paddpg, 0, &["paddpg.twin_critic=true".into()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("paddpg.twin_critic") && e.contains("HyAR-DDPG's option"),
        "{e}"
    );
}

/// Stops a run after `after` training episodes (its checkpoint saved at that episode's end).
struct StopAfter {
    after: u64,
    seen: u64,
}

impl hyar::experiment::run_dir::Observer for StopAfter {
    fn episode(&mut self, _run: hyar::experiment::RunView<'_>, _rec: &hyar::experiment::EpisodeRecord, _rate: f64) {
        self.seen += 1;
    }
    fn stop(&mut self) -> bool {
        self.seen >= self.after
    }
}

/// Every file of a directory and its subfolders with its bytes (the lock file aside), by path
/// relative to it.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for p in std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()) {
            if p.is_dir() {
                walk(root, &p, out);
            } else if p.file_name().unwrap() != "lock" {
                let name = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.push((name, std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut files = Vec::new();
    walk(dir, dir, &mut files);
    files.sort();
    files
}

/// A fork continues its source's state exactly: with nothing changed it reproduces the
/// uninterrupted run row for row; a changed exploration schedule takes effect from the fork's
/// first episode on and nowhere before; the source is left as it was; a fork resumes only under
/// the overrides it was made with; and every refused fork writes nothing.
#[test]
fn a_fork_continues_its_source_exactly_under_the_settings_it_changes() {
    use hyar::experiment::AnyAgent;
    use hyar::experiment::run_dir::FORK_FILE;
    let extra = ["hyar.sigma_decay_episodes=10", "train.total_steps=1200"];
    let cfg = small(EnvId::Goal, Algo::HyarTd3, 3, &extra);
    let whole = tmp("fork-whole");
    RunDir::new(&whole).train(cfg.clone(), &mut Quiet).unwrap();
    // The source: the same run stopped after 120 RL episodes.
    let source = tmp("fork-source");
    let mut stop = StopAfter { after: 120, seen: 0 };
    let stopped = RunDir::new(&source).train(cfg.clone(), &mut stop).unwrap_err();
    assert!(matches!(stopped, hyar::Error::Stopped { .. }), "{stopped}");
    let (at, ..) = RunDir::new(&source).load_checkpoint(None).unwrap();
    assert!(
        at.total_steps > 100 && at.total_steps < 1100,
        "stopped at {}",
        at.total_steps
    );
    // Rows past the checkpoint, as a run killed between checkpoints (or still training) has.
    let log = source.join("progress.csv");
    let text = std::fs::read_to_string(&log).unwrap();
    let last = text.lines().last().unwrap().to_string();
    std::fs::write(&log, format!("{text}{last}\n")).unwrap();
    let before = snapshot(&source);

    // Nothing changed: the uninterrupted run, row for row.
    let same = tmp("fork-same");
    let (fork_cfg, rec) = RunDir::new(&same).fork_from(&RunDir::new(&source), None, &[]).unwrap();
    assert!(rec.changes.is_empty(), "{:?}", rec.changes);
    assert_eq!((rec.at_step, rec.at_episode), (at.total_steps, at.episodes));
    assert_eq!(rec.from, source.canonicalize().unwrap().display().to_string());
    RunDir::new(&same).train(fork_cfg, &mut Quiet).unwrap();
    for f in ["eval.csv", "progress.csv"] {
        assert_eq!(
            rows(&whole.join(f)),
            rows(&same.join(f)),
            "{f}: the fork left the run's path"
        );
    }
    assert_eq!(snapshot(&source), before, "the fork changed its source");

    // A smaller exploration noise after the decay: the same rows up to the fork, other rows after.
    let quieter = tmp("fork-quieter");
    let set = ["hyar.sigma_end=0.02".to_string()];
    let (fork_cfg, rec) = RunDir::new(&quieter)
        .fork_from(&RunDir::new(&source), None, &set)
        .unwrap();
    assert_eq!(rec.changes.len(), 1);
    let c = &rec.changes[0];
    assert_eq!(
        (c.key.as_str(), c.from.as_str(), c.to.as_str()),
        ("hyar.sigma_end", "0.1", "0.02")
    );
    let written: hyar::experiment::run_dir::ForkRecord =
        serde_json::from_str(&std::fs::read_to_string(quieter.join(FORK_FILE)).unwrap()).unwrap();
    assert_eq!(written, rec);
    let (run, ..) = RunDir::new(&quieter).load_checkpoint(None).unwrap();
    let AnyAgent::Hyar(agent) = run.agent() else {
        panic!("a HyAR run")
    };
    assert_eq!(
        agent.exploration_sigma(),
        0.02,
        "the fork's checkpoint keeps the new schedule"
    );
    RunDir::new(&quieter).train(fork_cfg, &mut Quiet).unwrap();
    let (a, b) = (rows(&whole.join("progress.csv")), rows(&quieter.join("progress.csv")));
    let n = at.episodes as usize + 1; // and the header
    assert_eq!(a[..n], b[..n], "the fork's copied rows");
    assert_ne!(a[n..], b[n..], "sigma_end=0.02 changed nothing after the fork");
    let resumed = RunConfig::from_toml(&std::fs::read_to_string(quieter.join("config.toml")).unwrap()).unwrap();
    assert_eq!(resumed.hyar.sigma_end, 0.02);
    // The same command again resumes (here: finds the fork finished); other overrides are refused.
    let (again, _) = RunDir::new(&quieter)
        .fork_from(&RunDir::new(&source), None, &set)
        .unwrap();
    assert_eq!(again.hyar.sigma_end, 0.02);
    let other = ["hyar.sigma_end=0.03".to_string()];
    let err = RunDir::new(&quieter)
        .fork_from(&RunDir::new(&source), None, &other)
        .and_then(|(c, _)| RunDir::new(&quieter).train(c, &mut Quiet))
        .unwrap_err()
        .to_string();
    assert!(err.contains("hyar.sigma_end differs"), "{err}");

    // Refused, each before anything is written.
    let refused = tmp("fork-refused");
    for (set, want) in [
        ("td3.clipped_double_q=false", "td3.clipped_double_q"),
        (
            "ddpg.policy_noise=0.1",
            "ddpg.policy_noise: is a part of TD3 the twin critic",
        ),
        (
            "ddpg.actor_lr=0.001",
            "ddpg.actor_lr: is a setting hyar-td3 does not read",
        ),
        ("pdqn.q_lr=0.01", "pdqn.q_lr: is a setting hyar-td3 does not read"),
        ("repr.fusion=concat", "repr.fusion"),
        ("train.total_steps=100", "train.total_steps"),
        ("train.eval_env=shared", "train.eval_env"),
        ("seed=4", "keeps its run's seed"),
        ("profile=paper", "profile"),
        ("hyar.sigma_end=-1", "sigma_end"),
    ] {
        let err = RunDir::new(&refused)
            .fork_from(&RunDir::new(&source), None, &[set.to_string()])
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{set}: {err}");
        assert!(!refused.exists(), "{set}: the refused fork wrote {}", refused.display());
    }
    let stray = tmp("fork-stray");
    std::fs::create_dir_all(&stray).unwrap();
    std::fs::write(stray.join("eval.csv"), "kept\n").unwrap();
    for (into, from, want) in [
        (&whole, &source, "holds a run that is not a fork"),
        (&stray, &source, "already holds a run's files (eval.csv)"),
        (&source, &source, "into itself"),
        (&quieter, &whole, "is a fork of"),
        (&refused, &tmp("fork-nothing"), "fork-nothing"),
    ] {
        let err = RunDir::new(into)
            .fork_from(&RunDir::new(from), None, &[])
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{}: {err}", into.display());
    }
    assert!(!refused.exists());
    assert_eq!(std::fs::read_to_string(stray.join("eval.csv")).unwrap(), "kept\n");
    assert_eq!(snapshot(&source), before, "a refused fork changed its source");
    for d in [&whole, &source, &same, &quieter, &stray] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `train.keep_checkpoint_every` keeps the state after warm-up and pre-training and at the
/// first episode end past each multiple of its step count, and changes no number of the run;
/// a fork of a kept checkpoint (`--at`) continues the run from there row for row; a step with
/// no kept checkpoint, or a resume from another checkpoint than the fork's, is refused by
/// name before anything is written.
#[test]
fn a_fork_of_a_kept_checkpoint_continues_the_run_from_its_step() {
    use hyar::experiment::run_dir::{FORK_FILE, ForkRecord};
    let extra = ["hyar.sigma_decay_episodes=10", "train.total_steps=1200"];
    let plain = tmp("kept-plain");
    RunDir::new(&plain)
        .train(small(EnvId::Goal, Algo::HyarTd3, 3, &extra), &mut Quiet)
        .unwrap();
    let keeping = tmp("kept-keeping");
    let keep = [&extra[..], &["train.keep_checkpoint_every=400"]].concat();
    let cfg = small(EnvId::Goal, Algo::HyarTd3, 3, &keep);
    RunDir::new(&keeping).train(cfg.clone(), &mut Quiet).unwrap();
    for f in ["eval.csv", "progress.csv"] {
        assert_eq!(
            rows(&plain.join(f)),
            rows(&keeping.join(f)),
            "{f}: keeping checkpoints changed the run"
        );
    }
    let src = RunDir::new(&keeping);
    assert_eq!(src.kept_checkpoints().unwrap(), [0, 400, 800, 1200]);
    // Each kept state is the first episode end at or past its step (step 0: before any RL step).
    let steps: Vec<u64> = rows(&keeping.join("progress.csv"))[1..]
        .iter()
        .map(|r| r.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    let mut kept_episodes = Vec::new();
    for step in [0, 400, 800, 1200] {
        let (run, ..) = src.load_kept_checkpoint_of::<hyar::envs::Env>(step, None).unwrap();
        let e = run.episodes as usize;
        if step == 0 {
            assert_eq!(
                (run.total_steps, e),
                (0, 0),
                "kept at 0: not before the first RL episode"
            );
        } else {
            assert!(run.total_steps >= step, "kept at {step}: step {}", run.total_steps);
            assert_eq!(steps[e - 1], run.total_steps, "kept at {step}: not at an episode end");
            assert!(steps[e - 2] < step, "kept at {step}: not the first episode end past it");
        }
        kept_episodes.push((step, run.total_steps, run.episodes));
    }
    let before = snapshot(&keeping);

    // Forked with nothing changed, at 400 and at 0: the run itself from there on.
    for (at, at_step, at_episode) in [kept_episodes[1], kept_episodes[0]] {
        let fork = tmp(&format!("kept-fork-{at}"));
        let (fork_cfg, rec) = RunDir::new(&fork).fork_from(&src, Some(at), &[]).unwrap();
        assert_eq!((rec.kept, rec.at_step, rec.at_episode), (Some(at), at_step, at_episode));
        assert!(rec.changes.is_empty(), "{:?}", rec.changes);
        let written: ForkRecord =
            serde_json::from_str(&std::fs::read_to_string(fork.join(FORK_FILE)).unwrap()).unwrap();
        assert_eq!(written, rec);
        assert_eq!(
            rows(&fork.join("progress.csv")).len(),
            at_episode as usize + 1,
            "the fork's logs end at the kept checkpoint"
        );
        RunDir::new(&fork).train(fork_cfg, &mut Quiet).unwrap();
        for f in ["eval.csv", "progress.csv"] {
            assert_eq!(
                rows(&plain.join(f)),
                rows(&fork.join(f)),
                "{f}: the fork of step {at} left the run's path"
            );
        }
        // Resumed from another checkpoint than its own: refused.
        let err = RunDir::new(&fork).fork_from(&src, None, &[]).unwrap_err().to_string();
        assert!(
            err.contains(&format!("checkpoint kept at step {at}, not of its last checkpoint")),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&fork);
    }

    // No kept checkpoint at that step: refused, naming the steps kept (or that none are).
    let refused = tmp("kept-refused");
    for (from, want) in [
        (
            &keeping,
            "kept no checkpoint at step 500: it keeps those at steps 0, 400, 800, 1200",
        ),
        (&plain, "keeps none (train it with --set train.keep_checkpoint_every=N"),
    ] {
        let err = RunDir::new(&refused)
            .fork_from(&RunDir::new(from), Some(500), &[])
            .unwrap_err()
            .to_string();
        assert!(err.contains(want), "{err}");
        assert!(!refused.exists(), "the refused fork wrote {}", refused.display());
    }
    assert_eq!(snapshot(&keeping), before, "a fork changed its source");
    for d in [&plain, &keeping] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A fork may change HyAR's learner rates and representation schedule, and they take effect
/// from the fork on exactly: forked from the state kept after warm-up and pre-training (which
/// none of them has touched yet), each learner's run is the run trained under them from the
/// start, row for row (HyAR-TD3, HyAR-DDPG, HyAR-DDPG with the twin critic; on Platform, whose
/// episodes are long enough for the targets' rates to matter: Goal's first ones end after one
/// step, so that its targets never enter a TD target); the
/// representation's rate and LSC range are those of its model and optimiser from the fork on;
/// a baseline's fork refuses HyAR's keys by name.
#[test]
fn a_fork_changes_the_learner_rates_and_representation_schedule_from_its_step() {
    use hyar::experiment::AnyAgent;
    let base = ["hyar.sigma_decay_episodes=10", "train.total_steps=800"];
    let keep = [&base[..], &["train.keep_checkpoint_every=400"]].concat();
    let td3 = [
        "td3.actor_lr=0.001",
        "td3.critic_lr=0.0001",
        "td3.tau=0.02",
        "td3.tau_actor=0.001",
        "td3.policy_noise=0.3",
        "td3.noise_clip=0.2",
        "td3.policy_freq=3",
        "td3.actor_update=dpg",
        "repr.update_every_episodes=5",
    ];
    let ddpg = [
        "ddpg.actor_lr=0.0003",
        "ddpg.critic_lr=0.0003",
        "ddpg.tau_actor=0.001",
        "ddpg.tau_critic=0.02",
        "ddpg.actor_update=dpg",
        "repr.update_every_episodes=5",
    ];
    // The twin critic's TD3 parts besides.
    let twin = [
        &ddpg[..],
        &["ddpg.policy_noise=0.2", "ddpg.noise_clip=0.3", "ddpg.policy_freq=2"],
    ]
    .concat();
    for (name, algo, extra, set) in [
        ("td3", Algo::HyarTd3, &[][..], &td3[..]),
        ("ddpg", Algo::HyarDdpg, &[][..], &ddpg[..]),
        ("twin", Algo::HyarDdpg, &["ddpg.twin_critic=true"][..], &twin[..]),
    ] {
        // The source: stopped after one RL episode, its state after pre-training kept.
        let source = tmp(&format!("rates-source-{name}"));
        let mut stop = StopAfter { after: 1, seen: 0 };
        let cfg = small(EnvId::Platform, algo, 3, &[&keep[..], extra].concat());
        let stopped = RunDir::new(&source).train(cfg, &mut stop).unwrap_err();
        assert!(matches!(stopped, hyar::Error::Stopped { .. }), "{stopped}");
        let fresh = tmp(&format!("rates-fresh-{name}"));
        let cfg = small(EnvId::Platform, algo, 3, &[&base[..], extra, set].concat());
        RunDir::new(&fresh).train(cfg, &mut Quiet).unwrap();
        let fork = tmp(&format!("rates-fork-{name}"));
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let (fork_cfg, rec) = RunDir::new(&fork)
            .fork_from(&RunDir::new(&source), Some(0), &set)
            .unwrap();
        let changed: Vec<&str> = rec.changes.iter().map(|c| c.key.as_str()).collect();
        let mut want: Vec<&str> = set.iter().map(|s| s.split('=').next().unwrap()).collect();
        want.sort();
        assert_eq!(changed, want, "{name}");
        RunDir::new(&fork).train(fork_cfg, &mut Quiet).unwrap();
        for f in ["eval.csv", "progress.csv"] {
            assert_eq!(
                rows(&fresh.join(f)),
                rows(&fork.join(f)),
                "{name} {f}: the fork's rates are not the run's under them"
            );
        }
        for d in [&source, &fresh, &fork] {
            let _ = std::fs::remove_dir_all(d);
        }
    }

    // The representation's rate and LSC range: its model's and optimiser's from the fork on,
    // the bounds as they were until the next refresh.
    let source = tmp("rates-repr-source");
    let cfg = small(EnvId::Goal, Algo::HyarTd3, 3, &keep);
    RunDir::new(&source).train(cfg, &mut Quiet).unwrap();
    let fork = tmp("rates-repr-fork");
    let set = ["repr.lr=0.0003".to_string(), "repr.lsc_range_pct=80".to_string()];
    let (fork_cfg, _) = RunDir::new(&fork)
        .fork_from(&RunDir::new(&source), Some(400), &set)
        .unwrap();
    let bounds = |dir: &Path, at: Option<u64>| {
        let d = RunDir::new(dir);
        let (run, ..) = match at {
            Some(step) => d.load_kept_checkpoint_of::<hyar::envs::Env>(step, None).unwrap(),
            None => d.load_checkpoint(None).unwrap(),
        };
        let AnyAgent::Hyar(a) = run.agent() else {
            panic!("a HyAR run")
        };
        let r = a.representation();
        (r.cfg.lr, r.adam.lr, r.cfg.lsc_range_pct, a.latent_bounds().clone())
    };
    let (lr, adam_lr, range, kept_bounds) = bounds(&source, Some(400));
    assert_eq!((lr, adam_lr, range), (1e-4, 1e-4, 96.0));
    let (lr, adam_lr, range, fork_bounds) = bounds(&fork, None);
    assert_eq!((lr, adam_lr, range), (3e-4, 3e-4, 80.0));
    assert_eq!(
        fork_bounds, kept_bounds,
        "the bounds change at the next refresh, not at the fork"
    );
    RunDir::new(&fork).train(fork_cfg, &mut Quiet).unwrap();
    let a = rows(&source.join("progress.csv"));
    let b = rows(&fork.join("progress.csv"));
    assert_ne!(a, b, "the representation's rate and range changed nothing");
    let (.., last_bounds) = bounds(&fork, None);
    let (.., source_bounds) = bounds(&source, None);
    assert_ne!(last_bounds, source_bounds, "the LSC range changed no bounds");

    // A baseline reads none of HyAR's sections: refused by name, nothing written.
    let pdqn = tmp("rates-pdqn");
    RunDir::new(&pdqn)
        .train(
            small(EnvId::Goal, Algo::Pdqn, 0, &["train.total_steps=200"]),
            &mut Quiet,
        )
        .unwrap();
    let refused = tmp("rates-refused");
    for key in ["td3.critic_lr=0.001", "hyar.sigma_end=0.05", "repr.lr=0.001"] {
        let err = RunDir::new(&refused)
            .fork_from(&RunDir::new(&pdqn), None, &[key.to_string()])
            .unwrap_err()
            .to_string();
        let name = key.split('=').next().unwrap();
        assert!(
            err.contains(&format!("{name}: is a setting pdqn does not read")),
            "{err}"
        );
        assert!(!refused.exists());
    }
    for d in [&source, &fork, &pdqn] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `hyar fork` end to end: it names what it changed, trains the fork to its budget, leaves the
/// source alone, resumes under the same command, and refuses a setting the state fixes with a
/// message naming it.
#[test]
fn fork_command_continues_a_finished_run_under_a_larger_budget() {
    let bin = env!("CARGO_BIN_EXE_hyar");
    let source = tmp("fork-cli-source");
    RunDir::new(&source)
        .train(small(EnvId::Goal, Algo::HyarTd3, 1, &[]), &mut Quiet)
        .unwrap();
    let before = snapshot(&source);
    let fork = tmp("fork-cli");
    let (s, f) = (source.to_str().unwrap(), fork.to_str().unwrap());
    let args = [
        "fork",
        "--from",
        s,
        "--out",
        f,
        "--steps",
        "600",
        "--set",
        "hyar.sigma_end=0.05",
        "--quiet",
    ];
    let out = Command::new(bin).args(args).output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains("at step 400") && stdout.contains("hyar.sigma_end 0.1 -> 0.05, train.total_steps 400 -> 600"),
        "{stdout}"
    );
    let fin: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fork.join("final.json")).unwrap()).unwrap();
    assert_eq!(fin["total_steps"], 600);
    let evals: Vec<u64> = rows(&fork.join("eval.csv"))[1..]
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(evals, [100, 200, 300, 400, 500, 600]);
    assert_eq!(snapshot(&source), before, "the fork changed its source");
    // Again: the fork is finished and stays so; a changed override is refused.
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(rows(&fork.join("eval.csv")).len(), 7);
    let bad = tmp("fork-cli-bad");
    let out = Command::new(bin)
        .args(["fork", "--from", s, "--out", bad.to_str().unwrap(), "--steps", "600"])
        .args(["--set", "td3.hidden=64"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("td3.hidden") && stderr.contains("hyar.sigma_end"),
        "{stderr}"
    );
    assert!(!bad.exists());
    let out = Command::new(bin)
        .args(["fork", "--from", s, "--out", bad.to_str().unwrap(), "--at", "200"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && stderr.contains("kept no checkpoint at step 200: it keeps none"),
        "{stderr}"
    );
    assert!(!bad.exists());
    let _ = std::fs::remove_dir_all(&source);
    let _ = std::fs::remove_dir_all(&fork);
}
