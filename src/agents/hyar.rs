//! The HyAR agent (paper Algorithms 1 and 2; algorithms spec 2-7): a hybrid action
//! representation (embedding table + conditional VAE with a dynamics head) and a latent TD3 or
//! DDPG policy acting in its space.
//!
//! - warm-up transitions fill the embedding buffer; the representation is pre-trained with the
//!   early stop, then LSC bounds and D_ref come from 5000 samples;
//! - acting: actor output + N(0, sigma^2) (sigma 1.0 -> 0.1 over 1000 episodes), clipped, decoded
//!   to (k, x_k) by the nearest embedding and the decoder (Eq. 6);
//! - one latent TD3/DDPG update per env step plus one at every episode start, each critic batch
//!   relabelled by RSC;
//! - every 10 episodes from episode 1000: one VAE step and new LSC bounds.

use crate::agents::agent::{Experience, HybridAgent};
use crate::agents::registry::{AgentContext, Algo, BuildAgent, Sections};
use crate::agents::replay::StoreRows;
use crate::agents::schedule::LinearDecay;
use crate::agents::{
    Critic, Ddpg, DdpgConfig, LatentActor, LatentBatch, LatentDims, LatentReplay, LatentTransition, Rsc, Td3,
    Td3Config, TrainStats,
};
use crate::error::{Error, Result};
use crate::repr::{ActionRepr, LatentBounds, ReprBatch, ReprConfig, ReprDims};
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{Array1, Array2, ArrayView2};
use serde::{Deserialize, Serialize};

/// The latent policy learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum LearnerConfig {
    /// TD3 (HyAR-TD3).
    Td3(Td3Config),
    /// DDPG (HyAR-DDPG).
    Ddpg(DdpgConfig),
}

impl LearnerConfig {
    /// The section `algo` reads for its learner: `[td3]` for HyAR-TD3, `[ddpg]` for HyAR-DDPG.
    pub fn of(algo: Algo, s: &Sections<'_>) -> Self {
        match algo.is_td3_based() {
            true => LearnerConfig::Td3(s.td3.clone()),
            false => LearnerConfig::Ddpg(s.ddpg.clone()),
        }
    }
}

/// HyAR's own loop settings, the `[hyar]` section (defaults: the CODE's Platform values; the
/// per-env values are in `data/configs/`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HyarConfig {
    /// Uniform-random warm-up episodes filling the embedding buffer before RL; not counted in
    /// the RL budget (algorithms spec 2.7).
    pub warmup_episodes: u64,
    /// RL buffer capacity under HyAR-TD3 ...
    pub rl_buffer: usize,
    /// ... and under HyAR-DDPG (the CODE's scripts differ).
    pub rl_buffer_ddpg: usize,
    /// Embedding buffer capacity (warm-up and RL transitions for the representation).
    pub embed_buffer: usize,
    /// The latent policy's batch size.
    pub batch_size: usize,
    /// Updates start once this many RL env steps were taken (128).
    pub learning_starts: u64,
    /// The CODE's extra update at every episode start (1.33 updates per step on Platform).
    pub update_at_episode_start: bool,
    /// Exploration std: sigma_start -> sigma_end linearly over `sigma_decay_episodes`
    /// (algorithms spec 6.3; PAPER: constant 0.1, i.e. sigma_start = sigma_end = 0.1).
    pub sigma_start: f64,
    /// The exploration std after the decay.
    pub sigma_end: f64,
    /// Episodes over which the exploration std decays.
    pub sigma_decay_episodes: u64,
}

impl Default for HyarConfig {
    fn default() -> Self {
        HyarConfig {
            warmup_episodes: 5000,
            rl_buffer: 100_000,
            rl_buffer_ddpg: 100_000,
            embed_buffer: 1_000_000,
            batch_size: 128,
            learning_starts: 128,
            update_at_episode_start: true,
            sigma_start: 1.0,
            sigma_end: 0.1,
            sigma_decay_episodes: 1000,
        }
    }
}

