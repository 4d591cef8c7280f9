//! PADDPG and PATD3 (algorithms spec 8.1, 8.2; Hausknecht & Stone 2016): DDPG / TD3 over
//! the flat action (a_K, x_P), where a_K are K continuous action scores and x_P every action's
//! parameters. The discrete action is argmax a_K and its parameters the matching slice of x_P.
//!
//! The actor s -> 256 -> 256 -> (tanh K | tanh P) and the critic [s, a_K, x_P] -> 256 -> 256 -> 1
//! are the latent-policy networks with (d1, d2) = (K, P); the update is the TD3 / DDPG update
//! without a representation to relabel against: inverting gradients on both parts, norm clip
//! 1 (PADDPG) or 10 (PATD3), PATD3's target smoothing N(0, 0.2^2) clipped to 0.5.
//! Exploration: constant N(0, 0.1^2) on every actor output, clipped to [-1, 1].

use crate::agents::agent::{Experience, HybridAgent};
use crate::agents::registry::{AgentContext, BuildAgent};
use crate::agents::replay::StoreRows;
use crate::agents::{
    Ddpg, DdpgConfig, LatentBatch, LatentDims, LatentReplay, LatentTransition, Td3, Td3Config, TrainStats,
};
use crate::error::Result;
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{Array1, Array2};
use serde::{Deserialize, Serialize};

/// Settings shared by the off-policy baselines' loops (algorithms spec 8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaConfig {
    /// Std of the Gaussian exploration noise on every actor output (0.1).
    pub noise_std: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Updates start once this many env steps were taken.
    pub learning_starts: u64,
    /// Replay capacity.
    pub rl_buffer: usize,
}

impl Default for PaConfig {
    fn default() -> Self {
        PaConfig {
            noise_std: 0.1,
            batch_size: 128,
            learning_starts: 128,
            rl_buffer: 100_000,
        }
    }
}

impl PaConfig {
    /// Every value usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("baseline");
        k.non_negative("noise_std", self.noise_std)?;
        k.size("batch_size", self.batch_size)?;
        k.size("rl_buffer", self.rl_buffer)
    }
}

/// PATD3's TD3 defaults (algorithms spec 8.2).
pub fn patd3_default() -> Td3Config {
    Td3Config {
        policy_noise: 0.2,
        ..Td3Config::default()
    }
}

/// PADDPG's DDPG defaults (algorithms spec 8.1, the CODE's hard-coded values).
pub fn paddpg_default() -> DdpgConfig {
    DdpgConfig {
        actor_lr: 3e-4,
        critic_lr: 3e-4,
        tau_actor: 5e-3,
        tau_critic: 5e-3,
        actor_clip_norm: 1.0,
        ..DdpgConfig::default()
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)]
enum Learner {
    Ddpg(Ddpg<f32>),
    Td3(Td3<f32>),
}

#[derive(Clone, Debug, Default)]
struct Scratch {
    s: Array2<f32>,
    a: Array1<f32>,
    x: Vec<f64>,
    pending: Array1<f32>,
    store: StoreRows,
}

/// PADDPG or PATD3: one actor outputs every action's score and all parameters (algorithms spec 8.1-8.2).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PaAgent {
    cfg: PaConfig,
    learner: Learner,
    replay: LatentReplay<f32>,
    param_sizes: Vec<usize>,
    offsets: Vec<usize>,
    rng_explore: Rng,
    rng_train: Rng,
    #[serde(skip)]
    sc: Scratch,
    #[serde(skip)]
    batch: Option<LatentBatch<f32>>,
}

impl BuildAgent for PaAgent {
    /// `[baseline]` and `[paddpg]` (PADDPG) or `[patd3]` (PATD3).
    fn from_context(ctx: &AgentContext) -> Result<Self> {
        let (s, sizes) = (&ctx.sections, ctx.param_sizes.to_vec());
        match ctx.algo.is_td3_based() {
            true => PaAgent::patd3(s.baseline.clone(), s.patd3.clone(), ctx.state_dim, sizes, ctx.seed),
            false => PaAgent::paddpg(s.baseline.clone(), s.paddpg.clone(), ctx.state_dim, sizes, ctx.seed),
        }
    }
}

impl PaAgent {
    /// PADDPG: the shared loop over a DDPG learner.
    pub fn paddpg(
        cfg: PaConfig,
        ddpg: DdpgConfig,
        state_dim: usize,
        param_sizes: Vec<usize>,
        seed: u64,
    ) -> Result<Self> {
        // Its own section's rules first (Ddpg::new checks the shared ones as `ddpg`).
        ddpg.check("paddpg")?;
        let (k, p) = (param_sizes.len(), param_sizes.iter().sum::<usize>().max(1));
        let mut init = Rng::derive(seed, 3);
        let learner = Learner::Ddpg(Ddpg::new(ddpg, state_dim, k, p, &mut init)?);
        Self::build(cfg, learner, state_dim, param_sizes, seed)
    }

