//! HHQN and HHQN-TD3 as the released code implements them (algorithms spec 8.6, 8.7): a
//! DDPG-style hierarchy. The high-level actor scores the K actions, hi(s) = tanh(.) in
//! [-1, 1]^K (k = argmax); the low-level actor proposes every parameter given those scores,
//! lo(s, a_K) = tanh(.) in [-1, 1]^P; one critic (HHQN-TD3: two, min target) rates
//! [s, a_K, x_P].
//!
//! - critic step: y = r + gamma * not_done * Q'(s', hi'(s'), lo'(s', hi'(s'))); Adam with L2
//!   weight decay 3e-4 (lr 1e-3);
//! - actor step: dQ/d(a_K, x_P) at (hi(s), lo(s, hi(s))), inverting gradients on the joint
//!   output, then backprop through both actors: the high level receives its own part plus the
//!   low level's input gradient with respect to a_K; norm clip 10 each; soft updates tau 0.005.
//! - exploration: N(0, 0.1^2) on both outputs, clipped to [-1, 1].

use crate::agents::TrainStats;
use crate::agents::agent::{Experience, HybridAgent};
use crate::agents::networks::Critic;
use crate::agents::registry::{AgentContext, BuildAgent};
use crate::agents::replay::StoreRows;
use crate::agents::{LatentBatch, LatentDims, LatentReplay, LatentTransition};
use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::loss::squared_error;
use crate::nn::{
    Activation, Adam, Buf, Mlp, Module, clip_grad_norm, invert_gradients, soft_update, soft_update_with_floor,
};
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{Array2, ArrayView1, ArrayView2, Zip, s};
use serde::{Deserialize, Serialize};

/// HHQN's and HHQN-TD3's `[hhqn]` section; defaults the CODE's (algorithms spec 8.6-8.7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HhqnConfig {
    /// Hidden width of every network's layers.
    pub hidden: usize,
    /// Both actor levels' Adam learning rate.
    pub actor_lr: f64,
    /// The critic's Adam learning rate.
    pub critic_lr: f64,
    /// L2 weight decay of the critic's Adam (PyTorch style: added to the gradient).
    pub critic_weight_decay: f64,
    /// Discount.
    pub gamma: f64,
    /// Soft-update rate of the targets.
    pub tau: f64,
    /// Global norm limit of each actor level's gradient.
    pub actor_clip_norm: f64,
    /// Std of the Gaussian exploration noise on both levels' outputs.
    pub noise_std: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Updates start once this many env steps were taken.
    pub learning_starts: u64,
    /// Replay capacity.
    pub rl_buffer: usize,
    /// The release never soft-updates the low-level target network.
    pub release_bug_frozen_low_target: bool,
    /// The release takes dQ/da at lo(s', hi(s)) (the next state) but backpropagates through
    /// lo(s, hi(s)).
    pub release_bug_next_state_actor_grad: bool,
    /// HHQN-TD3: Q2 computed with Q1's layers, so the twins are identical.
    pub release_bug_identical_twins: bool,
}

impl Default for HhqnConfig {
    fn default() -> Self {
        HhqnConfig {
            hidden: 256,
            actor_lr: 3e-4,
            critic_lr: 1e-3,
            critic_weight_decay: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            actor_clip_norm: 10.0,
            noise_std: 0.1,
            batch_size: 128,
            learning_starts: 128,
            rl_buffer: 100_000,
            release_bug_frozen_low_target: false,
            release_bug_next_state_actor_grad: false,
            release_bug_identical_twins: false,
        }
    }
}

impl HhqnConfig {
    /// Every value usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("hhqn");
        k.positive("actor_lr", self.actor_lr)?;
        k.positive("critic_lr", self.critic_lr)?;
        k.positive("actor_clip_norm", self.actor_clip_norm)?;
        k.fraction("gamma", self.gamma)?;
        k.fraction("tau", self.tau)?;
        k.non_negative("noise_std", self.noise_std)?;
        k.non_negative("critic_weight_decay", self.critic_weight_decay)?;
        k.size("hidden", self.hidden)?;
        k.size("batch_size", self.batch_size)?;
        k.size("rl_buffer", self.rl_buffer)
    }
}

