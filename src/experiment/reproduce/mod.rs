//! `make reproduce`: the paper's Table 2 (every column, plus MP-DQN) over envs x algorithms x seeds,
//! run in parallel by a pool of worker threads (one run per thread), resumable (finished runs
//! are skipped, interrupted ones resume from their checkpoints), then summarised as
//! `results/table2.md`, `results/curves.{png,svg}` and `results/scaling.{png,svg}`.

mod ablations;
mod figures;
mod profiles;
mod slurm;
mod status;
mod table;

pub use ablations::{ABLATION_ENVS, Ablation, TABLE8};
pub use profiles::CLOSING_SEEDS;
pub use slurm::{SlurmOptions, SlurmScripts, absolute, shell_word};
pub use status::{Progress, another_config, another_run};
pub use table::{read_curve, trailing_mean};

use super::config::{Algo, RunConfig};
use super::run::{EpisodeRecord, Run, RunView};
use super::run_dir::{Observer, RunDir, TrainEnv};
use crate::envs::{Env, EnvId};
use crate::error::{Error, Result};
use status::{finished, holds_another};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What to run and where.
#[derive(Clone, Debug)]
pub struct Grid {
    /// The envs (Table 2's rows) ...
    pub envs: Vec<EnvId>,
    /// ... the algorithms (its columns) ...
    pub algos: Vec<Algo>,
    /// ... and the seeds of every cell.
    pub seeds: Vec<u64>,
    /// Extra `--set` overrides for every run (the quick grid's reduced budgets).
    pub overrides: Vec<String>,
    /// Per-env step budget override (quick grid).
    pub steps: Option<fn(EnvId) -> u64>,
    /// Where the per-env configs are (`None`: the ones built into the binary).
    pub config_dir: Option<PathBuf>,
    /// Where the runs go (`<env>/<algo>/seed<k>`).
    pub runs_dir: PathBuf,
    /// Where the table and figures go.
    pub results_dir: PathBuf,
    /// Runs at a time.
    pub jobs: usize,
    /// Also run MP-DQN where it is impractical ([`Grid::left_out`]); the CLI sets it when both
    /// `--algos` and `--envs` are named.
    pub every_cell: bool,
    /// How often a running job logs its progress (steps, last evaluation, speed).
    pub progress_every: std::time::Duration,
}

/// A job's progress lines for [`Grid::run`]'s log, at most one per `every`.
struct Progressing<'a> {
    label: String,
    every: std::time::Duration,
    last: std::time::Instant,
    log: &'a (dyn Fn(&str) + Sync),
}

impl Observer for Progressing<'_> {
    fn episode(&mut self, run: RunView<'_>, _rec: &EpisodeRecord, steps_per_s: f64) {
        if self.last.elapsed() < self.every {
            return;
        }
        self.last = std::time::Instant::now();
        let last_eval = run.evals.last().map_or_else(
            || "no evaluation yet".to_string(),
            |e| format!("last evaluation {:.4}", e.score),
        );
        (self.log)(&format!(
            "progress {}: {} / {} steps, {last_eval}, {steps_per_s:.0} steps/s",
            self.label, run.total_steps, run.cfg.train.total_steps
        ));
    }
}

/// MP-DQN runs its Q network once per discrete action and state. At K = 16 (Hard Move 4) an
/// update costs 4.8x Platform's (K = 3), at K = 64 (Hard Move 6) 26x: about two days per 1M-step
/// run on one core, a week at K = 256. A default grid leaves MP-DQN out above this K.
pub const MPDQN_MAX_K: usize = 16;

/// One run of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Its env.
    pub env: EnvId,
    /// Its algorithm.
    pub algo: Algo,
    /// Its seed.
    pub seed: u64,
}

impl Grid {
    /// The job's run directory.
    pub fn run_dir(&self, j: &Job) -> PathBuf {
        self.runs_dir
            .join(j.env.to_string())
            .join(j.algo.to_string())
            .join(format!("seed{}", j.seed))
    }