    /// PATD3: the shared loop over a TD3 learner.
    pub fn patd3(cfg: PaConfig, td3: Td3Config, state_dim: usize, param_sizes: Vec<usize>, seed: u64) -> Result<Self> {
        let (k, p) = (param_sizes.len(), param_sizes.iter().sum::<usize>().max(1));
        let mut init = Rng::derive(seed, 3);
        let learner = Learner::Td3(Td3::new(td3, state_dim, k, p, &mut init)?);
        Self::build(cfg, learner, state_dim, param_sizes, seed)
    }

    fn build(cfg: PaConfig, learner: Learner, state_dim: usize, param_sizes: Vec<usize>, seed: u64) -> Result<Self> {
        cfg.check()?;
        let k = param_sizes.len();
        let p = param_sizes.iter().sum::<usize>().max(1);
        let x = param_sizes.iter().copied().max().unwrap_or(0).max(1);
        let offsets = crate::envs::param_offsets(&param_sizes);
        let dims = LatentDims {
            state: state_dim,
            param: x,
            embed: k,
            latent: p,
        };
        Ok(PaAgent {
            replay: LatentReplay::new(cfg.rl_buffer, dims)?,
            cfg,
            learner,
            param_sizes,
            offsets,
            rng_explore: Rng::derive(seed, 4),
            rng_train: Rng::derive(seed, 5),
            sc: Scratch::default(),
            batch: None,
        })
    }
}

impl HybridAgent for PaAgent {
    fn act(&mut self, obs: &[f64], explore: bool) -> Result<(usize, &[f64])> {
        let sc = &mut self.sc;
        if sc.s.ncols() != obs.len() {
            sc.s = Array2::zeros((1, obs.len()));
        }
        for (d, &v) in sc.s.iter_mut().zip(obs) {
            *d = v as f32;
        }
        let out = match &mut self.learner {
            Learner::Ddpg(l) => l.nets.actor.forward(sc.s.view())?,
            Learner::Td3(l) => l.nets.actor.forward(sc.s.view())?,
        };
        if sc.a.len() != out.ncols() {
            sc.a = Array1::zeros(out.ncols());
            sc.pending = Array1::zeros(out.ncols());
        }
        sc.a.assign(&out.row(0));
        if explore && self.cfg.noise_std > 0.0 {
            for v in sc.a.iter_mut() {
                *v = (*v as f64 + self.rng_explore.normal() * self.cfg.noise_std).clamp(-1.0, 1.0) as f32;
            }
        }
        let kk = self.param_sizes.len();
        // argmax over the K scores; ties go to the lowest index.
        let mut k = 0;
        for j in 1..kk {
            if sc.a[j] > sc.a[k] {
                k = j;
            }
        }
        let o = kk + self.offsets[k];
        sc.x.clear();
        sc.x.extend(sc.a.iter().skip(o).take(self.param_sizes[k]).map(|&v| v as f64));
        if explore {
            sc.pending.assign(&sc.a);
        }
        Ok((k, &sc.x))
    }

    /// Stores the whole noisy (a_K, x_P) vector, as the CODE does.
    fn observe(&mut self, e: &Experience) -> Result<()> {
        let kk = self.param_sizes.len();
        let x_dim = self.replay.dims().param;
        let sc = &mut self.sc;
        sc.store.fill(e.s, e.s_next, e.x, x_dim);
        let (a_k, x_p) = sc.pending.view().split_at(ndarray::Axis(0), kk);
        self.replay.push(LatentTransition {
            s: sc.store.s.view(),
            k: e.k,
            x: sc.store.x.view(),
            e: a_k,
            z: x_p,
            r: e.r as f32,
            s_next: sc.store.s_next.view(),
            terminal: e.terminal,
        })
    }

    fn update(&mut self, total_steps: u64) -> Result<Option<TrainStats>> {
        if total_steps < self.cfg.learning_starts {
            return Ok(None);
        }
        let b = self.cfg.batch_size;
        let dims = self.replay.dims();
        let batch = self.batch.get_or_insert_with(|| LatentBatch::zeros(b, dims));
        self.replay.sample(&mut self.rng_train, batch)?;
        let st = match &mut self.learner {
            Learner::Ddpg(l) => l.train(batch, None, &mut self.rng_train)?,
            Learner::Td3(l) => l.train(batch, None, &mut self.rng_train)?,
        };
        Ok(Some(st))
    }

    fn restore(&mut self) {
        match &mut self.learner {
            Learner::Ddpg(a) => a.restore_grads(),
            Learner::Td3(a) => a.restore_grads(),
        }
    }
}
