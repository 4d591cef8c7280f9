//! H-PPO (Fan et al. 2019) as the released code runs it (algorithms spec 8.8): PPO with a
//! categorical head over k and a Gaussian over every parameter.
//!
//! - actor: discrete branch s -> 256 -> 256 -> softmax(K); continuous branch
//!   s -> 256 -> 256 -> tanh(P) = mu, log_std = column sums of a zero-initialised 10 x P
//!   parameter minus 0.5; critic V: s -> 256 -> 256 -> 1;
//! - act: k ~ Cat(p), pi = clamp(mu + std * N(0, 1), -1, 1), log-prob of the clamped pi under
//!   N(mu, std) summed over all P dimensions; evaluation samples the same way (CODE);
//! - every 50 env steps (and at each episode end) GAE(0.99, 0.95) closes the path; after 50
//!   steps: 10 critic epochs on the value targets, then 2 actor epochs of the clipped surrogate
//!   -min(r A, clip(r, 0.8, 1.2) A) for each head, advantages normalised over the batch.

use crate::agents::TrainStats;
use crate::agents::agent::{Experience, HybridAgent};
use crate::agents::registry::{AgentContext, BuildAgent};
use crate::error::{Error, Result};
use crate::nn::{Activation, Adam, Buf, Mlp, Module, Param, mse};
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{Array2, ArrayView2, Axis, aview1};
use serde::{Deserialize, Serialize};

const LOG_2PI: f64 = 1.837_877_066_409_345_3;

/// HPPO's `[hppo]` section; defaults the CODE's (algorithms spec 8.8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HppoConfig {
    /// Hidden width of every network's layers.
    pub hidden: usize,
    /// The Adam learning rate of both policy heads and the log-std.
    pub actor_lr: f64,
    /// The value network's Adam learning rate.
    pub critic_lr: f64,
    /// Discount.
    pub gamma: f64,
    /// GAE's lambda.
    pub lambda: f64,
    /// PPO's ratio clip epsilon.
    pub clip: f64,
    /// Env steps per update (the CODE's epoch-steps).
    pub rollout_steps: usize,
    /// Full-batch value steps per update.
    pub critic_epochs: usize,
    /// Full-batch policy steps per update.
    pub actor_epochs: usize,
    /// Evaluate with sampled actions, as the CODE does (false: argmax k, mean parameters).
    pub stochastic_eval: bool,
    /// The release's discrete ratio exp(p_new(k) - max_j p_old(j)) of probabilities.
    pub release_bug_discrete_ratio: bool,
    /// The release bootstraps a terminal path end with the last reward instead of 0.
    pub release_bug_terminal_bootstrap: bool,
}

impl Default for HppoConfig {
    fn default() -> Self {
        HppoConfig {
            hidden: 256,
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            rollout_steps: 50,
            critic_epochs: 10,
            actor_epochs: 2,
            stochastic_eval: true,
            release_bug_discrete_ratio: false,
            release_bug_terminal_bootstrap: false,
        }
    }
}

impl HppoConfig {
    /// Every value usable, or a typed error naming the key.
    pub fn check(&self) -> Result<()> {
        let k = Keys::new("hppo");
        k.positive("actor_lr", self.actor_lr)?;
        k.positive("critic_lr", self.critic_lr)?;
        k.fraction("gamma", self.gamma)?;
        k.fraction("lambda", self.lambda)?;
        k.fraction("clip", self.clip)?;
        k.size("hidden", self.hidden)?;
        k.size("rollout_steps", self.rollout_steps)
    }
}

/// Generalised advantage estimation over one path (rewards r_t, values V_t, and the value
/// after the last step): delta_t = r_t + gamma V_{t+1} - V_t, A_t = sum_l (gamma lambda)^l
/// delta_{t+l}; value targets are the discounted rewards-to-go with `last_val` appended.
pub fn gae(r: &[f64], v: &[f64], last_val: f64, gamma: f64, lambda: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut adv, mut ret) = (vec![0.0; r.len()], vec![0.0; r.len()]);
    gae_into(r.iter().copied(), v, last_val, gamma, lambda, &mut adv, &mut ret);
    (adv, ret)
}

