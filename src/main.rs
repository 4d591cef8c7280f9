//! The `hyar` command line.

use clap::{Parser, Subcommand, ValueEnum};
use hyar::envs::{Env, EnvId, EnvInit, EnvOptions, HybridEnv, replay_line};
use hyar::experiment::reproduce::Grid;
use hyar::experiment::run_dir::{Observer, RunDir};
use hyar::experiment::{Algo, EpisodeRecord, RunConfig, RunView};
use hyar::nn::gradcheck::REL_TOL;
use hyar::repr::{ActionRepr, DynamicsHead, Fusion, LossWeights, ReprBatch, ReprConfig, ReprDims};
use hyar::rng::Rng;
use ndarray::Array2;
use std::process::ExitCode;

/// `println!` that ends the process quietly (exit 0) when stdout's reader has gone, as in
/// `hyar env list | head -1`, like a Unix tool stopped by SIGPIPE, instead of panicking.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($arg)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            eprintln!("error: writing to stdout: {e}");
            std::process::exit(2);
        }
    }};
}

#[derive(Parser)]
#[command(
    name = "hyar",
    version,
    about = "HyAR (Hybrid Action Representation, ICLR 2022) and its baselines, in pure Rust"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Audit the representation model's backward pass against finite differences (f64).
    Audit(AuditArgs),
    /// Inspect and drive the benchmark environments.
    #[command(subcommand)]
    Env(EnvCommand),
    /// Train one algorithm on one env and seed; resumes if the run directory holds a
    /// checkpoint of the same run (a config that agrees on everything the algorithm reads).
    Train(TrainArgs),
    /// Continue a run's last (or a kept) checkpoint in a new directory under changed settings
    /// (the step budget, the evaluations, HyAR's exploration schedule): the same agent, buffers,
    /// envs and random streams, the source's logs up to the checkpoint, and fork.json naming the
    /// source and each change. The same command resumes an interrupted fork.
    Fork(ForkArgs),
    /// Evaluate a run directory's last checkpoint with the greedy policy.
    Eval(EvalArgs),
    /// Run the paper's Table 2 (every algorithm, envs x algorithms x seeds) in parallel,
    /// skipping finished runs and runs another process is training, resuming interrupted ones,
    /// then write results/table2.md, results/curves.{png,svg} and results/scaling.{png,svg}.
    Reproduce(ReproduceArgs),
    /// The paper's t-SNE views of a trained HyAR run's latent actions (App. C, Figs. 8-9) over
    /// states its greedy policy visits: tsne-z (z_x, coloured by discrete action) and tsne-ez
    /// ((e, z_x), coloured by a 1-D t-SNE of the predicted s' - s) as PNG and SVG, with
    /// tsne.csv (every point and map coordinate) and tsne.json (neighbour purity and spread).
    Tsne(TsneArgs),
    /// The geometry of a trained HyAR run's discrete embedding, over states its greedy policy
    /// visits: the rows' spacing, how near the greedy e sits to the edge of its action's cell,
    /// how often exploration noise carries e into another action's cell, and which way the
    /// critic pushes e (towards the origin, where the cells meet, or away; before and after
    /// inverting gradients); printed, and written as JSON (to read checkpoints along a run
    /// against each other).
    Geometry(GeometryArgs),
}

#[derive(clap::Args)]
struct GeometryArgs {
    /// A HyAR-TD3 or HyAR-DDPG run directory written by `hyar train`; its checkpoint is read.
    #[arg(long)]
    run: std::path::PathBuf,
    /// A new JSON file for the figures (default: RUN/geometry-<the checkpoint's steps>.json);
    /// with --kept, a new or empty folder for its files (default: RUN/geometry).
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Greedy env steps on the run's evaluation env, one e each.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// Comma-separated noise levels whose cell-crossing rate is measured.
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.2")]
    sigma: Vec<f64>,
    /// Noise draws per sample and noise level.
    #[arg(long, default_value_t = 20)]
    draws: usize,
    /// Seeds the noise draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Read the checkpoint the run kept at this step (`--set train.keep_checkpoint_every=N`)
    /// instead of its last.
    #[arg(long)]
    at: Option<u64>,
    /// Measure every checkpoint the run kept (`--set train.keep_checkpoint_every=N`) and its
    /// last, in step order: each one's figures as geometry-<steps>.json and a table along the run,
    /// along.csv (a row per checkpoint), in the --out folder.
    #[arg(long, conflicts_with = "at")]
    kept: bool,
}

#[derive(clap::Args)]
struct TsneArgs {
    /// A HyAR-TD3 or HyAR-DDPG run directory written by `hyar train`; its checkpoint is read.
    #[arg(long)]
    run: std::path::PathBuf,
    /// A new folder for the files, or one without a tsne.json (default: RUN/tsne).
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// Greedy env steps on the run's evaluation env, one point each.
    #[arg(long, default_value_t = 2000)]
    samples: usize,
    /// t-SNE perplexity of every map; at most (samples - 1) / 3.
    #[arg(long, default_value_t = 30.0)]
    perplexity: f64,
    /// Optimisation iterations of each map.
    #[arg(long, default_value_t = 1000)]
    epochs: usize,
    /// Barnes-Hut accuracy of the 2-D maps (smaller: closer to exact); 0 for the exact gradient.
    #[arg(long, default_value_t = 0.5)]
    theta: f64,
    /// Seeds the maps' initial points.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Neighbours per point for tsne.json's purity and spread figures.
    #[arg(long, default_value_t = 10)]
    neighbours: usize,
}

