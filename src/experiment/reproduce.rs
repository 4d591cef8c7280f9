//! `make reproduce`: the paper's Table 2 (every column, plus MP-DQN) over envs x algorithms x seeds,
//! run in parallel by a pool of worker threads (one run per thread), resumable (finished runs
//! are skipped, interrupted ones resume from their checkpoints), then summarised as
//! `results/table2.md` and `results/curves.{png,svg}`.

use super::config::{Algo, RunConfig, TrainSettings};
use super::paper;
use super::run::{EpisodeRecord, Run};
use super::run_dir::{FinalScore, Observer, RunDir};
use super::run_lock::RunLock;
use crate::envs::EnvId;
use crate::error::{Error, Result};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What to run and where.
#[derive(Clone, Debug)]
pub struct Grid {
    pub envs: Vec<EnvId>,
    pub algos: Vec<Algo>,
    pub seeds: Vec<u64>,
    /// Extra `--set` overrides for every run (the quick grid's reduced budgets).
    pub overrides: Vec<String>,
    /// Per-env step budget override (quick grid).
    pub steps: Option<fn(EnvId) -> u64>,
    pub config_dir: PathBuf,
    pub runs_dir: PathBuf,
    pub results_dir: PathBuf,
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
    fn episode(&mut self, run: &Run, _rec: &EpisodeRecord, steps_per_s: f64) {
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

/// How far a job of the grid has got ([`Grid::status`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Progress {
    /// `differs`: the keys at which the run's `config.toml` is another run than the grid's
    /// config (empty when it is the grid's run).
    Finished {
        score: f64,
        differs: Vec<String>,
    },
    /// Env steps at its last evaluation (0 when it has a checkpoint but no evaluation yet);
    /// `running`: the pid of the process training it now (0 if not written yet), None when
    /// it waits to be resumed; `steps_per_s`: its speed over its last ten minutes of training,
    /// if known.
    Started {
        steps: u64,
        total: u64,
        running: Option<u32>,
        steps_per_s: Option<f64>,
    },
    NotStarted {
        total: u64,
    },
}

/// The job's finished run, if its final score covers `cfg`'s budget, with the keys at which its
/// `config.toml` makes it another run than `cfg` (see [`RunConfig::differences`]; an
/// unreadable one is reported as such). Both `run` (which skips it) and `status` ask this.
fn finished(dir: &RunDir, cfg: &RunConfig) -> Option<(FinalScore, Vec<String>)> {
    let f = dir.read_final().filter(|f| f.total_steps >= cfg.train.total_steps)?;
    let path = dir.dir.join("config.toml");
    let differs = match std::fs::read_to_string(&path).map(|t| RunConfig::from_toml(&t)) {
        Ok(Ok(old)) => old.differences(cfg),
        _ => vec![format!("{} (unreadable)", path.display())],
    };
    Some((f, differs))
}

/// How the skip line, `--status` and the table say that a finished run is another config's.
pub fn another_config(differs: &[String]) -> Option<String> {
    (!differs.is_empty()).then(|| format!("under another config ({} differs)", differs.join(", ")))
}

/// How far back [`last_eval`] measures a run's speed: its last ten minutes of wall time.
const RATE_WINDOW_S: f64 = 600.0;

/// The total_steps of a run's last evaluation row, and its env steps per second over the last
/// [`RATE_WINDOW_S`] of the wall time in the `wall_s` column (None without two rows to compare).
fn last_eval(path: &Path) -> Option<(u64, Option<f64>)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let wall_col = lines.next()?.split(',').position(|c| c == "wall_s");
    let rows: Vec<(u64, Option<f64>)> = lines
        .filter_map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let steps = cells.first()?.parse().ok()?;
            Some((steps, wall_col.and_then(|c| cells.get(c)?.parse().ok())))
        })
        .collect();
    let &(steps, last_wall) = rows.last()?;
    let rate = last_wall.and_then(|w1| {
        let &(s0, w0) = rows.iter().find(|r| r.1.is_some_and(|w| w >= w1 - RATE_WINDOW_S))?;
        let dt = w1 - w0?;
        (dt > 0.0 && steps > s0).then(|| (steps - s0) as f64 / dt)
    });
    Some((steps, rate))
}

