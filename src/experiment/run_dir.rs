//! A run directory: `config.toml`, `progress.csv` (per episode), `eval.csv` (per evaluation),
//! `final.json`, and `checkpoint.bin` (postcard). A killed run resumes from its last
//! checkpoint and reproduces the uninterrupted curve: rows written after that checkpoint are
//! cut off on resume, and the whole random state is part of the checkpoint. A process trains
//! in a directory only while it holds the directory's [`RunLock`].

use super::config::{Algo, RunConfig};
use super::run::{EpisodeRecord, EvalRecord, Run};
use super::run_lock::{RunLock, io};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

const FORMAT: &str = "hyar-checkpoint-7";

/// Whether this build reads a checkpoint of `format` written for `algo`. Each format after 3
/// changed one family's state: 4 and 5 the PDQN family's (the passthrough's weights, the
/// parameter network's output init), 6 and 7 HyAR's (its loop settings moved to the `[hyar]`
/// section; the representation's one `[repr]` config), so the other algorithms' checkpoints in
/// the older formats still load.
fn readable(format: &str, algo: Algo) -> bool {
    match format {
        FORMAT => true,
        "hyar-checkpoint-6" | "hyar-checkpoint-5" => !algo.is_hyar(),
        "hyar-checkpoint-3" | "hyar-checkpoint-4" => !algo.is_hyar() && !algo.is_pdqn_family(),
        _ => false,
    }
}
const PROGRESS_HEADER: &str = "episode,total_steps,length,return,success,updates,critic_loss,actor_loss,rsc_discrete,rsc_continuous,repr_loss,wall_s\n";
const EVAL_HEADER: &str =
    "total_steps,episode,score,mean_return,success_rate,mean_length,train_return_last100,wall_s\n";

/// The leading fields of a [`Checkpoint`], read first to check the format.
#[derive(Deserialize)]
struct Header {
    format: String,
    config_toml: String,
}

#[derive(Serialize, Deserialize)]
struct Checkpoint {
    format: String,
    config_toml: String,
    progress_bytes: u64,
    eval_bytes: u64,
    wall_s: f64,
    run: Run,
}

/// The end-of-training score (final.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FinalScore {
    /// The env.
    pub env: String,
    /// The algorithm.
    pub algo: String,
    /// The run seed.
    pub seed: u64,
    /// The paper's metric ("mean return" or "success rate").
    pub metric: String,
    /// The table's score: the metric over the last evaluations.
    pub score: f64,
    /// How the score was measured, in words.
    pub how: String,
    /// Evaluations made.
    pub evaluations: usize,
    /// RL env steps taken.
    pub total_steps: u64,
    /// Training episodes played.
    pub episodes: u64,
    /// Wall-clock seconds over every session of the run.
    pub wall_s: f64,
}

/// What a driver reports while a run goes on.
pub trait Observer {
    /// A stage of preparation (warm-up, pre-training) advanced to `done` of `total`.
    fn stage(&mut self, _what: &str, _done: u64, _total: u64) {}
    /// A training episode finished (with the recent env steps per second).
    fn episode(&mut self, _run: &Run, _rec: &EpisodeRecord, _steps_per_s: f64) {}
}

/// An observer that reports nothing.
pub struct Quiet;
impl Observer for Quiet {}

/// A run directory: config.toml, progress.csv, eval.csv, checkpoint.bin, final.json.
pub struct RunDir {
    /// The directory.
    pub dir: PathBuf,
}

fn f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6}")
    } else {
        String::new()
    }
}

impl RunDir {
    /// The run directory at `dir` (nothing is read or written yet).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        RunDir { dir: dir.into() }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Where final.json goes.
    pub fn final_path(&self) -> PathBuf {
        self.path("final.json")
    }

