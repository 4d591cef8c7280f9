//! P-DQN (Xiong et al. 2018), its TD3-style twin variant PDQN-TD3, and MP-DQN (Bester et al.
//! 2019), as algorithms spec 8.3-8.5 describe the code behind the paper's numbers.
//!
//! A parameter network x(s) (s -> 256 -> 256 -> P, linear, plus a frozen linear passthrough
//! W s + b holding hand-made initial parameters) proposes every action's parameters; a Q network on [s, x]
//! scores the K discrete actions. MP-DQN evaluates the Q network K times, pass k seeing only
//! x_k (the other slices zeroed), and keeps output k of pass k.
//!
//! - act: epsilon-greedy over k (epsilon 1 -> 0.01 over 1000 episodes), x(s) plus a tiny OU
//!   noise on the chosen action's parameters;
//! - Q step: y = r + gamma * not_done * max_k Q'(s', x'(s')) (PDQN-TD3: the min over two Q
//!   trunks), loss `MSE(Q(s, x_stored)[k], y)`, global norm clip;
//! - x step: ascend mean_n sum_k Q(s_n, x(s_n))_k through dQ/dx with inverting gradients on the
//!   unsquashed outputs, norm clip; soft updates of both targets every step.

use crate::agents::TrainStats;
use crate::agents::agent::{Experience, HybridAgent};
use crate::agents::registry::{AgentContext, Algo, BuildAgent};
use crate::agents::replay::StoreRows;
use crate::agents::schedule::LinearDecay;
use crate::agents::{LatentBatch, LatentDims, LatentReplay, LatentTransition};
use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Activation, Adam, Buf, Mlp, Module, clip_grad_norm, invert_gradients, mse, soft_update};
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{Array2, ArrayView1, ArrayView2, ArrayViewMut2, Axis, aview1, s};
use serde::{Deserialize, Serialize};

/// Which member of the PDQN family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PdqnVariant {
    /// One Q network (algorithms spec 8.3).
    Pdqn,
    /// Twin Q networks with TD3's target rules (algorithms spec 8.4).
    PdqnTd3,
    /// One Q pass per discrete action (algorithms spec 8.5).
    MpDqn,
}

/// How the parameter network's output layer starts (its hidden layers always take the PyTorch
/// default).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum XOutputInit {
    /// The PyTorch default U(-1/sqrt(fan_in), 1/sqrt(fan_in)), as the release.
    Default,
    /// Weights and bias 0: x(s) starts exactly at the passthrough's hand-made parameters.
    Zeros,
    /// Weights N(0, x_output_std^2), bias 0: x(s) starts within a tiny spread of the passthrough.
    Normal,
}

/// The PDQN family's `[pdqn]` section; defaults the CODE's (algorithms spec 8.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PdqnConfig {
    /// Hidden width of both networks' layers.
    pub hidden: usize,
    /// The Q network's learning rate.
    pub q_lr: f64,
    /// The parameter network's learning rate.
    pub x_lr: f64,
    /// Soft-update rate of the Q target.
    pub tau_q: f64,
    /// Soft-update rate of the parameter network's target.
    pub tau_x: f64,
    /// Discount.
    pub gamma: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Replay capacity.
    pub rl_buffer: usize,
    /// Updates start at max(batch_size, this) env steps.
    pub learning_starts: u64,
    /// Global gradient-norm clip of both networks.
    pub clip_norm: f64,
    /// Epsilon-greedy: epsilon at episode 0 ...
    pub epsilon_start: f64,
    /// ... after the decay ...
    pub epsilon_end: f64,
    /// ... which takes this many episodes.
    pub epsilon_episodes: u64,
    /// OU noise on the chosen parameters (theta 0.15, sigma 1e-4, never reset).
    pub ou_theta: f64,
    /// The OU noise's sigma (see `ou_theta`).
    pub ou_sigma: f64,
    /// The passthrough's bias: the initial parameters in [-1, 1] (length P; empty: zeros).
    pub initial_params: Vec<f64>,
    /// The passthrough's weights on the scaled state, one row of state_dim values per
    /// parameter (P rows; empty: zeros, a constant passthrough).
    pub initial_weights: Vec<Vec<f64>>,
    /// The parameter network's output-layer init. On Goal it decides whether a seed's greedy
    /// policy collapses to shooting from the kick-off (results/README.md).
    pub x_output_init: XOutputInit,
    /// The weights' standard deviation under `x_output_init = "normal"`.
    pub x_output_std: f64,
    /// The release's `rnd < 1.0` epsilon test (Platform / Goal / Hard Goal scripts): every
    /// action is random.
    pub release_bug_always_random: bool,
    /// PDQN-TD3: Q2's output layer is Q1's (the release computes `layers_1[-1](trunk_2)`).
    pub release_bug_shared_q2_head: bool,
}