    /// The job's config: the env's file, the grid's overrides and budget.
    pub fn config(&self, j: &Job) -> Result<RunConfig> {
        let mut set = self.overrides.clone();
        if let Some(steps) = self.steps {
            set.push(format!("train.total_steps={}", steps(j.env)));
        }
        RunConfig::load_from(self.config_dir.as_deref(), j.env, j.algo, j.seed, &set)
    }

    /// MP-DQN on an env with more than [`MPDQN_MAX_K`] discrete actions, unless `every_cell`.
    pub fn left_out(&self, env: EnvId, algo: Algo) -> bool {
        !self.every_cell && algo == Algo::Mpdqn && env.discrete_actions().is_some_and(|k| k > MPDQN_MAX_K)
    }

    /// Every job of the grid, cell by cell (MP-DQN left out where [`Grid::left_out`] says).
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for &env in &self.envs {
            for &algo in &self.algos {
                if self.left_out(env, algo) {
                    continue;
                }
                for &seed in &self.seeds {
                    jobs.push(Job { env, algo, seed });
                }
            }
        }
        jobs
    }

    /// Run every unfinished job; `log` receives one line per start / finish / failure.
    /// Returns the number of runs that failed.
    pub fn run(&self, log: &(dyn Fn(&str) + Sync)) -> Result<usize> {
        self.run_with(&Run::<Env>::new, log)
    }

    /// [`Grid::run`] over envs of the caller's: `make` builds each job's run from its config
    /// (a custom env's grid names its env `EnvId::Custom`, and `make` calls
    /// [`Run::with_envs`] with two instances of it), the same skips, resumes and failures.
    pub fn run_with<E: TrainEnv>(
        &self,
        make: &(dyn Fn(RunConfig) -> Result<Run<E>> + Sync),
        log: &(dyn Fn(&str) + Sync),
    ) -> Result<usize> {
        Grid::run_all(std::slice::from_ref(self), make, log)
    }

    /// The unfinished jobs of several grids (Table 8's rows) in one pool of the first grid's
    /// `jobs` threads, longest first, with [`Grid::run_with`]'s skips, resumes and failures.
    pub fn run_all<E: TrainEnv>(
        grids: &[Grid],
        make: &(dyn Fn(RunConfig) -> Result<Run<E>> + Sync),
        log: &(dyn Fn(&str) + Sync),
    ) -> Result<usize> {
        let mut todo = Vec::new();
        for g in grids {
            for j in g.jobs() {
                let cfg = g.config(&j)?;
                let dir = RunDir::new(g.run_dir(&j));
                match finished(&dir, &cfg)? {
                    Some((f, differs)) => {
                        // A finished run is never overwritten; say when the configs have moved on.
                        let note = another_config(&differs)
                            .map_or_else(String::new, |n| format!(", {n}: move it away to rerun"));
                        log(&format!("skip {} (finished: {:.4}{note})", g.label(&j), f.score))
                    }
                    None => todo.push((g, j, cfg)),
                }
            }
        }
        // A directory of another run (a `hyar train` of other settings into the grid's folder)
        // is never resumed or overwritten: each is a failure of the grid, named as `--status`
        // names it.
        let mut refused = 0;
        todo.retain(|(g, j, cfg)| {
            let dir = RunDir::new(g.run_dir(j));
            match holds_another(&dir, cfg) {
                Some(differs) => {
                    refused += 1;
                    log(&format!("FAILED {}: {}", g.label(j), another_run(&dir.dir, &differs)));
                    false
                }
                None => true,
            }
        });
        // Longest runs first, so the pool drains evenly.
        todo.sort_by_key(|(_, _, c)| std::cmp::Reverse(c.train.total_steps));
        let queue = Mutex::new(std::collections::VecDeque::from(todo));
        let failures = Mutex::new(refused);
        let (threads, every) = grids
            .first()
            .map_or((1, std::time::Duration::MAX), |g| (g.jobs.max(1), g.progress_every));
        std::thread::scope(|scope| {
            for _ in 0..threads {
                scope.spawn(|| {
                    loop {
                        let Some((g, j, cfg)) = queue.lock().unwrap().pop_front() else {
                            break;
                        };
                        let dir = RunDir::new(g.run_dir(&j));
                        let resumed = dir.checkpoint_path().exists();
                        let label = g.label(&j);
                        log(&format!(
                            "{} {label} ({} steps)",
                            if resumed { "resume" } else { "start" },
                            cfg.train.total_steps
                        ));
                        let mut progress = Progressing {
                            label: label.clone(),
                            every,
                            last: std::time::Instant::now(),
                            log,
                        };
                        match make(cfg).and_then(|run| dir.train_run(run, &mut progress)) {
                            Ok(f) => log(&format!(
                                "done {label}: {} {:.4} in {:.0} s",
                                f.metric, f.score, f.wall_s
                            )),
                            // The other process finishes it; not a failure of this grid.
                            Err(e @ Error::Busy { .. }) => log(&format!("skip {label}: {e}")),
                            Err(e) => {
                                *failures.lock().unwrap() += 1;
                                log(&format!("FAILED {label}: {e}"));
                            }
                        }
                    }
                });
            }
        });
        Ok(failures.into_inner().unwrap())
    }

    /// A job as the log names it: "goal hyar-td3 seed 0", with the grid's profile, if any, in
    /// brackets after it.
    pub fn label(&self, j: &Job) -> String {
        let profile = self
            .overrides
            .iter()
            .filter_map(|o| o.trim_start().strip_prefix("profile="))
            .map(str::trim)
            .collect::<Vec<_>>()
            .join(", ");
        let tag = if profile.is_empty() {
            String::new()
        } else {
            format!(" [{profile}]")
        };
        format!("{} {} seed {}{tag}", j.env, j.algo, j.seed)
    }

    /// This grid extended by every env, algorithm and seed that has a run directory under
    /// `runs_dir` (`<env>/<algo>/seed<N>`), in Table 2's env and column order (other envs
    /// after), so a summary of a partial grid keeps the cells of earlier runs.
    pub fn widened_to_runs_on_disk(&self) -> Grid {
        let mut envs = self.envs.clone();
        let mut algos = self.algos.clone();
        let mut seeds = self.seeds.clone();
        let subdirs = |dir: &Path| -> Vec<String> {
            let Ok(rd) = std::fs::read_dir(dir) else {
                return Vec::new();
            };
            let mut names: Vec<String> = rd
                .filter_map(|e| e.ok())
                .filter(|e| e.path().is_dir())
                .filter_map(|e| e.file_name().into_string().ok())
                .collect();
            names.sort();
            names
        };
        for env_name in subdirs(&self.runs_dir) {
            let Ok(env) = env_name.parse::<EnvId>() else {
                continue;
            };
            for algo_name in subdirs(&self.runs_dir.join(&env_name)) {
                let Ok(algo) = algo_name.parse::<Algo>() else {
                    continue;
                };
                let found: Vec<u64> = subdirs(&self.runs_dir.join(&env_name).join(&algo_name))
                    .iter()
                    .filter_map(|s| s.strip_prefix("seed")?.parse().ok())
                    .collect();
                if found.is_empty() {
                    continue;
                }
                if !envs.contains(&env) {
                    envs.push(env);
                }
                if !algos.contains(&algo) {
                    algos.push(algo);
                }
                for s in found {
                    if !seeds.contains(&s) {
                        seeds.push(s);
                    }
                }
            }
        }
        let rank_env = |e: &EnvId| EnvId::TABLE2.iter().position(|t| t == e).unwrap_or(usize::MAX);
        let rank_algo = |a: &Algo| Algo::TABLE2.iter().position(|t| t == a).unwrap_or(usize::MAX);
        envs.sort_by_key(rank_env);
        algos.sort_by_key(rank_algo);
        seeds.sort_unstable();
        Grid {
            envs,
            algos,
            seeds,
            ..self.clone()
        }
    }
}