#[derive(Clone, Debug)]
pub struct Job {
    pub env: EnvId,
    pub algo: Algo,
    pub seed: u64,
}

impl Grid {
    pub fn run_dir(&self, j: &Job) -> PathBuf {
        self.runs_dir
            .join(j.env.to_string())
            .join(j.algo.to_string())
            .join(format!("seed{}", j.seed))
    }

    pub fn config(&self, j: &Job) -> Result<RunConfig> {
        let mut set = self.overrides.clone();
        if let Some(steps) = self.steps {
            set.push(format!("train.total_steps={}", steps(j.env)));
        }
        RunConfig::load(&self.config_dir, j.env, j.algo, j.seed, &set)
    }

    /// MP-DQN on an env with more than [`MPDQN_MAX_K`] discrete actions, unless `every_cell`.
    pub fn left_out(&self, env: EnvId, algo: Algo) -> bool {
        !self.every_cell && algo == Algo::Mpdqn && env.discrete_actions() > MPDQN_MAX_K
    }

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

    /// Where every job of the grid stands, without touching any run.
    pub fn status(&self) -> Result<Vec<(Job, Progress)>> {
        let mut out = Vec::new();
        for j in self.jobs() {
            let cfg = self.config(&j)?;
            let total = cfg.train.total_steps;
            let dir = RunDir::new(self.run_dir(&j));
            let progress = match finished(&dir, &cfg) {
                Some((f, differs)) => Progress::Finished {
                    score: f.score,
                    differs,
                },
                None => {
                    let running = RunLock::holder(&dir.dir);
                    match last_eval(&dir.dir.join("eval.csv")) {
                        Some((steps, steps_per_s)) => Progress::Started {
                            steps,
                            total,
                            running,
                            steps_per_s,
                        },
                        None if running.is_some() || dir.checkpoint_path().exists() => Progress::Started {
                            steps: 0,
                            total,
                            running,
                            steps_per_s: None,
                        },
                        None => Progress::NotStarted { total },
                    }
                }
            };
            out.push((j, progress));
        }
        Ok(out)
    }

    /// Run every unfinished job; `log` receives one line per start / finish / failure.
    /// Returns the number of runs that failed.
    pub fn run(&self, log: &(dyn Fn(&str) + Sync)) -> Result<usize> {
        let mut todo = Vec::new();
        for j in self.jobs() {
            let cfg = self.config(&j)?;
            let dir = RunDir::new(self.run_dir(&j));
            match finished(&dir, &cfg) {
                Some((f, differs)) => {
                    // A finished run is never overwritten; say when the configs have moved on.
                    let note =
                        another_config(&differs).map_or_else(String::new, |n| format!(", {n}: move it away to rerun"));
                    log(&format!(
                        "skip {} {} seed {} (finished: {:.4}{note})",
                        j.env, j.algo, j.seed, f.score
                    ))
                }
                None => todo.push((j, cfg)),
            }
        }
        // Longest runs first, so the pool drains evenly.
        todo.sort_by_key(|(_, c)| std::cmp::Reverse(c.train.total_steps));
        let queue = Mutex::new(std::collections::VecDeque::from(todo));
        let failures = Mutex::new(0usize);
        std::thread::scope(|scope| {
            for _ in 0..self.jobs.max(1) {
                scope.spawn(|| {
                    loop {
                        let Some((j, cfg)) = queue.lock().unwrap().pop_front() else {
                            break;
                        };
                        let dir = RunDir::new(self.run_dir(&j));
                        let resumed = dir.checkpoint_path().exists();
                        log(&format!(
                            "{} {} {} seed {} ({} steps)",
                            if resumed { "resume" } else { "start" },
                            j.env,
                            j.algo,
                            j.seed,
                            cfg.train.total_steps
                        ));
                        let mut progress = Progressing {
                            label: format!("{} {} seed {}", j.env, j.algo, j.seed),
                            every: self.progress_every,
                            last: std::time::Instant::now(),
                            log,
                        };
                        match dir.train(cfg, &mut progress) {
                            Ok(f) => log(&format!(
                                "done {} {} seed {}: {} {:.4} in {:.0} s",
                                j.env, j.algo, j.seed, f.metric, f.score, f.wall_s
                            )),
                            // The other process finishes it; not a failure of this grid.
                            Err(e @ Error::Busy { .. }) => {
                                log(&format!("skip {} {} seed {}: {e}", j.env, j.algo, j.seed))
                            }
                            Err(e) => {
                                *failures.lock().unwrap() += 1;
                                log(&format!("FAILED {} {} seed {}: {e}", j.env, j.algo, j.seed));
                            }
                        }
                    }
                });
            }
        });
        Ok(failures.into_inner().unwrap())
    }