/// `gae` written into `adv` and `ret` (as long as `v`), the rewards given by an iterator.
fn gae_into(
    r: impl DoubleEndedIterator<Item = f64>,
    v: &[f64],
    last_val: f64,
    gamma: f64,
    lambda: f64,
    adv: &mut [f64],
    ret: &mut [f64],
) {
    let n = v.len();
    let (mut a, mut g) = (0.0, last_val);
    for (t, r) in (0..n).rev().zip(r.rev()) {
        let v_next = if t + 1 < n { v[t + 1] } else { last_val };
        a = r + gamma * v_next - v[t] + gamma * lambda * a;
        g = r + gamma * g;
        adv[t] = a;
        ret[t] = g;
    }
}

/// Softmax of each row.
pub fn softmax<T: crate::float::Float>(logits: ArrayView2<T>) -> Array2<f64> {
    let mut p = logits.mapv(|v| v.to_f64());
    for mut row in p.rows_mut() {
        softmax_in_place(row.as_slice_mut().expect("a fresh array's rows are contiguous"));
    }
    p
}

/// Softmax of one row of logits, in place (max-shifted).
pub fn softmax_in_place(row: &mut [f64]) {
    let m = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    row.iter_mut().for_each(|v| *v = (*v - m).exp());
    let s: f64 = row.iter().sum();
    row.iter_mut().for_each(|v| *v /= s);
}

/// The index the inverse CDF of `probs` gives `u` in [0, 1): the first k with
/// u < p_0 + ... + p_k (the last index when rounding leaves the sum below u).
fn categorical(probs: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    for (j, &p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return j;
        }
    }
    probs.len() - 1
}

/// Gaussian log-density of `pi` under N(mu, exp(log_std)^2), summed over the row.
pub fn gauss_logp(pi: &[f64], mu: &[f64], log_std: &[f64]) -> f64 {
    pi.iter()
        .zip(mu)
        .zip(log_std)
        .map(|((&x, &m), &ls)| {
            let z = (x - m) / ls.exp();
            -0.5 * z * z - ls - 0.5 * LOG_2PI
        })
        .sum()
}

/// One PPO batch for the surrogate.
pub struct SurrogateBatch<'a> {
    /// The stored discrete actions.
    pub k: &'a [usize],
    /// The stored parameters of every action, B x P.
    pub pi: ArrayView2<'a, f64>,
    /// Old log-probabilities of the stored k (the bug variant: the old maximum probability).
    pub old_d: &'a [f64],
    /// Old log-densities of the stored parameters.
    pub old_c: &'a [f64],
    /// Normalised advantages.
    pub adv: &'a [f64],
}

/// -mean_n [min(r_d A, clip(r_d) A) + min(r_c A, clip(r_c) A)] and its gradients with respect
/// to the logits (B x K), mu (B x P) and log_std (P).
pub fn surrogate(
    logits: ArrayView2<f64>,
    mu: ArrayView2<f64>,
    log_std: &[f64],
    b: &SurrogateBatch,
    clip: f64,
    bug_ratio: bool,
) -> (f64, Array2<f64>, Array2<f64>, Vec<f64>) {
    let mut g = SurrogateGrads::default();
    let loss = surrogate_into(logits, mu, log_std, b, clip, bug_ratio, &mut g);
    (loss, g.dlogits.view().to_owned(), g.dmu.view().to_owned(), g.dls)
}

/// The surrogate's gradients (and the softmax it needs), reused across calls.
#[derive(Clone, Debug, Default)]
pub struct SurrogateGrads {
    probs: Buf<f64>,
    /// d loss / d logits, B x K.
    pub dlogits: Buf<f64>,
    /// d loss / d mu, B x P.
    pub dmu: Buf<f64>,
    /// d loss / d log_std, P.
    pub dls: Vec<f64>,
}