#[derive(clap::Args)]
struct ReproduceArgs {
    /// Comma-separated algorithms (default: all nine of Table 2 and MP-DQN; with --quick,
    /// hyar-td3 and hyar-ddpg). MP-DQN is left out on Hard Move n >= 6 (K >= 64 Q passes per
    /// state, days per run) unless both --algos and --envs are given.
    #[arg(long)]
    algos: Option<String>,
    /// A config profile for every run (`paper`: the paper's hyperparameter table; `release`: the
    /// baselines' release bugs switched back on; the others as `train --help` lists them); runs
    /// then go under runs/<profile>/.
    #[arg(long)]
    profile: Option<String>,
    /// Comma-separated envs (default: the paper's eight).
    #[arg(long)]
    envs: Option<String>,
    /// Seeds: N for seeds 0..N-1, A..B for seeds A to B-1, or a comma-separated list (e.g. 2..5 or
    /// 1,3), so a grid can be split across machines or sessions (default: 5, with --quick 1).
    #[arg(long)]
    seeds: Option<String>,
    /// Parallel runs, at least 1 (default: the number of cores).
    #[arg(long, value_parser = at_least_one)]
    jobs: Option<usize>,
    /// Seconds between a running job's progress lines (steps, last evaluation, speed).
    #[arg(long, default_value_t = 600)]
    progress_secs: u64,
    /// The reduced grid (Platform, Goal, Catch Point, Hard Move 4; one seed; 20k-30k steps;
    /// HyAR-TD3 and HyAR-DDPG unless --algos), about 11 minutes on 2 cores; runs under
    /// runs/quick, results under results/quick.
    #[arg(long)]
    quick: bool,
    /// Only rewrite the table and curves from existing runs.
    #[arg(long)]
    summarise_only: bool,
    /// Only say where every run of the grid stands (finished with its score; started with its
    /// steps, whether a process trains it now, its speed and the time left at that speed; or not
    /// started) and how many env steps are left; runs nothing, writes nothing.
    #[arg(long, conflicts_with = "summarise_only")]
    status: bool,
    /// The paper's Table 8 instead of Table 2: HyAR-TD3 and its nine ablations (each a built-in
    /// `ablation-*` profile, runs under RUNS/<profile>/; the first row is Table 2's HyAR-TD3
    /// runs, shared) on Goal and Hard Move 8 unless --envs; writes RESULTS/ablations.md and
    /// RESULTS/ablations/<env>.{png,svg}.
    #[arg(long, conflicts_with = "algos")]
    ablations: bool,
    #[arg(long, default_value = "runs")]
    runs: std::path::PathBuf,
    #[arg(long, default_value = "results")]
    results: std::path::PathBuf,
    /// A folder of per-env configs (and profiles/) to use instead of the built-in ones; a
    /// key its files leave out keeps its built-in value.
    #[arg(long)]
    config_dir: Option<std::path::PathBuf>,
    /// Run nothing; write the grid's unfinished runs as a scheduler's jobs instead: `slurm`
    /// writes <runs>/slurm/{grid.sbatch, summary.sbatch, submit.sh} (a job array with one
    /// `hyar train` per run into the shared runs folder, and the table and figures after it);
    /// with --ablations, every row's runs in one array under <runs>/slurm-ablations/.
    #[arg(long, value_enum, conflicts_with_all = ["status", "summarise_only"])]
    emit: Option<Emit>,
    /// With --emit slurm: the partition (default: the cluster's).
    #[arg(long, requires = "emit", value_parser = slurm_name)]
    partition: Option<String>,
    /// With --emit slurm: each job's time limit [default: 24:00:00] (a run killed by it
    /// resumes from its last checkpoint when submitted again).
    #[arg(long, requires = "emit", value_parser = slurm_time)]
    time: Option<String>,
    /// With --emit slurm: cores per run [default: 1] (a run uses one).
    #[arg(long, requires = "emit", value_parser = at_least_one)]
    cpus_per_task: Option<usize>,
    /// With --emit slurm: memory per run (e.g. 4G; default: the cluster's).
    #[arg(long, requires = "emit", value_parser = slurm_mem)]
    mem: Option<String>,
    /// With --emit slurm: at most this many runs at once.
    #[arg(long, requires = "emit", value_parser = at_least_one)]
    max_running: Option<usize>,
    /// With --emit slurm: another #SBATCH option for both jobs, e.g. --sbatch=--account=proj
    /// (repeatable).
    #[arg(
        long = "sbatch",
        requires = "emit",
        value_name = "OPTION",
        allow_hyphen_values = true,
        value_parser = sbatch_option
    )]
    sbatch: Vec<String>,
}

/// A scheduler `reproduce --emit` writes jobs for.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum Emit {
    /// Slurm: sbatch scripts.
    Slurm,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// platform, goal, hard-goal, catch-point or hard-move-N.
    #[arg(long)]
    env: String,
    /// One of the algorithms (`Algo::NAMES`).
    #[arg(long, default_value = "hyar-td3", help = Algo::NAMES)]
    algo: String,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// RL env steps (default: the paper's budget from the env's config).
    #[arg(long)]
    steps: Option<u64>,
    /// Override any config key, e.g. --set td3.policy_noise=0.2 --set repr.fusion=concat.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// A config profile merged before the --set overrides: `paper` uses the paper's table
    /// values where they differ from the official code's; `release` switches the baselines'
    /// release bugs back on (PDQN's always-random exploration, HHQN-TD3's identical twins, ...);
    /// `dpg-actor`: HyAR-TD3 with the plain DPG actor step; `twin-critic`, `twin-critic-dpg`,
    /// `twin-critic-dpg-delay`, `paper-ddpg-tau`: HyAR-DDPG with two critics, with two critics
    /// and the DPG step, with those and TD3's delayed actor, with the paper's actor target rate;
    /// `ablation-*`: Table 8's rows (data/configs/profiles/).
    #[arg(long)]
    profile: Option<String>,
    /// Run directory (default runs/<env>/<algo>/seed<seed>).
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// A folder of per-env configs (and profiles/) to use instead of the ones built into the
    /// binary (the repository's data/configs); a key its files leave out keeps its built-in value.
    #[arg(long)]
    config_dir: Option<std::path::PathBuf>,
    #[command(flatten)]
    training: TrainingArgs,
}

/// How `train` and `fork` report and run the training.
#[derive(clap::Args)]
struct TrainingArgs {
    /// Log lines instead of the progress bar (the default when stderr is not a terminal:
    /// a cluster log, nohup).
    #[arg(long)]
    quiet: bool,
    /// With log lines: one at most every this many seconds (steps, steps/s, ETA, the last
    /// evaluation); 0: one at every evaluation.
    #[arg(long, default_value_t = 60)]
    log_secs: u64,
    /// Threads for the training updates (the batch's products and Adam split over them; the
    /// same numbers for any count). Acting and the env stay on one thread.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    threads: u16,
}

#[derive(clap::Args)]
struct ForkArgs {
    /// The run directory to fork (any `hyar train` run with a checkpoint; finished or not, and
    /// left unchanged).
    #[arg(long)]
    from: std::path::PathBuf,
    /// The fork's directory: new, or an interrupted fork of the same run to resume.
    #[arg(long)]
    out: std::path::PathBuf,
    /// Fork the checkpoint the source kept at this step instead of its last one (a run trained
    /// with --set train.keep_checkpoint_every=N keeps one at step 0, after warm-up and
    /// pre-training, and at every multiple of N, in its checkpoints/ folder).
    #[arg(long, value_name = "STEP")]
    at: Option<u64>,
    /// The fork's budget in RL env steps, counted from the source run's start (default: the
    /// source's budget; a fork of a finished run needs a larger one).
    #[arg(long)]
    steps: Option<u64>,
    /// Change a setting, e.g. --set hyar.sigma_end=0.05. Only the step budget, the evaluation
    /// settings (train.eval_every, eval_episodes, final_evals) and HyAR's exploration schedule
    /// (hyar.sigma_start, sigma_end, sigma_decay_episodes), learner rates and actor update rule
    /// (td3.actor_lr, critic_lr, tau, tau_actor, actor_update; ddpg.actor_lr, critic_lr,
    /// tau_actor, tau_critic, actor_update) and
    /// representation schedule (repr.lr, update_every_episodes, lsc_range_pct) may change: the
    /// rest is fixed by the state the run has built.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    #[command(flatten)]
    training: TrainingArgs,
}