    /// The env's budget in the table: the longest of its algorithms' (a profile may shorten
    /// some, as the release's 2e5-step Goal runs of PDQN and HPPO).
    fn budget(&self, env: EnvId) -> Result<u64> {
        let mut most = 0;
        for &algo in &self.algos {
            most = most.max(self.config(&Job { env, algo, seed: 0 })?.train.total_steps);
        }
        Ok(most)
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

    /// Write table2.md and the curves from whatever runs exist.
    pub fn summarise(&self) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.results_dir).map_err(|e| results_io(&self.results_dir, e))?;
        let mut md = String::new();
        writeln!(md, "# Table 2 reproduced\n").unwrap();
        writeln!(
            md,
            "Written by `hyar reproduce` from the runs under `{}`. Each cell: mean +- std over seeds of the \
             end-of-training score (mean of the last evaluations of each run, see a run's `final.json`), \
             the number of finished seeds in brackets; the paper's value (5 runs) under it. Metric: mean \
             evaluation return on Platform, success rate elsewhere.\n",
            self.runs_dir.display()
        )
        .unwrap();
        let mut header = String::from("| env | steps |");
        let mut rule = String::from("|---|---|");
        for a in &self.algos {
            write!(header, " {a} |").unwrap();
            rule.push_str("---|");
        }
        writeln!(md, "{header}\n{rule}").unwrap();
        let mut details = String::new();
        for &env in &self.envs {
            let steps = self.budget(env)?;
            let mut row = format!("| {env} | {steps} |");
            for &algo in &self.algos {
                let mut finals: Vec<FinalScore> = Vec::new();
                let mut partial = Vec::new();
                let mut stale = false;
                // The algorithm's own budget: a profile may give it another one than the
                // env's (the release's 2e5-step Goal runs of PDQN and HPPO).
                let budget = self.config(&Job { env, algo, seed: 0 })?.train.total_steps;
                for &seed in &self.seeds {
                    let j = Job { env, algo, seed };
                    let dir = RunDir::new(self.run_dir(&j));
                    match finished(&dir, &self.config(&j)?) {
                        Some((f, differs)) => {
                            let note = another_config(&differs).map_or_else(String::new, |n| format!(", {n}"));
                            stale |= !differs.is_empty();
                            writeln!(
                                details,
                                "- {env} {algo} seed {}: {:.4} ({} steps, {} episodes, {:.0} s{note})",
                                f.seed, f.score, f.total_steps, f.episodes, f.wall_s
                            )
                            .unwrap();
                            finals.push(f);
                        }
                        None => {
                            if let Some(last) = read_curve(&self.run_dir(&j)).last() {
                                partial.push(format!("seed {seed} at {} steps: {:.3}", last.0, last.1));
                            }
                        }
                    }
                }
                let ours = if finals.is_empty() {
                    "-".to_string()
                } else {
                    let v: Vec<f64> = finals.iter().map(|f| f.score).collect();
                    let (m, s) = mean_std(&v);
                    let at = if budget != steps {
                        format!(" at {budget} steps")
                    } else {
                        String::new()
                    };
                    let mark = if stale { " (another config, see Runs)" } else { "" };
                    format!("{m:.3} +- {s:.3} ({}){at}{mark}", v.len())
                };
                let theirs = paper::reference(env, &algo.to_string()).unwrap_or_else(|| "paper -".into());
                write!(row, " {ours}<br>{theirs} |").unwrap();
                for p in partial {
                    writeln!(details, "- {env} {algo} unfinished, {p}").unwrap();
                }
            }
            writeln!(md, "{row}").unwrap();
        }
        writeln!(md, "\n## Runs\n\n{details}").unwrap();
        let path = self.results_dir.join("table2.md");
        std::fs::write(&path, md).map_err(|e| results_io(&path, e))?;
        self.plot_curves()?;
        Ok(path)
    }

    /// One panel per env, one line per algorithm: the evaluation score against env steps,
    /// each run smoothed by a trailing mean, then the mean over seeds with a +-1 std band (like
    /// the paper's Figure 6). Beside the overview, `curves/<env>.{png,svg}` shows each env larger
    /// in two panels, Table 2's two halves (TD3-based columns on the right), since ten bands in
    /// one panel hide each other.
    fn plot_curves(&self) -> Result<()> {
        let mut panels = Vec::new();
        for &env in &self.envs {
            let mut lines = Vec::new();
            for &algo in &self.algos {
                // Each run's curve is the trailing mean of its last `final_evals` evaluations,
                // so a curve ends at the run's table score.
                let curves: Vec<Vec<(u64, f64)>> = self
                    .seeds
                    .iter()
                    .map(|&seed| {
                        let dir = self.run_dir(&Job { env, algo, seed });
                        let window = std::fs::read_to_string(dir.join("config.toml"))
                            .ok()
                            .and_then(|t| RunConfig::from_toml(&t).ok())
                            .map_or(TrainSettings::default().final_evals, |c| c.train.final_evals);
                        trailing_mean(&read_curve(&dir), window)
                    })
                    .filter(|c| !c.is_empty())
                    .collect();
                if let Some(band) = band(&curves) {
                    lines.push((algo, band));
                }
            }
            // The env's budget sets the x range, so a panel without runs yet still shows it.
            let steps = self.budget(env)?;
            panels.push(Panel {
                title: env.to_string(),
                env,
                budget: steps as f64,
                lines,
            });
        }
        font();
        let write = |name: &Path, size: (u32, u32), panels: &[Panel]| -> Result<()> {
            let (svg, png) = (name.with_extension("svg"), name.with_extension("png"));
            draw(SVGBackend::new(&svg, size).into_drawing_area(), panels)?;
            draw(BitMapBackend::new(&png, size).into_drawing_area(), panels)
        };
        // results/curves.{svg,png}, and beside them the directory results/curves/.
        let curves = self.results_dir.join("curves");
        write(&curves, (1400, 736), &panels)?;
        std::fs::create_dir_all(&curves).map_err(|e| results_io(&curves, e))?;
        for p in &panels {
            let half = |td3: bool, name: &str| Panel {
                title: format!("{}, {name}", p.title),
                lines: p
                    .lines
                    .iter()
                    .filter(|(a, _)| a.is_td3_based() == td3)
                    .cloned()
                    .collect(),
                ..*p
            };
            let halves = [half(false, "DDPG-based and others"), half(true, "TD3-based")];
            write(&curves.join(p.env.to_string()), (1200, 520), &halves)?;
        }
        Ok(())
    }
}