/// The two-level actor.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Hierarchy<T: Float> {
    /// The high level: s -> K discrete scores.
    pub hi: Mlp<T>,
    /// The low level: [s, a_K] -> all P parameters.
    pub lo: Mlp<T>,
    /// The low level's input rows [s, a_K].
    #[serde(skip)]
    lo_in: Buf<T>,
    /// dL/da_K, direct part plus the low level's.
    #[serde(skip)]
    d_hi: Buf<T>,
}

impl<T: Float> Hierarchy<T> {
    /// Both levels for K actions with P parameters in all.
    pub fn new(state_dim: usize, k: usize, p: usize, hidden: usize, rng: &mut Rng) -> Result<Self> {
        Ok(Hierarchy {
            hi: Mlp::new("hi", &[state_dim, hidden, hidden, k], Activation::Tanh, rng)?,
            lo: Mlp::new("lo", &[state_dim + k, hidden, hidden, p], Activation::Tanh, rng)?,
            lo_in: Buf::new(),
            d_hi: Buf::new(),
        })
    }

    /// x_P = lo([s, a_K]).
    pub fn low(&mut self, s: ArrayView2<T>, a_k: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        low_level(&mut self.lo, &mut self.lo_in, s, a_k)
    }

    /// (a_K, x_P) = (hi(s), lo(s, hi(s))), as owned arrays (the gradient audit).
    pub fn forward(&mut self, s: ArrayView2<T>) -> Result<(Array2<T>, Array2<T>)> {
        self.run(s)?;
        Ok((self.hi.output().to_owned(), self.lo.output().to_owned()))
    }

    /// `forward` leaving a_K in `hi.output()` and x_P in `lo.output()`.
    pub fn run(&mut self, s: ArrayView2<T>) -> Result<()> {
        let a_k = self.hi.forward(s)?;
        low_level(&mut self.lo, &mut self.lo_in, s, a_k)?;
        Ok(())
    }

    /// Backpropagate dL/da_K (direct) and dL/dx_P after `forward` or `run`: the low level gets dL/dx,
    /// the high level its own part plus the low level's gradient with respect to its a_K input.
    pub fn backward(&mut self, da: ArrayView2<T>, dx: ArrayView2<T>) -> Result<()> {
        let sd = self.hi.inputs();
        let d_in = self.lo.backward(dx)?;
        let mut total = self.d_hi.rows(da.nrows(), da.ncols());
        total.assign(&da);
        total += &d_in.slice(s![.., sd..]);
        Ok(self.hi.backward_params(self.d_hi.view())?)
    }
}

/// The low level on [s, a_K] (its input rows assembled in `inp`).
fn low_level<'a, T: Float>(
    lo: &'a mut Mlp<T>,
    inp: &mut Buf<T>,
    s: ArrayView2<T>,
    a_k: ArrayView2<T>,
) -> Result<ArrayView2<'a, T>> {
    if s.nrows() != a_k.nrows() {
        return Err(Error::shape(
            "hhqn.lo",
            "s and a_K with the same rows",
            format!("{:?} and {:?}", s.dim(), a_k.dim()),
        ));
    }
    let sd = s.ncols();
    let mut rows = inp.rows(s.nrows(), sd + a_k.ncols());
    rows.slice_mut(s![.., ..sd]).assign(&s);
    rows.slice_mut(s![.., sd..]).assign(&a_k);
    Ok(lo.forward(inp.view())?)
}

crate::impl_module!(Hierarchy { hi, lo });

/// One or two critics.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
struct Critics<T: Float> {
    q1: Critic<T>,
    q2: Option<Critic<T>>,
}

crate::impl_module!(Critics { q1, q2 });

/// HHQN or HHQN-TD3 (a hierarchical DDPG, as the release's code is).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Hhqn {
    cfg: HhqnConfig,
    sizes: Vec<usize>,
    offsets: Vec<usize>,
    actor: Hierarchy<f32>,
    actor_target: Hierarchy<f32>,
    critic: Critics<f32>,
    critic_target: Critics<f32>,
    hi_opt: Adam<f32>,
    lo_opt: Adam<f32>,
    critic_opt: Adam<f32>,
    replay: LatentReplay<f32>,
    rng_explore: Rng,
    rng_train: Rng,
    #[serde(skip)]
    pending: (Vec<f32>, Vec<f32>),
    #[serde(skip)]
    act_x: Vec<f64>,
    #[serde(skip)]
    batch: Option<LatentBatch<f32>>,
    /// Acting buffers: s, a_K (after noise), x_P (after noise).
    #[serde(skip)]
    act_bufs: [Buf<f32>; 3],
    /// The last env step converted for the replay.
    #[serde(skip)]
    store: StoreRows,
    #[serde(skip)]
    scratch: TrainScratch,
}