/// `surrogate` with its gradients written into `g`; returns the loss.
pub fn surrogate_into(
    logits: ArrayView2<f64>,
    mu: ArrayView2<f64>,
    log_std: &[f64],
    b: &SurrogateBatch,
    clip: f64,
    bug_ratio: bool,
    g: &mut SurrogateGrads,
) -> f64 {
    let (n, kk) = logits.dim();
    let mut p = g.probs.rows(n, kk);
    p.assign(&logits);
    for mut row in p.rows_mut() {
        softmax_in_place(row.as_slice_mut().expect("buffer rows are contiguous"));
    }
    let p = g.probs.view();
    let mut dlogits = g.dlogits.rows(n, kk);
    let mut dmu = g.dmu.rows(n, mu.ncols());
    g.dls.clear();
    g.dls.resize(log_std.len(), 0.0);
    let dls = &mut g.dls;
    let mut loss = 0.0;
    // d(-min(r A, clip(r) A))/dr: -A where the unclipped term is the smaller (or clip inactive).
    let term = |r: f64, a: f64| -> (f64, f64) {
        let rc = r.clamp(1.0 - clip, 1.0 + clip);
        let (u, c) = (r * a, rc * a);
        let grad = if u <= c || (r > 1.0 - clip && r < 1.0 + clip) {
            -a
        } else {
            0.0
        };
        (-u.min(c), grad)
    };
    for i in 0..n {
        let (k, a) = (b.k[i], b.adv[i]);
        // Discrete head: new = log p_k, d new / d logit_j = [j = k] - p_j; the bug variant
        // uses p_k itself, whose derivative is p_k ([j = k] - p_j).
        let pk = p[[i, k]];
        let (new, scale) = if bug_ratio { (pk, Some(pk)) } else { (pk.ln(), None) };
        let r_d = (new - b.old_d[i]).exp();
        let (l_d, g_d) = term(r_d, a);
        for j in 0..kk {
            let d = f64::from(u8::from(j == k)) - p[[i, j]];
            let dnew = scale.map_or(d, |s| s * d);
            dlogits[[i, j]] = g_d * r_d * dnew / n as f64;
        }
        // Continuous head over all P dimensions.
        let pi = b.pi.row(i);
        let mut lp = 0.0;
        for j in 0..mu.ncols() {
            let s = log_std[j].exp();
            let z = (pi[j] - mu[[i, j]]) / s;
            lp += -0.5 * z * z - log_std[j] - 0.5 * LOG_2PI;
        }
        let r_c = (lp - b.old_c[i]).exp();
        let (l_c, g_c) = term(r_c, a);
        for j in 0..mu.ncols() {
            let s = log_std[j].exp();
            let z = (pi[j] - mu[[i, j]]) / s;
            let w = g_c * r_c / n as f64;
            dmu[[i, j]] = w * z / s;
            dls[j] += w * (z * z - 1.0);
        }
        loss += (l_d + l_c) / n as f64;
    }
    loss
}

/// log_std as column sums of a 10 x P parameter, minus 0.5.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LogStd {
    /// The 10 x P parameter.
    pub p: Param<f32>,
}

impl LogStd {
    fn values_into(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.p
                .value
                .columns()
                .into_iter()
                .map(|c| c.iter().map(|&v| v as f64).sum::<f64>() - 0.5),
        );
    }
}

crate::impl_module!(LogStd: f32 { p });

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Sample {
    s: Vec<f32>,
    k: usize,
    pi: Vec<f64>,
    old_d: f64,
    old_c: f64,
    r: f64,
    v: f64,
}