/// A failure to write the table or the curves, as a typed error naming the path.
fn results_io(path: &Path, e: std::io::Error) -> Error {
    Error::config("results", format!("{}: {e}", path.display()))
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// (total_steps, score) rows of a run's eval.csv.
pub fn read_curve(dir: &Path) -> Vec<(u64, f64)> {
    let Ok(text) = std::fs::read_to_string(dir.join("eval.csv")) else {
        return Vec::new();
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let mut it = l.split(',');
            let steps = it.next()?.parse().ok()?;
            let _episode = it.next()?;
            let score = it.next()?.parse().ok()?;
            Some((steps, score))
        })
        .collect()
}

/// Point i becomes the mean of points i+1-w ..= i (fewer at the start): with w = the run's
/// `final_evals`, the last point is the run's table score.
pub fn trailing_mean(curve: &[(u64, f64)], w: usize) -> Vec<(u64, f64)> {
    (0..curve.len())
        .map(|i| {
            let win = &curve[(i + 1).saturating_sub(w.max(1))..=i];
            (curve[i].0, win.iter().map(|p| p.1).sum::<f64>() / win.len() as f64)
        })
        .collect()
}

/// Mean and std over seeds at the evaluation points all seeds reached.
fn band(curves: &[Vec<(u64, f64)>]) -> Option<Band> {
    let n = curves.iter().map(Vec::len).min()?;
    if n == 0 {
        return None;
    }
    Some(
        (0..n)
            .map(|i| {
                let v: Vec<f64> = curves.iter().map(|c| c[i].1).collect();
                let (m, s) = mean_std(&v);
                (curves[0][i].0 as f64, m, s)
            })
            .collect(),
    )
}

