//! `results/table2.md`: Table 2's cells from the finished runs, beside the paper's values.

use super::status::{another_config, finished};
use super::{Grid, Job};
use crate::envs::EnvId;
use crate::error::{Error, Result};
use crate::experiment::config::Algo;
use crate::experiment::files;
use crate::experiment::paper;
use crate::experiment::run::warmup_steps;
use crate::experiment::run_dir::RunDir;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The finished runs of one (env, algorithm) cell of the table.
pub(super) struct Cell {
    pub env: EnvId,
    pub algo: Algo,
    /// Each finished run's seed, end-of-training score (its `final.json`) and the mean of its
    /// evaluations over the last [`TAIL`] of its training.
    pub runs: Vec<(u64, f64, f64)>,
}

impl Cell {
    /// Mean +- std over seeds of the end-of-training scores.
    pub fn score(&self) -> Option<(f64, f64)> {
        (!self.runs.is_empty()).then(|| mean_std(&self.runs.iter().map(|r| r.1).collect::<Vec<_>>()))
    }
}

/// A cell's finished runs: (seed, end-of-training score, mean of the last [`TAIL`] of training).
pub(super) type SeedScores = Vec<(u64, f64, f64)>;

/// What a table says after a score when some of its runs ran under another config.
pub(super) const STALE: &str = " (another config, see Runs)";

/// The second end-of-training window the table reports: the last tenth of the env steps.
pub const TAIL: f64 = 0.1;

