//! HHQN and HHQN-TD3 as the released code implements them (specs/algorithms.md 8.6, 8.7): a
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
use crate::agents::{LatentBatch, LatentDims, LatentReplay, LatentTransition};
use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Activation, Adam, Buf, Mlp, Module, Param, clip_grad_norm, invert_gradients, soft_update};
use crate::rng::Rng;
use ndarray::{Array1, Array2, ArrayView2, Axis, Zip, concatenate, s};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HhqnConfig {
    pub hidden: usize,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// L2 weight decay of the critic's Adam (PyTorch style: added to the gradient).
    pub critic_weight_decay: f64,
    pub gamma: f64,
    pub tau: f64,
    pub actor_clip_norm: f64,
    pub noise_std: f64,
    pub batch_size: usize,
    pub learning_starts: u64,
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
    pub fn check(&self) -> Result<()> {
        for (f, v) in [
            ("hhqn.actor_lr", self.actor_lr),
            ("hhqn.critic_lr", self.critic_lr),
            ("hhqn.actor_clip_norm", self.actor_clip_norm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::config(f, format!("must be positive, got {v}")));
            }
        }
        for (f, v) in [("hhqn.gamma", self.gamma), ("hhqn.tau", self.tau)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::config(f, format!("must lie in [0, 1], got {v}")));
            }
        }
        if !(self.noise_std >= 0.0 && self.critic_weight_decay >= 0.0) {
            return Err(Error::config("hhqn", "noise_std and critic_weight_decay must be >= 0"));
        }
        if self.hidden == 0 || self.batch_size == 0 || self.rl_buffer == 0 {
            return Err(Error::config(
                "hhqn",
                "hidden, batch_size and rl_buffer must be at least 1",
            ));
        }
        Ok(())
    }
}

/// The two-level actor.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Hierarchy<T: Float> {
    pub hi: Mlp<T>,
    pub lo: Mlp<T>,
    /// The low level's input rows [s, a_K].
    #[serde(skip)]
    lo_in: Buf<T>,
}

impl<T: Float> Hierarchy<T> {
    pub fn new(state_dim: usize, k: usize, p: usize, hidden: usize, rng: &mut Rng) -> Result<Self> {
        Ok(Hierarchy {
            hi: Mlp::new("hi", &[state_dim, hidden, hidden, k], Activation::Tanh, rng)?,
            lo: Mlp::new("lo", &[state_dim + k, hidden, hidden, p], Activation::Tanh, rng)?,
            lo_in: Buf::new(),
        })
    }

    /// x_P = lo([s, a_K]).
    pub fn low(&mut self, s: ArrayView2<T>, a_k: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        if s.nrows() != a_k.nrows() {
            return Err(Error::shape(
                "hhqn.lo",
                "s and a_K with the same rows",
                format!("{:?} and {:?}", s.dim(), a_k.dim()),
            ));
        }
        let sd = s.ncols();
        let mut inp = self.lo_in.rows(s.nrows(), sd + a_k.ncols());
        inp.slice_mut(s![.., ..sd]).assign(&s);
        inp.slice_mut(s![.., sd..]).assign(&a_k);
        self.lo.forward(self.lo_in.view())
    }

    /// (a_K, x_P) = (hi(s), lo(s, hi(s))).
    pub fn forward(&mut self, s: ArrayView2<T>) -> Result<(Array2<T>, Array2<T>)> {
        let a = self.hi.forward(s)?.to_owned();
        let x = self.low(s, a.view())?.to_owned();
        Ok((a, x))
    }

    /// Backpropagate dL/da_K (direct) and dL/dx_P after `forward`: the low level gets dL/dx,
    /// the high level its own part plus the low level's gradient with respect to its a_K input.
    pub fn backward(&mut self, da: ArrayView2<T>, dx: ArrayView2<T>) -> Result<()> {
        let sd = self.hi.inputs();
        let d_in = self.lo.backward(dx)?;
        let mut total = da.to_owned();
        total += &d_in.slice(s![.., sd..]);
        self.hi.backward_params(total.view())
    }
}

impl<T: Float> Module<T> for Hierarchy<T> {
    fn visit(&self, f: &mut dyn FnMut(&Param<T>)) {
        self.hi.visit(f);
        self.lo.visit(f);
    }
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<T>)) {
        self.hi.visit_mut(f);
        self.lo.visit_mut(f);
    }
    fn visit_pair(&mut self, o: &Self, f: &mut dyn FnMut(&mut Param<T>, &Param<T>)) {
        self.hi.visit_pair(&o.hi, f);
        self.lo.visit_pair(&o.lo, f);
    }
}

/// One or two critics.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
struct Critics<T: Float> {
    q1: Critic<T>,
    q2: Option<Critic<T>>,
}

