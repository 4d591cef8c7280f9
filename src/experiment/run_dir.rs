//! A run directory: `config.toml`, `progress.csv` (per episode), `eval.csv` (per evaluation),
//! `final.json`, and `checkpoint.bin` (postcard). A killed run resumes from its last
//! checkpoint and reproduces the uninterrupted curve: rows written after that checkpoint are
//! cut off on resume, and the whole random state is part of the checkpoint. A process trains
//! in a directory only while it holds the directory's [`RunLock`].
//!
//! Any env type trains here whose state serde can write ([`TrainEnv`]): the built-in [`Env`]
//! through [`RunDir::train`], a user's own through [`RunDir::train_run`].

use super::config::{Algo, RunConfig};
use super::files;
use super::run::{Change, EpisodeRecord, EvalRecord, Run, RunView};
use super::run_lock::{RunLock, io};
use super::tensorboard::{EVENTS_FILE, EventWriter};
use crate::envs::{Env, HybridEnv};
use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

const FORMAT: &str = "hyar-checkpoint-11";
/// How every unsealed checkpoint (written before the envelope) begins: postcard's length byte
/// of its format name (17 bytes, "hyar-checkpoint-N"), then the name's stem.
const LEGACY_PREFIX: &[u8] = b"\x11hyar-checkpoint-";

/// Whether this build reads a checkpoint of `format` written for `algo`. Each format after 3
/// changed one family's state: 4 and 5 the PDQN family's (the passthrough's weights, the
/// parameter network's output init), 6 and 7 HyAR's (its loop settings moved to the `[hyar]`
/// section; the representation's one `[repr]` config), 8 the DDPG learners' (HyAR-DDPG's and
/// PADDPG's settings gained `twin_critic`), 9 and 10 the TD3 learners' (`tau_actor`, then
/// `clipped_double_q`: HyAR-TD3's, PATD3's and HyAR-DDPG's twin critic), 11 the DDPG
/// learners' again (`policy_noise`, `noise_clip`, `policy_freq`), so the other algorithms'
/// checkpoints in the older formats still load. Format 11 changed the state of a DDPG only:
/// a twin-critic HyAR-DDPG's learner is the latent TD3, whose state format 10 already had.
fn readable(format: &str, cfg: &RunConfig) -> bool {
    let algo = cfg.algo;
    let ddpg = matches!(algo, Algo::HyarDdpg | Algo::Paddpg);
    let td3 = matches!(algo, Algo::HyarTd3 | Algo::HyarDdpg | Algo::Patd3);
    let single_ddpg = algo == Algo::Paddpg || (algo == Algo::HyarDdpg && !cfg.ddpg.twin_critic);
    match format {
        FORMAT => true,
        "hyar-checkpoint-10" => !single_ddpg,
        "hyar-checkpoint-9" | "hyar-checkpoint-8" | "hyar-checkpoint-7" => !ddpg && !td3,
        "hyar-checkpoint-6" | "hyar-checkpoint-5" => !algo.is_hyar() && !ddpg && !td3,
        "hyar-checkpoint-3" | "hyar-checkpoint-4" => !algo.is_hyar() && !algo.is_pdqn_family() && !ddpg && !td3,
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

/// An env a run directory can train on: a [`HybridEnv`] whose whole state (its random stream
/// included) goes into the checkpoint, so a resumed run continues exactly. A custom env opts
/// in with `impl TrainEnv for MyEnv {}`.
pub trait TrainEnv: HybridEnv + Serialize + DeserializeOwned {
    /// Whether the type is the built-in benchmarks' [`Env`] (whose runs name a built-in env),
    /// so a checkpoint is never read as the other kind's state.
    fn is_builtin_env() -> bool {
        false
    }
}

impl TrainEnv for Env {
    fn is_builtin_env() -> bool {
        true
    }
}

/// A checkpoint as read back.
#[derive(Deserialize)]
#[serde(bound = "E: DeserializeOwned")]
struct Checkpoint<E> {
    // Read (and checked) through `Header` first; here only to be stepped over.
    _format: String,
    _config_toml: String,
    progress_bytes: u64,
    eval_bytes: u64,
    wall_s: f64,
    run: Run<E>,
}

/// A checkpoint as written: the same fields, the run borrowed (not copied: a HyAR run holds
/// up to a million transitions).
#[derive(Serialize)]
#[serde(bound = "E: Serialize")]
struct CheckpointRef<'a, E> {
    format: &'a str,
    config_toml: String,
    progress_bytes: u64,
    eval_bytes: u64,
    wall_s: f64,
    run: &'a Run<E>,
}

/// A fork's record (fork.json): the run it continues and what it changed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ForkRecord {
    /// The run directory forked from (its absolute path).
    pub from: String,
    /// Env steps of the checkpoint forked from: the fork's logs hold the rows up to it.
    pub at_step: u64,
    /// RL episodes of that checkpoint (its progress.csv rows; the warm-up's are not counted).
    pub at_episode: u64,
    /// The kept checkpoint forked from (`--at`, the multiple of `train.keep_checkpoint_every`
    /// its file is named by); absent: the source's last checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kept: Option<u64>,
    /// The settings the fork changed.
    pub changes: Vec<Change>,
}

