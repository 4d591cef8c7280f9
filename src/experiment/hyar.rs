//! HyAR end to end (paper Algorithms 1 and 2; specs/algorithms.md 2.6-2.8 and 7), one episode
//! at a time so a driver can log, checkpoint and resume between episodes:
//!
//! 1. warm-up: uniform random hybrid actions fill the embedding buffer (not the RL buffer);
//! 2. pre-train the representation with the early stop, then LSC bounds and D_ref;
//! 3. per training episode: act in the latent space with decaying Gaussian noise, decode,
//!    store in both buffers, one latent TD3/DDPG update per env step (plus one at the episode
//!    start), evaluate every `eval_every` env steps; every 10 episodes from episode 1000 one VAE
//!    step and new LSC bounds.

use super::config::{Algo, EvalEnv, RunConfig};
use crate::agents::{
    HyarDdpg, HyarTd3, LatentActor, LatentBatch, LatentDims, LatentReplay, LatentTransition, TrainStats,
};
use crate::envs::{Env, HybridEnv, Metric};
use crate::error::{Error, Result};
use crate::nn::Module;
use crate::repr::{ActionRepr, LatentBounds, ReprBatch, ReprConfig};
use crate::rng::Rng;
use ndarray::{Array1, Array2};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The latent policy learner. Held once per run, so the size difference does not matter.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)]
pub enum LatentAgent {
    Td3(HyarTd3<f32>),
    Ddpg(HyarDdpg<f32>),
}

impl LatentAgent {
    fn actor_mut(&mut self) -> &mut LatentActor<f32> {
        match self {
            LatentAgent::Td3(a) => &mut a.actor,
            LatentAgent::Ddpg(a) => &mut a.actor,
        }
    }

    fn train(
        &mut self,
        batch: &LatentBatch<f32>,
        repr: &mut ActionRepr<f32>,
        bounds: &LatentBounds<f32>,
        d_ref: f64,
        rng: &mut Rng,
    ) -> Result<TrainStats> {
        match self {
            LatentAgent::Td3(a) => a.train(batch, repr, bounds, d_ref, rng),
            LatentAgent::Ddpg(a) => a.train(batch, repr, bounds, d_ref, rng),
        }
    }

    /// Gradient buffers are not checkpointed; size them again after loading.
    fn restore(&mut self) {
        let mut f = |p: &mut crate::nn::Param<f32>| p.restore_grad();
        match self {
            LatentAgent::Td3(a) => {
                a.actor.visit_mut(&mut f);
                a.actor_target.visit_mut(&mut f);
                a.critic.visit_mut(&mut f);
                a.critic_target.visit_mut(&mut f);
            }
            LatentAgent::Ddpg(a) => {
                a.actor.visit_mut(&mut f);
                a.actor_target.visit_mut(&mut f);
                a.critic.visit_mut(&mut f);
                a.critic_target.visit_mut(&mut f);
            }
        }
    }
}

/// One evaluation (specs 7): greedy policy, `eval_episodes` episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    pub total_steps: u64,
    pub episode: u64,
    pub mean_return: f64,
    pub success_rate: f64,
    pub mean_length: f64,
    /// Mean return of the last 100 training episodes (the paper's curve quantity).
    pub train_return_last100: f64,
    /// The env's metric: mean return (Platform) or success rate.
    pub score: f64,
}

/// What one training episode did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeRecord {
    pub episode: u64,
    pub total_steps: u64,
    pub length: u64,
    pub ret: f64,
    pub success: bool,
    pub sigma: f64,
    pub updates: u64,
    pub critic_loss: f64,
    pub actor_loss: f64,
    /// Fraction of relabelled discrete / continuous latents over this episode's updates.
    pub rsc_discrete: f64,
    pub rsc_continuous: f64,
    pub repr_loss: Option<f64>,
    pub evals: Vec<EvalRecord>,
}

