//! `hyar._hyar`: the Rust side of the Python package. The Gymnasium classes in `hyar/envs.py`
//! wrap [`RawEnv`]; `hyar.train` calls [`train_builtin`] for a built-in env and
//! [`train_python`] for a user's Gymnasium env (through [`PyEnv`]); `hyar.load` calls
//! [`load_policy`]. Every error the core crate returns reaches Python as `ValueError` with its
//! message.

use hyar::envs::{ActionSpace, Env, EnvError, EnvId, EnvInit, EnvOptions, HybridEnv, Metric, Step, validate};
use hyar::experiment::run_dir::{Observer, RunDir, TrainEnv};
use hyar::experiment::{Algo, AnyAgent, EpisodeRecord, Run, RunConfig, RunView, env_seeds};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::path::PathBuf;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

thread_local! {
    /// A KeyboardInterrupt (or another exception that is not an `Exception`, as SystemExit)
    /// met while this thread trains: the run stops, saving its checkpoint, and the caller
    /// gets this exception back instead of a ValueError.
    static INTERRUPT: std::cell::RefCell<Option<PyErr>> = const { std::cell::RefCell::new(None) };
}

/// The training result for Python: the exception that interrupted it, if one did.
fn finish(result: hyar::Result<hyar::experiment::run_dir::FinalScore>) -> PyResult<String> {
    let interrupt = INTERRUPT.with(|i| i.borrow_mut().take());
    match (result, interrupt) {
        (Err(_), Some(e)) => Err(e),
        (r, _) => Ok(serde_json::to_string(&r.map_err(value_error)?).expect("final.json serialises")),
    }
}

/// A built-in benchmark env, stepped from Python (parameters in [-1, 1], as the agents see
/// them). Rebuilt by `reseed`, so a Python env reset with a seed starts the same stream as the
/// Rust env made with that seed.
#[pyclass(module = "hyar._hyar")]
struct RawEnv {
    id: EnvId,
    options: EnvOptions,
    env: Env,
}

#[pymethods]
impl RawEnv {
    /// `RawEnv(name, seed, options_json=None)`: `name` as `hyar train --env` takes it,
    /// `options_json` the `[env_options]` keys as a JSON object.
    #[new]
    #[pyo3(signature = (name, seed, options_json=None))]
    fn new(name: &str, seed: u64, options_json: Option<&str>) -> PyResult<Self> {
        let id: EnvId = name.parse().map_err(value_error)?;
        let options: EnvOptions = match options_json {
            Some(text) => serde_json::from_str(text).map_err(|e| value_error(format!("env options: {e}")))?,
            None => EnvOptions::default(),
        };
        let env = Env::new(id, &options, seed).map_err(value_error)?;
        Ok(RawEnv { id, options, env })
    }

    /// Builds the env anew with noise stream `seed` and, if given, a fixed initial state (the
    /// JSON object `hyar env replay --init` takes) for every reset until the next `reseed`.
    /// A built env has started its first episode (`obs`), as the Rust env made with `seed` has.
    #[pyo3(signature = (seed, init_json=None))]
    fn reseed(&mut self, seed: u64, init_json: Option<&str>) -> PyResult<()> {
        let mut options = self.options.clone();
        options.init = match init_json {
            Some(text) => Some(serde_json::from_str::<EnvInit>(text).map_err(|e| value_error(format!("init: {e}")))?),
            None => self.options.init.clone(),
        };
        self.env = Env::new(self.id, &options, seed).map_err(value_error)?;
        Ok(())
    }

    /// The constructor's arguments for unpickling (the state follows in `__setstate__`).
    fn __getnewargs__(&self) -> (String, u64) {
        (self.id.to_string(), 0)
    }