#[derive(clap::Args)]
struct EvalArgs {
    /// A run directory written by `hyar train`.
    #[arg(long)]
    run: std::path::PathBuf,
    /// Evaluation episodes (default: the run's config).
    #[arg(long)]
    episodes: Option<usize>,
    /// Also write every episode played to this new file, one JSON line each: its initial state
    /// (as `env replay --init` takes it), its actions ({"k": .., "x": [..]}, parameters in
    /// [-1, 1]), return, success and final observation, so it can be replayed step by step.
    #[arg(long)]
    trace: Option<std::path::PathBuf>,
}

#[derive(Subcommand)]
enum EnvCommand {
    /// List every env with its observation size, action space, episode end and metric.
    List,
    /// Step an env with actions read as JSON lines from stdin, e.g. {"k": 0, "x": [0.3]}
    /// (parameters in [-1, 1]); Platform and Goal also accept {"k": 1, "raw": [5.0]} in raw
    /// units. Prints the initial reset, then one JSON line per step, and a reset line after
    /// every episode end.
    Replay(ReplayArgs),
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// platform, goal, hard-goal, catch-point or hard-move (with --n).
    #[arg(long)]
    env: String,
    /// Hard Move's number of actuators (1..=12).
    #[arg(long)]
    n: Option<u32>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Normal draws return their mean, uniform draws their midpoint (environments spec 8).
    #[arg(long)]
    noise_free: bool,
    /// Random initial state to fix at every reset, e.g. '{"y0": 5}' (Goal) or
    /// '{"agent": [0, 0], "target": [0.5, 0]}' (Catch Point, Hard Move).
    #[arg(long)]
    init: Option<String>,
    /// Hard Goal with the paper's ten equal segments.
    #[arg(long)]
    paper_ten_segments: bool,
    /// Step cap (0 keeps the CODE value).
    #[arg(long, default_value_t = 0)]
    max_steps: u32,
}

#[derive(Clone, Copy, ValueEnum)]
enum FusionArg {
    Product,
    Concat,
}

#[derive(Clone, Copy, ValueEnum)]
enum HeadArg {
    Cascaded,
    Parallel,
}

#[derive(Clone, Copy, ValueEnum)]
enum LossArg {
    /// 1 dyn + 2 rec + 0.5 KL, per-element means (official code)
    Code,
    /// 10 dyn + 1 rec + 0.5 KL, squared-norm sums (paper Eq. 12, beta = 10)
    Paper,
}

#[derive(clap::Args)]
struct AuditArgs {
    /// Observation dimension of the audited model.
    #[arg(long, default_value_t = 5)]
    state_dim: usize,
    /// Number of discrete actions K.
    #[arg(long, default_value_t = 4)]
    actions: usize,
    /// Parameter width X.
    #[arg(long, default_value_t = 2)]
    param_dim: usize,
    /// Embedding width d1 and latent width d2.
    #[arg(long, default_value_t = 3)]
    latent: usize,
    /// Hidden width (256 in training; small keeps the exhaustive audit fast).
    #[arg(long, default_value_t = 16)]
    hidden: usize,
    /// Batch size of the audited loss.
    #[arg(long, default_value_t = 6)]
    batch: usize,
    #[arg(long, value_enum, default_value_t = FusionArg::Product)]
    fusion: FusionArg,
    #[arg(long, value_enum, default_value_t = HeadArg::Cascaded)]
    head: HeadArg,
    #[arg(long, value_enum, default_value_t = LossArg::Code)]
    loss: LossArg,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn audit(a: &AuditArgs) -> Result<bool, hyar::Error> {
    let dims = ReprDims {
        state_dim: a.state_dim,
        num_actions: a.actions,
        param_dim: a.param_dim,
    };
    let mut cfg = ReprConfig::sized(a.latent, a.latent);
    cfg.hidden = a.hidden;
    cfg.fusion = match a.fusion {
        FusionArg::Product => Fusion::Product,
        FusionArg::Concat => Fusion::Concat,
    };
    cfg.dynamics_head = match a.head {
        HeadArg::Cascaded => DynamicsHead::Cascaded,
        HeadArg::Parallel => DynamicsHead::Parallel,
    };
    cfg = cfg.with_loss(match a.loss {
        LossArg::Code => LossWeights::CODE,
        LossArg::Paper => LossWeights::PAPER,
    });
    if a.batch == 0 {
        return Err(hyar::Error::config("--batch", "must be at least 1"));
    }
    let mut rng = Rng::new(a.seed);
    let mut repr = ActionRepr::<f64>::new(dims, cfg, &mut rng)?;
    let b = a.batch;
    let s = Array2::from_shape_fn((b, a.state_dim), |_| rng.normal());
    let k: Vec<usize> = (0..b).map(|_| rng.below(a.actions)).collect();
    let x = Array2::from_shape_fn((b, a.param_dim), |_| rng.uniform() * 2.0 - 1.0);
    let delta = Array2::from_shape_fn((b, a.state_dim), |_| 0.3 * rng.normal());
    let eps = Array2::from_shape_fn((b, a.latent), |_| rng.normal());
    let batch = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: delta.view(),
    };
    let reports = hyar::repr::audit::audit(&mut repr, batch, eps.view());
    let mut ok = true;
    for r in &reports {
        say!("{} {r}", if r.passes() { "ok  " } else { "FAIL" });
        ok &= r.passes();
    }
    say!(
        "{} tensors, tolerance {REL_TOL:e}: {}",
        reports.len(),
        if ok { "all pass" } else { "FAILURES" }
    );
    Ok(ok)
}