impl Default for PdqnConfig {
    /// The CODE's Catch Point / Hard Move values (algorithms spec 8.3).
    fn default() -> Self {
        PdqnConfig {
            hidden: 256,
            q_lr: 1e-3,
            x_lr: 1e-4,
            tau_q: 0.01,
            tau_x: 0.001,
            gamma: 0.95,
            batch_size: 128,
            rl_buffer: 100_000,
            learning_starts: 128,
            clip_norm: 1.0,
            epsilon_start: 1.0,
            epsilon_end: 0.01,
            epsilon_episodes: 1000,
            ou_theta: 0.15,
            ou_sigma: 1e-4,
            initial_params: Vec::new(),
            initial_weights: Vec::new(),
            x_output_init: XOutputInit::Default,
            x_output_std: 1e-5,
            release_bug_always_random: false,
            release_bug_shared_q2_head: false,
        }
    }
}

impl PdqnConfig {
    /// Every value usable, or a typed error naming the key (the passthrough's sizes too).
    pub fn check(&self, state_dim: usize, total_params: usize) -> Result<()> {
        let k = Keys::new("pdqn");
        k.positive("q_lr", self.q_lr)?;
        k.positive("x_lr", self.x_lr)?;
        k.positive("clip_norm", self.clip_norm)?;
        k.positive("x_output_std", self.x_output_std)?;
        k.fraction("tau_q", self.tau_q)?;
        k.fraction("tau_x", self.tau_x)?;
        k.fraction("gamma", self.gamma)?;
        k.fraction("epsilon_start", self.epsilon_start)?;
        k.fraction("epsilon_end", self.epsilon_end)?;
        k.size("hidden", self.hidden)?;
        k.size("batch_size", self.batch_size)?;
        k.size("rl_buffer", self.rl_buffer)?;
        if !self.initial_params.is_empty() && self.initial_params.len() != total_params {
            return Err(Error::config(
                "pdqn.initial_params",
                format!(
                    "needs {total_params} values (one per parameter), got {}",
                    self.initial_params.len()
                ),
            ));
        }
        let rows_ok = self.initial_weights.iter().all(|r| r.len() == state_dim);
        if !self.initial_weights.is_empty() && (self.initial_weights.len() != total_params || !rows_ok) {
            return Err(Error::config(
                "pdqn.initial_weights",
                format!("needs {total_params} rows (one per parameter) of {state_dim} values (one per state feature)"),
            ));
        }
        if let Some(v) = self
            .initial_params
            .iter()
            .chain(self.initial_weights.iter().flatten())
            .find(|v| !v.is_finite())
        {
            return Err(Error::config(
                "pdqn.initial_params / initial_weights",
                format!("must be finite, got {v}"),
            ));
        }
        Ok(())
    }
}

/// The Q network(s) on [s, x]: K outputs each.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct QNets<T: Float> {
    /// The first Q network.
    pub q1: Mlp<T>,
    /// The second (PDQN-TD3).
    pub q2: Option<Mlp<T>>,
}

crate::impl_module!(QNets { q1, q2 });

/// The frozen passthrough x0(s) = W s + b of the hand-made initial parameters (never trained).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Passthrough<T: Float> {
    /// P values.
    pub bias: Vec<T>,
    /// P x state_dim, row-major; empty when W = 0 (Platform: a constant).
    pub weights: Vec<T>,
}

impl<T: Float> Passthrough<T> {
    /// x += W s + b, row by row.
    fn add_to(&self, s: ArrayView2<T>, mut x: ArrayViewMut2<T>) {
        let sd = s.ncols();
        for (srow, mut row) in s.rows().into_iter().zip(x.rows_mut()) {
            for (j, (v, &b)) in row.iter_mut().zip(&self.bias).enumerate() {
                let mut x0 = b;
                if !self.weights.is_empty() {
                    for (&w, &si) in self.weights[j * sd..(j + 1) * sd].iter().zip(srow) {
                        x0 += w * si;
                    }
                }
                *v += x0;
            }
        }
    }
}

/// The parameter network with its frozen passthrough.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct ParamNet<T: Float> {
    /// The trained network.
    pub net: Mlp<T>,
    /// The frozen hand-made part.
    pub passthrough: Passthrough<T>,
    #[serde(skip)]
    out: Buf<T>,
}