    /// The whole env (its random stream included) as bytes, so an env pickles and deep-copies
    /// exactly.
    fn __getstate__<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let state = serde_json::to_vec(&(&self.options, &self.env)).expect("an env serialises");
        PyBytes::new(py, &state)
    }

    /// Restores what `__getstate__` wrote.
    fn __setstate__(&mut self, state: &[u8]) -> PyResult<()> {
        let (options, env): (EnvOptions, Env) =
            serde_json::from_slice(state).map_err(|e| value_error(format!("a pickled hyar env: {e}")))?;
        self.options = options;
        self.env = env;
        Ok(())
    }

    /// Starts an episode; returns its first observation.
    fn reset(&mut self) -> Vec<f64> {
        self.env.reset().to_vec()
    }

    /// One step: `(obs, reward, terminated, truncated, success, substeps)`. A refused action
    /// raises `ValueError` with the env's message and changes nothing.
    fn step(&mut self, k: usize, x: Vec<f64>) -> PyResult<(Vec<f64>, f64, bool, bool, bool, u32)> {
        let s = self.env.step(k, &x).map_err(value_error)?;
        Ok((
            self.env.obs().to_vec(),
            s.reward,
            s.terminated,
            s.truncated,
            s.success,
            s.substeps,
        ))
    }

    /// The current observation (after construction or `reseed`, the first episode's).
    fn obs(&self) -> Vec<f64> {
        self.env.obs().to_vec()
    }

    /// The random parts of the state after the last reset, as a JSON object (`init`).
    fn initial_state(&self) -> String {
        serde_json::to_string(&self.env.initial_state()).expect("an init serialises")
    }

    /// The env's name (`hard-move-4`, ...).
    #[getter]
    fn name(&self) -> String {
        self.id.to_string()
    }

    /// The observation's width.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// P_k for every discrete action k.
    #[getter]
    fn param_sizes(&self) -> Vec<usize> {
        self.env.action_space().param_sizes.clone()
    }

    /// Each parameter's raw range: its value at x = -1 and at x = +1, per discrete action.
    #[getter]
    fn param_ranges(&self) -> Vec<Vec<(f64, f64)>> {
        self.env.param_ranges()
    }

    /// "success rate" or "mean return": the paper's metric on this env.
    #[getter]
    fn metric(&self) -> &'static str {
        self.env.metric().name()
    }

    /// Whether the episode has ended (stepping again raises until `reset`).
    #[getter]
    fn episode_over(&self) -> bool {
        self.env.episode_over()
    }
}

/// Progress lines for a Python caller, at most one per `every` seconds (0: silent), and its
/// Ctrl-C: Python's signal handlers run at most every 0.2 s between episodes.
struct Lines {
    every: f64,
    last: Option<std::time::Instant>,
    checked: std::time::Instant,
}

impl Lines {
    fn every(secs: f64) -> Self {
        Lines {
            every: secs,
            last: None,
            checked: std::time::Instant::now(),
        }
    }
}

impl Observer for Lines {
    fn stop(&mut self) -> bool {
        if self.checked.elapsed().as_secs_f64() >= 0.2 {
            self.checked = std::time::Instant::now();
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                INTERRUPT.with(|i| *i.borrow_mut() = Some(e));
            }
        }
        INTERRUPT.with(|i| i.borrow().is_some())
    }

    fn episode(&mut self, run: RunView<'_>, _rec: &EpisodeRecord, steps_per_s: f64) {
        if self.every <= 0.0 || self.last.is_some_and(|t| t.elapsed().as_secs_f64() < self.every) {
            return;
        }
        self.last = Some(std::time::Instant::now());
        let eval = run
            .evals
            .last()
            .map_or("no evaluation yet".into(), |e| format!("eval {:.3}", e.score));
        eprintln!(
            "hyar: step {}/{} | episode {} | {steps_per_s:.0} steps/s | {eval}",
            run.total_steps, run.cfg.train.total_steps, run.episodes
        );
    }
}

/// Trains `algo` on the built-in env `env` into `out` (resuming what is there) with the
/// CLI's `overrides` (`key=value`, `profile=NAME`); returns final.json as a JSON string. The
/// GIL is released while it trains.
#[pyfunction]
#[pyo3(signature = (env, algo, seed, out, overrides, log_secs, threads=1))]
#[allow(clippy::too_many_arguments)]
fn train_builtin(
    py: Python<'_>,
    env: &str,
    algo: &str,
    seed: u64,
    out: PathBuf,
    overrides: Vec<String>,
    log_secs: f64,
    threads: usize,
) -> PyResult<String> {
    let id: EnvId = env.parse().map_err(value_error)?;
    let algo: Algo = algo.parse().map_err(value_error)?;
    let cfg = RunConfig::load_builtin(id, algo, seed, &overrides).map_err(value_error)?;
    let dir = RunDir::new(out).with_threads(threads).map_err(value_error)?;
    finish(py.detach(|| dir.train(cfg, &mut Lines::every(log_secs))))
}