fn env_list() -> Result<bool, hyar::Error> {
    say!(
        "{:<13} {:>3} {:>5} {:<22} {:<13} {:<8} episode end (CODE)",
        "env",
        "obs",
        "K",
        "params per action",
        "metric",
        "HyAR-TD3"
    );
    for id in EnvId::TABLE2 {
        let env = Env::new(id, &EnvOptions::default(), 0)?;
        let p = &env.action_space().param_sizes;
        let params = if p.iter().all(|&v| v == p[0]) {
            format!("{} x {}", p.len(), p[0])
        } else {
            format!("{p:?}")
        };
        let paper = hyar::experiment::paper::table2(id, Algo::HyarTd3)
            .map(|(v, _)| format!("{v:.2}"))
            .unwrap_or_default();
        say!(
            "{:<13} {:>3} {:>5} {:<22} {:<13} {:<8} {}",
            id.to_string(),
            env.obs_dim(),
            p.len(),
            params,
            env.metric().name(),
            paper,
            id.episode_end()
        );
    }
    say!("hard-move-N accepts any N in 1..=12 (K = 2^N).");
    Ok(true)
}

fn env_replay(a: &ReplayArgs) -> Result<bool, hyar::Error> {
    use std::io::{BufRead, Write};
    let mut name = a.env.clone();
    if let Some(n) = a.n {
        if !name.eq_ignore_ascii_case("hard-move") {
            return Err(hyar::Error::config("--n", "applies to hard-move only"));
        }
        name = format!("hard-move-{n}");
    } else if name.eq_ignore_ascii_case("hard-move") {
        return Err(hyar::Error::config("--n", "hard-move needs --n (1..=12)"));
    }
    let id: EnvId = name.parse()?;
    let init = match &a.init {
        Some(text) => {
            Some(serde_json::from_str::<EnvInit>(text).map_err(|e| hyar::Error::config("--init", e.to_string()))?)
        }
        None => None,
    };
    let opts = EnvOptions {
        noise_free: a.noise_free,
        max_steps: a.max_steps,
        paper_ten_segments: a.paper_ten_segments,
        init,
        ..EnvOptions::default()
    };
    let mut env = Env::new(id, &opts, a.seed)?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let reset_line = |obs: &[f64]| serde_json::json!({"reset": true, "obs": obs}).to_string();
    writeln!(out, "{}", reset_line(env.obs())).ok();
    for (i, line) in std::io::stdin().lock().lines().enumerate() {
        let line = line.map_err(|e| hyar::Error::config("stdin", format!("line {}: {e}", i + 1)))?;
        if line.trim().is_empty() {
            continue;
        }
        match replay_line(&mut env, &line) {
            Ok(s) => {
                let rec = serde_json::json!({
                    "obs": env.obs(),
                    "reward": s.reward,
                    "terminated": s.terminated,
                    "truncated": s.truncated,
                    "success": s.success,
                    "substeps": s.substeps,
                });
                writeln!(out, "{rec}").ok();
                if s.done() {
                    let obs = env.reset().to_vec();
                    writeln!(out, "{}", reset_line(&obs)).ok();
                }
            }
            Err(e) => {
                out.flush().ok();
                eprintln!("error: stdin line {}: {e}", i + 1);
                return Ok(false);
            }
        }
    }
    Ok(true)
}

/// Progress of `hyar train`: a bar on a terminal; otherwise (a cluster log, nohup, `--quiet`)
/// a line at most every `log_every` (at every evaluation if zero).
struct Bar {
    bar: indicatif::ProgressBar,
    /// `Some`: log lines instead of the bar.
    log_every: Option<std::time::Duration>,
    last_line: Option<std::time::Instant>,
    last_eval: String,
}