impl BuildAgent for Hhqn {
    /// `[hhqn]`; twin critics for HHQN-TD3.
    fn from_context(ctx: &AgentContext) -> Result<Self> {
        let sizes = ctx.param_sizes.to_vec();
        Hhqn::new(
            ctx.sections.hhqn.clone(),
            ctx.algo.is_td3_based(),
            ctx.state_dim,
            sizes,
            ctx.seed,
        )
    }
}

impl Hhqn {
    /// `twin`: HHQN-TD3.
    pub fn new(cfg: HhqnConfig, twin: bool, state_dim: usize, sizes: Vec<usize>, seed: u64) -> Result<Self> {
        cfg.check()?;
        let (k, p) = (sizes.len(), sizes.iter().sum::<usize>().max(1));
        let mut init = Rng::derive(seed, 3);
        let actor = Hierarchy::new(state_dim, k, p, cfg.hidden, &mut init)?;
        let q1 = Critic::new("q1", state_dim, k + p, cfg.hidden, &mut init)?;
        let q2 = if twin {
            Some(Critic::new("q2", state_dim, k + p, cfg.hidden, &mut init)?)
        } else {
            None
        };
        let critic = Critics { q1, q2 };
        let offsets = crate::envs::param_offsets(&sizes);
        let dims = LatentDims {
            state: state_dim,
            param: sizes.iter().copied().max().unwrap_or(0).max(1),
            embed: k,
            latent: p,
        };
        Ok(Hhqn {
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            hi_opt: Adam::new(cfg.actor_lr)?,
            lo_opt: Adam::new(cfg.actor_lr)?,
            critic_opt: Adam::new(cfg.critic_lr)?,
            replay: LatentReplay::new(cfg.rl_buffer, dims)?,
            rng_explore: Rng::derive(seed, 4),
            rng_train: Rng::derive(seed, 5),
            pending: (Vec::new(), Vec::new()),
            act_x: Vec::new(),
            store: StoreRows::default(),
            scratch: TrainScratch::default(),
            act_bufs: Default::default(),
            batch: None,
            sizes,
            offsets,
            cfg,
        })
    }

    fn train_once(&mut self) -> Result<TrainStats> {
        let b = self.cfg.batch_size;
        let dims = self.replay.dims();
        let mut batch = self.batch.take().unwrap_or_else(|| LatentBatch::zeros(b, dims));
        self.replay.sample(&mut self.rng_train, &mut batch)?;
        let out = self.train_on(&batch);
        self.batch = Some(batch);
        out
    }

    fn train_on(&mut self, batch: &LatentBatch<f32>) -> Result<TrainStats> {
        self.target_values(batch)?;
        let critic_loss = self.critic_update(batch)?;
        let actor_loss = self.actor_update(batch)?;
        self.update_targets();
        Ok(TrainStats {
            critic_loss,
            actor_loss: Some(actor_loss),
            discrete_relabelled: 0,
            continuous_relabelled: 0,
        })
    }

    /// y = r + gamma (1 - done) Q'(s', mu'(s')) through the target hierarchy (the twins'
    /// minimum for HHQN-TD3), into `scratch.y`.
    fn target_values(&mut self, batch: &LatentBatch<f32>) -> Result<()> {
        let b = batch.len();
        let sc = &mut self.scratch;
        self.actor_target.run(batch.s_next.view())?;
        join(
            &mut sc.joint,
            self.actor_target.hi.output(),
            self.actor_target.lo.output(),
        );
        let q1n = self.critic_target.q1.forward(batch.s_next.view(), sc.joint.view())?;
        sc.qn.rows(b, 1).assign(&q1n);
        if let Some(q2) = &mut self.critic_target.q2
            && !self.cfg.release_bug_identical_twins
        {
            let q2n = q2.forward(batch.s_next.view(), sc.joint.view())?;
            Zip::from(&mut sc.qn.view_mut())
                .and(&q2n)
                .for_each(|a, &b| *a = a.min(b));
        }
        let gamma = self.cfg.gamma as f32;
        Zip::from(&mut sc.y.rows(b, 1))
            .and(&batch.r)
            .and(&batch.not_done)
            .and(&sc.qn.view())
            .for_each(|y, &r, &nd, &q| *y = r + nd * gamma * q);
        Ok(())
    }