/// Forks the run in `from` (its checkpoint kept at step `at`, or its last) into `out` under
/// `overrides` ([`RunDir::fork_from`]; resuming an interrupted fork) and trains it; returns its
/// final.json and fork.json as JSON strings. The GIL is released while it trains.
#[pyfunction]
#[pyo3(signature = (from, out, overrides, log_secs, threads=1, at=None))]
fn fork_builtin(
    py: Python<'_>,
    from: PathBuf,
    out: PathBuf,
    overrides: Vec<String>,
    log_secs: f64,
    threads: usize,
    at: Option<u64>,
) -> PyResult<(String, String)> {
    let dir = RunDir::new(out).with_threads(threads).map_err(value_error)?;
    let (cfg, rec) = dir.fork_from(&RunDir::new(from), at, &overrides).map_err(value_error)?;
    let fin = finish(py.detach(|| dir.train(cfg, &mut Lines::every(log_secs))))?;
    Ok((fin, serde_json::to_string(&rec).expect("fork.json serialises")))
}

/// A user's Gymnasium env, through its `hyar.custom.Adapter` (which maps the agents' [-1, 1]
/// to the env's Box bounds). Its first reset passes the seed the run derived for it; a
/// checkpoint holds it pickled, so a resumed run continues the env where it was.
struct PyEnv {
    adapter: Py<PyAny>,
    name: &'static str,
    space: ActionSpace,
    obs_dim: usize,
    metric: Metric,
    obs: Vec<f64>,
    over: bool,
    /// The seed of the next reset (only the first has one).
    seed: Option<u64>,
    /// A reset that raised, reported by the step after it (a reset cannot fail in the loop).
    failed: Option<String>,
}

/// What a checkpoint keeps of a [`PyEnv`].
#[derive(Serialize, Deserialize)]
struct PyEnvState {
    name: String,
    param_sizes: Vec<usize>,
    obs_dim: usize,
    metric: Metric,
    obs: Vec<f64>,
    over: bool,
    seed: Option<u64>,
    /// The adapter (and the env in it), pickled.
    pickle: Vec<u8>,
}

impl PyEnv {
    fn new(py: Python<'_>, adapter: Py<PyAny>, id: EnvId, metric: Metric, seed: u64) -> PyResult<Self> {
        let EnvId::Custom(name) = id else {
            return Err(value_error(format!("{id} is a built-in env")));
        };
        let a = adapter.bind(py);
        let param_sizes: Vec<usize> = a.getattr("param_sizes")?.extract()?;
        let obs_dim: usize = a.getattr("obs_dim")?.extract()?;
        Ok(PyEnv {
            adapter,
            name,
            space: ActionSpace { param_sizes },
            obs_dim,
            metric,
            obs: vec![0.0; obs_dim],
            over: true,
            seed: Some(seed),
            failed: None,
        })
    }

    fn failure(&self, e: PyErr) -> EnvError {
        // Ctrl-C inside the env's Python: the run stops and the caller gets it back.
        let interrupt = Python::attach(|py| !e.is_instance_of::<pyo3::exceptions::PyException>(py));
        if interrupt {
            INTERRUPT.with(|i| *i.borrow_mut() = Some(e));
            return EnvError::Failed {
                env: self.name,
                reason: "interrupted".into(),
            };
        }
        EnvError::Failed {
            env: self.name,
            reason: Python::attach(|py| {
                let tb = e.traceback(py).and_then(|t| t.format().ok()).unwrap_or_default();
                format!("the Python env raised {e}\n{tb}")
            }),
        }
    }
}