impl Bar {
    fn new(total_steps: u64, quiet: bool, log_secs: u64) -> Self {
        use std::io::IsTerminal as _;
        let lines = quiet || !std::io::stderr().is_terminal();
        let bar = if lines {
            indicatif::ProgressBar::hidden()
        } else {
            indicatif::ProgressBar::new(total_steps)
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps, ETA {eta} | {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        Bar {
            bar,
            log_every: lines.then(|| std::time::Duration::from_secs(log_secs)),
            last_line: None,
            last_eval: String::new(),
        }
    }
}

/// `h:mm:ss` (or `-` while no speed is known yet).
fn clock(secs: f64) -> String {
    if !secs.is_finite() || secs < 0.0 {
        return "-".into();
    }
    let s = secs.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}

impl Observer for Bar {
    fn stage(&mut self, what: &str, done: u64, total: u64) {
        if self.log_every.is_some() {
            if done == total {
                eprintln!("{what}: {done}/{total}");
            }
        } else {
            self.bar.set_message(format!("{what} {done}/{total}"));
        }
    }

    fn episode(&mut self, run: RunView<'_>, rec: &EpisodeRecord, steps_per_s: f64) {
        if let Some(e) = rec.evals.last() {
            self.last_eval = format!("eval {:.3} @ {}", e.score, e.total_steps);
        }
        let Some(every) = self.log_every else {
            self.bar.set_position(run.total_steps);
            self.bar.set_message(format!(
                "ep {} | {:.0} steps/s | {}",
                run.episodes, steps_per_s, self.last_eval
            ));
            return;
        };
        let due = if every.is_zero() {
            !rec.evals.is_empty()
        } else {
            self.last_line.is_none_or(|t| t.elapsed() >= every)
        };
        if due {
            let total = run.cfg.train.total_steps;
            let left = total.saturating_sub(run.total_steps) as f64;
            let eta = if steps_per_s > 0.0 {
                left / steps_per_s
            } else {
                f64::NAN
            };
            eprintln!(
                "step {}/{} ({:.1} %) | episode {} | {:.0} steps/s | ETA {} | {}",
                run.total_steps,
                total,
                100.0 * run.total_steps as f64 / total as f64,
                run.episodes,
                steps_per_s,
                clock(eta),
                if self.last_eval.is_empty() {
                    "no evaluation yet"
                } else {
                    &self.last_eval
                }
            );
            self.last_line = Some(std::time::Instant::now());
        }
    }
}

fn train(a: &TrainArgs) -> Result<bool, hyar::Error> {
    let env: EnvId = a.env.parse()?;
    let algo: Algo = a.algo.parse()?;
    let mut set = a.set.clone();
    if let Some(p) = &a.profile {
        set.insert(0, format!("profile={p}"));
    }
    if let Some(n) = a.steps {
        set.push(format!("train.total_steps={n}"));
    }
    let cfg = RunConfig::load_from(a.config_dir.as_deref(), env, algo, a.seed, &set)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| format!("runs/{env}/{algo}/seed{}", a.seed).into());
    let dir = RunDir::new(&out).with_threads(a.training.threads.into())?;
    train_in(&dir, cfg, &a.training, "")
}

/// Trains `dir` under `cfg` (starting or resuming it) with progress on stderr, then prints
/// the final score; `what` is said of the run after its seed (e.g. " (fork)").
fn train_in(dir: &RunDir, cfg: RunConfig, t: &TrainingArgs, what: &str) -> Result<bool, hyar::Error> {
    let mut obs = Bar::new(cfg.train.total_steps, t.quiet, t.log_secs);
    let fin = dir.train(cfg, &mut obs)?;
    obs.bar.finish_and_clear();
    say!(
        "{} {} seed {}{what}: {} = {:.4} ({}); {} steps, {} episodes, {:.0} s; written to {}",
        fin.env,
        fin.algo,
        fin.seed,
        fin.metric,
        fin.score,
        fin.how,
        fin.total_steps,
        fin.episodes,
        fin.wall_s,
        dir.dir.display()
    );
    Ok(true)
}

fn fork(a: &ForkArgs) -> Result<bool, hyar::Error> {
    let mut set = a.set.clone();
    if let Some(n) = a.steps {
        set.push(format!("train.total_steps={n}"));
    }
    let dir = RunDir::new(&a.out).with_threads(a.training.threads.into())?;
    let (cfg, rec) = dir.fork_from(&RunDir::new(&a.from), a.at, &set)?;
    let changes: Vec<String> = rec
        .changes
        .iter()
        .map(|c| format!("{} {} -> {}", c.key, c.from, c.to))
        .collect();
    say!(
        "fork of {}{} at step {} (episode {}): {}",
        rec.from,
        rec.kept.map_or(String::new(), |k| format!("'s checkpoint kept at {k}")),
        rec.at_step,
        rec.at_episode,
        if changes.is_empty() {
            "no setting changed".to_string()
        } else {
            changes.join(", ")
        }
    );
    train_in(&dir, cfg, &a.training, " (fork)")
}

fn eval(a: &EvalArgs) -> Result<bool, hyar::Error> {
    let dir = RunDir::new(&a.run);
    let (mut run, ..) = dir.load_checkpoint(None)?;
    if let Some(n) = a.episodes {
        if n == 0 {
            return Err(hyar::Error::config("--episodes", "must be at least 1"));
        }
        run.cfg.train.eval_episodes = n;
    }
    let shared = run.cfg.train.eval_env == hyar::experiment::EvalEnv::Shared;
    let e = match &a.trace {
        None => run.evaluate(shared)?,
        Some(path) => {
            // A new file only: an earlier trace is never overwritten.
            let io = |e: std::io::Error| hyar::Error::config("--trace", format!("{}: {e}", path.display()));
            use std::io::Write as _;
            let mut out = std::io::BufWriter::new(std::fs::File::create_new(path).map_err(io)?);
            let mut written = Ok(());
            let mut episode = 0usize;
            let e = run.evaluate_traced(shared, &mut |ep| {
                let actions: Vec<serde_json::Value> = ep
                    .actions
                    .iter()
                    .map(|(k, x)| serde_json::json!({"k": k, "x": x}))
                    .collect();
                let line = serde_json::json!({
                    "episode": episode,
                    "init": ep.init,
                    "actions": actions,
                    "return": ep.ret,
                    "success": ep.success,
                    "final_obs": ep.final_obs,
                });
                episode += 1;
                if written.is_ok() {
                    written = writeln!(out, "{line}");
                }
            })?;
            written.and_then(|_| out.flush()).map_err(io)?;
            e
        }
    };
    say!(
        "{} {} seed {} after {} steps: {} = {:.4} (mean return {:.4}, success {:.3}, mean length {:.2}, {} episodes)",
        run.cfg.env,
        run.cfg.algo,
        run.cfg.seed,
        run.total_steps,
        run.metric().name(),
        e.score,
        e.mean_return,
        e.success_rate,
        e.mean_length,
        run.cfg.train.eval_episodes
    );
    Ok(true)
}

fn tsne(a: &TsneArgs) -> Result<bool, hyar::Error> {
    use hyar::experiment::tsne::{TsneSettings, refuse_earlier, views};
    let s = TsneSettings {
        samples: a.samples,
        perplexity: a.perplexity,
        epochs: a.epochs,
        theta: a.theta,
        seed: a.seed,
        neighbours: a.neighbours,
    };
    s.check()?;
    let out = a.out.clone().unwrap_or_else(|| a.run.join("tsne"));
    // Refused before the checkpoint is read, and again by `write`.
    refuse_earlier(&out)?;
    let (mut run, ..) = RunDir::new(&a.run).load_checkpoint(None)?;
    let name = a.run.display().to_string();
    let v = views(&mut run, &name, &s, &mut |what| eprintln!("tsne: {what}"))?;
    v.write(&out)?;
    let r = &v.report;
    say!(
        "{} {} seed {} after {} steps: {} points, {} of {} actions used",
        r.env,
        r.algo,
        r.seed,
        r.total_steps,
        v.samples.len(),
        r.actions_used,
        r.num_actions
    );
    say!(
        "  (a) z_x by discrete action: {}-NN purity {:.3} in the map, {:.3} in z_x, chance {:.3}",
        s.neighbours,
        r.purity_map,
        r.purity_latent,
        r.purity_chance
    );
    say!(
        "  (b) (e, z_x) by impact: {}-NN spread of predicted s' - s {:.3}, of observed {:.3} (1 = random)",
        s.neighbours,
        r.delta_hat_spread_map,
        r.delta_spread_map
    );
    say!(
        "wrote {}/tsne-z.{{png,svg}}, tsne-ez.{{png,svg}}, tsne.csv, tsne.json",
        out.display()
    );
    Ok(true)
}

fn geometry(a: &GeometryArgs) -> Result<bool, hyar::Error> {
    use hyar::experiment::geometry::{GeometrySettings, geometry, refuse_existing, refuse_nonempty, write_along};
    let s = GeometrySettings {
        samples: a.samples,
        sigmas: a.sigma.clone(),
        draws: a.draws,
        seed: a.seed,
    };
    s.check()?;
    let dir = RunDir::new(&a.run);
    let name = a.run.display().to_string();
    let mut progress = |what: &str| eprintln!("geometry: {what}");
    if a.kept {
        let folder = a.out.clone().unwrap_or_else(|| a.run.join("geometry"));
        // Refused before any checkpoint is read, and again by `write_along`.
        refuse_nonempty(&folder)?;
        let steps = dir.kept_checkpoints()?;
        if steps.is_empty() {
            return Err(hyar::Error::config(
                "--kept",
                format!("{name} kept no checkpoints (train it with --set train.keep_checkpoint_every=N to keep them)"),
            ));
        }
        let mut along = Vec::new();
        for (i, &step) in steps.iter().enumerate() {
            progress(&format!("the checkpoint kept at {step} ({} of {})", i + 1, steps.len()));
            let (mut run, ..) = dir.load_kept_checkpoint_of::<hyar::envs::Env>(step, None)?;
            along.push(geometry(&mut run, &name, &s, &mut progress)?);
        }
        // A kept checkpoint holds the steps of the episode that crossed its multiple, so the last
        // checkpoint is told from the kept ones by its steps: measured unless one of them has them.
        let (mut last, ..) = dir.load_checkpoint(None)?;
        if along.iter().all(|g| g.total_steps != last.total_steps) {
            progress(&format!("the last checkpoint, at {}", last.total_steps));
            along.push(geometry(&mut last, &name, &s, &mut progress)?);
        }
        write_along(&folder, &along)?;
        say!(
            "{} {} seed {}: K = {}, d1 = {}, {} checkpoints",
            along[0].env,
            along[0].algo,
            along[0].seed,
            along[0].num_actions,
            along[0].embed_dim,
            along.len()
        );
        for g in &along {
            let crossings: Vec<String> = s
                .sigmas
                .iter()
                .zip(&g.crossing)
                .map(|(sigma, c)| format!("{:.1} % at {sigma}", 100.0 * c))
                .collect();
            say!(
                "  {:>8} steps: e's norm {:.3}, margin p10 {:.3} median {:.3}, push {:.3} as dQ/de ({:.3} inverted), crossings {}",
                g.total_steps,
                g.e_norm.median,
                g.margin.p10,
                g.margin.median,
                g.inward_push_dpg,
                g.inward_push_inverting,
                crossings.join(", ")
            );
        }
        say!(
            "wrote {} (along.csv and a geometry-<steps>.json per checkpoint)",
            folder.display()
        );
        return Ok(true);
    }
    if let Some(out) = &a.out {
        // Refused before the checkpoint is read, and again by `write`.
        refuse_existing(out)?;
    }
    let (mut run, ..) = match a.at {
        None => dir.load_checkpoint(None)?,
        Some(step) => {
            dir.require_kept(step, "--at")?;
            dir.load_kept_checkpoint_of::<hyar::envs::Env>(step, None)?
        }
    };
    let g = geometry(&mut run, &name, &s, &mut progress)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.run.join(format!("geometry-{}.json", g.total_steps)));
    g.write(&out)?;
    let sp =
        |s: &hyar::experiment::geometry::Spread| format!("min {:.3}, median {:.3}, max {:.3}", s.min, s.median, s.max);
    say!(
        "{} {} seed {} after {} steps: K = {}, d1 = {}, {} actions used by {} greedy steps",
        g.env,
        g.algo,
        g.seed,
        g.total_steps,
        g.num_actions,
        g.embed_dim,
        g.actions_used,
        s.samples
    );
    say!("  rows' spacing (nearest other row): {}", sp(&g.row_spacing));
    say!(
        "  rows' norms: {}; greedy e's norms: {}",
        sp(&g.row_norm),
        sp(&g.e_norm)
    );
    if g.e_mapped {
        say!("  (distances at e mapped by the LSC on e, as decoding maps it)");
    }
    say!(
        "  greedy e to its row: {}; its nearest row the action taken in {:.1} % of the steps",
        sp(&g.to_nearest),
        100.0 * g.nearest_is_taken
    );
    say!(
        "  greedy e's margin (second-nearest - nearest): p10 {:.3}, {}",
        g.margin.p10,
        sp(&g.margin)
    );
    say!(
        "  the critic's push on the greedy e towards the origin (-1 outward .. 1 inward): {:.3} as dQ/de, {:.3} after inverting gradients",
        g.inward_push_dpg,
        g.inward_push_inverting
    );
    for (sigma, c) in s.sigmas.iter().zip(&g.crossing) {
        say!(
            "  noise sigma {sigma}: {:.1} % of noisy e decode to another action",
            100.0 * c
        );
    }
    say!(
        "  the run explores at sigma {:.3}; LSC widths of z {:?}; D_ref {:.4}",
        g.exploration_sigma,
        g.lsc_width.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>(),
        g.d_ref
    );
    say!("wrote {}", out.display());
    Ok(true)
}