impl<T: Float> Module<T> for Critics<T> {
    fn visit(&self, f: &mut dyn FnMut(&Param<T>)) {
        self.q1.visit(f);
        if let Some(q) = &self.q2 {
            q.visit(f);
        }
    }
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<T>)) {
        self.q1.visit_mut(f);
        if let Some(q) = &mut self.q2 {
            q.visit_mut(f);
        }
    }
    fn visit_pair(&mut self, o: &Self, f: &mut dyn FnMut(&mut Param<T>, &Param<T>)) {
        self.q1.visit_pair(&o.q1, f);
        if let (Some(a), Some(b)) = (&mut self.q2, &o.q2) {
            a.visit_pair(b, f);
        }
    }
}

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
        let mut offsets = Vec::new();
        let mut acc = 0;
        for &n in &sizes {
            offsets.push(acc);
            acc += n;
        }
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
        let b = batch.len();
        let bugs = (
            self.cfg.release_bug_frozen_low_target,
            self.cfg.release_bug_next_state_actor_grad,
            self.cfg.release_bug_identical_twins,
        );
        // Compute the target Q value through the target hierarchy.
        let (an, xn) = self.actor_target.forward(batch.s_next.view())?;
        let a_next = concatenate(Axis(1), &[an.view(), xn.view()]).expect("same rows");
        let mut qn = self
            .critic_target
            .q1
            .forward(batch.s_next.view(), a_next.view())?
            .to_owned();
        if let Some(q2) = &mut self.critic_target.q2
            && !bugs.2
        {
            let q2n = q2.forward(batch.s_next.view(), a_next.view())?;
            Zip::from(&mut qn).and(&q2n).for_each(|a, &b| *a = a.min(b));
        }
        let gamma = self.cfg.gamma as f32;
        let y = Zip::from(&batch.r)
            .and(&batch.not_done)
            .and(&qn)
            .map_collect(|&r, &nd, &q| r + nd * gamma * q);

        // Critic step(s) on the stored (a_K, x_P), with L2 weight decay.
        let a_stored = concatenate(Axis(1), &[batch.e.view(), batch.z.view()]).expect("same rows");
        self.critic.zero_grad();
        let mut critic_loss = 0.0;
        let twins = self.critic.q2.is_some();
        let mut step_critic = |q: &mut Critic<f32>, weight: f32| -> Result<()> {
            let qv = q.forward(batch.s.view(), a_stored.view())?;
            let mut g = Array2::zeros((b, 1));
            for n in 0..b {
                let d = qv[[n, 0]] - y[[n, 0]];
                critic_loss += weight as f64 * (d as f64) * (d as f64) / b as f64;
                g[[n, 0]] = weight * 2.0 * d / b as f32;
            }
            q.backward(g.view())
        };
        if twins && bugs.2 {
            // Identical twins: the doubled loss lands on Q1 alone.
            step_critic(&mut self.critic.q1, 2.0)?;
        } else {
            step_critic(&mut self.critic.q1, 1.0)?;
            if let Some(q2) = &mut self.critic.q2 {
                step_critic(q2, 1.0)?;
            }
        }
        if !critic_loss.is_finite() {
            return Err(Error::NonFinite {
                what: "critic loss",
                value: critic_loss,
                step: self.critic_opt.steps(),
            });
        }
        let wd = self.cfg.critic_weight_decay as f32;
        if wd > 0.0 {
            self.critic.visit_mut(&mut |p| p.grad.scaled_add(wd, &p.value));
        }
        self.critic_opt.step(&mut self.critic);

        // Actor step: dQ1/d(a_K, x_P) at the actors' output, inverting gradients, then both
        // actors by the chain rule.
        let (a, x) = self.actor.forward(batch.s.view())?;
        let x_eval = if bugs.1 {
            // The release's mix-up: the low level evaluated at the next state.
            let xs = self.actor.low(batch.s_next.view(), a.view())?.to_owned();
            // Re-run the current-state pass so the backward goes through lo(s, hi(s)).
            self.actor.forward(batch.s.view())?;
            xs
        } else {
            x.clone()
        };
        let joint = concatenate(Axis(1), &[a.view(), x_eval.view()]).expect("same rows");
        let q = self.critic.q1.forward(batch.s.view(), joint.view())?;
        let actor_loss = -q.iter().map(|&v| v as f64).sum::<f64>() / b as f64;
        if !actor_loss.is_finite() {
            return Err(Error::NonFinite {
                what: "actor loss",
                value: actor_loss,
                step: self.hi_opt.steps(),
            });
        }
        let mut g = self.critic.q1.action_grad(1.0 / b as f32)?.to_owned();
        invert_gradients(g.view_mut(), joint.view(), -1.0, 1.0);
        g.mapv_inplace(|v| -v);
        let k = a.ncols();
        self.actor.zero_grad();
        self.actor.backward(g.slice(s![.., ..k]), g.slice(s![.., k..]))?;
        clip_grad_norm(&mut self.actor.hi, self.cfg.actor_clip_norm);
        clip_grad_norm(&mut self.actor.lo, self.cfg.actor_clip_norm);
        self.hi_opt.step(&mut self.actor.hi);
        self.lo_opt.step(&mut self.actor.lo);

        let tau = self.cfg.tau;
        soft_update(&mut self.critic_target, &self.critic, tau);
        soft_update(&mut self.actor_target.hi, &self.actor.hi, tau);
        if !bugs.0 {
            soft_update(&mut self.actor_target.lo, &self.actor.lo, tau);
        }
        Ok(TrainStats {
            critic_loss,
            actor_loss: Some(actor_loss),
            discrete_relabelled: 0,
            continuous_relabelled: 0,
        })
    }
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
        let s = Array1::from_iter(e.s.iter().map(|&v| v as f32));
        let s2 = Array1::from_iter(e.s_next.iter().map(|&v| v as f32));
        let xd = self.replay.dims().param;
        let x = Array1::from_iter((0..xd).map(|i| e.x.get(i).map_or(0.0, |&v| v as f32)));
        let a = Array1::from_vec(self.pending.0.clone());
        let xp = Array1::from_vec(self.pending.1.clone());
        self.replay.push(LatentTransition {
            s: s.view(),
            k: e.k,
            x: x.view(),
            e: a.view(),
            z: xp.view(),
            r: e.r as f32,
            s_next: s2.view(),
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