/// A fork's record in its directory.
pub const FORK_FILE: &str = "fork.json";

/// The folder of the checkpoints a run keeps (`train.keep_checkpoint_every`).
pub const KEPT_DIR: &str = "checkpoints";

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
    fn episode(&mut self, _run: RunView<'_>, _rec: &EpisodeRecord, _steps_per_s: f64) {}
    /// Asked after every episode: true stops the run with [`Error::Stopped`] after saving its
    /// checkpoint (and the logs up to it).
    fn stop(&mut self) -> bool {
        false
    }
}

/// An observer that reports nothing.
pub struct Quiet;
impl Observer for Quiet {}

/// A run directory: config.toml, progress.csv, eval.csv, checkpoint.bin, final.json.
pub struct RunDir {
    /// The directory.
    pub dir: PathBuf,
    threads: usize,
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
        RunDir {
            dir: dir.into(),
            threads: 1,
        }
    }

    /// Train on `threads` threads ([`Run::set_threads`]: the same numbers for any count);
    /// 0 is refused here, before anything is written.
    pub fn with_threads(mut self, threads: usize) -> Result<Self> {
        if threads == 0 {
            return Err(Error::config("threads", "must be at least 1, got 0"));
        }
        self.threads = threads;
        Ok(self)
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

    /// The finished run's final.json (None if there is none yet); one that does not parse is an
    /// error naming it, never taken for an unfinished run.
    pub fn read_final(&self) -> Result<Option<FinalScore>> {
        let path = self.final_path();
        let text = match fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(&path, e)),
        };
        serde_json::from_str(&text).map(Some).map_err(|e| {
            Error::config(
                "run directory",
                format!(
                    "{} is damaged ({e}); restore it, or delete it to finish the run again from its checkpoint",
                    path.display()
                ),
            )
        })
    }

    /// Makes this directory a fork of `from`'s last checkpoint, or with `at` of the one it kept
    /// at that step ([`RunDir::kept_checkpoints`]): the same run state (agent,
    /// buffers, envs, random streams) under `from`'s config with `overrides` (`key=value`, as
    /// `--set` takes them) applied, which may change only the [`FORKABLE`](super::run::FORKABLE)
    /// settings. The directory gets `from`'s logs up to the checkpoint, the new config, the
    /// checkpoint and [`FORK_FILE`]; [`RunDir::train`] with the returned config then trains it
    /// on (its event file is rebuilt from the logs). Returns that config with the record.
    ///
    /// Everything is checked before anything is written: `from`'s checkpoint and logs, the
    /// overrides, a budget past the checkpoint's step, and a directory holding no run's files
    /// (an interrupted fork, its record written but no checkpoint, is started again). If this
    /// directory is already a fork of `from` with a checkpoint, nothing is written and its
    /// config under `overrides` is returned, for `train` to resume it (and to refuse other
    /// overrides than it was forked with). A fork of a finished run continues with a new
    /// episode: the budget cut its last one.
    pub fn fork_from(&self, from: &RunDir, at: Option<u64>, overrides: &[String]) -> Result<(RunConfig, ForkRecord)> {
        self.fork_from_of::<Env>(from, at, overrides)
    }

    /// [`RunDir::fork_from`] for a run on env type `E` (a custom env's run).
    pub fn fork_from_of<E: TrainEnv>(
        &self,
        from: &RunDir,
        at: Option<u64>,
        overrides: &[String],
    ) -> Result<(RunConfig, ForkRecord)> {
        let canonical = |d: &Path| d.canonicalize().map_err(|e| io(d, e));
        let source = canonical(&from.dir)?;
        if self.dir.exists() && canonical(&self.dir)? == source {
            return Err(Error::config(
                "fork",
                format!("{} cannot be forked into itself", from.dir.display()),
            ));
        }
        let record_path = self.path(FORK_FILE);
        let record = self.read_fork()?;
        if let Some(rec) = &record
            && rec.from != source.display().to_string()
        {
            return Err(Error::config(
                "fork",
                format!(
                    "{} is a fork of {}, not of {}; fork into another directory",
                    self.dir.display(),
                    rec.from,
                    source.display()
                ),
            ));
        }
        if self.checkpoint_path().exists() {
            let Some(rec) = record else {
                return Err(Error::config(
                    "fork",
                    format!(
                        "{} holds a run that is not a fork; resume it with `hyar train`, or fork into another directory",
                        self.dir.display()
                    ),
                ));
            };
            if rec.kept != at {
                let point = |kept: Option<u64>| match kept {
                    Some(step) => format!("checkpoint kept at step {step}"),
                    None => "last checkpoint".to_string(),
                };
                return Err(Error::config(
                    "fork",
                    format!(
                        "{} is a fork of {}'s {}, not of its {}; fork into another directory",
                        self.dir.display(),
                        rec.from,
                        point(rec.kept),
                        point(at)
                    ),
                ));
            }
            // Resume: the fork's own config (config.toml, written at each start) under the overrides.
            let config_path = self.path("config.toml");
            let text = fs::read_to_string(&config_path).map_err(|e| io(&config_path, e))?;
            return Ok((RunConfig::from_toml(&text)?.with_overrides(overrides)?, rec));
        }
        if record.is_none() {
            let held: Vec<&str> = ["config.toml", "progress.csv", "eval.csv", "final.json"]
                .into_iter()
                .filter(|n| self.path(n).exists())
                .collect();
            if !held.is_empty() {
                return Err(Error::config(
                    "fork",
                    format!(
                        "{} already holds a run's files ({}); fork into a new directory",
                        self.dir.display(),
                        held.join(", ")
                    ),
                ));
            }
        }
        let (mut run, progress_bytes, eval_bytes, wall_s) = match at {
            Some(step) => from.load_kept_checkpoint_of::<E>(step, None)?,
            None => from.load_checkpoint_of::<E>(None)?,
        };
        let cfg = run.cfg.with_overrides(overrides)?;
        let changes = run.reconfigure(cfg.clone())?;
        if run.total_steps >= cfg.train.total_steps {
            return Err(Error::config(
                "train.total_steps",
                format!(
                    "{} is not past the step of {}'s checkpoint ({}): give the fork a larger budget (--steps)",
                    cfg.train.total_steps,
                    from.dir.display(),
                    run.total_steps
                ),
            ));
        }
        from.check_logs(&run, progress_bytes, eval_bytes)?;
        let prefix = |name: &str, len: u64| -> Result<Vec<u8>> {
            let path = from.path(name);
            let mut bytes = fs::read(&path).map_err(|e| io(&path, e))?;
            bytes.truncate(len as usize);
            Ok(bytes)
        };
        let logs = [
            ("progress.csv", prefix("progress.csv", progress_bytes)?),
            ("eval.csv", prefix("eval.csv", eval_bytes)?),
        ];
        let rec = ForkRecord {
            from: source.display().to_string(),
            at_step: run.total_steps,
            at_episode: run.episodes,
            kept: at,
            changes,
        };
        fs::create_dir_all(&self.dir).map_err(|e| io(&self.dir, e))?;
        let _lock = RunLock::acquire(&self.dir)?;
        // Checked without the lock above; another fork into the same directory may have won since.
        if self.checkpoint_path().exists() {
            return Err(Error::config(
                "fork",
                format!("{} was forked into by another process meanwhile", self.dir.display()),
            ));
        }
        // The record first and the checkpoint last: a fork cut short anywhere between leaves a
        // record without a checkpoint, which the next call replaces.
        let json = serde_json::to_string_pretty(&rec).expect("serialises");
        files::write_atomic(&record_path, json.as_bytes()).map_err(|e| io(&record_path, e))?;
        for (name, bytes) in &logs {
            let path = self.path(name);
            files::write_atomic(&path, bytes).map_err(|e| io(&path, e))?;
        }
        let config_path = self.path("config.toml");
        files::write_atomic(&config_path, run.cfg.to_toml().as_bytes()).map_err(|e| io(&config_path, e))?;
        self.save_checkpoint(&run, wall_s)?;
        Ok((cfg, rec))
    }

    /// The directory's fork record (None if it is not a fork); one that does not parse is an
    /// error naming it.
    pub fn read_fork(&self) -> Result<Option<ForkRecord>> {
        let path = self.path(FORK_FILE);
        let text = match fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(&path, e)),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| Error::config("fork", format!("{} is damaged ({e})", path.display())))
    }

    /// Load the checkpoint, checking it belongs to `cfg`. A sealed checkpoint's header,
    /// length and checksum are checked before anything is parsed; one written before sealing
    /// (format 7 and older) must parse to its last byte. A damaged file is refused, naming it.
    pub fn load_checkpoint(&self, cfg: Option<&RunConfig>) -> Result<(Run<Env>, u64, u64, f64)> {
        self.load_checkpoint_of::<Env>(cfg)
    }

    /// [`RunDir::load_checkpoint`] of a run on env type `E` (a custom env's run).
    pub fn load_checkpoint_of<E: TrainEnv>(&self, cfg: Option<&RunConfig>) -> Result<(Run<E>, u64, u64, f64)> {
        load_checkpoint_file(&self.checkpoint_path(), cfg)
    }

    /// [`RunDir::load_checkpoint`] of the checkpoint this run kept at `step`
    /// ([`TrainSettings::keep_checkpoint_every`](super::config::TrainSettings)); one it did not
    /// keep is an error naming the steps it did.
    pub fn load_kept_checkpoint_of<E: TrainEnv>(
        &self,
        step: u64,
        cfg: Option<&RunConfig>,
    ) -> Result<(Run<E>, u64, u64, f64)> {
        self.require_kept(step, "fork")?;
        load_checkpoint_file(&self.kept_checkpoint_path(step), cfg)
    }

    /// A typed error naming `key` (the option that asked for it) and the steps this run did
    /// keep, unless it kept a checkpoint at `step`.
    pub fn require_kept(&self, step: u64, key: &str) -> Result<()> {
        if self.kept_checkpoint_path(step).exists() {
            return Ok(());
        }
        let kept = self.kept_checkpoints()?;
        let has = if kept.is_empty() {
            "keeps none (train it with --set train.keep_checkpoint_every=N to keep them)".to_string()
        } else {
            let steps: Vec<String> = kept.iter().map(u64::to_string).collect();
            format!("keeps those at steps {}", steps.join(", "))
        };
        Err(Error::config(
            key,
            format!("{} kept no checkpoint at step {step}: it {has}", self.dir.display()),
        ))
    }

    /// Where the checkpoint kept at `step` (a multiple of `train.keep_checkpoint_every`) is.
    pub fn kept_checkpoint_path(&self, step: u64) -> PathBuf {
        self.path(KEPT_DIR).join(format!("step-{step}.bin"))
    }

    /// The steps of the checkpoints this run kept, in order (empty if it keeps none).
    pub fn kept_checkpoints(&self) -> Result<Vec<u64>> {
        let dir = self.path(KEPT_DIR);
        let entries = match fs::read_dir(&dir) {
            Ok(e) => e,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(io(&dir, e)),
        };
        let mut steps = Vec::new();
        for entry in entries {
            let name = entry.map_err(|e| io(&dir, e))?.file_name();
            let step: Option<u64> = name
                .to_str()
                .and_then(|n| n.strip_prefix("step-")?.strip_suffix(".bin")?.parse().ok());
            steps.extend(step);
        }
        steps.sort_unstable();
        Ok(steps)
    }

    fn save_checkpoint<E: TrainEnv>(&self, run: &Run<E>, wall_s: f64) -> Result<()> {
        self.save_checkpoint_to(&self.checkpoint_path(), run, wall_s)
    }

    /// Keeps a copy of the run's state as the checkpoint at `step`, beside the last one.
    fn keep_checkpoint<E: TrainEnv>(&self, step: u64, run: &Run<E>, wall_s: f64) -> Result<()> {
        let dir = self.path(KEPT_DIR);
        fs::create_dir_all(&dir).map_err(|e| io(&dir, e))?;
        self.save_checkpoint_to(&self.kept_checkpoint_path(step), run, wall_s)
    }

    fn save_checkpoint_to<E: TrainEnv>(&self, path: &Path, run: &Run<E>, wall_s: f64) -> Result<()> {
        let progress_bytes = fs::metadata(self.path("progress.csv")).map(|m| m.len()).unwrap_or(0);
        let eval_bytes = fs::metadata(self.path("eval.csv")).map(|m| m.len()).unwrap_or(0);
        let ck = CheckpointRef {
            format: FORMAT,
            config_toml: run.cfg.to_toml(),
            progress_bytes,
            eval_bytes,
            wall_s,
            run,
        };
        let bytes = postcard::to_allocvec(&ck).map_err(|e| Error::config("checkpoint", e.to_string()))?;
        // Sealed, and written atomically: a kill mid-write leaves the previous checkpoint intact.
        files::write_atomic_parts(path, &[&files::header(&bytes), &bytes]).map_err(|e| io(path, e))
    }

    /// Both logs checked against `run`, the checkpoint that recorded their lengths
    /// ([`check_log`](Self::check_log)): one row per episode, one per evaluation at its step.
    fn check_logs<E: HybridEnv>(&self, run: &Run<E>, progress_bytes: u64, eval_bytes: u64) -> Result<()> {
        let steps: Vec<u64> = run.evals.iter().map(|e| e.total_steps).collect();
        let episodes = run.episodes as usize;
        self.check_log("progress.csv", progress_bytes, PROGRESS_HEADER, episodes, None)?;
        self.check_log("eval.csv", eval_bytes, EVAL_HEADER, run.evals.len(), Some(&steps))
    }

    /// Checks a log against the checkpoint before a resume appends to it: it must hold at
    /// least the `len` bytes the checkpoint recorded, and those must be the header and `rows`
    /// whole rows of its columns (for eval.csv, at the checkpoint's evaluation steps). A log
    /// that was cut, replaced or damaged after the checkpoint is refused, naming it, instead
    /// of being padded or appended to.
    fn check_log(&self, name: &str, len: u64, header: &str, rows: usize, steps: Option<&[u64]>) -> Result<()> {
        let path = self.path(name);
        let refuse = |why: String| {
            Error::config(
                "run directory",
                format!(
                    "{}: {why}; the checkpoint expects its first {rows} rows ({len} bytes). It was cut, \
                     replaced or damaged after the checkpoint: restore it, or start the run again under \
                     another --out",
                    path.display()
                ),
            )
        };
        let bytes = match fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(refuse("missing".into())),
            Err(e) => return Err(io(&path, e)),
        };
        if (bytes.len() as u64) < len {
            return Err(refuse(format!("{} bytes", bytes.len())));
        }
        let kept = std::str::from_utf8(&bytes[..len as usize]).map_err(|_| refuse("not text".into()))?;
        let Some(body) = kept.strip_prefix(header) else {
            return Err(refuse("its header is not this build's".into()));
        };
        if !body.is_empty() && !body.ends_with('\n') {
            return Err(refuse("a row is cut short".into()));
        }
        let columns = header.trim_end().split(',').count();
        let mut n = 0;
        for (i, line) in body.lines().enumerate() {
            let fields: Vec<&str> = line.split(',').collect();
            let at_step = |want: u64| fields[0].parse::<u64>().ok() == Some(want);
            if fields.len() != columns || steps.is_some_and(|s| s.get(i).is_none_or(|&w| !at_step(w))) {
                return Err(refuse(format!("row {} does not belong to this run: {line:?}", i + 1)));
            }
            n += 1;
        }
        if n != rows {
            return Err(refuse(format!("{n} rows")));
        }
        Ok(())
    }

    /// A log opened for appending: created with its header for a new run, cut back to the
    /// checkpoint's `len` (a [`check_log`](Self::check_log)ed prefix) on resume.
    fn open_log(&self, name: &str, len: u64, header: &str) -> Result<File> {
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
    /// The whole configuration is checked first (the env and the agent are built from it), so
    /// a rejected command writes nothing; a resume checks the checkpoint and both logs before
    /// it changes any file.
    pub fn train(&self, cfg: RunConfig, obs: &mut dyn Observer) -> Result<FinalScore> {
        self.train_run(Run::<Env>::new(cfg)?, obs)
    }

    /// [`RunDir::train`] for a run built by the caller, on any env type ([`Run::with_envs`]):
    /// `fresh` is the run to start if the directory holds none; a directory with a checkpoint
    /// of the same config resumes from it instead (and `fresh` is dropped).
    pub fn train_run<E: TrainEnv>(&self, fresh: Run<E>, obs: &mut dyn Observer) -> Result<FinalScore> {
        let cfg = fresh.cfg.clone();
        fs::create_dir_all(&self.dir).map_err(|e| io(&self.dir, e))?;
        let _lock = RunLock::acquire(&self.dir)?;
        let (mut run, progress_bytes, eval_bytes, wall0) = self.open(cfg, fresh)?;
        run.set_threads(self.threads)?;
        if progress_bytes > 0 {
            self.check_logs(&run, progress_bytes, eval_bytes)?;
        }
        let config_path = self.path("config.toml");
        files::write_atomic(&config_path, run.cfg.to_toml().as_bytes()).map_err(|e| io(&config_path, e))?;
        let mut progress = self.open_log("progress.csv", progress_bytes, PROGRESS_HEADER)?;
        let mut evals = self.open_log("eval.csv", eval_bytes, EVAL_HEADER)?;
        // Unix time of the run's wall-clock zero, for the event file's time stamps.
        let anchor = unix_now() - wall0;
        let mut tb = self.open_events(anchor)?;
        let tb_path = self.path(EVENTS_FILE);
        let start = Instant::now();
        let wall = |start: &Instant| wall0 + start.elapsed().as_secs_f64();
        let t = run.cfg.train.clone();
        if !run.prepared {
            run.prepare(&mut |w, d, t| obs.stage(w, d, t))?;
            self.save_checkpoint(&run, wall(&start))?;
            if t.keep_checkpoint_every > 0 {
                self.keep_checkpoint(0, &run, wall(&start))?;
            }
        }
        let mut last_ck = Instant::now();
        let mut episodes_since_ck = 0;
        let mut rate = Rate::new(run.total_steps);
        while !run.finished() {
            let before = run.total_steps;
            let rec = run.train_episode()?;
            let w = wall(&start);
            let line = progress_line(&rec, w);
            progress
                .write_all(line.as_bytes())
                .map_err(|e| io(&self.path("progress.csv"), e))?;
            tb.row("train", PROGRESS_HEADER, &line, anchor)
                .map_err(|e| io(&tb_path, e))?;
            for e in &rec.evals {
                let line = eval_line(e, w);
                evals
                    .write_all(line.as_bytes())
                    .map_err(|er| io(&self.path("eval.csv"), er))?;
                tb.row("eval", EVAL_HEADER, &line, anchor)
                    .map_err(|e| io(&tb_path, e))?;
            }
            if !rec.evals.is_empty() {
                tb.flush().map_err(|e| io(&tb_path, e))?;
            }
            obs.episode(run.view(), &rec, rate.update(run.total_steps));
            episodes_since_ck += 1;
            let due_time = t.checkpoint_secs > 0 && last_ck.elapsed().as_secs() >= t.checkpoint_secs;
            let due_eps = t.checkpoint_episodes > 0 && episodes_since_ck >= t.checkpoint_episodes;
            if obs.stop() {
                progress.flush().ok();
                evals.flush().ok();
                tb.flush().map_err(|e| io(&tb_path, e))?;
                self.save_checkpoint(&run, w)?;
                return Err(Error::Stopped {
                    dir: self.dir.display().to_string(),
                    step: run.total_steps,
                });
            }
            if due_time || due_eps {
                progress.flush().ok();
                evals.flush().ok();
                self.save_checkpoint(&run, w)?;
                last_ck = Instant::now();
                episodes_since_ck = 0;
            }
            let every = t.keep_checkpoint_every;
            if every > 0 && run.total_steps / every > before / every {
                // The logs are unbuffered files: the lengths it records are the rows written.
                self.keep_checkpoint(run.total_steps / every * every, &run, w)?;
            }
        }
        let w = wall(&start);
        tb.flush().map_err(|e| io(&tb_path, e))?;
        self.save_checkpoint(&run, w)?;
        self.write_final(&run, w)
    }

    /// The TensorBoard event file, written anew from the logs as they stand (cut back to the
    /// checkpoint on resume, so the events never hold rows the logs lost), then open for the
    /// rows to come.
    fn open_events(&self, anchor: f64) -> Result<EventWriter<BufWriter<File>>> {
        let path = self.path(EVENTS_FILE);
        let mut rebuilt = EventWriter::new(Vec::new(), anchor).map_err(|e| io(&path, e))?;
        for (name, prefix, header) in [
            ("progress.csv", "train", PROGRESS_HEADER),
            ("eval.csv", "eval", EVAL_HEADER),
        ] {
            let log = self.path(name);
            let text = fs::read_to_string(&log).map_err(|e| io(&log, e))?;
            for line in text.lines().skip(1) {
                rebuilt.row(prefix, header, line, anchor).map_err(|e| io(&path, e))?;
            }
        }
        let bytes = rebuilt.into_inner();
        files::write_atomic(&path, &bytes).map_err(|e| io(&path, e))?;
        let file = OpenOptions::new().append(true).open(&path).map_err(|e| io(&path, e))?;
        Ok(EventWriter::resume(BufWriter::new(file)))
    }

    /// The run to continue: the checkpoint's (under `cfg`, which must be the same run), or
    /// `fresh`, after checking that the directory's config.toml (if any) is this run's.
    /// Returns it with the log lengths and wall clock it had reached. Writes nothing.
    fn open<E: TrainEnv>(&self, cfg: RunConfig, fresh: Run<E>) -> Result<(Run<E>, u64, u64, f64)> {
        let config_path = self.path("config.toml");
        if self.checkpoint_path().exists() {
            return self.load_checkpoint_of(Some(&cfg));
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
        Ok((fresh, 0, 0, 0.0))
    }

    /// final.json: the paper's metric over the last evaluations, and how it was measured.
    fn write_final<E: HybridEnv>(&self, run: &Run<E>, wall_s: f64) -> Result<FinalScore> {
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
        let json = serde_json::to_string_pretty(&fin).expect("serialises");
        files::write_atomic(&path, json.as_bytes()).map_err(|e| io(&path, e))?;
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

/// Seconds since the Unix epoch.
fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// One eval.csv row.
fn eval_line(e: &EvalRecord, wall: f64) -> String {
    format!(
        "{},{},{},{},{},{},{},{:.1}\n",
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

/// Loads the checkpoint in `path`, checking it belongs to `cfg` ([`RunDir::load_checkpoint`]).
fn load_checkpoint_file<E: TrainEnv>(path: &Path, cfg: Option<&RunConfig>) -> Result<(Run<E>, u64, u64, f64)> {
    let bytes = fs::read(path).map_err(|e| io(path, e))?;
    let damaged = |why: String| {
        Error::config(
            "checkpoint",
            format!(
                "{} is damaged or not a hyar checkpoint ({why}); nothing was resumed from it. Restore \
                 it from a copy, or start the run again under another --out",
                path.display()
            ),
        )
    };
    let payload = if files::is_sealed(&bytes) {
        files::unseal(&bytes).map_err(|e| damaged(e.to_string()))?
    } else if bytes.starts_with(LEGACY_PREFIX) {
        &bytes[..]
    } else {
        return Err(damaged(files::SealError::NotSealed.to_string()));
    };
    let corrupt = |e: postcard::Error| damaged(format!("its contents do not parse: {e}"));
    let (head, _) = postcard::take_from_bytes::<Header>(payload).map_err(corrupt)?;
    let ck_cfg = RunConfig::from_toml(&head.config_toml)?;
    if !readable(&head.format, &ck_cfg) {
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
    if ck_cfg.env.is_builtin() != E::is_builtin_env() {
        let what = if ck_cfg.env.is_builtin() {
            "a built-in"
        } else {
            "a custom"
        };
        return Err(Error::config(
            "checkpoint",
            format!(
                "{} holds a run on {what} env ({}), which this caller cannot load{}",
                path.display(),
                ck_cfg.env,
                if ck_cfg.env.is_builtin() {
                    ""
                } else {
                    ": load it with the env's own type (RunDir::load_checkpoint_of)"
                }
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
    let (ck, rest): (Checkpoint<E>, _) = postcard::take_from_bytes(payload).map_err(corrupt)?;
    if !rest.is_empty() {
        return Err(damaged(format!("{} bytes after its end", rest.len())));
    }
    let mut run = ck.run;
    // Same identity: the requested config differs at most in what this run never reads.
    run.cfg = cfg.cloned().unwrap_or(ck_cfg);
    run.restore();
    Ok((run, ck.progress_bytes, ck.eval_bytes, ck.wall_s))
}