crate::impl_module!(ParamNet { net });

impl<T: Float> ParamNet<T> {
    /// The network with its passthrough.
    pub fn new(net: Mlp<T>, passthrough: Passthrough<T>) -> Self {
        ParamNet {
            net,
            passthrough,
            out: Buf::new(),
        }
    }

    /// x(s) = net(s) + W s + b (B x P).
    pub fn forward(&mut self, s: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        let y = self.net.forward(s)?;
        let mut x = self.out.rows(y.nrows(), y.ncols());
        x.assign(&y);
        self.passthrough.add_to(s, x);
        Ok(self.out.view())
    }
}

/// The action layout and how the Q network sees x.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Layout {
    /// Observation width.
    pub state_dim: usize,
    /// P_k for every discrete action k.
    pub sizes: Vec<usize>,
    /// Where each action's parameters start in x.
    pub offsets: Vec<usize>,
    /// MP-DQN: one pass per action, the other actions' parameters zeroed.
    pub multipass: bool,
}

impl Layout {
    /// The layout of `sizes`.
    pub fn new(state_dim: usize, sizes: Vec<usize>, multipass: bool) -> Self {
        let offsets = crate::envs::param_offsets(&sizes);
        Layout {
            state_dim,
            sizes,
            offsets,
            multipass,
        }
    }
    /// K.
    pub fn k(&self) -> usize {
        self.sizes.len()
    }
    /// P, all parameters (at least 1).
    pub fn p(&self) -> usize {
        self.sizes.iter().sum::<usize>().max(1)
    }

    /// The Q network's input rows, written into `buf`: [s, x] (B rows), or for MP-DQN K rows
    /// per sample, row (n, k) = [s_n, x_n with every slice but k zeroed].
    pub fn q_input_into<'a, T: Float>(
        &self,
        s: ArrayView2<T>,
        x: ArrayView2<T>,
        buf: &'a mut Buf<T>,
    ) -> ArrayView2<'a, T> {
        let (b, sd) = (s.nrows(), self.state_dim);
        let rows = if self.multipass { b * self.k() } else { b };
        let mut inp = buf.rows(rows, sd + self.p());
        inp.fill(T::zero());
        for n in 0..b {
            if !self.multipass {
                inp.slice_mut(s![n, ..sd]).assign(&s.row(n));
                inp.slice_mut(s![n, sd..]).assign(&x.row(n));
                continue;
            }
            for j in 0..self.k() {
                let r = n * self.k() + j;
                inp.slice_mut(s![r, ..sd]).assign(&s.row(n));
                let (o, w) = (self.offsets[j], self.sizes[j]);
                inp.slice_mut(s![r, sd + o..sd + o + w])
                    .assign(&x.slice(s![n, o..o + w]));
            }
        }
        buf.view()
    }

    /// Q(s_n, .)_j from the network output on `q_input` rows.
    pub fn q_value<T: Float>(&self, out: ArrayView2<T>, n: usize, j: usize) -> T {
        if self.multipass {
            out[[n * self.k() + j, j]]
        } else {
            out[[n, j]]
        }
    }

    /// Q values (B x K) from the network output on `q_input_into` rows, written into `buf`.
    pub fn q_values_into<'a, T: Float>(&self, out: ArrayView2<T>, b: usize, buf: &'a mut Buf<T>) -> ArrayView2<'a, T> {
        let mut q = buf.rows(b, self.k());
        for n in 0..b {
            for j in 0..self.k() {
                q[[n, j]] = self.q_value(out, n, j);
            }
        }
        buf.view()
    }

    /// dL/d(network output) from dL/dQ (B x K).
    pub fn q_out_grad<T: Float>(&self, dq: ArrayView2<T>) -> Array2<T> {
        self.q_out_grad_into(dq, &mut Buf::new()).to_owned()
    }

    /// `q_out_grad` written into `buf`.
    pub fn q_out_grad_into<'a, T: Float>(&self, dq: ArrayView2<T>, buf: &'a mut Buf<T>) -> ArrayView2<'a, T> {
        let (b, k) = dq.dim();
        if !self.multipass {
            buf.rows(b, k).assign(&dq);
            return buf.view();
        }
        let mut g = buf.rows(b * k, k);
        g.fill(T::zero());
        for n in 0..b {
            for j in 0..k {
                g[[n * k + j, j]] = dq[[n, j]];
            }
        }
        buf.view()
    }

    /// dL/dx (B x P) from dL/d(input rows), written into `buf`: pass k contributes only to
    /// slice k.
    pub fn x_grad_into<'a, T: Float>(&self, d_in: ArrayView2<T>, b: usize, buf: &'a mut Buf<T>) -> ArrayView2<'a, T> {
        let sd = self.state_dim;
        let mut g = buf.rows(b, self.p());
        if !self.multipass {
            g.assign(&d_in.slice(s![.., sd..]));
            return buf.view();
        }
        let k = self.k();
        g.fill(T::zero());
        for n in 0..b {
            for j in 0..k {
                let (o, w) = (self.offsets[j], self.sizes[j]);
                g.slice_mut(s![n, o..o + w])
                    .assign(&d_in.slice(s![n * k + j, sd + o..sd + o + w]));
            }
        }
        buf.view()
    }
}

