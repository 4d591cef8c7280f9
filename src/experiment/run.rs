//! One run = (env, algorithm, config, seed), advanced one training episode at a time so a
//! driver can log, checkpoint and resume between episodes. The loop is the CODE's (algorithms spec 7),
//! written once for every algorithm:
//!
//! ```text
//! warm-up episodes with the uniform random policy (if the agent wants them), then prepare
//! per episode: reset; act; [episode-start update]
//!   per step: env step -> observe -> act on s' -> update; every `eval_every` steps evaluate
//! after the episode: the agent's episode-end hook (HyAR: VAE step + new LSC bounds)
//! ```
//!
//! A run holds its envs by type, `Run<E>`: the built-in benchmarks (`Run<Env>`, from the
//! config alone) or any [`HybridEnv`] of the user's (`Run::with_envs`), with no cost for the
//! built-in ones' dispatch.
//!
//! The agent's training work (its updates and episode hooks) can run on a rayon pool of several
//! threads ([`Run::set_threads`]): the products split over the batch, Adam over its elements,
//! with the same bits for any thread count. Acting and the envs stay on the caller's thread
//! (a Python env is stepped where Python called from).

use super::config::{EvalEnv, RunConfig};
use crate::agents::hyar::LearnerConfig;
pub use crate::agents::registry::AnyAgent;
use crate::agents::{Experience, TrainStats};
use crate::envs::{Env, EnvInit, HybridEnv, Metric};
use crate::error::{Error, Result};
use crate::rng::Rng;
use rand::RngCore;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

/// The noise seeds of a run's training and evaluation envs, streams 1 and 2 of the run seed
/// (what [`Run::new`] gives the built-in envs; a custom env's run should seed its two
/// instances with them too, so each run seed gets its own env streams).
pub fn env_seeds(seed: u64) -> (u64, u64) {
    (Rng::derive(seed, 1).next_u64(), Rng::derive(seed, 2).next_u64())
}

/// The env steps of a run's random warm-up (HyAR's; the baselines have none), which the RL
/// budget does not count: the same episodes [`Run::prepare`] plays, replayed on a fresh env
/// without an agent.
pub fn warmup_steps(cfg: &RunConfig) -> Result<u64> {
    if !cfg.algo.is_hyar() {
        return Ok(0);
    }
    let mut env = Env::new(cfg.env, &cfg.env_options, env_seeds(cfg.seed).0)?;
    random_episodes(
        &mut env,
        cfg.seed,
        cfg.hyar.warmup_episodes,
        &mut |_| Ok(()),
        &mut |_, _, _| (),
    )
}

/// `episodes` episodes of the uniform random policy (uniform k, every parameter U(-1, 1)) on
/// `env`, each transition handed to `visit`; returns the env steps taken.
fn random_episodes<E: HybridEnv>(
    env: &mut E,
    seed: u64,
    episodes: u64,
    visit: &mut dyn FnMut(&Experience) -> Result<()>,
    progress: &mut dyn FnMut(&str, u64, u64),
) -> Result<u64> {
    let mut rng = Rng::derive(seed, 7);
    let sizes = env.action_space().param_sizes.clone();
    let mut x = vec![0.0f64; sizes.iter().copied().max().unwrap_or(0)];
    let mut steps = 0;
    for ep in 0..episodes {
        let mut s = env.reset().to_vec();
        loop {
            let k = rng.below(sizes.len());
            for v in x.iter_mut() {
                *v = rng.uniform() * 2.0 - 1.0;
            }
            let step = env.step(k, &x[..sizes[k]])?;
            steps += 1;
            let s_next = env.obs();
            visit(&Experience {
                s: &s,
                k,
                x: &x[..sizes[k]],
                r: step.reward,
                s_next,
                terminal: step.terminated,
                done: step.done(),
            })?;
            s.clear();
            s.extend_from_slice(s_next);
            if step.done() {
                break;
            }
        }
        if (ep + 1) % 500 == 0 || ep + 1 == episodes {
            progress("warm-up episodes", ep + 1, episodes);
        }
    }
    Ok(steps)
}

