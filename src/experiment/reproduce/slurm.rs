//! The grid as Slurm jobs (`reproduce --emit slurm`): a job array with one task per unfinished
//! run, each a `hyar train` into the shared runs directory (so a resubmission resumes from the
//! checkpoints and a finished run is never trained again), and a summary job that writes the
//! table and figures once the array has ended (`--dependency=afterany`).

use super::status::{finished, holds_another};
use super::table::results_io;
use super::{Grid, Job};
use crate::error::{Error, Result};
use crate::experiment::files;
use crate::experiment::run_dir::RunDir;
use std::path::{Path, PathBuf};

/// The `#SBATCH` settings of the emitted jobs.
#[derive(Clone, Debug, Default)]
pub struct SlurmOptions {
    /// `--partition` (none: the cluster's default).
    pub partition: Option<String>,
    /// `--time` of each array task and of the summary job (e.g. `12:00:00`).
    pub time: String,
    /// `--cpus-per-task` of each array task; above 1, each task's `hyar train` gets
    /// `--threads` of that many.
    pub cpus_per_task: usize,
    /// `--mem` of each array task (none: the cluster's default).
    pub mem: Option<String>,
    /// At most this many array tasks at once (`--array=1-N%M`; none: no limit).
    pub max_running: Option<usize>,
    /// Further `#SBATCH` lines for both jobs, e.g. `--account=proj`.
    pub extra: Vec<String>,
}

/// What [`Grid::emit_slurm`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct SlurmScripts {
    /// The folder of the scripts (`<runs>/slurm`, or the folder name given).
    pub dir: PathBuf,
    /// `submit.sh`: submits the array, then the summary after it.
    pub submit: PathBuf,
    /// The array's tasks in order, each named as the log names a job ([`Grid::label`]).
    pub tasks: Vec<String>,
    /// Jobs left out, named the same way: finished ones, and folders holding another run (with
    /// why).
    pub left_out: Vec<(String, String)>,
}

/// `s` as one word of a POSIX shell: itself if it needs no quoting, else single-quoted.
pub fn shell_word(s: &str) -> String {
    let plain = !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A command line of shell words.
fn command(words: &[String]) -> String {
    words.iter().map(|w| shell_word(w)).collect::<Vec<_>>().join(" ")
}

/// `p` made absolute against the current directory (a job may start elsewhere).
pub fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::config("--emit", format!("{}: {e}", p.display())))
}

impl Grid {
    /// The `hyar train` arguments that train job `j` exactly as [`Grid::run`] would: its env,
    /// algorithm and seed, its folder, the grid's budget, overrides and config folder.
    pub fn train_args(&self, j: &Job) -> Result<Vec<String>> {
        let mut a: Vec<String> = vec![
            "train".into(),
            "--env".into(),
            j.env.to_string(),
            "--algo".into(),
            j.algo.to_string(),
            "--seed".into(),
            j.seed.to_string(),
            "--out".into(),
            absolute(&self.run_dir(j))?.display().to_string(),
        ];
        if let Some(steps) = self.steps {
            a.extend(["--steps".into(), steps(j.env).to_string()]);
        }
        for o in &self.overrides {
            a.extend(["--set".into(), o.clone()]);
        }
        if let Some(dir) = &self.config_dir {
            a.extend(["--config-dir".into(), absolute(dir)?.display().to_string()]);
        }
        Ok(a)
    }