/// Buffers of the Q products, reused across training calls.
#[derive(Clone, Debug, Default)]
pub struct QScratch<T> {
    input: Buf<T>,
    q: Buf<T>,
    dq: Buf<T>,
    out_grad: Buf<T>,
    x_grad: Buf<T>,
}

/// Q(s, x) of one trunk (B x K).
pub fn q_forward<T: Float>(net: &mut Mlp<T>, layout: &Layout, s: ArrayView2<T>, x: ArrayView2<T>) -> Result<Array2<T>> {
    Ok(q_forward_with(net, layout, s, x, &mut QScratch::default())?.to_owned())
}

/// `q_forward` into the scratch buffers (the view is `sc`'s Q buffer).
pub fn q_forward_with<'a, T: Float>(
    net: &mut Mlp<T>,
    layout: &Layout,
    s: ArrayView2<T>,
    x: ArrayView2<T>,
    sc: &'a mut QScratch<T>,
) -> Result<ArrayView2<'a, T>> {
    let inp = layout.q_input_into(s, x, &mut sc.input);
    let out = net.forward(inp)?;
    Ok(layout.q_values_into(out, s.nrows(), &mut sc.q))
}

/// Backpropagate dL/dQ (B x K) through one trunk after `q_forward_with`, accumulating its
/// parameter gradients.
pub fn q_backward_params<T: Float>(
    net: &mut Mlp<T>,
    layout: &Layout,
    dq: ArrayView2<T>,
    sc: &mut QScratch<T>,
) -> Result<()> {
    let g_out = layout.q_out_grad_into(dq, &mut sc.out_grad);
    Ok(net.backward_params(g_out)?)
}

/// The parameter network's objective mean_n sum_k Q(s_n, x(s_n))_k: returns (value, dL/dx),
/// leaving the Q network's parameter gradients untouched (algorithms spec 8.3).
pub fn param_objective<T: Float>(
    q: &mut Mlp<T>,
    layout: &Layout,
    s: ArrayView2<T>,
    x: ArrayView2<T>,
) -> Result<(f64, Array2<T>)> {
    let mut sc = QScratch::default();
    let (value, g) = param_objective_with(q, layout, s, x, &mut sc)?;
    Ok((value, g.to_owned()))
}

/// `param_objective` into the scratch buffers (dL/dx is `sc`'s x-gradient buffer).
pub fn param_objective_with<'a, T: Float>(
    q: &mut Mlp<T>,
    layout: &Layout,
    s: ArrayView2<T>,
    x: ArrayView2<T>,
    sc: &'a mut QScratch<T>,
) -> Result<(f64, ArrayView2<'a, T>)> {
    let b = s.nrows();
    let qv = q_forward_with(q, layout, s, x, sc)?;
    let value = qv.iter().map(|v| v.to_f64()).sum::<f64>() / b as f64;
    let k = qv.ncols();
    sc.dq.rows(b, k).fill(T::from_f64(1.0 / b as f64));
    let g_out = layout.q_out_grad_into(sc.dq.view(), &mut sc.out_grad);
    let d_in = q.backward_input(g_out)?;
    Ok((value, layout.x_grad_into(d_in, b, &mut sc.x_grad)))
}

/// PDQN, PDQN-TD3 or MP-DQN.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Pdqn {
    cfg: PdqnConfig,
    variant: PdqnVariant,
    layout: Layout,
    q: QNets<f32>,
    q_target: QNets<f32>,
    x: ParamNet<f32>,
    x_target: ParamNet<f32>,
    q_opt: Adam<f32>,
    x_opt: Adam<f32>,
    replay: LatentReplay<f32>,
    rng_explore: Rng,
    rng_train: Rng,
    ou: Vec<f64>,
    episodes: u64,
    #[serde(skip)]
    act_x: Vec<f64>,
    #[serde(skip)]
    pending: Vec<f64>,
    #[serde(skip)]
    batch: Option<LatentBatch<f32>>,
    /// Acting buffers: the observation row and the Q network's input.
    #[serde(skip)]
    act_s: Buf<f32>,
    #[serde(skip)]
    act_in: Buf<f32>,
    /// The last env step converted for the replay.
    #[serde(skip)]
    store: StoreRows,
    #[serde(skip)]
    scratch: TrainScratch,
}