impl HyarConfig {
    /// Every value usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("hyar");
        k.require(
            "warmup_episodes",
            self.warmup_episodes > 0,
            "HyAR needs warm-up data to pre-train its representation, got 0",
        )?;
        k.size("rl_buffer", self.rl_buffer)?;
        k.size("rl_buffer_ddpg", self.rl_buffer_ddpg)?;
        k.size("embed_buffer", self.embed_buffer)?;
        k.size("batch_size", self.batch_size)?;
        k.require(
            "learning_starts",
            self.learning_starts >= self.batch_size as u64,
            format_args!(
                "must be at least hyar.batch_size ({}): an update samples that many stored transitions, got {}",
                self.batch_size, self.learning_starts
            ),
        )?;
        k.non_negative("sigma_start", self.sigma_start)?;
        k.non_negative("sigma_end", self.sigma_end)
    }
}

/// The latent policy learner.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)]
enum LatentAgent {
    Td3(Td3<f32>),
    Ddpg(Ddpg<f32>),
}

impl LatentAgent {
    /// The critic that drives the actor step (TD3's Q1, DDPG's one).
    fn actor_critic(&self) -> &Critic<f32> {
        match self {
            LatentAgent::Td3(a) => &a.nets.critic.q1,
            LatentAgent::Ddpg(a) => &a.nets.critic,
        }
    }

    fn actor_mut(&mut self) -> &mut LatentActor<f32> {
        match self {
            LatentAgent::Td3(a) => &mut a.nets.actor,
            LatentAgent::Ddpg(a) => &mut a.nets.actor,
        }
    }

    fn train(&mut self, batch: &LatentBatch<f32>, rsc: Rsc<'_, f32>, rng: &mut Rng) -> Result<TrainStats> {
        match self {
            LatentAgent::Td3(a) => a.train(batch, Some(rsc), rng),
            LatentAgent::Ddpg(a) => a.train(batch, Some(rsc), rng),
        }
    }

    /// A fork's learner settings from the learner's section; a twin-critic HyAR-DDPG's TD3
    /// takes them from its `[ddpg]` section as it was built from it.
    fn retune(&mut self, cfg: &LearnerConfig) -> Result<()> {
        match (self, cfg) {
            (LatentAgent::Td3(a), LearnerConfig::Td3(c)) => a.retune(c),
            (LatentAgent::Td3(a), LearnerConfig::Ddpg(c)) if c.twin_critic => a.retune(&c.as_twin_td3()),
            (LatentAgent::Ddpg(a), LearnerConfig::Ddpg(c)) if !c.twin_critic => a.retune(c),
            _ => Err(Error::config(
                "ddpg.twin_critic",
                "a fork keeps the learner the run was built with (one critic or two)",
            )),
        }
    }

    fn restore(&mut self) {
        match self {
            LatentAgent::Td3(a) => a.restore_grads(),
            LatentAgent::Ddpg(a) => a.restore_grads(),
        }
    }
}

/// Batch-1 acting buffers.
#[derive(Clone, Debug, Default)]
struct Scratch {
    s: Array2<f32>,
    e: Array2<f32>,
    e_lat: Array2<f32>,
    z: Array2<f32>,
    x: Vec<f64>,
    k: [usize; 1],
    /// The last env step as f32 rows for the buffers.
    store: StoreRows,
    /// The latents of the last explored action, which `observe` stores. Greedy acting
    /// (evaluation in the middle of a training episode) must not overwrite them.
    pending_e: Array1<f32>,
    pending_z: Array1<f32>,
}

/// HyAR-TD3 or HyAR-DDPG: the representation, the latent learner, both buffers and its streams.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HyarAgent {
    cfg: HyarConfig,
    param_sizes: Vec<usize>,
    repr: ActionRepr<f32>,
    learner: LatentAgent,
    bounds: LatentBounds<f32>,
    /// LSC bounds of e, when `repr.lsc_rescale_e` (the PAPER's variant) constrains e too.
    e_bounds: Option<LatentBounds<f32>>,
    d_ref: f64,
    rl: LatentReplay<f32>,
    embed: LatentReplay<f32>,
    rng_explore: Rng,
    rng_train: Rng,
    rng_repr: Rng,
    episodes: u64,
    /// Pre-training steps taken (5000..5010 with the CODE's early stop).
    pub pretrain_steps: u64,
    #[serde(skip)]
    sc: Scratch,
    #[serde(skip)]
    batch: Option<LatentBatch<f32>>,
    #[serde(skip)]
    repr_batch: Option<LatentBatch<f32>>,
    /// The LSC pass's M samples, kept between passes.
    #[serde(skip)]
    lsc_batch: Option<LatentBatch<f32>>,
}