/// One evaluation (algorithms spec 7): greedy policy, `eval_episodes` episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// RL env steps when it ran.
    pub total_steps: u64,
    /// Training episodes finished when it ran.
    pub episode: u64,
    /// Mean undiscounted return of its episodes.
    pub mean_return: f64,
    /// Fraction of its episodes flagged successful.
    pub success_rate: f64,
    /// Mean episode length in agent steps.
    pub mean_length: f64,
    /// Mean return of the last 100 training episodes (the paper's curve quantity).
    pub train_return_last100: f64,
    /// The env's metric: mean return (Platform) or success rate.
    pub score: f64,
}

/// One evaluation episode as played: enough to replay it (`hyar env replay --init`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EvalEpisode {
    /// The random parts of its initial state ([`Env::initial_state`]).
    pub init: crate::envs::EnvInit,
    /// Each step's discrete action and its parameters in [-1, 1].
    pub actions: Vec<(usize, Vec<f64>)>,
    /// The episode's undiscounted return.
    #[serde(rename = "return")]
    pub ret: f64,
    /// The env's success flag at its end.
    pub success: bool,
    /// The observation the episode ended on.
    pub final_obs: Vec<f64>,
}

/// What one training episode did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeRecord {
    /// Its number (1-based).
    pub episode: u64,
    /// RL env steps after it.
    pub total_steps: u64,
    /// Its length in agent steps.
    pub length: u64,
    /// Its undiscounted return.
    pub ret: f64,
    /// The env's success flag at its end.
    pub success: bool,
    /// Training calls made during it.
    pub updates: u64,
    /// Mean critic loss over them.
    pub critic_loss: f64,
    /// Mean actor loss over them (a call that did not step the actor counts 0).
    pub actor_loss: f64,
    /// Fraction of relabelled discrete / continuous latents over this episode's updates.
    pub rsc_discrete: f64,
    /// The continuous part's fraction (see `rsc_discrete`).
    pub rsc_continuous: f64,
    /// The representation loss, when the episode-end hook trained it.
    pub repr_loss: Option<f64>,
    /// The evaluations that fell due during it.
    pub evals: Vec<EvalRecord>,
}

impl EpisodeRecord {
    fn add(&mut self, st: Option<TrainStats>, batch: usize) {
        if let Some(st) = st {
            self.updates += 1;
            self.critic_loss += st.critic_loss;
            self.actor_loss += st.actor_loss.unwrap_or(0.0);
            self.rsc_discrete += st.discrete_relabelled as f64 / batch as f64;
            self.rsc_continuous += st.continuous_relabelled as f64 / batch as f64;
        }
    }
}

/// One run in memory: its config, envs and agent, advanced an episode at a time. `E` is the
/// env type: the built-in benchmarks' [`Env`] by default, or a user's own.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Run<E = Env> {
    /// Not in the binary state: a checkpoint stores the config as TOML beside it, so adding
    /// config keys (with defaults) keeps older checkpoints loadable.
    #[serde(skip, default = "RunConfig::placeholder")]
    pub cfg: RunConfig,
    env: E,
    eval_env: E,
    agent: AnyAgent,
    /// RL env steps so far.
    pub total_steps: u64,
    /// Training episodes so far.
    pub episodes: u64,
    /// Every evaluation so far.
    pub evals: Vec<EvalRecord>,
    recent: VecDeque<f64>,
    /// Warm-up and preparation done.
    pub prepared: bool,
    /// Where the agent's training work runs (none: on the caller's thread). Not part of the
    /// run's state: the numbers are the same for any thread count.
    #[serde(skip)]
    pool: Option<Arc<rayon::ThreadPool>>,
}