    /// Writes `<runs>/<folder>/{grid.sbatch, summary.sbatch, submit.sh}` (`<runs>` the first
    /// grid's): one array of the unfinished runs of every grid (Table 8's rows; finished ones and
    /// folders that hold another run are left out and returned with why) calling `hyar` at
    /// `bin`, and the summary job running `hyar <summary_args>`. Writes nothing and returns no
    /// tasks when every run is finished or refused.
    pub fn emit_slurm(
        grids: &[Grid],
        folder: &str,
        bin: &Path,
        summary_args: &[String],
        opts: &SlurmOptions,
    ) -> Result<SlurmScripts> {
        let (mut tasks, mut left_out) = (Vec::new(), Vec::new());
        for g in grids {
            for j in g.jobs() {
                let cfg = g.config(&j)?;
                let dir = RunDir::new(g.run_dir(&j));
                if let Some((f, _)) = finished(&dir, &cfg)? {
                    left_out.push((g.label(&j), format!("finished, {:.4}", f.score)));
                } else if let Some(differs) = holds_another(&dir, &cfg) {
                    left_out.push((g.label(&j), super::another_run(&dir.dir, &differs)));
                } else {
                    tasks.push((g, j));
                }
            }
        }
        let Some(first) = grids.first() else {
            return Err(Error::config("--emit", "no grid to emit"));
        };
        let slurm = absolute(&first.runs_dir)?.join(folder);
        let out = SlurmScripts {
            submit: slurm.join("submit.sh"),
            dir: slurm.clone(),
            tasks: tasks.iter().map(|(g, j)| g.label(j)).collect(),
            left_out,
        };
        if out.tasks.is_empty() {
            return Ok(out);
        }
        let logs = slurm.join("logs");
        std::fs::create_dir_all(&logs).map_err(|e| results_io(&logs, e))?;
        let bin = absolute(bin)?.display().to_string();
        let header = |name: &str, time: &str| {
            let mut h = format!("#!/bin/bash\n#SBATCH --job-name={name}\n#SBATCH --time={time}\n");
            if let Some(p) = &opts.partition {
                h.push_str(&format!("#SBATCH --partition={p}\n"));
            }
            for e in &opts.extra {
                h.push_str(&format!("#SBATCH {e}\n"));
            }
            h
        };

        let mut array = header("hyar-grid", &opts.time);
        let limit = opts.max_running.map_or(String::new(), |m| format!("%{m}"));
        array.push_str(&format!(
            "#SBATCH --array=1-{}{limit}\n#SBATCH --cpus-per-task={}\n",
            out.tasks.len(),
            opts.cpus_per_task
        ));
        if let Some(m) = &opts.mem {
            array.push_str(&format!("#SBATCH --mem={m}\n"));
        }
        array.push_str(&format!(
            "#SBATCH --output={}\n\
             # Written by `hyar reproduce --emit slurm`: one task per run that was unfinished then.\n\
             # Each trains into the shared runs folder and resumes from its checkpoint when submitted\n\
             # again; a run another task or machine trains now is refused by its lock.\n\
             set -eu\n\
             case \"$SLURM_ARRAY_TASK_ID\" in\n",
            logs.join("%x-%A_%a.out").display()
        ));
        for (i, (g, j)) in tasks.iter().enumerate() {
            let mut words = vec![bin.clone()];
            words.extend(g.train_args(j)?);
            // A task given several CPUs trains on all of them (the same numbers as on one).
            if opts.cpus_per_task > 1 {
                words.extend(["--threads".to_string(), opts.cpus_per_task.to_string()]);
            }
            array.push_str(&format!("  {}) exec {} ;;\n", i + 1, command(&words)));
        }
        array.push_str("  *) echo \"no task $SLURM_ARRAY_TASK_ID in this array\" >&2; exit 2 ;;\nesac\n");

        let mut summary = header("hyar-summary", &opts.time);
        summary.push_str(&format!(
            "#SBATCH --cpus-per-task=1\n#SBATCH --output={}\n\
             # Written by `hyar reproduce --emit slurm`: the table and figures from every finished run.\n\
             set -eu\n",
            logs.join("%x-%j.out").display()
        ));
        let mut words = vec![bin];
        words.extend(summary_args.iter().cloned());
        summary.push_str(&format!("exec {}\n", command(&words)));

        let (grid_path, summary_path) = (slurm.join("grid.sbatch"), slurm.join("summary.sbatch"));
        let submit = format!(
            "#!/bin/bash\n\
             # Submits the grid's array, then its summary once the array has ended (afterany: a\n\
             # failed task does not hold the table back). Written by `hyar reproduce --emit slurm`.\n\
             set -eu\n\
             array=$(sbatch --parsable {})\n\
             array=${{array%%;*}}\n\
             summary=$(sbatch --parsable --dependency=afterany:\"$array\" {})\n\
             echo \"submitted array $array ({} runs) and summary ${{summary%%;*}}\"\n",
            shell_word(&grid_path.display().to_string()),
            shell_word(&summary_path.display().to_string()),
            out.tasks.len()
        );
        for (path, text) in [(&grid_path, &array), (&summary_path, &summary), (&out.submit, &submit)] {
            files::write_atomic(path, text.as_bytes()).map_err(|e| results_io(path, e))?;
            executable(path)?;
        }
        Ok(out)
    }
}

/// Marks a written script executable (rwxr-xr-x).
fn executable(path: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).map_err(|e| results_io(path, e))?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::shell_word;

    #[test]
    fn shell_words_survive_the_shell() {
        assert_eq!(shell_word("hard-move-4"), "hard-move-4");
        assert_eq!(shell_word("train.total_steps=300"), "train.total_steps=300");
        assert_eq!(shell_word("/a b/c"), "'/a b/c'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
        assert_eq!(shell_word(""), "''");
        assert_eq!(shell_word("$HOME"), "'$HOME'");
        // What a shell makes of the quoted words is the words again.
        let words = ["a b", "it's", "$x", "plain", "", "`cmd`", "tab\there"];
        let line: Vec<String> = words.iter().map(|w| shell_word(w)).collect();
        let out = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!("for w in {}; do printf '%s\\n' \"$w\"; done", line.join(" ")))
            .output()
            .unwrap();
        let got: Vec<String> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        assert_eq!(got, words);
    }
}