    /// Critic step(s) on the stored (a_K, x_P) towards `scratch.y`, with L2 weight decay;
    /// returns the critic loss.
    fn critic_update(&mut self, batch: &LatentBatch<f32>) -> Result<f64> {
        let sc = &mut self.scratch;
        join(&mut sc.stored, batch.e.view(), batch.z.view());
        self.critic.zero_grad();
        let twins = self.critic.q2.is_some();
        let (s, a, y) = (batch.s.view(), sc.stored.view(), sc.y.view());
        let mut critic_loss = 0.0;
        if twins && self.cfg.release_bug_identical_twins {
            // Identical twins: the doubled loss lands on Q1 alone.
            critic_loss += critic_step(&mut self.critic.q1, s, a, y, 2.0, &mut sc.dq)?;
        } else {
            critic_loss += critic_step(&mut self.critic.q1, s, a, y, 1.0, &mut sc.dq)?;
            if let Some(q2) = &mut self.critic.q2 {
                critic_loss += critic_step(q2, s, a, y, 1.0, &mut sc.dq)?;
            }
        }
        Error::check_finite("critic loss", critic_loss, self.critic_opt.steps())?;
        self.critic_opt
            .step_with_weight_decay(&mut self.critic, self.cfg.critic_weight_decay);
        Ok(critic_loss)
    }

    /// Actor step: dQ1/d(a_K, x_P) at the actors' output, inverting gradients, then both
    /// actors by the chain rule; returns -mean Q1.
    fn actor_update(&mut self, batch: &LatentBatch<f32>) -> Result<f64> {
        let b = batch.len();
        let sc = &mut self.scratch;
        self.actor.run(batch.s.view())?;
        let k = self.actor.hi.outputs();
        if self.cfg.release_bug_next_state_actor_grad {
            // The release's mix-up: the low level evaluated at the next state.
            sc.a.rows(b, k).assign(&self.actor.hi.output());
            let xs = self.actor.low(batch.s_next.view(), sc.a.view())?;
            sc.x_eval.rows(b, xs.ncols()).assign(&xs);
            // Re-run the low level at the current state so the backward goes through
            // lo(s, hi(s)); the high level's pass on s is still cached.
            self.actor.low(batch.s.view(), sc.a.view())?;
            join(&mut sc.joint, self.actor.hi.output(), sc.x_eval.view());
        } else {
            join(&mut sc.joint, self.actor.hi.output(), self.actor.lo.output());
        }
        let q = self.critic.q1.forward(batch.s.view(), sc.joint.view())?;
        let actor_loss = -q.iter().map(|&v| v as f64).sum::<f64>() / b as f64;
        Error::check_finite("actor loss", actor_loss, self.hi_opt.steps())?;
        let dq = self.critic.q1.action_grad(1.0 / b as f32)?;
        let mut g = sc.g.rows(b, dq.ncols());
        g.assign(&dq);
        invert_gradients(g.view_mut(), sc.joint.view(), -1.0, 1.0);
        g.mapv_inplace(|v| -v);
        self.actor.zero_grad();
        let g = sc.g.view();
        self.actor.backward(g.slice(s![.., ..k]), g.slice(s![.., k..]))?;
        clip_grad_norm(&mut self.actor.hi, self.cfg.actor_clip_norm);
        clip_grad_norm(&mut self.actor.lo, self.cfg.actor_clip_norm);
        self.hi_opt.step(&mut self.actor.hi);
        self.lo_opt.step(&mut self.actor.lo);
        Ok(actor_loss)
    }

    /// Soft target updates (the critic's with the weight-decay floor; the low level's frozen
    /// under the release's bug).
    fn update_targets(&mut self) {
        let tau = self.cfg.tau;
        let floor = self.critic_opt.weight_floor(self.cfg.critic_weight_decay);
        soft_update_with_floor(&mut self.critic_target, &self.critic, tau, floor);
        soft_update(&mut self.actor_target.hi, &self.actor.hi, tau);
        if !self.cfg.release_bug_frozen_low_target {
            soft_update(&mut self.actor_target.lo, &self.actor.lo, tau);
        }
    }
}