/// Batch-1 acting buffers.
#[derive(Clone, Debug, Default)]
struct ActScratch {
    s: Array2<f32>,
    e: Array2<f32>,
    z: Array2<f32>,
    x: Vec<f64>,
    k: [usize; 1],
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HyarRun {
    pub cfg: RunConfig,
    env: Env,
    eval_env: Env,
    repr: ActionRepr<f32>,
    agent: LatentAgent,
    bounds: LatentBounds<f32>,
    d_ref: f64,
    rl: LatentReplay<f32>,
    embed: LatentReplay<f32>,
    rng_explore: Rng,
    rng_train: Rng,
    rng_repr: Rng,
    pub total_steps: u64,
    pub episodes: u64,
    pub evals: Vec<EvalRecord>,
    recent: VecDeque<f64>,
    /// Warm-up and pre-training done.
    pub prepared: bool,
    pub pretrain_steps: u64,
    #[serde(skip)]
    act: ActScratch,
    #[serde(skip)]
    batch: Option<LatentBatch<f32>>,
    #[serde(skip)]
    repr_batch: Option<LatentBatch<f32>>,
}

fn stream(seed: u64, label: u64) -> Rng {
    Rng::derive(seed, label)
}

impl HyarRun {
    pub fn new(cfg: RunConfig) -> Result<Self> {
        cfg.check()?;
        let seed = cfg.seed;
        let env = Env::new(cfg.env, &cfg.env_options, stream(seed, 1).next_seed())?;
        let eval_env = Env::new(cfg.env, &cfg.env_options, stream(seed, 2).next_seed())?;
        let space = env.action_space().clone();
        let (sd, k, x) = (env.obs_dim(), space.num_actions(), space.max_params().max(1));
        let r = &cfg.repr;
        let mut rc = ReprConfig::new(sd, k, x, r.embed_dim, r.latent_dim);
        rc.hidden = r.hidden;
        rc.fusion = r.fusion;
        rc.dynamics_head = r.dynamics_head;
        rc.loss = cfg.loss_weights();
        rc.lr = r.lr;
        rc.adam_reset = r.adam_reset;
        let mut init = stream(seed, 3);
        let repr = ActionRepr::new(rc, &mut init)?;
        let agent = match cfg.algo {
            Algo::HyarTd3 => LatentAgent::Td3(HyarTd3::new(cfg.td3.clone(), sd, r.embed_dim, r.latent_dim, &mut init)?),
            Algo::HyarDdpg => LatentAgent::Ddpg(HyarDdpg::new(
                cfg.ddpg.clone(),
                sd,
                r.embed_dim,
                r.latent_dim,
                &mut init,
            )?),
        };
        let dims = LatentDims {
            state: sd,
            param: x,
            embed: r.embed_dim,
            latent: r.latent_dim,
        };
        let embed_dims = LatentDims {
            embed: 0,
            latent: 0,
            ..dims
        };
        Ok(HyarRun {
            rl: LatentReplay::new(cfg.rl_buffer(), dims)?,
            embed: LatentReplay::new(cfg.train.embed_buffer, embed_dims)?,
            bounds: LatentBounds::identity(r.latent_dim),
            d_ref: 0.0,
            rng_explore: stream(seed, 4),
            rng_train: stream(seed, 5),
            rng_repr: stream(seed, 6),
            cfg,
            env,
            eval_env,
            repr,
            agent,
            total_steps: 0,
            episodes: 0,
            evals: Vec::new(),
            recent: VecDeque::new(),
            prepared: false,
            pretrain_steps: 0,
            act: ActScratch::default(),
            batch: None,
            repr_batch: None,
        })
    }

    /// After loading from a checkpoint: rebuild what is not stored (gradient buffers, caches).
    pub fn restore(&mut self) {
        self.repr.restore();
        self.agent.restore();
    }

    pub fn metric(&self) -> Metric {
        self.env.metric()
    }

    pub fn finished(&self) -> bool {
        self.total_steps >= self.cfg.train.total_steps
    }