/// Training-call buffers: the Q products', the targets, dL/dQ and the parameter gradient.
#[derive(Clone, Debug, Default)]
struct TrainScratch {
    q: QScratch<f32>,
    next: Vec<f32>,
    y: Vec<f32>,
    /// Q(s, x_stored)[k] of each row, and the MSE's gradient with respect to it.
    q_picked: Buf<f32>,
    d_picked: Buf<f32>,
    dq: Buf<f32>,
    g: Buf<f32>,
}

impl BuildAgent for Pdqn {
    /// `[pdqn]`; the variant from the algorithm.
    fn from_context(ctx: &AgentContext) -> Result<Self> {
        let variant = match ctx.algo {
            Algo::Pdqn => PdqnVariant::Pdqn,
            Algo::PdqnTd3 => PdqnVariant::PdqnTd3,
            Algo::Mpdqn => PdqnVariant::MpDqn,
            other => return Err(Error::config("algo", format!("{other} is not in the PDQN family"))),
        };
        let sizes = ctx.param_sizes.to_vec();
        Pdqn::new(ctx.sections.pdqn.clone(), variant, ctx.state_dim, sizes, ctx.seed)
    }
}

/// The parameter network x(s) = net(s) + W s + b: the hidden layers drawn from `init` after
/// the Q networks, the output layer as `x_output_init` says, the passthrough from the config's
/// initial parameters and weights.
fn param_net(cfg: &PdqnConfig, state_dim: usize, p: usize, init: &mut Rng) -> Result<ParamNet<f32>> {
    let h = cfg.hidden;
    let passthrough = Passthrough {
        bias: if cfg.initial_params.is_empty() {
            vec![0.0; p]
        } else {
            cfg.initial_params.iter().map(|&v| v as f32).collect()
        },
        weights: cfg.initial_weights.iter().flatten().map(|&v| v as f32).collect(),
    };
    // The default draw comes first whatever the option, so the Q networks and hidden layers
    // are the same networks under every output init.
    let mut x_net = Mlp::new("x", &[state_dim, h, h, p], Activation::Identity, init)?;
    let out = x_net.layers.last_mut().expect("three layers");
    match cfg.x_output_init {
        XOutputInit::Default => {}
        XOutputInit::Zeros => {
            out.w.value.fill(0.0);
            out.b.value.fill(0.0);
        }
        XOutputInit::Normal => {
            let std = cfg.x_output_std;
            out.w.value.mapv_inplace(|_| (std * init.normal()) as f32);
            out.b.value.fill(0.0);
        }
    }
    Ok(ParamNet::new(x_net, passthrough))
}

impl Pdqn {
    /// The agent `variant` for K actions with `sizes[k]` parameters each.
    pub fn new(cfg: PdqnConfig, variant: PdqnVariant, state_dim: usize, sizes: Vec<usize>, seed: u64) -> Result<Self> {
        let layout = Layout::new(state_dim, sizes, variant == PdqnVariant::MpDqn);
        cfg.check(state_dim, layout.p())?;
        let (k, p, h) = (layout.k(), layout.p(), cfg.hidden);
        let mut init = Rng::derive(seed, 3);
        let q1 = Mlp::new("q1", &[state_dim + p, h, h, k], Activation::Identity, &mut init)?;
        let q2 = match variant {
            PdqnVariant::PdqnTd3 => Some(Mlp::new(
                "q2",
                &[state_dim + p, h, h, k],
                Activation::Identity,
                &mut init,
            )?),
            _ => None,
        };
        let q = QNets { q1, q2 };
        let x = param_net(&cfg, state_dim, p, &mut init)?;
        let dims = LatentDims {
            state: state_dim,
            param: p,
            embed: 0,
            latent: 0,
        };
        let mut agent = Pdqn {
            q_target: q.clone(),
            x_target: x.clone(),
            q,
            x,
            q_opt: Adam::new(cfg.q_lr)?,
            x_opt: Adam::new(cfg.x_lr)?,
            replay: LatentReplay::new(cfg.rl_buffer, dims)?,
            rng_explore: Rng::derive(seed, 4),
            rng_train: Rng::derive(seed, 5),
            ou: vec![0.0; p],
            episodes: 0,
            act_x: Vec::new(),
            store: StoreRows::default(),
            scratch: TrainScratch::default(),
            pending: Vec::new(),
            act_s: Buf::new(),
            act_in: Buf::new(),
            batch: None,
            layout,
            variant,
            cfg,
        };
        agent.sync_shared_head();
        Ok(agent)
    }