/// Hybrid PPO: a discrete and a continuous policy head on one value function.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Hppo {
    cfg: HppoConfig,
    sizes: Vec<usize>,
    offsets: Vec<usize>,
    disc: Mlp<f32>,
    cont: Mlp<f32>,
    log_std: LogStd,
    value: Mlp<f32>,
    opt_disc: Adam<f32>,
    opt_cont: Adam<f32>,
    opt_std: Adam<f32>,
    opt_value: Adam<f32>,
    rollout: Vec<Sample>,
    adv: Vec<f64>,
    ret: Vec<f64>,
    /// Start of the open path within the rollout.
    path_start: usize,
    last_s_next: Vec<f64>,
    rng_explore: Rng,
    rng_eval: Rng,
    #[serde(skip)]
    pending: Option<Sample>,
    #[serde(skip)]
    act_x: Vec<f64>,
    /// Acting scratch, kept between steps: the observation row, the action probabilities, mu,
    /// the log std, the parameters; samples of past rollouts whose vectors are reused.
    #[serde(skip)]
    act: ActScratch,
    /// Update scratch: the rollout as arrays, targets, gradients.
    #[serde(skip)]
    upd: UpdateScratch,
}

#[derive(Clone, Debug, Default)]
struct UpdateScratch {
    s: Buf<f32>,
    /// dL/d(output) of the value, discrete and continuous nets (one buffer per width: a
    /// `Buf` reallocates when its width changes).
    g_value: Buf<f32>,
    g_disc: Buf<f32>,
    g_cont: Buf<f32>,
    /// The value's outputs in f64 and the MSE's gradient with respect to them.
    v64: Buf<f64>,
    g_v64: Buf<f64>,
    v: Vec<f64>,
    adv: Vec<f64>,
    k: Vec<usize>,
    pi: Buf<f64>,
    old_d: Vec<f64>,
    old_c: Vec<f64>,
    logits: Buf<f64>,
    mu: Buf<f64>,
    ls: Vec<f64>,
    grads: SurrogateGrads,
}

#[derive(Clone, Debug, Default)]
struct ActScratch {
    s: Buf<f32>,
    probs: Vec<f64>,
    mu: Vec<f64>,
    ls: Vec<f64>,
    pi: Vec<f64>,
    spare: Vec<Sample>,
}

impl BuildAgent for Hppo {
    /// `[hppo]`.
    fn from_context(ctx: &AgentContext) -> Result<Self> {
        Hppo::new(
            ctx.sections.hppo.clone(),
            ctx.state_dim,
            ctx.param_sizes.to_vec(),
            ctx.seed,
        )
    }
}

impl Hppo {
    /// Value network and both heads for K actions with `sizes[k]` parameters each.
    pub fn new(cfg: HppoConfig, state_dim: usize, sizes: Vec<usize>, seed: u64) -> Result<Self> {
        cfg.check()?;
        let (k, p, h) = (sizes.len(), sizes.iter().sum::<usize>().max(1), cfg.hidden);
        let mut init = Rng::derive(seed, 3);
        let offsets = crate::envs::param_offsets(&sizes);
        Ok(Hppo {
            disc: Mlp::new("disc", &[state_dim, h, h, k], Activation::Identity, &mut init)?,
            cont: Mlp::new("cont", &[state_dim, h, h, p], Activation::Tanh, &mut init)?,
            log_std: LogStd {
                p: Param::new("log_std", Array2::zeros((10, p))),
            },
            value: Mlp::new("v", &[state_dim, h, h, 1], Activation::Identity, &mut init)?,
            opt_disc: Adam::new(cfg.actor_lr)?,
            opt_cont: Adam::new(cfg.actor_lr)?,
            opt_std: Adam::new(cfg.actor_lr)?,
            opt_value: Adam::new(cfg.critic_lr)?,
            rollout: Vec::new(),
            adv: Vec::new(),
            ret: Vec::new(),
            path_start: 0,
            last_s_next: Vec::new(),
            rng_explore: Rng::derive(seed, 4),
            rng_eval: Rng::derive(seed, 8),
            pending: None,
            act_x: Vec::new(),
            act: ActScratch::default(),
            upd: UpdateScratch::default(),
            sizes,
            offsets,
            cfg,
        })
    }