    /// Where the checkpoint goes.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.path("checkpoint.bin")
    }

    /// The finished run's final.json, if there is one that parses.
    pub fn read_final(&self) -> Option<FinalScore> {
        let text = fs::read_to_string(self.final_path()).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Load the checkpoint, checking it belongs to `cfg`.
    pub fn load_checkpoint(&self, cfg: Option<&RunConfig>) -> Result<(Run, u64, u64, f64)> {
        let path = self.checkpoint_path();
        let bytes = fs::read(&path).map_err(|e| io(&path, e))?;
        let corrupt = |e: postcard::Error| {
            Error::config(
                "checkpoint",
                format!(
                    "{} is corrupt, not a hyar checkpoint, or written by an incompatible version ({e})",
                    path.display()
                ),
            )
        };
        let (head, _) = postcard::take_from_bytes::<Header>(&bytes).map_err(corrupt)?;
        let ck_cfg = RunConfig::from_toml(&head.config_toml)?;
        if !readable(&head.format, ck_cfg.algo) {
            return Err(Error::config(
                "checkpoint",
                format!(
                    "{}: format {:?} ({}), expected {FORMAT:?}: an older hyar wrote it and this \
                     algorithm's state has changed since; finish the run with that version or start \
                     it again under another --out",
                    path.display(),
                    head.format,
                    ck_cfg.algo
                ),
            ));
        }
        if let Some(cfg) = cfg {
            let diff = ck_cfg.differences(cfg);
            if !diff.is_empty() {
                return Err(Error::config(
                    "checkpoint",
                    format!(
                        "{} was written by a different configuration ({} differs); use another --out or delete it",
                        path.display(),
                        diff.join(", ")
                    ),
                ));
            }
        }
        let ck: Checkpoint = postcard::from_bytes(&bytes).map_err(corrupt)?;
        let mut run = ck.run;
        // Same identity: the requested config differs at most in what this run never reads.
        run.cfg = cfg.cloned().unwrap_or(ck_cfg);
        run.restore();
        Ok((run, ck.progress_bytes, ck.eval_bytes, ck.wall_s))
    }

    fn save_checkpoint(&self, run: &Run, wall_s: f64) -> Result<()> {
        let progress_bytes = fs::metadata(self.path("progress.csv")).map(|m| m.len()).unwrap_or(0);
        let eval_bytes = fs::metadata(self.path("eval.csv")).map(|m| m.len()).unwrap_or(0);
        let ck = Checkpoint {
            format: FORMAT.into(),
            config_toml: run.cfg.to_toml(),
            progress_bytes,
            eval_bytes,
            wall_s,
            run: run.clone(),
        };
        let bytes = postcard::to_allocvec(&ck).map_err(|e| Error::config("checkpoint", e.to_string()))?;
        // Write then rename, so a kill mid-write leaves the previous checkpoint intact.
        let tmp = self.path("checkpoint.bin.tmp");
        fs::write(&tmp, &bytes).map_err(|e| io(&tmp, e))?;
        fs::rename(&tmp, self.checkpoint_path()).map_err(|e| io(&tmp, e))
    }

    fn truncate(&self, name: &str, len: u64, header: &str) -> Result<File> {
        let path = self.path(name);
        let mut file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| io(&path, e))?;
        file.set_len(len).map_err(|e| io(&path, e))?;
        if len == 0 {
            file.write_all(header.as_bytes()).map_err(|e| io(&path, e))?;
        }
        Ok(file)
    }

    /// Train to the end (or resume), writing every file. Returns the final score, or
    /// [`Error::Busy`] before touching any file if another process trains in this directory.
    pub fn train(&self, cfg: RunConfig, obs: &mut dyn Observer) -> Result<FinalScore> {
        fs::create_dir_all(&self.dir).map_err(|e| io(&self.dir, e))?;
        let _lock = RunLock::acquire(&self.dir)?;
        let (mut run, progress_bytes, eval_bytes, wall0) = self.open(cfg)?;
        let mut progress = self.truncate("progress.csv", progress_bytes, PROGRESS_HEADER)?;
        let mut evals = self.truncate("eval.csv", eval_bytes, EVAL_HEADER)?;
        let start = Instant::now();
        let wall = |start: &Instant| wall0 + start.elapsed().as_secs_f64();
        if !run.prepared {
            run.prepare(&mut |w, d, t| obs.stage(w, d, t))?;
            self.save_checkpoint(&run, wall(&start))?;
        }
        let t = run.cfg.train.clone();
        let mut last_ck = Instant::now();
        let mut episodes_since_ck = 0;
        let mut rate = Rate::new(run.total_steps);
        while !run.finished() {
            let rec = run.train_episode()?;
            let w = wall(&start);
            progress
                .write_all(progress_line(&rec, w).as_bytes())
                .map_err(|e| io(&self.path("progress.csv"), e))?;
            for e in &rec.evals {
                write_eval(&mut evals, e, w).map_err(|er| io(&self.path("eval.csv"), er))?;
            }
            obs.episode(&run, &rec, rate.update(run.total_steps));
            episodes_since_ck += 1;
            let due_time = t.checkpoint_secs > 0 && last_ck.elapsed().as_secs() >= t.checkpoint_secs;
            let due_eps = t.checkpoint_episodes > 0 && episodes_since_ck >= t.checkpoint_episodes;
            if due_time || due_eps {
                progress.flush().ok();
                evals.flush().ok();
                self.save_checkpoint(&run, w)?;
                last_ck = Instant::now();
                episodes_since_ck = 0;
            }
        }
        let w = wall(&start);
        self.save_checkpoint(&run, w)?;
        self.write_final(&run, w)
    }

    /// The run to continue: the checkpoint's (under `cfg`, which must be the same run), or a
    /// new one, after checking that the directory's config.toml (if any) is this run's.
    /// Returns it with the log lengths and wall clock it had reached.
    fn open(&self, cfg: RunConfig) -> Result<(Run, u64, u64, f64)> {
        let config_path = self.path("config.toml");
        if self.checkpoint_path().exists() {
            let resumed = self.load_checkpoint(Some(&cfg))?;
            fs::write(&config_path, cfg.to_toml()).map_err(|e| io(&config_path, e))?;
            return Ok(resumed);
        }
        if config_path.exists() {
            let old = fs::read_to_string(&config_path).map_err(|e| io(&config_path, e))?;
            let diff = match RunConfig::from_toml(&old) {
                Ok(o) => o.differences(&cfg).join(", "),
                Err(e) => format!("its config.toml does not parse: {e}"),
            };
            if !diff.is_empty() {
                return Err(Error::config(
                    "run directory",
                    format!(
                        "{} holds a different run ({diff}); use another --out",
                        self.dir.display()
                    ),
                ));
            }
        }
        fs::write(&config_path, cfg.to_toml()).map_err(|e| io(&config_path, e))?;
        Ok((Run::new(cfg)?, 0, 0, 0.0))
    }

    /// final.json: the paper's metric over the last evaluations, and how it was measured.
    fn write_final(&self, run: &Run, wall_s: f64) -> Result<FinalScore> {
        let t = &run.cfg.train;
        let score = run
            .final_score()
            .ok_or_else(|| Error::config("train", "the run ended without an evaluation; lower train.eval_every"))?;
        let k = t.final_evals.min(run.evals.len());
        let fin = FinalScore {
            env: run.cfg.env.to_string(),
            algo: run.cfg.algo.to_string(),
            seed: run.cfg.seed,
            metric: run.metric().name().into(),
            score,
            how: format!(
                "mean of the last {k} evaluations of the {} ({} {} episodes each, every {} env steps)",
                run.metric().name(),
                t.eval_episodes,
                run.eval_policy(),
                t.eval_every
            ),
            evaluations: run.evals.len(),
            total_steps: run.total_steps,
            episodes: run.episodes,
            wall_s,
        };
        let path = self.final_path();
        fs::write(&path, serde_json::to_string_pretty(&fin).expect("serialises")).map_err(|e| io(&path, e))?;
        Ok(fin)
    }
}