fn quick_steps(env: EnvId) -> u64 {
    match env {
        EnvId::Platform | EnvId::Goal | EnvId::HardGoal => 20_000,
        // The grid parses its envs with `--envs`, which names built-in envs only.
        EnvId::CatchPoint | EnvId::HardMove(_) | EnvId::Custom(_) => 30_000,
    }
}

fn list<T: std::str::FromStr>(text: &str) -> Result<Vec<T>, hyar::Error>
where
    hyar::Error: From<T::Err>,
{
    text.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse::<T>().map_err(hyar::Error::from))
        .collect()
}

/// A count that must be at least 1 (`--jobs`).
fn at_least_one(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// A Slurm time limit as sbatch reads it: M, M:S, H:M:S, D-H, D-H:M or D-H:M:S (or UNLIMITED).
fn slurm_time(text: &str) -> Result<String, String> {
    let bad = || format!("{text:?} is not a Slurm time (M, M:S, H:M:S, D-H, D-H:M, D-H:M:S or UNLIMITED)");
    if text.eq_ignore_ascii_case("unlimited") || text.eq_ignore_ascii_case("infinite") {
        return Ok(text.to_string());
    }
    let (days, rest) = match text.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, text),
    };
    let fields: Vec<&str> = rest.split(':').collect();
    let numbers = days
        .into_iter()
        .chain(fields.iter().copied())
        .all(|f| !f.is_empty() && f.bytes().all(|b| b.is_ascii_digit()));
    if numbers && (1..=3).contains(&fields.len()) {
        Ok(text.to_string())
    } else {
        Err(bad())
    }
}

/// A Slurm memory size: digits with an optional K, M, G or T.
fn slurm_mem(text: &str) -> Result<String, String> {
    let digits = text.trim_end_matches(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't']);
    let one_unit = text.len() - digits.len() <= 1;
    if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) && one_unit {
        Ok(text.to_string())
    } else {
        Err(format!("{text:?} is not a Slurm memory size (e.g. 4G, 500M, 8000)"))
    }
}

/// A Slurm name (partition): no spaces, quotes or shell characters.
fn slurm_name(text: &str) -> Result<String, String> {
    let ok = !text.is_empty() && text.chars().all(|c| c.is_ascii_alphanumeric() || "-_.,".contains(c));
    if ok {
        Ok(text.to_string())
    } else {
        Err(format!(
            "{text:?} is not a Slurm partition name (letters, digits, - _ . ,)"
        ))
    }
}