impl BuildAgent for HyarAgent {
    /// `[hyar]`, `[repr]` and the latent learner's section: `[td3]` for HyAR-TD3, `[ddpg]` for
    /// HyAR-DDPG.
    fn from_context(ctx: &AgentContext) -> Result<Self> {
        let s = &ctx.sections;
        let learner = LearnerConfig::of(ctx.algo, s);
        let sizes = ctx.param_sizes.to_vec();
        HyarAgent::new(s.hyar.clone(), s.repr.clone(), learner, ctx.state_dim, sizes, ctx.seed)
    }
}

impl HyarAgent {
    /// HyAR over the latent learner `learner`, for an env with `state_dim` observations and
    /// one parameter vector of `param_sizes[k]` values per discrete action k.
    pub fn new(
        cfg: HyarConfig,
        repr_cfg: ReprConfig,
        learner: LearnerConfig,
        state_dim: usize,
        param_sizes: Vec<usize>,
        seed: u64,
    ) -> Result<Self> {
        cfg.check()?;
        let rd = ReprDims::of_env(state_dim, &param_sizes);
        let x = rd.param_dim;
        let (d1, d2) = (repr_cfg.embed_dim, repr_cfg.latent_dim);
        let mut init = Rng::derive(seed, 3);
        let repr = ActionRepr::new(rd, repr_cfg, &mut init)?;
        let (learner, rl_buffer) = match learner {
            LearnerConfig::Td3(c) => (
                LatentAgent::Td3(Td3::new(c, state_dim, d1, d2, &mut init)?),
                cfg.rl_buffer,
            ),
            LearnerConfig::Ddpg(c) if c.twin_critic => {
                c.check("ddpg")?;
                (
                    LatentAgent::Td3(Td3::new(c.as_twin_td3(), state_dim, d1, d2, &mut init)?),
                    cfg.rl_buffer_ddpg,
                )
            }
            LearnerConfig::Ddpg(c) => (
                LatentAgent::Ddpg(Ddpg::new(c, state_dim, d1, d2, &mut init)?),
                cfg.rl_buffer_ddpg,
            ),
        };
        let dims = LatentDims {
            state: state_dim,
            param: x,
            embed: d1,
            latent: d2,
        };
        let embed_dims = LatentDims {
            embed: 0,
            latent: 0,
            ..dims
        };
        Ok(HyarAgent {
            rl: LatentReplay::new(rl_buffer, dims)?,
            embed: LatentReplay::new(cfg.embed_buffer, embed_dims)?,
            bounds: LatentBounds::identity(d2),
            e_bounds: None,
            d_ref: 0.0,
            rng_explore: Rng::derive(seed, 4),
            rng_train: Rng::derive(seed, 5),
            rng_repr: Rng::derive(seed, 6),
            cfg,
            param_sizes,
            repr,
            learner,
            episodes: 0,
            pretrain_steps: 0,
            sc: Scratch::default(),
            batch: None,
            repr_batch: None,
            lsc_batch: None,
        })
    }

    /// Exploration std for the current episode (algorithms spec 6.3).
    fn sigma(&self) -> f64 {
        let p = &self.cfg;
        LinearDecay {
            start: p.sigma_start,
            end: p.sigma_end,
            over: p.sigma_decay_episodes,
        }
        .at(self.episodes)
    }

    /// s, s' and the zero-padded executed x in f32 scratch rows (sized once, then reused).
    fn stage(&mut self, e: &Experience) {
        let x_dim = self.rl.dims().param;
        self.sc.store.fill(e.s, e.s_next, e.x, x_dim);
    }