/// The settings a fork may change ([`Run::reconfigure`]): the step budget, the evaluations'
/// cadence, size and scoring window, HyAR's exploration schedule, its learner's Adam and
/// soft-update rates, TD3's target smoothing and actor delay, and its actor update rule
/// (HyAR-TD3's `[td3]`, HyAR-DDPG's `[ddpg]`, twin critic or not: the single critic refuses
/// the TD3 parts) and its representation's rate, refresh cadence and LSC range. Everything else
/// is fixed by what the run has built (networks, optimizers and buffers sized and trained under
/// it).
pub const FORKABLE: [&str; 26] = [
    "train.total_steps",
    "train.eval_every",
    "train.eval_episodes",
    "train.final_evals",
    "hyar.sigma_start",
    "hyar.sigma_end",
    "hyar.sigma_decay_episodes",
    "td3.actor_lr",
    "td3.critic_lr",
    "td3.tau",
    "td3.tau_actor",
    "td3.policy_noise",
    "td3.noise_clip",
    "td3.policy_freq",
    "td3.actor_update",
    "ddpg.actor_lr",
    "ddpg.critic_lr",
    "ddpg.tau_actor",
    "ddpg.tau_critic",
    "ddpg.policy_noise",
    "ddpg.noise_clip",
    "ddpg.policy_freq",
    "ddpg.actor_update",
    "repr.lr",
    "repr.update_every_episodes",
    "repr.lsc_range_pct",
];

/// One setting a fork changed, with its value before and after (as TOML writes them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Change {
    /// The dotted key, e.g. `hyar.sigma_end`.
    pub key: String,
    /// Its value in the run forked from.
    pub from: String,
    /// Its value in the fork.
    pub to: String,
}

/// The value at a dotted key of a config table, as TOML writes it (empty if there is none).
fn toml_at(table: &toml::Table, key: &str) -> String {
    let mut parts = key.split('.').peekable();
    let mut node = table;
    while let Some(p) = parts.next() {
        match (node.get(p), parts.peek()) {
            (Some(toml::Value::Table(t)), Some(_)) => node = t,
            (Some(v), None) => return v.to_string(),
            _ => break,
        }
    }
    String::new()
}

/// What an observer sees of a run after each episode, whatever its env type.
#[derive(Clone, Copy, Debug)]
pub struct RunView<'a> {
    /// The run's config.
    pub cfg: &'a RunConfig,
    /// RL env steps so far.
    pub total_steps: u64,
    /// Training episodes so far.
    pub episodes: u64,
    /// Every evaluation so far.
    pub evals: &'a [EvalRecord],
}

impl Run<Env> {
    /// A new run on a built-in env (both envs and the agent built from `cfg`, nothing played
    /// yet): the training env seeded from stream 1 of the run seed, the evaluation env from
    /// stream 2.
    pub fn new(cfg: RunConfig) -> Result<Self> {
        cfg.check()?;
        let (train_seed, eval_seed) = env_seeds(cfg.seed);
        let env = Env::new(cfg.env, &cfg.env_options, train_seed)?;
        let eval_env = Env::new(cfg.env, &cfg.env_options, eval_seed)?;
        Self::with_envs(cfg, env, eval_env)
    }

    /// [`Run::evaluate`], handing every episode played to `trace` (its initial state, actions
    /// and outcome) as it ends.
    pub fn evaluate_traced(&mut self, shared: bool, trace: &mut dyn FnMut(&EvalEpisode)) -> Result<EvalRecord> {
        self.play_evaluation(shared, Some((trace, Env::initial_state)))
    }
}

/// An evaluation's trace: where each episode goes, and how to read its initial state.
type Trace<'a, E> = (&'a mut dyn FnMut(&EvalEpisode), fn(&E) -> EnvInit);

impl<E: HybridEnv> Run<E> {
    /// A new run on envs of the caller's: `env` to train on, `eval_env` (a second instance,
    /// seeded apart) to evaluate on; the agent is built from `cfg` for their sizes. Both
    /// must have the same observation width and action space; a custom env's run needs a
    /// config made for it ([`RunConfig::for_custom`](super::config::RunConfig::for_custom)).
    pub fn with_envs(cfg: RunConfig, env: E, eval_env: E) -> Result<Self> {
        cfg.check()?;
        // The env must be the config's: by name (a built-in id names its family, "hard-move"
        // for "hard-move-4") and, for a built-in id, by K.
        let named = match cfg.env {
            crate::envs::EnvId::Custom(name) => env.name() == name,
            id => {
                id.to_string().starts_with(env.name())
                    && id.discrete_actions() == Some(env.action_space().num_actions())
            }
        };
        if !named {
            return Err(Error::config(
                "env",
                format!(
                    "the config is for env \"{}\", the env given is {:?} with {} discrete actions",
                    cfg.env,
                    env.name(),
                    env.action_space().num_actions()
                ),
            ));
        }
        if env.obs_dim() != eval_env.obs_dim() || env.action_space() != eval_env.action_space() {
            return Err(Error::config(
                "env",
                format!(
                    "{}: the evaluation env differs from the training env (observation width {} vs {}, \
                     parameter counts {:?} vs {:?})",
                    env.name(),
                    env.obs_dim(),
                    eval_env.obs_dim(),
                    env.action_space().param_sizes,
                    eval_env.action_space().param_sizes
                ),
            ));
        }
        let space = env.action_space();
        if space.num_actions() == 0 {
            return Err(Error::config(
                "env",
                format!("{}: the action space has no discrete action", env.name()),
            ));
        }
        let sizes = space.param_sizes.clone();
        let agent = AnyAgent::new(&cfg.agent_context(env.obs_dim(), &sizes))?;
        Ok(Run {
            cfg,
            env,
            eval_env,
            agent,
            total_steps: 0,
            episodes: 0,
            evals: Vec::new(),
            recent: VecDeque::new(),
            prepared: false,
            pool: None,
        })
    }