/// An extra #SBATCH option: one `--option[=value]` word, no newline.
fn sbatch_option(text: &str) -> Result<String, String> {
    let ok = text.starts_with('-') && !text.contains(['\n', '\r']);
    if ok {
        Ok(text.to_string())
    } else {
        Err(format!("{text:?} is not an sbatch option (write it as --option=value)"))
    }
}

/// The most seeds `--seeds` takes: far beyond any grid one machine or cluster runs, and small
/// enough that listing them never exhausts memory.
const MAX_SEEDS: u64 = 10_000;

/// `--seeds`: "N" (0..N), "A..B" (A..B) or "a,b,c".
fn seed_set(text: &str) -> Result<Vec<u64>, hyar::Error> {
    let bad = |why: &str| hyar::Error::config("--seeds", format!("{text:?}: {why} (N, A..B or a,b,c)"));
    let num = |t: &str| t.trim().parse::<u64>().map_err(|_| bad("not a seed number"));
    let range = |a: u64, b: u64| {
        if b.saturating_sub(a) > MAX_SEEDS {
            return Err(bad(&format!("{} seeds; a grid takes at most {MAX_SEEDS}", b - a)));
        }
        Ok((a..b).collect::<Vec<u64>>())
    };
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..") {
        range(num(a)?, num(b)?)?
    } else if text.contains(',') {
        text.split(',').map(num).collect::<Result<_, _>>()?
    } else {
        range(0, num(text)?)?
    };
    if seeds.len() as u64 > MAX_SEEDS {
        return Err(bad(&format!("{} seeds; a grid takes at most {MAX_SEEDS}", seeds.len())));
    }
    if seeds.is_empty() {
        return Err(bad("no seeds"));
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if sorted.len() != seeds.len() {
        return Err(bad("a seed is repeated"));
    }
    Ok(seeds)
}

fn reproduce(a: &ReproduceArgs) -> Result<bool, hyar::Error> {
    // clap does not enforce `requires` beside an argument that conflicts with --emit (--status).
    let slurm_only = [
        ("--partition", a.partition.is_some()),
        ("--time", a.time.is_some()),
        ("--cpus-per-task", a.cpus_per_task.is_some()),
        ("--mem", a.mem.is_some()),
        ("--max-running", a.max_running.is_some()),
        ("--sbatch", !a.sbatch.is_empty()),
    ];
    if let (None, Some((flag, _))) = (a.emit, slurm_only.iter().find(|(_, given)| *given)) {
        return Err(hyar::Error::config(*flag, "is an option of --emit slurm"));
    }
    let grid = reproduce_grid(a)?;
    if a.ablations && a.emit.is_none() {
        return ablations(a, &grid);
    }
    if a.status {
        print_status(&grid)?;
        return Ok(true);
    }
    if let Some(Emit::Slurm) = a.emit {
        return emit_slurm(a, &grid);
    }
    let failed = if a.summarise_only { 0 } else { run_grid(&grid)? };
    // The table covers every finished run on disk, not only this grid's: running a subset
    // (ALGOS=, ENVS=) updates its cells and keeps the others.
    let widened = grid.widened_to_runs_on_disk();
    let table = widened.summarise()?;
    say!(
        "wrote {} and, beside it, curves.{{png,svg}}, curves/<env>.{{png,svg}} and scaling.{{png,svg}}",
        table.display()
    );
    // The CODE defaults' grid also sets each HyAR cell beside the profiles' runs of it.
    if a.profile.is_none() && !a.quick {
        say!(
            "wrote {} and, beside it, scaling-profiles.{{png,svg}}",
            widened.summarise_profiles()?.display()
        );
    }
    if failed > 0 {
        eprintln!("error: {failed} run(s) failed; their directories keep the last good checkpoint");
    }
    Ok(failed == 0)
}

/// `reproduce --ablations`: Table 8's rows over the grid's envs and seeds, in one pool.
fn ablations(a: &ReproduceArgs, grid: &Grid) -> Result<bool, hyar::Error> {
    let rows = grid.ablations();
    if a.status {
        for g in &rows {
            print_status(g)?;
        }
        return Ok(true);
    }
    let mut failed = 0;
    if !a.summarise_only {
        let n: usize = rows.iter().map(|g| g.jobs().len()).sum();
        eprintln!(
            "{n} runs of Table 8's {} rows ({} parallel) under {}",
            rows.len(),
            grid.jobs,
            grid.runs_dir.display()
        );
        let t0 = std::time::Instant::now();
        let log = |line: &str| eprintln!("[{:>6.0} s] {line}", t0.elapsed().as_secs_f64());
        failed = Grid::run_all(&rows, &hyar::experiment::Run::new, &log)?;
    }
    let table = grid.summarise_ablations()?;
    say!("wrote {} and, beside it, ablations/<env>.{{png,svg}}", table.display());
    if failed > 0 {
        eprintln!("error: {failed} run(s) failed; their directories keep the last good checkpoint");
    }
    Ok(failed == 0)
}

/// `reproduce --emit slurm`: the grid's unfinished runs as a Slurm job array and a summary job.
fn emit_slurm(a: &ReproduceArgs, grid: &Grid) -> Result<bool, hyar::Error> {
    let abs = |p: &std::path::Path| hyar::experiment::reproduce::absolute(p).map(|p| p.display().to_string());
    // The summary job repeats this command's grid, as `--summarise-only`.
    let mut summary: Vec<String> = vec![
        "reproduce".into(),
        "--summarise-only".into(),
        "--runs".into(),
        abs(&a.runs)?,
        "--results".into(),
        abs(&a.results)?,
    ];
    let given = [
        ("--envs", &a.envs),
        ("--algos", &a.algos),
        ("--seeds", &a.seeds),
        ("--profile", &a.profile),
    ];
    for (flag, v) in given {
        if let Some(v) = v {
            summary.extend([flag.to_string(), v.clone()]);
        }
    }
    if a.quick {
        summary.push("--quick".into());
    }
    if let Some(d) = &a.config_dir {
        summary.extend(["--config-dir".into(), abs(d)?]);
    }
    let opts = hyar::experiment::reproduce::SlurmOptions {
        partition: a.partition.clone(),
        time: a.time.clone().unwrap_or_else(|| "24:00:00".into()),
        cpus_per_task: a.cpus_per_task.unwrap_or(1),
        mem: a.mem.clone(),
        max_running: a.max_running,
        extra: a.sbatch.clone(),
    };
    let bin = std::env::current_exe().map_err(|e| hyar::Error::config("--emit", format!("this binary's path: {e}")))?;
    let out = if a.ablations {
        summary.push("--ablations".into());
        Grid::emit_slurm(&grid.ablations(), "slurm-ablations", &bin, &summary, &opts)?
    } else {
        Grid::emit_slurm(std::slice::from_ref(grid), "slurm", &bin, &summary, &opts)?
    };
    for (label, why) in &out.left_out {
        eprintln!("left out {label}: {why}");
    }
    if out.tasks.is_empty() {
        say!(
            "nothing to submit: none of the grid's {} runs is left to train under {}",
            out.left_out.len(),
            grid.runs_dir.display()
        );
        return Ok(true);
    }
    say!(
        "wrote {} ({} runs as a job array) and {}; submit both with\n  bash {}",
        out.dir.join("grid.sbatch").display(),
        out.tasks.len(),
        out.dir.join("summary.sbatch").display(),
        out.submit.display()
    );
    Ok(true)
}