    /// One VAE step on a batch from the embedding buffer; returns the total loss.
    fn repr_step(&mut self) -> Result<f64> {
        let b = self.repr.cfg.batch_size;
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

    /// LSC bounds and D_ref from fresh samples (algorithms spec 4).
    fn refresh_bounds(&mut self) -> Result<()> {
        let m = self.repr.cfg.lsc_samples;
        let dims = self.embed.dims();
        let big = self.lsc_batch.get_or_insert_with(|| LatentBatch::zeros(m, dims));
        self.embed.sample(&mut self.rng_repr, big)?;
        let rb = ReprBatch {
            s: big.s.view(),
            k: &big.k,
            x: big.x.view(),
            delta: big.delta.view(),
        };
        let (bounds, d_ref) = self
            .repr
            .latent_bounds(rb, self.repr.cfg.lsc_range_pct, &mut self.rng_repr)?;
        self.bounds = bounds;
        self.d_ref = d_ref;
        if self.repr.cfg.lsc_rescale_e {
            // The PAPER's LSC also bounds e: the central range of e_k over the samples.
            let mut e = Array2::zeros((m, self.repr.cfg.embed_dim));
            self.repr.embedding.gather(&big.k, e.view_mut());
            self.e_bounds = Some(LatentBounds::from_samples(e.view(), self.repr.cfg.lsc_range_pct)?);
        }
        Ok(())
    }

    fn train_once(&mut self) -> Result<TrainStats> {
        let b = self.cfg.batch_size;
        let dims = self.rl.dims();
        let batch = self.batch.get_or_insert_with(|| LatentBatch::zeros(b, dims));
        self.rl.sample(&mut self.rng_train, batch)?;
        let rsc = Rsc {
            repr: &mut self.repr,
            bounds: &self.bounds,
            e_bounds: self.e_bounds.as_ref(),
            d_ref: self.d_ref,
        };
        self.learner.train(batch, rsc, &mut self.rng_train)
    }
}

impl HybridAgent for HyarAgent {
    /// Actor output + N(0, sigma^2) noise, clipped to [-1, 1], decoded (algorithms spec 3).
    fn act(&mut self, obs: &[f64], explore: bool) -> Result<(usize, &[f64])> {
        let sigma = if explore { self.sigma() } else { 0.0 };
        let (d1, d2) = (self.repr.cfg.embed_dim, self.repr.cfg.latent_dim);
        let sc = &mut self.sc;
        if sc.s.ncols() != obs.len() {
            sc.s = Array2::zeros((1, obs.len()));
            sc.e = Array2::zeros((1, d1));
            sc.z = Array2::zeros((1, d2));
        }
        for (d, &v) in sc.s.iter_mut().zip(obs) {
            *d = v as f32;
        }
        let out = self.learner.actor_mut().forward(sc.s.view())?;
        let rng = &mut self.rng_explore;
        let mut noisy = |v: f32| -> f32 {
            let n = if sigma > 0.0 { rng.normal() * sigma } else { 0.0 };
            (v as f64 + n).clamp(-1.0, 1.0) as f32
        };
        for j in 0..d1 {
            sc.e[[0, j]] = noisy(out[[0, j]]);
        }
        for j in 0..d2 {
            sc.z[[0, j]] = noisy(out[[0, d1 + j]]);
        }
        if let Some(eb) = &self.e_bounds {
            // The PAPER's LSC on e: the nearest embedding is searched at the mapped e.
            if sc.e_lat.dim() != (1, d1) {
                sc.e_lat = Array2::zeros((1, d1));
            }
            eb.to_latent(sc.e.view(), sc.e_lat.view_mut());
        }
        let e_dec = if self.e_bounds.is_some() {
            sc.e_lat.view()
        } else {
            sc.e.view()
        };
        let x = self
            .repr
            .decode(sc.s.view(), e_dec, sc.z.view(), &self.bounds, &mut sc.k)?;
        sc.x.clear();
        sc.x.extend(x.row(0).iter().map(|&v| v as f64));
        if explore {
            if sc.pending_e.len() != d1 || sc.pending_z.len() != d2 {
                sc.pending_e = Array1::zeros(d1);
                sc.pending_z = Array1::zeros(d2);
            }
            sc.pending_e.assign(&sc.e.row(0));
            sc.pending_z.assign(&sc.z.row(0));
        }
        let k = sc.k[0];
        Ok((k, &sc.x[..self.param_sizes[k]]))
    }