    /// Stage 1 (specs 2.7): warm-up episodes, representation pre-training with the early stop,
    /// LSC bounds and D_ref. Returns the number of warm-up env steps.
    pub fn prepare(&mut self, mut on_progress: impl FnMut(&str, u64, u64)) -> Result<u64> {
        let mut rng = stream(self.cfg.seed, 7);
        let space = self.env.action_space().clone();
        let x_dim = self.rl.dims().param;
        let mut x = vec![0.0f64; x_dim];
        let mut x32 = Array1::<f32>::zeros(x_dim);
        let mut warm_steps = 0;
        let n = self.cfg.train.warmup_episodes;
        for ep in 0..n {
            let mut s = Array1::from_iter(self.env.reset().iter().map(|&v| v as f32));
            loop {
                // The CODE's random policy: uniform k, every parameter U(-1, 1).
                let k = rng.below(space.num_actions());
                for v in x.iter_mut() {
                    *v = rng.uniform() * 2.0 - 1.0;
                }
                let p = space.param_sizes[k];
                let step = self.env.step(k, &x[..p])?;
                warm_steps += 1;
                let s_next = Array1::from_iter(self.env.obs().iter().map(|&v| v as f32));
                // The executed parameters, zero-padded to X (specs 2.6).
                for (i, v) in x32.iter_mut().enumerate() {
                    *v = if i < p { x[i] as f32 } else { 0.0 };
                }
                self.push_embed(&s, k, &x32, &s_next)?;
                s = s_next;
                if step.done() {
                    break;
                }
            }
            if (ep + 1) % 500 == 0 || ep + 1 == n {
                on_progress("warm-up episodes", ep + 1, n);
            }
        }
        // Pre-train: at least `pretrain_steps`, then stop once the last 5 losses no longer
        // improve on the last 10 (at most 10 more steps).
        let min_steps = self.cfg.repr.pretrain_steps;
        let mut losses: Vec<f64> = Vec::new();
        for i in 0..min_steps + 10 {
            losses.push(self.repr_step()?);
            let l = losses.len();
            if (i + 1) % 250 == 0 {
                on_progress("representation pre-training", i + 1, min_steps);
            }
            if l as u64 >= min_steps.max(10) {
                let m5 = losses[l - 5..].iter().sum::<f64>() / 5.0;
                let m10 = losses[l - 10..].iter().sum::<f64>() / 10.0;
                if m5 + 1e-5 >= m10 {
                    break;
                }
            }
        }
        self.pretrain_steps = losses.len() as u64;
        self.refresh_bounds()?;
        self.prepared = true;
        Ok(warm_steps)
    }

    fn push_embed(&mut self, s: &Array1<f32>, k: usize, x: &Array1<f32>, s_next: &Array1<f32>) -> Result<()> {
        let empty = Array1::<f32>::zeros(0);
        self.embed.push(LatentTransition {
            s: s.view(),
            k,
            x: x.view(),
            e: empty.view(),
            z: empty.view(),
            r: 0.0,
            s_next: s_next.view(),
            terminal: false,
        })
    }

    /// One VAE step on a batch from the embedding buffer; returns the total loss.
    fn repr_step(&mut self) -> Result<f64> {
        let b = self.cfg.repr.batch_size;
        let dims = self.embed.dims();
        let batch = self.repr_batch.get_or_insert_with(|| LatentBatch::zeros(b, dims));
        self.embed.sample(&mut self.rng_repr, batch)?;
        let rb = ReprBatch {
            s: batch.s.view(),
            k: &batch.k,
            x: batch.x.view(),
            delta: batch.delta.view(),
        };
        Ok(self.repr.train_step(rb, &mut self.rng_repr)?.total)
    }