/// The grid `reproduce` was asked for: the selected envs, algorithms and seeds (Table 2's by
/// default, a reduced one with `--quick`), under the profile's own runs and results.
fn reproduce_grid(a: &ReproduceArgs) -> Result<Grid, hyar::Error> {
    let algos: Vec<Algo> = match &a.algos {
        Some(text) => list(text)?,
        None if a.quick => Algo::HYAR.to_vec(),
        None => Algo::TABLE2.to_vec(),
    };
    let mut grid = Grid {
        envs: match &a.envs {
            Some(e) => list(e)?,
            None if a.ablations => hyar::experiment::reproduce::ABLATION_ENVS.to_vec(),
            None => EnvId::TABLE2.to_vec(),
        },
        algos,
        seeds: match &a.seeds {
            Some(text) => seed_set(text)?,
            None if a.quick => vec![0],
            None => (0..5).collect(),
        },
        overrides: Vec::new(),
        steps: None,
        config_dir: a.config_dir.clone(),
        runs_dir: a.runs.clone(),
        results_dir: a.results.clone(),
        jobs: a
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)),
        every_cell: a.algos.is_some() && a.envs.is_some(),
        progress_every: std::time::Duration::from_secs(a.progress_secs),
    };
    if grid.envs.is_empty() || grid.algos.is_empty() || grid.seeds.is_empty() {
        return Err(hyar::Error::config("reproduce", "the grid is empty"));
    }
    if let Some(p) = &a.profile {
        grid.overrides.push(format!("profile={p}"));
        grid.runs_dir = a.runs.join(p);
        grid.results_dir = a.results.join(p);
    }
    if a.quick {
        if a.envs.is_none() && !a.ablations {
            grid.envs = vec![EnvId::Platform, EnvId::Goal, EnvId::CatchPoint, EnvId::HardMove(4)];
        }
        grid.steps = Some(quick_steps);
        grid.overrides.extend([
            "train.eval_every=1000".into(),
            "train.eval_episodes=50".into(),
            "train.final_evals=3".into(),
        ]);
        grid.runs_dir = grid.runs_dir.join("quick");
        grid.results_dir = grid.results_dir.join("quick");
    }
    Ok(grid)
}

/// Runs the grid's unfinished jobs; returns how many failed.
fn run_grid(grid: &Grid) -> Result<usize, hyar::Error> {
    for &env in &grid.envs {
        if grid.left_out(env, Algo::Mpdqn) && grid.algos.contains(&Algo::Mpdqn) {
            eprintln!(
                "leaving out mpdqn on {env}: K = {} Q passes per state take days per run; name both \
                 --algos mpdqn and --envs {env} to run it",
                env.discrete_actions().unwrap_or_default()
            );
        }
    }
    let n = grid.jobs().len();
    eprintln!("{} runs ({} parallel) under {}", n, grid.jobs, grid.runs_dir.display());
    let t0 = std::time::Instant::now();
    grid.run(&|line| eprintln!("[{:>6.0} s] {line}", t0.elapsed().as_secs_f64()))
}

/// "42 s", "17 min", "3.4 h".
fn duration(secs: f64) -> String {
    if secs < 90.0 {
        format!("{secs:.0} s")
    } else if secs < 5400.0 {
        format!("{:.0} min", secs / 60.0)
    } else {
        format!("{:.1} h", secs / 3600.0)
    }
}

fn print_status(grid: &Grid) -> Result<(), hyar::Error> {
    use hyar::experiment::reproduce::Progress;
    let (mut finished, mut stale, mut started, mut other, mut fresh, mut left) = (0, 0, 0, 0, 0, 0u64);
    for (j, p) in grid.status()? {
        let what = match p {
            Progress::Finished { score, differs } => {
                finished += 1;
                match hyar::experiment::reproduce::another_config(&differs) {
                    None => format!("finished, {score:.4}"),
                    Some(note) => {
                        stale += 1;
                        format!("finished, {score:.4}, {note}")
                    }
                }
            }
            Progress::Started {
                steps,
                total,
                running,
                steps_per_s,
            } => {
                started += 1;
                let rest = total.saturating_sub(steps);
                left += rest;
                let now = match running {
                    Some(0) => ", training now".to_string(),
                    Some(pid) => format!(", training now in pid {pid}"),
                    None => ", interrupted: resumes from its checkpoint".to_string(),
                };
                let speed = steps_per_s.map_or_else(String::new, |r| {
                    let when = if running.is_some() { "" } else { " when it last ran" };
                    format!(
                        ", {r:.0} steps/s{when}, {} left at that speed",
                        duration(rest as f64 / r)
                    )
                });
                format!(
                    "{steps} / {total} steps ({:.0} %){now}{speed}",
                    100.0 * steps as f64 / total as f64
                )
            }
            Progress::Another { differs } => {
                other += 1;
                hyar::experiment::reproduce::another_run(&grid.run_dir(&j), &differs)
            }
            Progress::NotStarted { total } => {
                fresh += 1;
                left += total;
                format!("not started ({total} steps)")
            }
        };
        say!("{}: {what}", grid.label(&j));
    }
    say!(
        "{finished} finished ({stale} under another config than the current one), {started} started, {other} \
         holding another run, {fresh} not started under {}; {left} env steps left",
        grid.runs_dir.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Audit(a) => audit(a),
        Command::Env(EnvCommand::List) => env_list(),
        Command::Env(EnvCommand::Replay(a)) => env_replay(a),
        Command::Train(a) => train(a),
        Command::Fork(a) => fork(a),
        Command::Eval(a) => eval(a),
        Command::Reproduce(a) => reproduce(a),
        Command::Tsne(a) => tsne(a),
        Command::Geometry(a) => geometry(a),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
