//! Train HyAR-TD3 and a baseline (PDQN) on an env of your own.
//!
//! `Reach` is a small hybrid-action task defined here: a point on a line must get within 0.05
//! of a target. Each step it either *steps* (k = 0: move by 0.1 x) or *leaps* (k = 1: move by
//! 0.5 x), x in [-1, 1]; it earns the distance it closes, +1 on arrival, and the episode is cut
//! at 20 steps. Implementing [`HybridEnv`] (plus serde, for checkpoints) is all it takes to get
//! the whole training loop: warm-up, evaluation on a second instance, run directory, resume.
//!
//! ```text
//! cargo run --release --example custom_env -- [OUT_DIR] [STEPS]
//! ```

use hyar::envs::{ActionSpace, EnvError, HybridEnv, Metric, Step, validate};
use hyar::experiment::run_dir::{Quiet, RunDir};
use hyar::experiment::{Algo, Run, RunConfig, TrainEnv, env_seeds};
use hyar::rng::Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The example's env: a point at `pos` and a target at `target`, both in [-1, 1].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Reach {
    space: ActionSpace,
    rng: Rng,
    pos: f64,
    target: f64,
    steps: u32,
    over: bool,
    obs: [f64; 2],
}

impl Reach {
    /// Arrival radius.
    const RADIUS: f64 = 0.05;
    /// Step cap.
    const MAX_STEPS: u32 = 20;

    /// A new env; `seed` drives its initial states.
    pub fn new(seed: u64) -> Self {
        Reach {
            space: ActionSpace {
                param_sizes: vec![1, 1],
            },
            rng: Rng::new(seed),
            pos: 0.0,
            target: 0.0,
            steps: 0,
            over: true,
            obs: [0.0; 2],
        }
    }
}

impl HybridEnv for Reach {
    fn name(&self) -> &'static str {
        "reach"
    }
    fn obs_dim(&self) -> usize {
        2
    }
    fn action_space(&self) -> &ActionSpace {
        &self.space
    }
    fn metric(&self) -> Metric {
        Metric::SuccessRate
    }
    fn reset(&mut self) -> &[f64] {
        self.pos = self.rng.uniform() * 2.0 - 1.0;
        self.target = self.rng.uniform() * 2.0 - 1.0;
        self.steps = 0;
        self.over = false;
        self.obs = [self.pos, self.target];
        &self.obs
    }
    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        if self.over {
            return Err(EnvError::EpisodeOver { env: "reach" });
        }
        // A bad action is refused before anything changes.
        validate("reach", &self.space, k, x)?;
        let before = (self.pos - self.target).abs();
        let reach = if k == 0 { 0.1 } else { 0.5 };
        self.pos = (self.pos + reach * x[0]).clamp(-1.0, 1.0);
        self.steps += 1;
        let after = (self.pos - self.target).abs();
        let success = after < Self::RADIUS;
        let truncated = !success && self.steps >= Self::MAX_STEPS;
        self.over = success || truncated;
        self.obs = [self.pos, self.target];
        Ok(Step {
            reward: before - after + if success { 1.0 } else { 0.0 },
            terminated: success,
            truncated,
            success,
            substeps: 1,
        })
    }
    fn obs(&self) -> &[f64] {
        &self.obs
    }
    fn episode_over(&self) -> bool {
        self.over
    }
}

/// Its state is serde's to write, so checkpoints hold it and a killed run resumes exactly.
impl TrainEnv for Reach {}

/// Trains `algo` on `Reach` for `steps` env steps into `out/<algo>`, resuming what is there;
/// returns the final score (success rate over the last 3 of its 10 evaluations).
pub fn train(out: &Path, algo: Algo, steps: u64) -> hyar::Result<f64> {
    let set = [
        format!("train.total_steps={steps}"),
        format!("train.eval_every={}", (steps / 10).max(1)),
        "train.eval_episodes=50".into(),
        "train.final_evals=3".into(),
        // HyAR's schedules count episodes, sized for the paper's benchmarks: a small env wants
        // a short warm-up (CODE 5000 episodes) and a short exploration decay (CODE: sigma
        // 1.0 -> 0.1 over 1000 episodes, here 20k steps: the whole run near-random).
        "hyar.warmup_episodes=200".into(),
        "hyar.sigma_decay_episodes=100".into(),
    ];
    let cfg = RunConfig::for_custom(None, "reach", algo, 0, &set)?;
    // Two instances: one to train on, one to evaluate on, seeded apart from the run seed.
    let (train_seed, eval_seed) = env_seeds(cfg.seed);
    let run = Run::with_envs(cfg, Reach::new(train_seed), Reach::new(eval_seed))?;
    let fin = RunDir::new(out.join(algo.to_string())).train_run(run, &mut Quiet)?;
    Ok(fin.score)
}

fn main() -> hyar::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().unwrap_or_else(|| "runs/custom-env".into()));
    let steps = match args.next() {
        Some(s) => s
            .parse()
            .map_err(|_| hyar::Error::config("STEPS", format!("{s:?} is not a step count")))?,
        None => 20_000,
    };
    for algo in [Algo::HyarTd3, Algo::Pdqn] {
        let score = train(&out, algo, steps)?;
        println!(
            "{algo} on reach: success rate {score:.3} after {steps} steps ({})",
            out.join(algo.to_string()).display()
        );
    }
    Ok(())
}