/// The mean score of a curve's evaluations in the last [`TAIL`] of `total` env steps.
pub fn tail_mean(curve: &[(u64, f64)], total: u64) -> Option<f64> {
    let from = total as f64 * (1.0 - TAIL);
    let v: Vec<f64> = curve.iter().filter(|p| p.0 as f64 > from).map(|p| p.1).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

impl Grid {
    /// The env's budget in the table: the longest of its algorithms' (a profile may shorten
    /// some, as the release's 2e5-step Goal runs of PDQN and HPPO).
    pub(super) fn budget(&self, env: EnvId) -> Result<u64> {
        let mut most = 0;
        for &algo in &self.algos {
            most = most.max(self.config(&Job { env, algo, seed: 0 })?.train.total_steps);
        }
        Ok(most)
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
        let mut cells = Vec::new();
        for &env in &self.envs {
            let steps = self.budget(env)?;
            let mut row = format!("| {env} | {steps} |");
            for &algo in &self.algos {
                let (text, cell) = self.cell(env, algo, steps, &mut details)?;
                write!(row, " {text} |").unwrap();
                cells.push(cell);
            }
            writeln!(md, "{row}").unwrap();
        }
        windows(&mut md, &cells);
        self.warmup_cost(&mut md, &cells)?;
        writeln!(md, "\n## Runs\n\n{details}").unwrap();
        let path = self.results_dir.join("table2.md");
        files::write_atomic(&path, md.as_bytes()).map_err(|e| results_io(&path, e))?;
        self.plot_curves()?;
        self.plot_scaling(&cells)?;
        Ok(path)
    }

    /// One cell of the table: its text (ours over the paper's), the finished runs' scores, and
    /// a line per run (finished or not) appended to `details`.
    fn cell(&self, env: EnvId, algo: Algo, steps: u64, details: &mut String) -> Result<(String, Cell)> {
        // The algorithm's own budget: a profile may give it another one than the
        // env's (the release's 2e5-step Goal runs of PDQN and HPPO).
        let budget = self.config(&Job { env, algo, seed: 0 })?.train.total_steps;
        let (runs, stale) = self.finished_runs(env, algo, details)?;
        let ours = if runs.is_empty() {
            "-".to_string()
        } else {
            let v: Vec<f64> = runs.iter().map(|r| r.1).collect();
            let (m, s) = mean_std(&v);
            let at = if budget != steps {
                format!(" at {budget} steps")
            } else {
                String::new()
            };
            let mark = if stale { STALE } else { "" };
            format!("{m:.3} +- {s:.3} ({}){at}{mark}", v.len())
        };
        let theirs = paper::reference(env, algo).unwrap_or_else(|| "paper -".into());
        Ok((format!("{ours}<br>{theirs}"), Cell { env, algo, runs }))
    }

    /// This grid's finished runs of `algo` on `env` as (seed, score, mean of the last 10 % of
    /// training), and whether any of them ran under another config than the grid's (its line in
    /// `details` says which keys differ); a line per run (finished or not) is appended to `details`.
    pub(super) fn finished_runs(&self, env: EnvId, algo: Algo, details: &mut String) -> Result<(SeedScores, bool)> {
        let mut out = Vec::new();
        let mut stale = false;
        for &seed in &self.seeds {
            let j = Job { env, algo, seed };
            let dir = RunDir::new(self.run_dir(&j));
            let label = self.label(&j);
            match finished(&dir, &self.config(&j)?)? {
                Some((f, differs)) => {
                    let note = another_config(&differs).map_or_else(String::new, |n| format!(", {n}"));
                    stale |= !differs.is_empty();
                    writeln!(
                        details,
                        "- {label}: {:.4} ({} steps, {} episodes, {:.0} s{note})",
                        f.score, f.total_steps, f.episodes, f.wall_s
                    )
                    .unwrap();
                    let tail = tail_mean(&read_curve(&dir.dir)?, f.total_steps).unwrap_or(f64::NAN);
                    out.push((seed, f.score, tail));
                }
                None => {
                    if let Some(last) = read_curve(&dir.dir)?.last() {
                        writeln!(details, "- {label} unfinished, at {} steps: {:.3}", last.0, last.1).unwrap();
                    }
                }
            }
        }
        Ok((out, stale))
    }

    /// HyAR's random warm-up episodes are not in the step budget (nor on the curves' x axis);
    /// the baselines have none. Their env steps per env, replayed for the seeds of the
    /// finished HyAR runs, beside the budget.
    fn warmup_cost(&self, md: &mut String, cells: &[Cell]) -> Result<()> {
        let mut rows = String::new();
        // A custom env's warm-up could only be replayed on the env itself, which the summary
        // does not have.
        for &env in self.envs.iter().filter(|e| e.is_builtin()) {
            // HyAR-TD3's and HyAR-DDPG's warm-ups of a seed are the same episodes.
            let mut seeds = Vec::new();
            let mut steps = Vec::new();
            let mut cfg = None;
            for c in cells.iter().filter(|c| c.env == env && c.algo.is_hyar()) {
                for &(seed, _, _) in &c.runs {
                    if seeds.contains(&seed) {
                        continue;
                    }
                    let run_cfg = self.config(&Job {
                        env,
                        algo: c.algo,
                        seed,
                    })?;
                    steps.push(warmup_steps(&run_cfg)? as f64);
                    seeds.push(seed);
                    cfg = Some(run_cfg);
                }
            }
            let Some(cfg) = cfg else {
                continue;
            };
            let (m, s) = mean_std(&steps);
            let budget = cfg.train.total_steps as f64;
            writeln!(
                rows,
                "| {env} | {} | {m:.0} +- {s:.0} | {:.1} % | {} |",
                cfg.hyar.warmup_episodes,
                100.0 * m / budget,
                seeds.len()
            )
            .unwrap();
        }
        if !rows.is_empty() {
            write!(
                md,
                "\n## HyAR's warm-up\n\nHyAR-TD3 and HyAR-DDPG first play random-policy episodes (uniform k, \
                 every parameter U(-1, 1)) to pre-train the representation, as the official code does. Those \
                 env steps are not counted in the budget nor on the curves' x axis; the baselines have no \
                 warm-up. Env steps replayed for the seeds of the finished HyAR runs (mean +- std over seeds), \
                 and their share of the RL budget.\n\n\
                 | env | warm-up episodes | warm-up env steps | of the budget | seeds |\n|---|---|---|---|---|\n{rows}"
            )
            .unwrap();
        }
        Ok(())
    }
}

/// Beside each cell's end-of-training score (the last `final_evals` evaluations, as the CODE's
/// logs allow), the mean over the last [`TAIL`] of training, which a late dip or peak moves less.
fn windows(md: &mut String, cells: &[Cell]) {
    let mut rows = String::new();
    for c in cells.iter().filter(|c| !c.runs.is_empty()) {
        let tails: Vec<f64> = c.runs.iter().map(|r| r.2).collect();
        let (m, s) = c.score().expect("finished runs");
        let (tm, ts) = mean_std(&tails);
        let theirs = paper::reference(c.env, c.algo).unwrap_or_else(|| "-".into());
        writeln!(
            rows,
            "| {} | {} | {} | {m:.3} +- {s:.3} | {tm:.3} +- {ts:.3} | {theirs} |",
            c.env,
            c.algo,
            c.runs.len()
        )
        .unwrap();
    }
    if !rows.is_empty() {
        write!(
            md,
            "\n## Two end-of-training windows\n\nThe table's score is each run's mean over its last \
             evaluations (`final.json`); beside it, the mean over every evaluation in the last {:.0} % of \
             the run's env steps. Mean +- std over seeds.\n\n\
             | env | algorithm | seeds | last evaluations | last {:.0} % of training | paper |\n\
             |---|---|---|---|---|---|\n{rows}",
            100.0 * TAIL,
            100.0 * TAIL
        )
        .unwrap();
    }
}

/// A failure to write the table or the curves, as a typed error naming the path.
pub(super) fn results_io(path: &Path, e: std::io::Error) -> Error {
    Error::config("results", format!("{}: {e}", path.display()))
}

pub(super) fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// A run's evaluation curve, (env steps, score) from its eval.csv (none if there is no file
/// yet). A row that does not parse is an error naming the file and line, except an unfinished
/// last line (no newline yet: a run writing it right now).
pub fn read_curve(dir: &Path) -> Result<Vec<(u64, f64)>> {
    let path = dir.join("eval.csv");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(results_io(&path, e)),
    };
    let complete = text.rfind('\n').map_or("", |i| &text[..i]);
    complete
        .lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let mut it = l.split(',');
            let steps = it.next().and_then(|v| v.parse().ok());
            let score = it.nth(1).and_then(|v| v.parse().ok());
            steps.zip(score).ok_or_else(|| {
                Error::config(
                    "results",
                    format!("{} line {}: not an evaluation row: {l:?}", path.display(), i + 1),
                )
            })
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

#[cfg(test)]
mod tests {
    use super::{tail_mean, trailing_mean};

    #[test]
    fn the_tail_mean_covers_the_evaluations_after_nine_tenths_of_the_budget() {
        // Evaluations every 100 steps of a 2000-step run: the last tenth is steps 1900 and 2000
        // (1800 is at nine tenths, not after).
        let c: Vec<(u64, f64)> = (1..=20).map(|i| (100 * i, i as f64)).collect();
        assert_eq!(tail_mean(&c, 2000), Some(19.5));
        // A budget that is not a multiple of the cadence: after 1350, the rows 1400 and on.
        assert_eq!(tail_mean(&c[..15], 1500), Some(14.5));
        assert_eq!(tail_mean(&c[..5], 2000), None, "no evaluation in the last tenth");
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