    /// Epsilon for the current episode: linear decay (algorithms spec 8.3).
    fn epsilon(&self) -> f64 {
        let c = &self.cfg;
        LinearDecay {
            start: c.epsilon_start,
            end: c.epsilon_end,
            over: c.epsilon_episodes,
        }
        .at(self.episodes)
    }

    fn sync_shared_head(&mut self) {
        sync_shared_head(self.cfg.release_bug_shared_q2_head, &mut self.q, &mut self.q_target);
    }

    fn train_once(&mut self) -> Result<TrainStats> {
        let bug = self.cfg.release_bug_shared_q2_head;
        let dims = self.replay.dims();
        let b = self.cfg.batch_size;
        // Taken out for the update's steps and put back: sized once, reused every call.
        let mut batch = self.batch.take().unwrap_or_else(|| LatentBatch::zeros(b, dims));
        self.replay.sample(&mut self.rng_train, &mut batch)?;
        sync_shared_head(bug, &mut self.q, &mut self.q_target);
        let stats = self.update_on(&batch);
        self.batch = Some(batch);
        let stats = stats?;
        soft_update(&mut self.q_target, &self.q, self.cfg.tau_q);
        soft_update(&mut self.x_target, &self.x, self.cfg.tau_x);
        sync_shared_head(bug, &mut self.q, &mut self.q_target);
        Ok(stats)
    }

    /// The Q step towards the targets, then the parameter step, on one sampled batch.
    fn update_on(&mut self, batch: &LatentBatch<f32>) -> Result<TrainStats> {
        self.target_values(batch)?;
        let q_loss = self.q_update(batch)?;
        let value = self.param_update(batch)?;
        Ok(TrainStats {
            critic_loss: q_loss,
            actor_loss: Some(-value),
            discrete_relabelled: 0,
            continuous_relabelled: 0,
        })
    }

    /// y = r + gamma (1 - done) max_k Q'(s', x'(s'))_k (twin: the min of the two maxima),
    /// into `scratch.y`.
    fn target_values(&mut self, batch: &LatentBatch<f32>) -> Result<()> {
        let (lay, sc, b) = (&self.layout, &mut self.scratch, batch.len());
        let xn = self.x_target.forward(batch.s_next.view())?;
        let qn = q_forward_with(&mut self.q_target.q1, lay, batch.s_next.view(), xn, &mut sc.q)?;
        sc.next.clear();
        sc.next.extend(
            qn.rows()
                .into_iter()
                .map(|r| r.iter().copied().fold(f32::NEG_INFINITY, f32::max)),
        );
        if let Some(q2) = &mut self.q_target.q2 {
            let qn2 = q_forward_with(q2, lay, batch.s_next.view(), xn, &mut sc.q)?;
            for (a, r) in sc.next.iter_mut().zip(qn2.rows()) {
                *a = a.min(r.iter().copied().fold(f32::NEG_INFINITY, f32::max));
            }
        }
        let gamma = self.cfg.gamma as f32;
        sc.y.clear();
        sc.y.extend((0..b).map(|n| batch.r[[n, 0]] + batch.not_done[[n, 0]] * gamma * sc.next[n]));
        Ok(())
    }