impl HybridEnv for PyEnv {
    fn name(&self) -> &'static str {
        self.name
    }
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn action_space(&self) -> &ActionSpace {
        &self.space
    }
    fn metric(&self) -> Metric {
        self.metric
    }
    fn reset(&mut self) -> &[f64] {
        let seed = self.seed.take();
        let got = Python::attach(|py| -> PyResult<Vec<f64>> {
            self.adapter.bind(py).call_method1("reset", (seed,))?.extract()
        });
        match got {
            Ok(obs) => {
                self.obs = obs;
                self.over = false;
                self.failed = None;
            }
            Err(e) => self.failed = Some(self.failure(e).to_string()),
        }
        &self.obs
    }
    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        if let Some(reason) = self.failed.take() {
            return Err(EnvError::Failed { env: self.name, reason });
        }
        if self.over {
            return Err(EnvError::EpisodeOver { env: self.name });
        }
        validate(self.name, &self.space, k, x)?;
        let got = Python::attach(|py| -> PyResult<(Vec<f64>, f64, bool, bool, bool)> {
            self.adapter.bind(py).call_method1("step", (k, x.to_vec()))?.extract()
        });
        let (obs, reward, terminated, truncated, success) = got.map_err(|e| self.failure(e))?;
        if obs.len() != self.obs_dim || !reward.is_finite() {
            return Err(EnvError::Failed {
                env: self.name,
                reason: format!(
                    "the Python env returned {} observation values and reward {reward}",
                    obs.len()
                ),
            });
        }
        self.obs = obs;
        self.over = terminated || truncated;
        Ok(Step {
            reward,
            terminated,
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

impl Serialize for PyEnv {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let pickle = Python::attach(|py| -> PyResult<Vec<u8>> {
            let dumps = py.import("pickle")?.getattr("dumps")?;
            dumps.call1((self.adapter.bind(py),))?.extract()
        })
        .map_err(|e| serde::ser::Error::custom(format!("pickling the env: {e}")))?;
        PyEnvState {
            name: self.name.to_string(),
            param_sizes: self.space.param_sizes.clone(),
            obs_dim: self.obs_dim,
            metric: self.metric,
            obs: self.obs.clone(),
            over: self.over,
            seed: self.seed,
            pickle,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for PyEnv {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let st = PyEnvState::deserialize(d)?;
        let EnvId::Custom(name) = EnvId::custom(&st.name).map_err(serde::de::Error::custom)? else {
            unreachable!("EnvId::custom makes custom ids only")
        };
        let adapter = Python::attach(|py| -> PyResult<Py<PyAny>> {
            let loads = py.import("pickle")?.getattr("loads")?;
            Ok(loads.call1((PyBytes::new(py, &st.pickle),))?.unbind())
        })
        .map_err(|e| serde::de::Error::custom(format!("unpickling the env: {e}")))?;
        Ok(PyEnv {
            adapter,
            name,
            space: ActionSpace {
                param_sizes: st.param_sizes,
            },
            obs_dim: st.obs_dim,
            metric: st.metric,
            obs: st.obs,
            over: st.over,
            seed: st.seed,
            failed: None,
        })
    }
}

impl TrainEnv for PyEnv {}

/// Trains `algo` on a user's Gymnasium env, given as two `hyar.custom.Adapter`s (training and
/// evaluation instances) under the run name `name`; returns final.json as a JSON string.
/// `metric` is "success rate" (the adapters' `info["success"]`) or "mean return".
#[pyfunction]
#[pyo3(signature = (adapter, eval_adapter, name, metric, algo, seed, out, overrides, log_secs, threads=1))]
#[allow(clippy::too_many_arguments)]
fn train_python(
    py: Python<'_>,
    adapter: Py<PyAny>,
    eval_adapter: Py<PyAny>,
    name: &str,
    metric: &str,
    algo: &str,
    seed: u64,
    out: PathBuf,
    overrides: Vec<String>,
    log_secs: f64,
    threads: usize,
) -> PyResult<String> {
    let metric = match metric {
        "success rate" => Metric::SuccessRate,
        "mean return" => Metric::MeanReturn,
        other => {
            return Err(value_error(format!(
                "metric {other:?}: expected \"success rate\" or \"mean return\""
            )));
        }
    };
    let algo: Algo = algo.parse().map_err(value_error)?;
    let cfg = RunConfig::for_custom(None, name, algo, seed, &overrides).map_err(value_error)?;
    let (train_seed, eval_seed) = env_seeds(seed);
    let env = PyEnv::new(py, adapter, cfg.env, metric, train_seed)?;
    let eval_env = PyEnv::new(py, eval_adapter, cfg.env, metric, eval_seed)?;
    let run = Run::with_envs(cfg, env, eval_env).map_err(value_error)?;
    let dir = RunDir::new(out).with_threads(threads).map_err(value_error)?;
    // Other Python threads run between the env's calls (each takes the GIL back); the env
    // is stepped on this thread, the updates on the pool.
    finish(py.detach(|| dir.train_run(run, &mut Lines::every(log_secs))))
}

/// A trained agent, acting greedily: `act(obs) -> (k, x)` with x in [-1, 1].
#[pyclass(module = "hyar._hyar", unsendable)]
struct Policy {
    agent: AnyAgent,
    obs_dim: usize,
    /// The run's env, its algorithm, its steps.
    #[pyo3(get)]
    env: String,
    #[pyo3(get)]
    algo: String,
    #[pyo3(get)]
    total_steps: u64,
    #[pyo3(get)]
    param_sizes: Vec<usize>,
}

#[pymethods]
impl Policy {
    /// The greedy action for `obs`: (k, its parameters in [-1, 1]).
    fn act(&mut self, obs: Vec<f64>) -> PyResult<(usize, Vec<f64>)> {
        self.check_obs(&obs)?;
        let (k, x) = self.agent.inner().act(&obs, false).map_err(value_error)?;
        Ok((k, x.to_vec()))
    }

    /// HyAR's latent action for `obs` (greedy): (k, e, z_x, predicted s' - s), e and z_x as
    /// the actor outputs them, the prediction from the representation's dynamics head.
    #[allow(clippy::type_complexity)]
    fn latent(&mut self, obs: Vec<f64>) -> PyResult<(usize, Vec<f32>, Vec<f32>, Vec<f32>)> {
        self.check_obs(&obs)?;
        let AnyAgent::Hyar(agent) = &mut self.agent else {
            return Err(value_error(format!(
                "{} has no latent actions: latent() is for hyar-td3 and hyar-ddpg runs",
                self.algo
            )));
        };
        let la = agent.latent_action(&obs).map_err(value_error)?;
        Ok((la.k, la.e, la.z, la.delta_hat))
    }
}

impl Policy {
    /// A ValueError unless `obs` is `obs_dim` finite values.
    fn check_obs(&self, obs: &[f64]) -> PyResult<()> {
        if obs.len() != self.obs_dim || obs.iter().any(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "{}: an observation is {} finite values; got {}",
                self.env,
                self.obs_dim,
                obs.len()
            )));
        }
        Ok(())
    }
}