    /// Holds the explored action's sample until `observe` gives its reward: the state, the
    /// drawn parameters and the old log-probabilities the PPO ratios (Eq. 16) divide by. The
    /// action scratch still holds the policy act computed it from.
    fn hold_sample(&mut self, obs: &[f64], k: usize) -> Result<()> {
        let sc = &mut self.act;
        let old_d = if self.cfg.release_bug_discrete_ratio {
            sc.probs.iter().copied().fold(0.0, f64::max)
        } else {
            sc.probs[k].ln()
        };
        // An unobserved pending sample (greedy interruptions) or a spare one is refilled.
        let mut smp = self.pending.take().or_else(|| sc.spare.pop()).unwrap_or_default();
        smp.s.clear();
        smp.s.extend(obs.iter().map(|&v| v as f32));
        smp.pi.clear();
        smp.pi.extend_from_slice(&sc.pi);
        smp.k = k;
        smp.old_c = gauss_logp(&sc.pi, &sc.mu, &sc.ls);
        smp.old_d = old_d;
        smp.r = 0.0;
        smp.v = self.v_of(obs)?;
        self.pending = Some(smp);
        Ok(())
    }

    fn v_of(&mut self, s: &[f64]) -> Result<f64> {
        for (d, &o) in self.act.s.rows(1, s.len()).iter_mut().zip(s) {
            *d = o as f32;
        }
        Ok(self.value.forward(self.act.s.view())?[[0, 0]] as f64)
    }

    /// Close the open path with the value after its last step.
    fn finish_path(&mut self, last_val: f64) {
        let path = &self.rollout[self.path_start..];
        let sc = &mut self.upd;
        sc.v.clear();
        sc.v.extend(path.iter().map(|x| x.v));
        let start = self.adv.len();
        self.adv.resize(start + path.len(), 0.0);
        self.ret.resize(start + path.len(), 0.0);
        let (adv, ret) = (&mut self.adv[start..], &mut self.ret[start..]);
        gae_into(
            path.iter().map(|x| x.r),
            &sc.v,
            last_val,
            self.cfg.gamma,
            self.cfg.lambda,
            adv,
            ret,
        );
        self.path_start = self.rollout.len();
    }

    fn ppo_update(&mut self) -> Result<TrainStats> {
        self.stage_rollout();
        let v_loss = self.value_epochs()?;
        let pi_loss = self.policy_epochs()?;
        // Finished samples keep their vectors for the next rollout's steps.
        self.act.spare.append(&mut self.rollout);
        self.adv.clear();
        self.ret.clear();
        self.path_start = 0;
        Ok(TrainStats {
            critic_loss: v_loss,
            actor_loss: Some(pi_loss),
            discrete_relabelled: 0,
            continuous_relabelled: 0,
        })
    }

    /// The rollout as update tensors: states, actions, the behaviour policy's values and the
    /// advantages normalised over the batch.
    fn stage_rollout(&mut self) {
        let n = self.rollout.len();
        let sd = self.rollout[0].s.len();
        let sc = &mut self.upd;
        let mut s = sc.s.rows(n, sd);
        for (mut row, x) in s.rows_mut().into_iter().zip(&self.rollout) {
            row.iter_mut().zip(&x.s).for_each(|(d, &v)| *d = v);
        }
        let m = self.adv.iter().sum::<f64>() / n as f64;
        let sdv = (self.adv.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / n as f64).sqrt();
        sc.adv.clear();
        sc.adv.extend(self.adv.iter().map(|a| (a - m) / (sdv + 1e-8)));
        sc.k.clear();
        sc.k.extend(self.rollout.iter().map(|x| x.k));
        let p = self.log_std.p.value.ncols();
        let mut pi = sc.pi.rows(n, p);
        for (mut row, x) in pi.rows_mut().into_iter().zip(&self.rollout) {
            row.iter_mut().zip(&x.pi).for_each(|(d, &v)| *d = v);
        }
        sc.old_d.clear();
        sc.old_d.extend(self.rollout.iter().map(|x| x.old_d));
        sc.old_c.clear();
        sc.old_c.extend(self.rollout.iter().map(|x| x.old_c));
    }