    /// Both buffers: the RL buffer with the actor-space latents, the embedding buffer with
    /// (s, k, x, s' - s) (algorithms spec 2.6).
    fn observe(&mut self, e: &Experience) -> Result<()> {
        self.stage(e);
        let sc = &self.sc;
        let (ev, zv) = (sc.pending_e.view(), sc.pending_z.view());
        self.rl.push(LatentTransition {
            s: sc.store.s.view(),
            k: e.k,
            x: sc.store.x.view(),
            e: ev,
            z: zv,
            r: e.r as f32,
            s_next: sc.store.s_next.view(),
            terminal: e.terminal,
        })?;
        self.push_embed_k(e.k)
    }

    fn update(&mut self, total_steps: u64) -> Result<Option<TrainStats>> {
        if total_steps < self.cfg.learning_starts {
            return Ok(None);
        }
        self.train_once().map(Some)
    }

    fn episode_start(&mut self, total_steps: u64) -> Result<Option<TrainStats>> {
        if self.cfg.update_at_episode_start {
            self.update(total_steps)
        } else {
            Ok(None)
        }
    }

    /// Stage 2 representation updates (algorithms spec 2.8).
    fn episode_end(&mut self, episodes: u64) -> Result<Option<f64>> {
        self.episodes = episodes;
        let r = &self.repr.cfg;
        if r.update_every_episodes > 0
            && episodes.is_multiple_of(r.update_every_episodes)
            && episodes >= r.update_start_episode
        {
            let loss = self.repr_step()?;
            self.refresh_bounds()?;
            return Ok(Some(loss));
        }
        Ok(None)
    }

    fn warmup_episodes(&self) -> u64 {
        self.cfg.warmup_episodes
    }

    fn observe_warmup(&mut self, e: &Experience) -> Result<()> {
        self.stage(e);
        self.push_embed_k(e.k)
    }