    /// LSC bounds and D_ref from fresh samples (specs 4).
    fn refresh_bounds(&mut self) -> Result<()> {
        let m = self.cfg.repr.lsc_samples;
        let mut big = LatentBatch::zeros(m, self.embed.dims());
        self.embed.sample(&mut self.rng_repr, &mut big)?;
        let rb = ReprBatch {
            s: big.s.view(),
            k: &big.k,
            x: big.x.view(),
            delta: big.delta.view(),
        };
        let (bounds, d_ref) = self
            .repr
            .latent_bounds(rb, self.cfg.repr.lsc_range_pct, &mut self.rng_repr)?;
        self.bounds = bounds;
        self.d_ref = d_ref;
        Ok(())
    }

    /// Exploration std for the current episode (specs 6.3).
    fn sigma(&self) -> f64 {
        let t = &self.cfg.train;
        if self.episodes >= t.sigma_decay_episodes {
            t.sigma_end
        } else {
            t.sigma_start - (t.sigma_start - t.sigma_end) * self.episodes as f64 / t.sigma_decay_episodes as f64
        }
    }

    /// Actor output + N(0, sigma^2) noise, clipped to [-1, 1], decoded (specs 3). Leaves the
    /// actor-space (e, z_a) in `act.e`, `act.z`, k in `act.k`, x (X wide) in `act.x`.
    fn act(&mut self, obs: &[f64], sigma: f64) -> Result<usize> {
        let (d1, d2) = (self.cfg.repr.embed_dim, self.cfg.repr.latent_dim);
        let a = &mut self.act;
        if a.s.ncols() != obs.len() {
            a.s = Array2::zeros((1, obs.len()));
            a.e = Array2::zeros((1, d1));
            a.z = Array2::zeros((1, d2));
        }
        for (d, &v) in a.s.iter_mut().zip(obs) {
            *d = v as f32;
        }
        let out = self.agent.actor_mut().forward(a.s.view())?;
        let mut noisy = |v: f32| -> f32 {
            let n = if sigma > 0.0 {
                self.rng_explore.normal() * sigma
            } else {
                0.0
            };
            (v as f64 + n).clamp(-1.0, 1.0) as f32
        };
        for j in 0..d1 {
            a.e[[0, j]] = noisy(out[[0, j]]);
        }
        for j in 0..d2 {
            a.z[[0, j]] = noisy(out[[0, d1 + j]]);
        }
        let x = self
            .repr
            .decode(a.s.view(), a.e.view(), a.z.view(), &self.bounds, &mut a.k)?;
        a.x.clear();
        a.x.extend(x.row(0).iter().map(|&v| v as f64));
        Ok(a.k[0])
    }

    fn update(&mut self, acc: &mut EpisodeRecord) -> Result<()> {
        let b = self.cfg.train.batch_size;
        let dims = self.rl.dims();
        let batch = self.batch.get_or_insert_with(|| LatentBatch::zeros(b, dims));
        self.rl.sample(&mut self.rng_train, batch)?;
        let st = self
            .agent
            .train(batch, &mut self.repr, &self.bounds, self.d_ref, &mut self.rng_train)?;
        acc.updates += 1;
        acc.critic_loss += st.critic_loss;
        acc.actor_loss += st.actor_loss.unwrap_or(0.0);
        acc.rsc_discrete += st.discrete_relabelled as f64 / b as f64;
        acc.rsc_continuous += st.continuous_relabelled as f64 / b as f64;
        Ok(())
    }