    /// How its evaluation episodes choose actions ("greedy", or HPPO's "sampled-policy").
    pub fn eval_policy(&self) -> &'static str {
        self.agent.get().eval_policy()
    }

    /// Its progress, as observers see it.
    pub fn view(&self) -> RunView<'_> {
        RunView {
            cfg: &self.cfg,
            total_steps: self.total_steps,
            episodes: self.episodes,
            evals: &self.evals,
        }
    }

    /// Run the agent's training work (updates, episode hooks) on `threads` threads: 1 (the
    /// default) keeps it on the caller's thread; more start a rayon pool of that size. Every
    /// thread count gives the same numbers. The representation pre-training after the warm-up
    /// stays on the caller's thread (it reports progress there; about 10 s of a run).
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        self.pool = match threads {
            0 => return Err(Error::config("threads", "must be at least 1, got 0")),
            1 => None,
            n => {
                let pool = crate::nn::par::pool(n)
                    .map_err(|e| Error::config("threads", format!("could not start {n} threads: {e}")))?;
                Some(Arc::new(pool))
            }
        };
        Ok(())
    }

    /// The thread count its training work runs on.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// `f` on the agent, on the run's pool if it has one.
    fn train_on_pool<R: Send>(&mut self, f: impl FnOnce(&mut AnyAgent) -> R + Send) -> R {
        let agent = &mut self.agent;
        match &self.pool {
            Some(pool) => crate::nn::par::install(pool, || f(agent)),
            None => f(agent),
        }
    }

    /// After loading from a checkpoint.
    pub fn restore(&mut self) {
        self.agent.inner().restore();
    }

    /// Continues under `cfg` from here on: the start of a fork. `cfg` may differ from the
    /// run's config in the [`FORKABLE`] settings the algorithm reads and in the checkpoint
    /// cadences only; anything else (a key of a section it never reads included, which would
    /// change nothing) is refused, naming the key, with the run unchanged. Returns the settings
    /// changed, in key order.
    pub fn reconfigure(&mut self, cfg: RunConfig) -> Result<Vec<Change>> {
        if let Some(k) = self.cfg.unread_differences(&cfg).first() {
            return Err(Error::config(
                k.as_str(),
                format!("is a setting {} does not read: the fork would change nothing", cfg.algo),
            ));
        }
        let keys = self.cfg.differences(&cfg);
        if let Some(k) = keys.iter().find(|k| !FORKABLE.contains(&k.as_str())) {
            return Err(Error::config(
                k.as_str(),
                format!(
                    "a fork continues the run's state, which fixes this setting; a fork may change {}",
                    FORKABLE.join(", ")
                ),
            ));
        }
        // Only HyAR reads the sections of the agent's forkable keys (the check above).
        if let AnyAgent::Hyar(a) = &mut self.agent
            && keys.iter().any(|k| !k.starts_with("train."))
        {
            let learner = LearnerConfig::of(cfg.algo, &cfg.sections());
            a.reconfigure(&cfg.hyar, &cfg.repr, &learner)?;
        }
        let (old, new) = (self.cfg.identity(), cfg.identity());
        let changes = keys
            .into_iter()
            .map(|key| Change {
                from: toml_at(&old, &key),
                to: toml_at(&new, &key),
                key,
            })
            .collect();
        self.cfg = cfg;
        Ok(changes)
    }

    /// The paper's metric on its env.
    pub fn metric(&self) -> Metric {
        self.env.metric()
    }

    /// Whether the RL budget (`train.total_steps`) is spent.
    pub fn finished(&self) -> bool {
        self.total_steps >= self.cfg.train.total_steps
    }

    /// The agent, for inspection.
    pub fn agent(&self) -> &AnyAgent {
        &self.agent
    }

    /// The agent and the evaluation env together, for analyses that drive the trained agent
    /// themselves (`experiment::tsne`). Playing moves the eval env's stream: a run trained on
    /// after it would not be the run its checkpoint continues.
    pub fn agent_and_eval_env(&mut self) -> (&mut AnyAgent, &mut E) {
        (&mut self.agent, &mut self.eval_env)
    }

    /// The training env, for inspection.
    pub fn env(&self) -> &E {
        &self.env
    }

    /// The agent, taken out of the run (a trained policy to act with).
    pub fn into_agent(self) -> AnyAgent {
        self.agent
    }

    /// The agent's warm-up (algorithms spec 2.7: uniform k, every parameter U(-1, 1), not counted in the
    /// RL budget) and preparation. Returns the number of warm-up env steps.
    pub fn prepare(&mut self, progress: &mut dyn FnMut(&str, u64, u64)) -> Result<u64> {
        let agent = self.agent.inner();
        let n = agent.warmup_episodes();
        let warm_steps = random_episodes(
            &mut self.env,
            self.cfg.seed,
            n,
            &mut |e| agent.observe_warmup(e),
            progress,
        )?;
        agent.finish_warmup(progress)?;
        self.prepared = true;
        Ok(warm_steps)
    }

    /// One training episode.
    pub fn train_episode(&mut self) -> Result<EpisodeRecord> {
        if !self.prepared {
            return Err(Error::config("run", "prepare() must run before training"));
        }
        // RSC's relabel counts are per HyAR batch (the other agents report none).
        let relabel_batch = self.cfg.hyar.batch_size;
        let mut rec = EpisodeRecord {
            episode: self.episodes + 1,
            ..Default::default()
        };
        let mut s = self.env.reset().to_vec();
        let agent = self.agent.inner();
        let (mut k, x) = agent.act(&s, true)?;
        let mut x = x.to_vec();
        let t = self.total_steps;
        rec.add(self.train_on_pool(|a| a.inner().episode_start(t))?, relabel_batch);
        loop {
            self.total_steps += 1;
            let step = self.env.step(k, &x)?;
            rec.length += 1;
            rec.ret += step.reward;
            rec.success |= step.success;
            // Platform's time limit counts as terminal for the learner, as in the CODE (environments spec 2.3).
            let terminal = step.terminated || (step.truncated && self.env.truncation_is_terminal());
            let agent = self.agent.inner();
            agent.observe(&Experience {
                s: &s,
                k,
                x: &x,
                r: step.reward,
                s_next: self.env.obs(),
                terminal,
                done: step.done(),
            })?;
            s.clear();
            s.extend_from_slice(self.env.obs());
            if !step.done() {
                let (k2, x2) = agent.act(&s, true)?;
                k = k2;
                x.clear();
                x.extend_from_slice(x2);
            }
            let t = self.total_steps;
            rec.add(self.train_on_pool(|a| a.inner().update(t))?, relabel_batch);
            let shared_eval = self.evaluate_if_due(&mut rec, step.done())?;
            if shared_eval || step.done() || self.finished() {
                break;
            }
        }
        self.end_episode(rec)
    }

    /// Evaluates when the step count reaches a multiple of `eval_every`. Returns whether the
    /// training episode ends here: the CODE's shared-env evaluation takes over the env, so the
    /// interrupted episode is first played out greedily and not continued.
    fn evaluate_if_due(&mut self, rec: &mut EpisodeRecord, done: bool) -> Result<bool> {
        let t = &self.cfg.train;
        if !self.total_steps.is_multiple_of(t.eval_every) {
            return Ok(false);
        }
        let shared = t.eval_env == EvalEnv::Shared;
        if shared && !done {
            self.finish_greedily(rec)?;
        }
        let ev = self.evaluate(shared)?;
        rec.evals.push(ev);
        Ok(shared)
    }

    /// The episode's bookkeeping: counts, the recent-return window, per-update means of the
    /// agent's statistics, and the agent's end-of-episode work (HyAR's representation refresh).
    fn end_episode(&mut self, mut rec: EpisodeRecord) -> Result<EpisodeRecord> {
        self.episodes += 1;
        rec.total_steps = self.total_steps;
        if self.recent.len() == 100 {
            self.recent.pop_front();
        }
        self.recent.push_back(rec.ret);
        if rec.updates > 0 {
            let u = rec.updates as f64;
            rec.critic_loss /= u;
            rec.actor_loss /= u;
            rec.rsc_discrete /= u;
            rec.rsc_continuous /= u;
        }
        let episodes = self.episodes;
        rec.repr_loss = self.train_on_pool(|a| a.inner().episode_end(episodes))?;
        Ok(rec)
    }

    /// The CODE's shared-env evaluation first plays the interrupted episode out greedily
    /// (nothing stored, no updates).
    fn finish_greedily(&mut self, rec: &mut EpisodeRecord) -> Result<()> {
        while !self.env.episode_over() {
            let (k, x) = self.agent.inner().act(self.env.obs(), false)?;
            let step = self.env.step(k, x)?;
            rec.ret += step.reward;
            rec.success |= step.success;
        }
        Ok(())
    }

    /// Greedy evaluation (algorithms spec 7) on the eval env (or the training env when shared).
    pub fn evaluate(&mut self, shared: bool) -> Result<EvalRecord> {
        self.play_evaluation(shared, None)
    }

    /// The evaluation episodes; only a trace records their actions (none is kept otherwise, so
    /// training's evaluations allocate nothing per step).
    fn play_evaluation(&mut self, shared: bool, mut trace: Option<Trace<'_, E>>) -> Result<EvalRecord> {
        let n = self.cfg.train.eval_episodes;
        let (mut ret_sum, mut wins, mut steps) = (0.0, 0usize, 0u64);
        let env = if shared { &mut self.env } else { &mut self.eval_env };
        let agent = self.agent.inner();
        let mut obs = Vec::new();
        let mut ep = EvalEpisode::default();
        for _ in 0..n {
            obs.clear();
            obs.extend_from_slice(env.reset());
            if let Some((_, initial_state)) = &trace {
                ep.init = initial_state(env);
                ep.actions.clear();
                ep.ret = 0.0;
            }
            loop {
                let (k, x) = agent.act(&obs, false)?;
                if trace.is_some() {
                    ep.actions.push((k, x.to_vec()));
                }
                let step = env.step(k, x)?;
                obs.clear();
                obs.extend_from_slice(env.obs());
                ret_sum += step.reward;
                ep.ret += step.reward;
                steps += 1;
                if step.done() {
                    wins += usize::from(step.success);
                    if let Some((t, _)) = trace.as_mut() {
                        ep.success = step.success;
                        ep.final_obs.clone_from(&obs);
                        t(&ep);
                    }
                    break;
                }
            }
        }
        let nf = n as f64;
        let mean_return = ret_sum / nf;
        let success_rate = wins as f64 / nf;
        let rec = EvalRecord {
            total_steps: self.total_steps,
            episode: self.episodes,
            mean_return,
            success_rate,
            mean_length: steps as f64 / nf,
            train_return_last100: if self.recent.is_empty() {
                f64::NAN
            } else {
                self.recent.iter().sum::<f64>() / self.recent.len() as f64
            },
            score: match self.env.metric() {
                Metric::MeanReturn => mean_return,
                Metric::SuccessRate => success_rate,
            },
        };
        self.evals.push(rec.clone());
        Ok(rec)
    }

    /// Mean score of the last `final_evals` evaluations.
    pub fn final_score(&self) -> Option<f64> {
        let k = self.cfg.train.final_evals.min(self.evals.len());
        if k == 0 {
            return None;
        }
        Some(self.evals[self.evals.len() - k..].iter().map(|e| e.score).sum::<f64>() / k as f64)
    }
}