    /// `critic_epochs` full-batch steps of the value MSE to the returns; the last loss.
    fn value_epochs(&mut self) -> Result<f64> {
        let n = self.rollout.len();
        let sc = &mut self.upd;
        let mut v_loss = 0.0;
        for _ in 0..self.cfg.critic_epochs {
            // The MSE in f64, against the f64 returns.
            let v = self.value.forward(sc.s.view())?;
            sc.v64.rows(n, 1).zip_mut_with(&v, |d, &x| *d = x as f64);
            let ret = aview1(&self.ret).insert_axis(Axis(1));
            v_loss = mse(sc.v64.view(), ret, &mut sc.g_v64);
            sc.g_value
                .rows(n, 1)
                .zip_mut_with(&sc.g_v64.view(), |d, &x| *d = x as f32);
            Error::check_finite("value loss", v_loss, self.opt_value.steps())?;
            self.value.zero_grad();
            self.value.backward_params(sc.g_value.view())?;
            self.opt_value.step(&mut self.value);
        }
        Ok(v_loss)
    }

    /// `actor_epochs` full-batch steps of the clipped surrogate on both heads and the shared
    /// log-std; the last loss.
    fn policy_epochs(&mut self) -> Result<f64> {
        let n = self.rollout.len();
        let sc = &mut self.upd;
        let s = sc.s.view();
        let batch = SurrogateBatch {
            k: &sc.k,
            pi: sc.pi.view(),
            old_d: &sc.old_d,
            old_c: &sc.old_c,
            adv: &sc.adv,
        };
        let mut pi_loss = 0.0;
        for _ in 0..self.cfg.actor_epochs {
            let logits = self.disc.forward(s)?;
            let mut l64 = sc.logits.rows(n, logits.ncols());
            l64.zip_mut_with(&logits, |d, &v| *d = v as f64);
            let mu = self.cont.forward(s)?;
            let mut mu64 = sc.mu.rows(n, mu.ncols());
            mu64.zip_mut_with(&mu, |d, &v| *d = v as f64);
            self.log_std.values_into(&mut sc.ls);
            let loss = surrogate_into(
                sc.logits.view(),
                sc.mu.view(),
                &sc.ls,
                &batch,
                self.cfg.clip,
                self.cfg.release_bug_discrete_ratio,
                &mut sc.grads,
            );
            Error::check_finite("policy loss", loss, self.opt_disc.steps())?;
            pi_loss = loss;
            let to_f32 = |src: ArrayView2<f64>, dst: &mut Buf<f32>| {
                dst.rows(src.nrows(), src.ncols())
                    .zip_mut_with(&src, |d, &v| *d = v as f32);
            };
            self.disc.zero_grad();
            to_f32(sc.grads.dlogits.view(), &mut sc.g_disc);
            self.disc.backward_params(sc.g_disc.view())?;
            self.opt_disc.step(&mut self.disc);
            self.cont.zero_grad();
            to_f32(sc.grads.dmu.view(), &mut sc.g_cont);
            self.cont.backward_params(sc.g_cont.view())?;
            self.opt_cont.step(&mut self.cont);
            // Every row of the 10 x P matrix receives d loss / d log_std of its column.
            for mut row in self.log_std.p.grad.rows_mut() {
                for (g, &d) in row.iter_mut().zip(&sc.grads.dls) {
                    *g = d as f32;
                }
            }
            self.opt_std.step(&mut self.log_std);
        }
        Ok(pi_loss)
    }
}