    /// One training episode (specs 7's loop body).
    pub fn train_episode(&mut self) -> Result<EpisodeRecord> {
        if !self.prepared {
            return Err(Error::config("run", "prepare() must run before training"));
        }
        let sigma = self.sigma();
        let t = self.cfg.train.clone();
        let space = self.env.action_space().clone();
        let mut rec = EpisodeRecord {
            episode: self.episodes + 1,
            sigma,
            ..Default::default()
        };
        let mut s = Array1::from_iter(self.env.reset().iter().map(|&v| v as f32));
        let obs = s.iter().map(|&v| v as f64).collect::<Vec<_>>();
        let mut k = self.act(&obs, sigma)?;
        if t.update_at_episode_start && self.total_steps >= t.learning_starts {
            self.update(&mut rec)?;
        }
        let x_dim = self.rl.dims().param;
        let mut x32 = Array1::<f32>::zeros(x_dim);
        loop {
            self.total_steps += 1;
            let p = space.param_sizes[k];
            for (i, v) in x32.iter_mut().enumerate() {
                *v = if i < p { self.act.x[i] as f32 } else { 0.0 };
            }
            let step = self.env.step(k, &self.act.x[..p])?;
            rec.length += 1;
            rec.ret += step.reward;
            rec.success |= step.success;
            let s_next = Array1::from_iter(self.env.obs().iter().map(|&v| v as f32));
            let terminal = step.terminated || (step.truncated && self.env.truncation_is_terminal());
            let e = Array1::from_iter(self.act.e.iter().copied());
            let z = Array1::from_iter(self.act.z.iter().copied());
            self.rl.push(LatentTransition {
                s: s.view(),
                k,
                x: x32.view(),
                e: e.view(),
                z: z.view(),
                r: step.reward as f32,
                s_next: s_next.view(),
                terminal,
            })?;
            self.push_embed(&s, k, &x32, &s_next)?;
            s = s_next;
            let done = step.done();
            if !done {
                let obs: Vec<f64> = s.iter().map(|&v| v as f64).collect();
                k = self.act(&obs, sigma)?;
            }
            if self.total_steps >= t.learning_starts {
                self.update(&mut rec)?;
            }
            if self.total_steps.is_multiple_of(t.eval_every) {
                let shared = t.eval_env == EvalEnv::Shared;
                if shared && !done {
                    self.finish_greedily(&mut rec)?;
                }
                let ev = self.evaluate(shared)?;
                rec.evals.push(ev);
                if shared {
                    break;
                }
            }
            if done || self.finished() {
                break;
            }
        }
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
        // Stage 2 representation updates (specs 2.8).
        let r = &self.cfg.repr;
        if r.update_every_episodes > 0
            && self.episodes.is_multiple_of(r.update_every_episodes)
            && self.episodes >= r.update_start_episode
        {
            rec.repr_loss = Some(self.repr_step()?);
            self.refresh_bounds()?;
        }
        Ok(rec)
    }

    /// The CODE's shared-env evaluation first plays the interrupted episode out greedily.
    fn finish_greedily(&mut self, rec: &mut EpisodeRecord) -> Result<()> {
        let space = self.env.action_space().clone();
        while !self.env.episode_over() {
            let obs = self.env.obs().to_vec();
            let k = self.act(&obs, 0.0)?;
            let step = self.env.step(k, &self.act.x[..space.param_sizes[k]])?;
            rec.ret += step.reward;
            rec.success |= step.success;
        }
        Ok(())
    }

    /// Greedy evaluation (specs 7) on the eval env (or the training env when shared).
    pub fn evaluate(&mut self, shared: bool) -> Result<EvalRecord> {
        let n = self.cfg.train.eval_episodes;
        let space = self.env.action_space().clone();
        let (mut ret_sum, mut wins, mut steps) = (0.0, 0usize, 0u64);
        for _ in 0..n {
            let env = if shared { &mut self.env } else { &mut self.eval_env };
            env.reset();
            loop {
                let obs = if shared {
                    self.env.obs().to_vec()
                } else {
                    self.eval_env.obs().to_vec()
                };
                let k = self.act(&obs, 0.0)?;
                let env = if shared { &mut self.env } else { &mut self.eval_env };
                let step = env.step(k, &self.act.x[..space.param_sizes[k]])?;
                ret_sum += step.reward;
                steps += 1;
                if step.done() {
                    wins += usize::from(step.success);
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

    pub fn warmup_transitions(&self) -> usize {
        self.embed.len()
    }
}

trait NextSeed {
    fn next_seed(&mut self) -> u64;
}

impl NextSeed for Rng {
    fn next_seed(&mut self) -> u64 {
        use rand::RngCore;
        self.next_u64()
    }
}