fn font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans (Bitstream Vera licence, data/fonts/LICENSE-DejaVu.txt): text rendering
        // must not depend on the machine's fonts.
        let bytes: &'static [u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the bundled font parses"));
    });
}

/// (steps, mean, std) points of a curve over seeds.
type Band = Vec<(f64, f64, f64)>;

/// One chart: an env, its step budget and the (steps, mean, std) points of each algorithm.
struct Panel {
    title: String,
    env: EnvId,
    budget: f64,
    lines: Vec<(Algo, Band)>,
}

/// Height in pixels of the legend strip under the panels.
const LEGEND_H: u32 = 36;

/// One colour per algorithm in every panel (a ten-colour qualitative palette in Table 2's
/// column order), so a line's colour names the same algorithm everywhere.
fn color(algo: Algo) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(255, 127, 14),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
    ];
    PALETTE[table2_column(algo) % PALETTE.len()]
}

/// The algorithm's column in Table 2.
fn table2_column(algo: Algo) -> usize {
    Algo::TABLE2
        .iter()
        .position(|&t| t == algo)
        .unwrap_or(Algo::TABLE2.len())
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, plotters::coord::Shift>, panels: &[Panel]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: &dyn std::fmt::Display| Error::config("curves", e.to_string());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    // One legend strip under the panels: a colour names the same algorithm in every panel, and
    // a legend inside a panel would hide its curves.
    let (w, h) = root.dim_in_pixel();
    let (grid, strip) = root.split_vertically(h.saturating_sub(LEGEND_H));
    let cols = 4.min(panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    let areas = grid.split_evenly((rows, cols));
    for (
        Panel {
            title,
            env,
            budget,
            lines,
        },
        area,
    ) in panels.iter().zip(areas)
    {
        let x_max = lines
            .iter()
            .flat_map(|l| l.1.iter().map(|p| p.0))
            .fold(budget.max(1.0), f64::max);
        // Both metrics (Platform's return, the others' success rate) lie in [0, 1].
        let (y_lo, y_hi) = (0.0, 1.0);
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 18))
            .margin(8)
            // Room for the last x label, which is centred on the panel's right edge.
            .margin_right(20)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(0.0..x_max, y_lo..y_hi)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_labels(4)
            .y_labels(5)
            .x_desc("env steps")
            .y_desc(if *env == EnvId::Platform {
                "eval return, trailing mean"
            } else {
                "eval success rate, trailing mean"
            })
            .x_label_formatter(&|v| format!("{:.0}k", v / 1000.0))
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(|e| err(&e))?;
        for (algo, pts) in lines {
            let c = color(*algo);
            let upper: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, (p.1 + p.2).min(y_hi))).collect();
            let lower: Vec<(f64, f64)> = pts.iter().rev().map(|p| (p.0, (p.1 - p.2).max(y_lo))).collect();
            let poly: Vec<(f64, f64)> = upper.into_iter().chain(lower).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))
                .map_err(|e| err(&e))?;
            // One pixel wide: plotters joins wider polylines with miters, which shoot far out of
            // the panel at the sharp turns of a noisy evaluation curve.
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), c.stroke_width(1)))
                .map_err(|e| err(&e))?;
        }
    }
    // Every algorithm with a curve in some panel, in Table 2's column order.
    let mut shown: Vec<Algo> = panels.iter().flat_map(|p| p.lines.iter().map(|l| l.0)).collect();
    shown.sort_by_key(|&a| table2_column(a));
    shown.dedup();
    if !shown.is_empty() {
        let slot = (w as i32 / (shown.len() as i32 + 1)).min(130);
        let x0 = (w as i32 - slot * shown.len() as i32) / 2;
        let y = LEGEND_H as i32 / 2;
        for (i, algo) in shown.into_iter().enumerate() {
            let (x, c) = (x0 + slot * i as i32, color(algo));
            strip
                .draw(&PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)))
                .map_err(|e| err(&e))?;
            strip
                .draw(&Text::new(
                    algo.to_string(),
                    (x + 30, y - 7),
                    ("sans-serif", 14).into_font().color(&BLACK),
                ))
                .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{last_eval, trailing_mean};

    #[test]
    fn the_speed_of_a_run_is_measured_over_its_last_ten_minutes() {
        let path = std::env::temp_dir().join(format!("hyar-last-eval-{}.csv", std::process::id()));
        // 100 steps/s for the first 1000 s, 50 steps/s from then on.
        let mut csv = String::from("total_steps,episode,score,wall_s\n");
        for i in 0..=20u64 {
            let (steps, wall) = if i <= 10 {
                (10_000 * i, 100 * i)
            } else {
                (100_000 + 5000 * (i - 10), 100 * i)
            };
            csv.push_str(&format!("{steps},{i},0.5,{wall}.0\n"));
        }
        std::fs::write(&path, &csv).unwrap();
        assert_eq!(last_eval(&path), Some((150_000, Some(50.0))));
        // Without a wall_s column (or with one row) the speed is unknown, the steps are not.
        std::fs::write(&path, "total_steps,episode,score\n100,3,0.1\n200,6,0.2\n").unwrap();
        assert_eq!(last_eval(&path), Some((200, None)));
        std::fs::write(&path, "total_steps,episode,score,wall_s\n100,3,0.1,5.0\n").unwrap();
        assert_eq!(last_eval(&path), Some((100, None)));
        std::fs::write(&path, "total_steps,episode,score,wall_s\n").unwrap();
        assert_eq!(last_eval(&path), None);
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn trailing_mean_ends_at_the_mean_of_the_last_window() {
        let c: Vec<(u64, f64)> = (0..6).map(|i| (100 * i, i as f64)).collect();
        let m = trailing_mean(&c, 3);
        let want = [0.0, 0.5, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(m.iter().map(|p| p.1).collect::<Vec<_>>(), want);
        assert_eq!(m.iter().map(|p| p.0).collect::<Vec<_>>(), [0, 100, 200, 300, 400, 500]);
        assert_eq!(trailing_mean(&c, 1), c);
        assert!(trailing_mean(&[], 10).is_empty());
    }
}