impl HybridAgent for Hppo {
    /// HPPO evaluates with its sampling policy, as the CODE does (algorithms spec 8.8).
    fn eval_policy(&self) -> &'static str {
        if self.cfg.stochastic_eval {
            "sampled-policy"
        } else {
            "greedy"
        }
    }

    fn act(&mut self, obs: &[f64], explore: bool) -> Result<(usize, &[f64])> {
        let sc = &mut self.act;
        for (d, &o) in sc.s.rows(1, obs.len()).iter_mut().zip(obs) {
            *d = o as f32;
        }
        sc.probs.clear();
        sc.probs
            .extend(self.disc.forward(sc.s.view())?.iter().map(|&v| v as f64));
        softmax_in_place(&mut sc.probs);
        sc.mu.clear();
        sc.mu.extend(self.cont.forward(sc.s.view())?.iter().map(|&v| v as f64));
        self.log_std.values_into(&mut sc.ls);
        let (probs, mu, ls) = (&sc.probs, &sc.mu, &sc.ls);
        let sample = explore || self.cfg.stochastic_eval;
        // Evaluation draws from its own stream so it never shifts the training noise.
        let rng = if explore {
            &mut self.rng_explore
        } else {
            &mut self.rng_eval
        };
        let k = if sample {
            categorical(probs, rng.uniform())
        } else {
            (0..probs.len()).fold(0, |b, j| if probs[j] > probs[b] { j } else { b })
        };
        sc.pi.clear();
        if sample {
            sc.pi.extend(
                mu.iter()
                    .zip(ls)
                    .map(|(&m, &l)| (m + l.exp() * rng.normal()).clamp(-1.0, 1.0)),
            );
        } else {
            sc.pi.extend_from_slice(mu);
        }
        let (o, w) = (self.offsets[k], self.sizes[k]);
        self.act_x.clear();
        self.act_x.extend_from_slice(&sc.pi[o..o + w]);
        if explore {
            self.hold_sample(obs, k)?;
        }
        Ok((k, &self.act_x))
    }

    fn observe(&mut self, e: &Experience) -> Result<()> {
        let mut smp = self
            .pending
            .take()
            .ok_or_else(|| Error::config("hppo", "observe without an explored action"))?;
        smp.r = e.r;
        self.rollout.push(smp);
        self.last_s_next.clear();
        self.last_s_next.extend_from_slice(e.s_next);
        if e.done {
            let last = if e.terminal {
                if self.cfg.release_bug_terminal_bootstrap {
                    e.r
                } else {
                    0.0
                }
            } else {
                self.v_of(e.s_next)?
            };
            self.finish_path(last);
        }
        Ok(())
    }

    fn update(&mut self, _total_steps: u64) -> Result<Option<TrainStats>> {
        if self.rollout.len() < self.cfg.rollout_steps {
            return Ok(None);
        }
        if self.path_start < self.rollout.len() {
            let s = std::mem::take(&mut self.last_s_next);
            let last = self.v_of(&s);
            self.last_s_next = s;
            self.finish_path(last?);
        }
        self.ppo_update().map(Some)
    }

    fn restore(&mut self) {
        self.disc.restore_grads();
        self.cont.restore_grads();
        self.log_std.restore_grads();
        self.value.restore_grads();
    }
}

#[cfg(test)]
mod tests {
    use super::categorical;

    #[test]
    fn categorical_inverts_the_cdf() {
        let p = [0.2, 0.5, 0.3];
        assert_eq!(categorical(&p, 0.0), 0);
        assert_eq!(categorical(&p, 0.199), 0);
        assert_eq!(categorical(&p, 0.2), 1);
        assert_eq!(categorical(&p, 0.69), 1);
        assert_eq!(categorical(&p, 0.71), 2);
        // Rounding can leave the sum below u: the last action, never out of range.
        assert_eq!(categorical(&[0.3, 0.3], 0.9), 1);
    }
}