/// `out` <- [left | right] (same rows).
fn join(out: &mut Buf<f32>, left: ArrayView2<f32>, right: ArrayView2<f32>) {
    let (b, l) = left.dim();
    let mut o = out.rows(b, l + right.ncols());
    o.slice_mut(s![.., ..l]).assign(&left);
    o.slice_mut(s![.., l..]).assign(&right);
}

/// One critic's regression step: weight * MSE(Q(s, a), y), backpropagated into its parameter
/// gradients. Returns the weighted loss.
fn critic_step(
    q: &mut Critic<f32>,
    s: ArrayView2<f32>,
    a: ArrayView2<f32>,
    y: ArrayView2<f32>,
    weight: f32,
    dq: &mut Buf<f32>,
) -> Result<f64> {
    let qv = q.forward(s, a)?;
    let loss = squared_error(qv, y, weight as f64, s.nrows() as f64, dq);
    q.backward(dq.view())?;
    Ok(weight as f64 * loss)
}

/// Training-call buffers.
#[derive(Clone, Debug, Default)]
struct TrainScratch {
    /// [a_K, x_P] rows: the target action, then the actor's.
    joint: Buf<f32>,
    qn: Buf<f32>,
    y: Buf<f32>,
    /// The stored [a_K, x_P].
    stored: Buf<f32>,
    dq: Buf<f32>,
    a: Buf<f32>,
    x_eval: Buf<f32>,
    g: Buf<f32>,
}

impl HybridAgent for Hhqn {
    fn act(&mut self, obs: &[f64], explore: bool) -> Result<(usize, &[f64])> {
        let sigma = if explore { self.cfg.noise_std } else { 0.0 };
        let rng = &mut self.rng_explore;
        let mut noisy = |v: f32| -> f32 {
            if sigma > 0.0 {
                (v as f64 + rng.normal() * sigma).clamp(-1.0, 1.0) as f32
            } else {
                v
            }
        };
        // The hierarchy on one row, with the noisy a_K fed to the low level.
        let [s_buf, a_buf, x_buf] = &mut self.act_bufs;
        for (d, &o) in s_buf.rows(1, obs.len()).iter_mut().zip(obs) {
            *d = o as f32;
        }
        let a_out = self.actor.hi.forward(s_buf.view())?;
        let mut a = a_buf.rows(1, a_out.ncols());
        a.assign(&a_out);
        a.mapv_inplace(&mut noisy);
        let x_out = self.actor.low(s_buf.view(), a_buf.view())?;
        let mut x = x_buf.rows(1, x_out.ncols());
        x.assign(&x_out);
        x.mapv_inplace(&mut noisy);
        let (a, x) = (a_buf.view(), x_buf.view());
        let mut k = 0;
        for j in 1..a.ncols() {
            if a[[0, j]] > a[[0, k]] {
                k = j;
            }
        }
        let (o, w) = (self.offsets[k], self.sizes[k]);
        self.act_x.clear();
        self.act_x.extend(x.row(0).iter().skip(o).take(w).map(|&v| v as f64));
        if explore {
            self.pending.0.clear();
            self.pending.0.extend(a.row(0).iter());
            self.pending.1.clear();
            self.pending.1.extend(x.row(0).iter());
        }
        Ok((k, &self.act_x))
    }

    fn observe(&mut self, e: &Experience) -> Result<()> {
        let xd = self.replay.dims().param;
        let st = &mut self.store;
        st.fill(e.s, e.s_next, e.x, xd);
        self.replay.push(LatentTransition {
            s: st.s.view(),
            k: e.k,
            x: st.x.view(),
            e: ArrayView1::from(&self.pending.0[..]),
            z: ArrayView1::from(&self.pending.1[..]),
            r: e.r as f32,
            s_next: st.s_next.view(),
            terminal: e.terminal,
        })
    }

    fn update(&mut self, total_steps: u64) -> Result<Option<TrainStats>> {
        if total_steps < self.cfg.learning_starts {
            return Ok(None);
        }
        self.train_once().map(Some)
    }

    fn restore(&mut self) {
        self.actor.restore_grads();
        self.actor_target.restore_grads();
        self.critic.restore_grads();
        self.critic_target.restore_grads();
    }
}