    /// Pre-train: at least `pretrain_steps`, then stop once the mean of the last 5 losses no
    /// longer improves on the mean of the last 10 (algorithms spec 2.7); then LSC bounds and D_ref.
    fn finish_warmup(&mut self, progress: &mut dyn FnMut(&str, u64, u64)) -> Result<()> {
        if self.embed.is_empty() {
            return Err(Error::config("hyar", "the warm-up collected no transitions"));
        }
        let min_steps = self.repr.cfg.pretrain_steps;
        let mut losses: Vec<f64> = Vec::new();
        for i in 0..min_steps + 10 {
            losses.push(self.repr_step()?);
            let l = losses.len();
            if (i + 1) % 250 == 0 {
                progress("representation pre-training", i + 1, min_steps);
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
        self.refresh_bounds()
    }

    fn restore(&mut self) {
        self.repr.restore();
        self.learner.restore();
    }
}

/// What the greedy latent policy chose on one observation, and what the representation makes
/// of it: the paper's t-SNE material (App. C).
#[derive(Clone, Debug, PartialEq)]
pub struct LatentAction {
    /// The actor's discrete latent e (d1 values in [-1, 1]).
    pub e: Vec<f32>,
    /// The actor's continuous latent z_x in actor space (d2 values in [-1, 1], before LSC).
    pub z: Vec<f32>,
    /// The discrete action e decodes to.
    pub k: usize,
    /// Its decoded parameters (P_k values in [-1, 1]), as `act` returns them.
    pub x: Vec<f64>,
    /// The dynamics head's predicted s' - s for that hybrid action.
    pub delta_hat: Vec<f32>,
}

impl HyarAgent {
    /// The discrete embedding rows as decoding uses them (tanh(E) or E, K x d1).
    pub fn embedding_rows(&self) -> ArrayView2<'_, f32> {
        self.repr.embedding.squashed()
    }

    /// The LSC bounds the actor's z is mapped into (identity before the first LSC pass).
    pub fn latent_bounds(&self) -> &LatentBounds<f32> {
        &self.bounds
    }

    /// Per row, dQ(s, a)/da of the critic that drives the actor step (HyAR-TD3's Q1), at the
    /// actor-space latent actions `a` = [e | z_a] (rows of `s`'s length): the push the actor step
    /// gives each output before its update rule (inverting gradients or plain DPG) and the
    /// chain through the actor. On a copy of the critic: the agent is unchanged.
    pub fn action_gradient(&self, s: ArrayView2<f32>, a: ArrayView2<f32>) -> Result<Array2<f32>> {
        let mut q = self.learner.actor_critic().clone();
        q.forward(s, a)?;
        Ok(q.action_grad(1.0)?.to_owned())
    }

    /// Q(s, a) (B x 1) of the critic that drives the actor step (HyAR-TD3's Q1), at the
    /// actor-space latent actions `a` = [e | z_a]; on a copy of the critic, as
    /// [`HyarAgent::action_gradient`].
    pub fn q_value(&self, s: ArrayView2<f32>, a: ArrayView2<f32>) -> Result<Array2<f32>> {
        let mut q = self.learner.actor_critic().clone();
        Ok(q.forward(s, a)?.to_owned())
    }

    /// The LSC bounds the actor's e is mapped into before decoding, when `repr.lsc_rescale_e`
    /// (the PAPER's variant; `None` under the CODE's, which decodes e as the actor gives it).
    pub fn e_latent_bounds(&self) -> Option<&LatentBounds<f32>> {
        self.e_bounds.as_ref()
    }

    /// RSC's reference dynamics error D_ref from the last LSC pass (0 before the first).
    pub fn d_ref(&self) -> f64 {
        self.d_ref
    }

    /// The representation (embedding table, VAE, its Adam and settings), for inspection.
    pub fn representation(&self) -> &ActionRepr<f32> {
        &self.repr
    }

    /// The exploration noise's standard deviation for the next training episode.
    pub fn exploration_sigma(&self) -> f64 {
        self.sigma()
    }

    /// Continues under a fork's settings (`Run::reconfigure`, which has refused any other
    /// change): `cfg`'s exploration schedule (sigma_start, sigma_end, sigma_decay_episodes,
    /// counted from the run's first episode as before), the learner's Adam and soft-update rates,
    /// target smoothing, actor delay and actor update rule, and the representation's rate,
    /// refresh cadence and LSC range. No other state depends on them; the rest of each section
    /// is not read. Every section is checked before anything changes.
    pub fn reconfigure(&mut self, cfg: &HyarConfig, repr: &ReprConfig, learner: &LearnerConfig) -> Result<()> {
        // Checked whole before anything changes (`retune` checks its section, or refuses
        // another learner, before it sets anything): an error leaves the agent as it was.
        cfg.check()?;
        repr.check()?;
        self.learner.retune(learner)?;
        self.repr.set_schedule(repr)?;
        self.cfg.sigma_start = cfg.sigma_start;
        self.cfg.sigma_end = cfg.sigma_end;
        self.cfg.sigma_decay_episodes = cfg.sigma_decay_episodes;
        Ok(())
    }

    /// The greedy action on `obs` with its latents and predicted state change. Acts like
    /// `act(obs, false)`: no noise is drawn and nothing a training step reads changes.
    pub fn latent_action(&mut self, obs: &[f64]) -> Result<LatentAction> {
        let (k, x) = self.act(obs, false)?;
        let x = x.to_vec();
        let sc = &self.sc;
        let delta = self
            .repr
            .predict_dynamics(sc.s.view(), &sc.k, sc.z.view(), &self.bounds)?;
        Ok(LatentAction {
            e: sc.e.iter().copied().collect(),
            z: sc.z.iter().copied().collect(),
            k,
            x,
            delta_hat: delta.iter().copied().collect(),
        })
    }

    fn push_embed_k(&mut self, k: usize) -> Result<()> {
        let empty = Array1::<f32>::zeros(0);
        let sc = &self.sc;
        self.embed.push(LatentTransition {
            s: sc.store.s.view(),
            k,
            x: sc.store.x.view(),
            e: empty.view(),
            z: empty.view(),
            r: 0.0,
            s_next: sc.store.s_next.view(),
            terminal: false,
        })
    }
}