/// The agent of the run in `run_dir`, from its last checkpoint (a built-in env's run, or a
/// Python env's: then its env is unpickled, so its class must be importable).
#[pyfunction]
fn load_policy(run_dir: PathBuf) -> PyResult<Policy> {
    let dir = RunDir::new(&run_dir);
    let cfg_path = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&cfg_path)
        .map_err(|e| value_error(format!("{}: {e}; is it a run directory?", cfg_path.display())))?;
    let cfg = RunConfig::from_toml(&text).map_err(value_error)?;
    fn policy<E: TrainEnv>(run: Run<E>) -> Policy {
        Policy {
            obs_dim: run.env().obs_dim(),
            param_sizes: run.env().action_space().param_sizes.clone(),
            env: run.cfg.env.to_string(),
            algo: run.cfg.algo.to_string(),
            total_steps: run.total_steps,
            agent: run.into_agent(),
        }
    }
    let p = if cfg.env.is_builtin() {
        policy(dir.load_checkpoint(None).map_err(value_error)?.0)
    } else {
        policy(dir.load_checkpoint_of::<PyEnv>(None).map_err(value_error)?.0)
    };
    Ok(p)
}

/// The extension module.
#[pymodule]
fn _hyar(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<RawEnv>()?;
    m.add_function(wrap_pyfunction!(train_builtin, m)?)?;
    m.add_function(wrap_pyfunction!(fork_builtin, m)?)?;
    m.add_function(wrap_pyfunction!(train_python, m)?)?;
    m.add_function(wrap_pyfunction!(load_policy, m)?)?;
    m.add_class::<Policy>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("FORKABLE", hyar::experiment::FORKABLE.to_vec())?;
    Ok(())
}
