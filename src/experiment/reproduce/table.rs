//! `results/table2.md`: Table 2's cells from the finished runs, beside the paper's values.

use super::status::{another_config, finished};
use super::{Grid, Job};
use crate::envs::EnvId;
use crate::error::{Error, Result};
use crate::experiment::paper;
use crate::experiment::run_dir::{FinalScore, RunDir};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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

#[cfg(test)]
mod tests {
    use super::trailing_mean;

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
