//! Where each job of the grid stands (`reproduce --status`), and whether a run directory
//! holds the grid's finished run.

use super::{Grid, Job};
use crate::error::Result;
use crate::experiment::config::RunConfig;
use crate::experiment::run_dir::{FinalScore, RunDir};
use crate::experiment::run_lock::RunLock;
use std::path::Path;

/// How far a job of the grid has got ([`Grid::status`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Progress {
    /// It has its final score.
    Finished {
        /// Its final score.
        score: f64,
        /// The keys at which the run's `config.toml` is another run than the grid's config
        /// (empty when it is the grid's run).
        differs: Vec<String>,
    },
    /// It has a checkpoint.
    Started {
        /// Env steps at its last evaluation (0 when it has no evaluation yet).
        steps: u64,
        /// Its budget.
        total: u64,
        /// The pid of the process training it now (0 if not written yet); None when it waits
        /// to be resumed.
        running: Option<u32>,
        /// Its speed over its last ten minutes of training, if known.
        steps_per_s: Option<f64>,
    },
    /// Its directory holds another run (a `hyar train` of other settings into the grid's
    /// folder); `reproduce` refuses it rather than overwrite or resume it.
    Another {
        /// The keys at which that run's config differs from the grid's.
        differs: Vec<String>,
    },
    /// No run directory with a checkpoint or final score yet.
    NotStarted {
        /// Its budget.
        total: u64,
    },
}

/// The keys at which the directory's `config.toml` is another run than `cfg` (see
/// [`RunConfig::differences`]; empty: `cfg`'s run; an unreadable file is named as such), or
/// None when it has none.
fn config_differences(dir: &RunDir, cfg: &RunConfig) -> Option<Vec<String>> {
    let path = dir.dir.join("config.toml");
    let unreadable = || vec![format!("{} (unreadable)", path.display())];
    match std::fs::read_to_string(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(_) => Some(unreadable()),
        Ok(text) => Some(RunConfig::from_toml(&text).map_or_else(|_| unreadable(), |old| old.differences(cfg))),
    }
}

/// The job's finished run, if its final score covers `cfg`'s budget, with the keys at which its
/// `config.toml` makes it another run than `cfg` (a missing or unreadable one is reported as
/// such). Both `run` (which skips it) and `status` ask this.
pub(super) fn finished(dir: &RunDir, cfg: &RunConfig) -> Result<Option<(FinalScore, Vec<String>)>> {
    let Some(f) = dir.read_final()?.filter(|f| f.total_steps >= cfg.train.total_steps) else {
        return Ok(None);
    };
    let differs = config_differences(dir, cfg)
        .unwrap_or_else(|| vec![format!("{} (unreadable)", dir.dir.join("config.toml").display())]);
    Ok(Some((f, differs)))
}

/// For a job that is not finished: the keys at which its directory's `config.toml` is another
/// run than `cfg` (None without one, or when it is `cfg`'s run). Both `run` (which refuses to
/// train there) and `status` ask this.
pub(super) fn holds_another(dir: &RunDir, cfg: &RunConfig) -> Option<Vec<String>> {
    config_differences(dir, cfg).filter(|d| !d.is_empty())
}

/// How `--status` and `reproduce` say that a job's directory holds another run.
pub fn another_run(dir: &Path, differs: &[String]) -> String {
    format!(
        "{} holds another run ({} differs): move it away, or give the grid another --runs",
        dir.display(),
        differs.join(", ")
    )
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

impl Grid {
    /// Where every job of the grid stands, without touching any run.
    pub fn status(&self) -> Result<Vec<(Job, Progress)>> {
        let mut out = Vec::new();
        for j in self.jobs() {
            let cfg = self.config(&j)?;
            let total = cfg.train.total_steps;
            let dir = RunDir::new(self.run_dir(&j));
            let progress = match finished(&dir, &cfg)? {
                Some((f, differs)) => Progress::Finished {
                    score: f.score,
                    differs,
                },
                None => {
                    let running = RunLock::holder(&dir.dir);
                    match (running, holds_another(&dir, &cfg)) {
                        // Another run that is being trained now is reported as training.
                        (None, Some(differs)) => Progress::Another { differs },
                        _ => match last_eval(&dir.dir.join("eval.csv")) {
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
                        },
                    }
                }
            };
            out.push((j, progress));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::last_eval;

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
}