/// One progress.csv row.
fn progress_line(rec: &EpisodeRecord, wall_s: f64) -> String {
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{:.1}\n",
        rec.episode,
        rec.total_steps,
        rec.length,
        f(rec.ret),
        u8::from(rec.success),
        rec.updates,
        f(rec.critic_loss),
        f(rec.actor_loss),
        f(rec.rsc_discrete),
        f(rec.rsc_continuous),
        rec.repr_loss.map(f).unwrap_or_default(),
        wall_s
    )
}

/// Env steps per second, re-measured at most every 2 s for the progress display.
struct Rate {
    since: Instant,
    steps: u64,
    rate: f64,
}

impl Rate {
    fn new(steps: u64) -> Self {
        Rate {
            since: Instant::now(),
            steps,
            rate: 0.0,
        }
    }

    fn update(&mut self, steps: u64) -> f64 {
        let dt = self.since.elapsed().as_secs_f64();
        if dt > 2.0 {
            self.rate = (steps - self.steps) as f64 / dt;
            self.since = Instant::now();
            self.steps = steps;
        }
        self.rate
    }
}

fn write_eval(file: &mut File, e: &EvalRecord, wall: f64) -> std::io::Result<()> {
    writeln!(
        file,
        "{},{},{},{},{},{},{},{:.1}",
        e.total_steps,
        e.episode,
        f(e.score),
        f(e.mean_return),
        f(e.success_rate),
        f(e.mean_length),
        f(e.train_return_last100),
        wall
    )
}