    /// Q step: MSE(Q(s, x_stored)[k], y) for each trunk; returns the summed loss.
    fn q_update(&mut self, batch: &LatentBatch<f32>) -> Result<f64> {
        let (lay, sc, b) = (&self.layout, &mut self.scratch, batch.len());
        self.q.zero_grad();
        let mut q_loss = 0.0;
        let (q1, q2) = (&mut self.q.q1, self.q.q2.as_mut());
        for net in std::iter::once(q1).chain(q2) {
            let qv = q_forward_with(net, lay, batch.s.view(), batch.x.view(), &mut sc.q)?;
            let k = qv.ncols();
            // The MSE on each row's stored action's Q; every other output gets no gradient.
            let mut picked = sc.q_picked.rows(b, 1);
            for n in 0..b {
                picked[[n, 0]] = qv[[n, batch.k[n]]];
            }
            let y = aview1(&sc.y).insert_axis(Axis(1));
            q_loss += mse(sc.q_picked.view(), y, &mut sc.d_picked);
            let mut dq = sc.dq.rows(b, k);
            dq.fill(0.0);
            for (n, d) in sc.d_picked.view().iter().enumerate() {
                dq[[n, batch.k[n]]] = *d;
            }
            q_backward_params(net, lay, sc.dq.view(), &mut sc.q)?;
        }
        Error::check_finite("Q loss", q_loss, self.q_opt.steps())?;
        if self.cfg.release_bug_shared_q2_head
            && let Some(q2) = &mut self.q.q2
        {
            // The shared head learns from both losses; Q2's copy carries no state of its own.
            let last = q2.layers.len() - 1;
            let (h1, h2) = (&mut self.q.q1.layers[last], &mut q2.layers[last]);
            h1.w.grad += &h2.w.grad;
            h1.b.grad += &h2.b.grad;
            h2.w.grad.fill(0.0);
            h2.b.grad.fill(0.0);
        }
        clip_grad_norm(&mut self.q, self.cfg.clip_norm);
        self.q_opt.step(&mut self.q);
        sync_shared_head(self.cfg.release_bug_shared_q2_head, &mut self.q, &mut self.q_target);
        Ok(q_loss)
    }

    /// Parameter step: ascend mean_n sum_k Q1(s_n, x(s_n))_k with inverting gradients;
    /// returns the objective.
    fn param_update(&mut self, batch: &LatentBatch<f32>) -> Result<f64> {
        let (lay, sc, b) = (&self.layout, &mut self.scratch, batch.len());
        let x = self.x.forward(batch.s.view())?;
        let (value, g) = param_objective_with(&mut self.q.q1, lay, batch.s.view(), x, &mut sc.q)?;
        Error::check_finite("parameter objective", value, self.x_opt.steps())?;
        let mut gm = sc.g.rows(b, g.ncols());
        gm.assign(&g);
        invert_gradients(gm.view_mut(), x, -1.0, 1.0);
        gm.mapv_inplace(|v| -v);
        self.x.zero_grad();
        self.x.net.backward_params(sc.g.view())?;
        clip_grad_norm(&mut self.x, self.cfg.clip_norm);
        self.x_opt.step(&mut self.x);
        Ok(value)
    }
}

impl HybridAgent for Pdqn {
    fn act(&mut self, obs: &[f64], explore: bool) -> Result<(usize, &[f64])> {
        let random = explore && (self.cfg.release_bug_always_random || self.rng_explore.uniform() < self.epsilon());
        for (d, &o) in self.act_s.rows(1, obs.len()).iter_mut().zip(obs) {
            *d = o as f32;
        }
        let s = self.act_s.view();
        let x = self.x.forward(s)?;
        let lay = &self.layout;
        let k = if random {
            self.rng_explore.below(lay.k())
        } else {
            let inp = lay.q_input_into(s, x, &mut self.act_in);
            let q = self.q.q1.forward(inp)?;
            let mut best = 0;
            for j in 1..lay.k() {
                if lay.q_value(q, 0, j) > lay.q_value(q, 0, best) {
                    best = j;
                }
            }
            best
        };
        let (o, w) = (lay.offsets[k], lay.sizes[k]);
        self.act_x.clear();
        self.act_x.extend(x.row(0).iter().skip(o).take(w).map(|&v| v as f64));
        if explore {
            // OU noise on the chosen action's parameters (state kept across episodes); the whole
            // noisy vector is what `observe` stores. Greedy acting must leave it alone.
            self.pending.clear();
            self.pending.extend(x.row(0).iter().map(|&v| v as f64));
            for i in o..o + w {
                let dx = self.cfg.ou_theta * (0.0 - self.ou[i]) + self.cfg.ou_sigma * self.rng_explore.normal();
                self.ou[i] += dx;
                self.pending[i] += self.ou[i];
            }
            self.act_x.clear();
            self.act_x.extend_from_slice(&self.pending[o..o + w]);
        }
        // The envs take parameters in [-1, 1] (they clip raw values to the same range).
        for v in self.act_x.iter_mut() {
            *v = v.clamp(-1.0, 1.0);
        }
        Ok((k, &self.act_x))
    }

    /// Stores the whole parameter vector x(s) (+ noise), as the CODE does.
    fn observe(&mut self, e: &Experience) -> Result<()> {
        let p = self.layout.p();
        let st = &mut self.store;
        st.fill(e.s, e.s_next, &self.pending, p);
        self.replay.push(LatentTransition {
            s: st.s.view(),
            k: e.k,
            x: st.x.view(),
            e: ArrayView1::from(&[][..]),
            z: ArrayView1::from(&[][..]),
            r: e.r as f32,
            s_next: st.s_next.view(),
            terminal: e.terminal,
        })
    }

