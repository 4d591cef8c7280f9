//! A user's own env through the whole training loop: the example's `Reach` trained by
//! HyAR-TD3 and PDQN into run directories, resumed exactly from a copy taken mid-run, and
//! every mismatch between config, env and checkpoint refused with a typed error.

#[path = "../examples/custom_env.rs"]
#[allow(dead_code)]
mod custom_env;

use custom_env::Reach;
use hyar::envs::{Env, EnvId, HybridEnv};
use hyar::experiment::run_dir::{Observer, Quiet, RunDir};
use hyar::experiment::{Algo, EpisodeRecord, Run, RunConfig, RunView};
use hyar::rng::Rng;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hyar-custom-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn rows(path: &Path) -> Vec<String> {
    // Every column but the wall clock.
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

/// The uniform random policy's success rate on Reach over `episodes` episodes.
fn random_success(episodes: usize) -> f64 {
    let (mut env, mut rng, mut wins) = (Reach::new(9), Rng::new(3), 0);
    for _ in 0..episodes {
        env.reset();
        loop {
            let step = env.step(rng.below(2), &[rng.uniform() * 2.0 - 1.0]).unwrap();
            if step.done() {
                wins += usize::from(step.success);
                break;
            }
        }
    }
    wins as f64 / episodes as f64
}

#[test]
fn hyar_and_pdqn_learn_a_custom_env() {
    let out = tmp("learn");
    let random = random_success(2000);
    let pdqn = custom_env::train(&out, Algo::Pdqn, 4000).unwrap();
    let hyar = custom_env::train(&out, Algo::HyarTd3, 12_000).unwrap();
    // Leaps reach the target by chance about 4 times in 10; both learners must do far better.
    println!("random {random}, pdqn {pdqn}, hyar-td3 {hyar}");
    assert!(random < 0.5, "random policy {random}");
    assert!(
        pdqn >= 0.8 && hyar >= 0.8,
        "pdqn {pdqn}, hyar-td3 {hyar} (random {random})"
    );
    // The run directories name the env as it names itself.
    for algo in ["pdqn", "hyar-td3"] {
        let dir = out.join(algo);
        let cfg = RunConfig::from_toml(&std::fs::read_to_string(dir.join("config.toml")).unwrap()).unwrap();
        assert_eq!(cfg.env, EnvId::Custom("reach"));
        let fin = RunDir::new(&dir).read_final().unwrap().unwrap();
        assert_eq!((fin.env.as_str(), fin.algo.as_str()), ("reach", algo));
        assert!(dir.join("events.out.tfevents.hyar").exists());
        // A checkpoint of a custom env is read back with its type, never as a built-in env's.
        let (run, ..) = RunDir::new(&dir).load_checkpoint_of::<Reach>(None).unwrap();
        assert!(run.finished());
        let e = RunDir::new(&dir).load_checkpoint(None).unwrap_err().to_string();
        assert!(
            e.contains("custom env (reach)") && e.contains("load_checkpoint_of"),
            "{e}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Copies the run directory (as a crash would leave it: a checkpoint and log rows past it)
/// after episode `at`.
struct CopyAt {
    from: PathBuf,
    to: PathBuf,
    at: u64,
}

impl Observer for CopyAt {
    fn episode(&mut self, run: RunView<'_>, _rec: &EpisodeRecord, _steps_per_s: f64) {
        if run.episodes == self.at {
            std::fs::create_dir_all(&self.to).unwrap();
            for f in ["config.toml", "checkpoint.bin", "progress.csv", "eval.csv"] {
                std::fs::copy(self.from.join(f), self.to.join(f)).unwrap();
            }
        }
    }
}

fn reach_run(algo: Algo) -> Run<Reach> {
    let set = [
        "train.total_steps=1500",
        "train.eval_every=250",
        "train.eval_episodes=5",
        "train.checkpoint_secs=0",
        "train.checkpoint_episodes=20",
        "hyar.warmup_episodes=30",
        "repr.pretrain_steps=50",
        "repr.lsc_samples=200",
        "repr.update_start_episode=40",
        "td3.hidden=32",
        "repr.hidden=32",
        "pdqn.hidden=32",
    ]
    .map(String::from);
    let cfg = RunConfig::for_custom(None, "reach", algo, 4, &set).unwrap();
    Run::with_envs(cfg, Reach::new(11), Reach::new(12)).unwrap()
}

#[test]
fn a_custom_env_run_resumes_to_the_uninterrupted_curve() {
    for algo in [Algo::HyarTd3, Algo::Pdqn] {
        let (whole, copy) = (tmp(&format!("whole-{algo}")), tmp(&format!("copy-{algo}")));
        let mut obs = CopyAt {
            from: whole.clone(),
            to: copy.clone(),
            at: 50,
        };
        RunDir::new(&whole).train_run(reach_run(algo), &mut obs).unwrap();
        assert!(copy.join("checkpoint.bin").exists(), "{algo}: no copy was taken");
        let before = std::fs::read_to_string(copy.join("progress.csv"))
            .unwrap()
            .lines()
            .count();
        // The copy holds rows past its checkpoint (episode 40): a resume cuts them, then plays on.
        assert_eq!(before, 51, "{algo}");
        RunDir::new(&copy).train_run(reach_run(algo), &mut Quiet).unwrap();
        for f in ["progress.csv", "eval.csv"] {
            assert_eq!(
                rows(&whole.join(f)),
                rows(&copy.join(f)),
                "{algo}: {f} differs after resume"
            );
        }
        let _ = std::fs::remove_dir_all(&whole);
        let _ = std::fs::remove_dir_all(&copy);
    }
}

#[test]
fn custom_env_mismatches_are_refused() {
    let cfg = || RunConfig::for_custom(None, "reach", Algo::Pdqn, 0, &[]).unwrap();
    // Names: a built-in env's, or one that is no plain name.
    for bad in ["platform", "hard-move-4", "hard_goal", "Reach", "my env", ""] {
        let e = RunConfig::for_custom(None, bad, Algo::Pdqn, 0, &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
    }
    // A config for another env.
    let other = RunConfig::for_custom(None, "maze", Algo::Pdqn, 0, &[]).unwrap();
    let e = Run::with_envs(other, Reach::new(1), Reach::new(2))
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"maze\"") && e.contains("\"reach\""), "{e}");
    // A custom env's config cannot build a built-in env.
    let e = Run::new(cfg()).unwrap_err().to_string();
    assert!(e.contains("not a built-in env") && e.contains("Run::with_envs"), "{e}");
    // Training and evaluation envs must agree.
    let platform = || Env::new(EnvId::Platform, &Default::default(), 0).unwrap();
    let goal = Env::new(EnvId::Goal, &Default::default(), 0).unwrap();
    let built = RunConfig::load_builtin(EnvId::Platform, Algo::Pdqn, 0, &[]).unwrap();
    let e = Run::with_envs(built.clone(), platform(), goal).unwrap_err().to_string();
    assert!(e.contains("evaluation env differs"), "{e}");
    // A built-in config takes only its own env.
    let goal_cfg = RunConfig::load_builtin(EnvId::Goal, Algo::Pdqn, 0, &[]).unwrap();
    let e = Run::with_envs(goal_cfg, platform(), platform())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("config is for env \"goal\"") && e.contains("\"platform\""),
        "{e}"
    );
    let hm6 = RunConfig::load_builtin(EnvId::HardMove(6), Algo::Pdqn, 0, &[]).unwrap();
    let hm4 = || Env::new(EnvId::HardMove(4), &Default::default(), 0).unwrap();
    let e = Run::with_envs(hm6, hm4(), hm4()).unwrap_err().to_string();
    assert!(
        e.contains("\"hard-move-6\"") && e.contains("16 discrete actions"),
        "{e}"
    );
    assert!(Run::with_envs(built, platform(), platform()).is_ok());
    // A built-in run's checkpoint is not read as a custom env's state.
    let dir = tmp("builtin");
    let set = ["train.total_steps=200", "train.eval_every=100", "train.eval_episodes=1"].map(String::from);
    let cfg = RunConfig::load_builtin(EnvId::Platform, Algo::Pdqn, 0, &set).unwrap();
    RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
    let e = RunDir::new(&dir)
        .load_checkpoint_of::<Reach>(None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("built-in env (platform)"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
    // The CLI's --env takes built-in names only: a typo is not taken for a custom env.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_hyar"))
        .args(["train", "--env", "platfrom", "--algo", "pdqn", "--out"])
        .arg(tmp("cli"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("unknown env \"platfrom\""),
        "{err}"
    );
    assert!(!tmp("cli").exists());
}

/// The grid runs a custom env's cells as it runs the benchmarks' (parallel jobs, finished
/// runs skipped on a second call) and its summary lists them.
#[test]
fn the_grid_runs_and_summarises_a_custom_env() {
    use hyar::experiment::reproduce::Grid;
    let root = tmp("grid");
    let grid = Grid {
        envs: vec![EnvId::custom("reach").unwrap()],
        algos: vec![Algo::Pdqn, Algo::HyarTd3],
        seeds: vec![0, 1],
        overrides: [
            "train.total_steps=600",
            "train.eval_every=200",
            "train.eval_episodes=5",
            "hyar.warmup_episodes=30",
            "repr.pretrain_steps=50",
            "repr.lsc_samples=200",
            "td3.hidden=32",
            "repr.hidden=32",
        ]
        .map(String::from)
        .to_vec(),
        steps: None,
        config_dir: None,
        runs_dir: root.join("runs"),
        results_dir: root.join("results"),
        jobs: 2,
        every_cell: false,
        progress_every: std::time::Duration::from_secs(3600),
    };
    let make = |cfg: RunConfig| {
        let (train, eval) = hyar::experiment::env_seeds(cfg.seed);
        Run::with_envs(cfg, Reach::new(train), Reach::new(eval))
    };
    let lines = std::sync::Mutex::new(Vec::new());
    let log = |l: &str| lines.lock().unwrap().push(l.to_string());
    assert_eq!(grid.run_with(&make, &log).unwrap(), 0);
    for algo in ["pdqn", "hyar-td3"] {
        for seed in [0, 1] {
            let dir = root.join(format!("runs/reach/{algo}/seed{seed}"));
            assert!(dir.join("final.json").exists(), "{}", dir.display());
        }
    }
    lines.lock().unwrap().clear();
    assert_eq!(grid.run_with(&make, &log).unwrap(), 0);
    let second = lines.lock().unwrap().clone();
    assert!(
        second.len() == 4 && second.iter().all(|l| l.starts_with("skip reach")),
        "{second:?}"
    );
    let table = std::fs::read_to_string(grid.summarise().unwrap()).unwrap();
    assert!(table.contains("| reach | 600 |") && table.contains("(2)"), "{table}");
    let _ = std::fs::remove_dir_all(&root);
}

/// Stops a run after `at` episodes (as a Python caller's Ctrl-C does).
struct StopAt(u64, u64);

impl Observer for StopAt {
    fn episode(&mut self, _run: RunView<'_>, _rec: &EpisodeRecord, _steps_per_s: f64) {
        self.1 += 1;
    }
    fn stop(&mut self) -> bool {
        self.1 >= self.0
    }
}

#[test]
fn an_observer_stops_a_run_and_it_resumes_to_the_uninterrupted_curve() {
    for algo in [Algo::Pdqn, Algo::HyarTd3] {
        let (whole, stopped) = (tmp(&format!("nostop-{algo}")), tmp(&format!("stop-{algo}")));
        RunDir::new(&whole).train_run(reach_run(algo), &mut Quiet).unwrap();
        let e = RunDir::new(&stopped)
            .train_run(reach_run(algo), &mut StopAt(33, 0))
            .unwrap_err();
        assert!(matches!(e, hyar::Error::Stopped { .. }), "{e}");
        assert!(e.to_string().contains("train again to resume"), "{e}");
        assert!(!stopped.join("final.json").exists());
        // The checkpoint is the stop's: 33 episodes, nothing to cut.
        let (run, ..) = RunDir::new(&stopped).load_checkpoint_of::<Reach>(None).unwrap();
        assert_eq!(run.episodes, 33);
        RunDir::new(&stopped).train_run(reach_run(algo), &mut Quiet).unwrap();
        for f in ["progress.csv", "eval.csv"] {
            assert_eq!(rows(&whole.join(f)), rows(&stopped.join(f)), "{algo}: {f}");
        }
        let _ = std::fs::remove_dir_all(&whole);
        let _ = std::fs::remove_dir_all(&stopped);
    }
}