    fn update(&mut self, total_steps: u64) -> Result<Option<TrainStats>> {
        if total_steps < self.cfg.learning_starts.max(self.cfg.batch_size as u64) {
            return Ok(None);
        }
        self.train_once().map(Some)
    }

    fn episode_end(&mut self, episodes: u64) -> Result<Option<f64>> {
        self.episodes = episodes;
        Ok(None)
    }

    fn restore(&mut self) {
        self.q.restore_grads();
        self.q_target.restore_grads();
        self.x.restore_grads();
        self.x_target.restore_grads();
    }
}

/// The release bug: Q2's head is Q1's. Kept as a copy refreshed before every use.
fn sync_shared_head(bug: bool, q: &mut QNets<f32>, q_target: &mut QNets<f32>) {
    if !bug {
        return;
    }
    for q in [q, q_target] {
        if let Some(q2) = &mut q.q2 {
            let last = q.q1.layers.len() - 1;
            q2.layers[last].w.value.assign(&q.q1.layers[last].w.value);
            q2.layers[last].b.value.assign(&q.q1.layers[last].b.value);
        }
    }
}

/// For the gradient audit: the parameter objective as a function of the parameter network.
pub fn param_loss_and_grad<T: Float>(
    xnet: &mut ParamNet<T>,
    q: &mut Mlp<T>,
    layout: &Layout,
    s: ArrayView2<T>,
) -> Result<f64> {
    let x = xnet.forward(s)?;
    let (value, g) = param_objective(q, layout, s, x.view())?;
    xnet.net.backward_params(g.view())?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn agent(init: XOutputInit) -> Pdqn {
        let cfg = PdqnConfig {
            hidden: 16,
            initial_params: vec![0.5, -0.25, 0.75],
            initial_weights: vec![vec![0.1, 0.0], vec![0.0, -0.2], vec![0.3, 0.3]],
            x_output_init: init,
            ..PdqnConfig::default()
        };
        Pdqn::new(cfg, PdqnVariant::PdqnTd3, 2, vec![1, 1, 1], 7).unwrap()
    }

    /// x(s) minus the passthrough W s + b, on a few states.
    fn learned_part(a: &mut Pdqn) -> Array2<f32> {
        let s = Array2::from_shape_fn((4, 2), |(i, j)| i as f32 * 0.3 - j as f32 * 0.7);
        let x = a.x.forward(s.view()).unwrap().to_owned();
        let mut pass = Array2::zeros(x.raw_dim());
        a.x.passthrough.add_to(s.view(), pass.view_mut());
        x - pass
    }

    #[test]
    fn the_output_init_sets_only_the_parameter_networks_last_layer() {
        let mut default = agent(XOutputInit::Default);
        let mut zeros = agent(XOutputInit::Zeros);
        let mut normal = agent(XOutputInit::Normal);
        // Zeros: x(s) is exactly the passthrough; normal: within a few std of it.
        assert!(learned_part(&mut zeros).iter().all(|&v| v == 0.0));
        let spread = learned_part(&mut normal).iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(spread > 0.0 && spread < 1e-3, "normal(1e-5) output spread {spread}");
        assert!(learned_part(&mut default).iter().any(|v| v.abs() > 1e-2));
        // Every other weight is the same draw, and so are the targets.
        for other in [&zeros, &normal] {
            assert_eq!(other.q.q1.layers[2].w.value, default.q.q1.layers[2].w.value);
            let (q2, q2d) = (other.q.q2.as_ref().unwrap(), default.q.q2.as_ref().unwrap());
            assert_eq!(q2.layers[0].w.value, q2d.layers[0].w.value);
            assert_eq!(other.x.net.layers[1].w.value, default.x.net.layers[1].w.value);
            assert_ne!(other.x.net.layers[2].w.value, default.x.net.layers[2].w.value);
            assert_eq!(other.x_target.net.layers[2].w.value, other.x.net.layers[2].w.value);
        }
    }

    #[test]
    fn a_non_positive_output_std_is_refused() {
        let cfg = PdqnConfig {
            x_output_std: 0.0,
            ..PdqnConfig::default()
        };
        let e = Pdqn::new(cfg, PdqnVariant::Pdqn, 2, vec![1], 0)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("pdqn.x_output_std"), "{e}");
    }
}
