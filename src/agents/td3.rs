//! HyAR-TD3 update (paper Algorithm 1; algorithms spec 5, 6.1): twin critics on the
//! relabelled latent actions, target policy smoothing, delayed actor steps with inverting
//! gradients and norm clipping, soft target updates.

use crate::agents::TrainStats;
use crate::agents::networks::{ActorCritic, Critic, LatentActor, TwinCritic};
use crate::agents::replay::LatentBatch;
use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Adam, Buf, Module, clip_grad_norm, invert_gradients, mse, par, soft_update};
use crate::repr::{Relabeler, Rsc, RscBatch, RscConfig};
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::{ArrayView2, ArrayViewMut2, Zip, s};
use serde::{Deserialize, Serialize};

/// How the actor follows dQ/da.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActorUpdate {
    /// Inverting gradients on dQ/da with bounds [-1, 1] (CODE).
    InvertingGradients,
    /// Plain deterministic policy gradient (PAPER Eq. 8).
    Dpg,
}

/// HyAR-TD3's `[td3]` section (and PATD3's `[patd3]`); defaults the CODE's (algorithms spec 6.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Hidden width of the actor's and critics' two layers (256).
    pub hidden: usize,
    /// The actor's Adam learning rate.
    pub actor_lr: f64,
    /// The critics' Adam learning rate.
    pub critic_lr: f64,
    /// Discount.
    pub gamma: f64,
    /// Soft-update rate of the targets.
    pub tau: f64,
    /// The actor target's own soft-update rate, where it differs from the critics' `tau`
    /// (unset: `tau`). HyAR-DDPG's twin critic needs it on Goal and Hard Goal, whose CODE
    /// rates are 1e-4 for the actor and 1e-3 for the critic.
    pub tau_actor: Option<f64>,
    /// Std of the target smoothing noise (CODE 0.1, sfujim 0.2).
    pub policy_noise: f64,
    /// The smoothing noise is clipped to [-noise_clip, noise_clip].
    pub noise_clip: f64,
    /// Actor (and target) update every this many critic updates.
    pub policy_freq: u64,
    /// The target's clipped double Q (Eq. 7): the smaller of the two target critics' values
    /// (on in the CODE and sfujim). Off, the target is the first critic's alone, which makes
    /// the update a single-critic DDPG with TD3's delay and target smoothing (the second critic
    /// still trained, never read): the ablation that tells the min's part in keeping a critic in
    /// range from the delay's and the smoothing's (results/README.md, Catch Point).
    pub clipped_double_q: bool,
    /// Global norm limit of the actor gradient (CODE 10).
    pub actor_clip_norm: f64,
    /// How the actor's gradient is formed (the CODE's or the plain DPG).
    pub actor_update: ActorUpdate,
    /// Representation Shift Correction of the sampled latents.
    pub rsc: RscConfig,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            hidden: 256,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            gamma: 0.99,
            tau: 0.005,
            tau_actor: None,
            policy_noise: 0.1,
            noise_clip: 0.5,
            policy_freq: 2,
            clipped_double_q: true,
            actor_clip_norm: 10.0,
            actor_update: ActorUpdate::InvertingGradients,
            rsc: RscConfig::default(),
        }
    }
}

impl Td3Config {
    /// Every value usable, or a typed error naming `<section>.<key>`.
    pub fn check(&self, section: &str) -> Result<()> {
        let k = Keys::new(section);
        k.positive("actor_lr", self.actor_lr)?;
        k.positive("critic_lr", self.critic_lr)?;
        k.positive("actor_clip_norm", self.actor_clip_norm)?;
        k.fraction("gamma", self.gamma)?;
        k.fraction("tau", self.tau)?;
        if let Some(t) = self.tau_actor {
            k.fraction("tau_actor", t)?;
        }
        k.non_negative("policy_noise", self.policy_noise)?;
        k.non_negative("noise_clip", self.noise_clip)?;
        k.at_least_one("policy_freq", self.policy_freq)?;
        k.size("hidden", self.hidden)?;
        self.rsc.check(&k.nested("rsc"))
    }
}

#[derive(Clone, Debug, Default)]
struct Scratch<T> {
    a_used: Buf<T>,
    a_next: Buf<T>,
    a_pi: Buf<T>,
    y: Buf<T>,
    dq1: Buf<T>,
    dq2: Buf<T>,
    da: Buf<T>,
}

/// TD3 on the latent space (HyAR-TD3) or on a baseline's flat action (PATD3).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Td3<T: Float> {
    /// Its settings.
    pub cfg: Td3Config,
    /// Actor, critics, targets, optimisers, update count.
    pub nets: ActorCritic<T, TwinCritic<T>>,
    #[serde(skip)]
    relabeler: Relabeler<T>,
    #[serde(skip)]
    scratch: Scratch<T>,
}

impl<T: Float> Td3<T> {
    /// After loading from a checkpoint: gradient buffers of every network.
    pub fn restore_grads(&mut self) {
        self.nets.restore_grads();
    }

    /// A fork's learner settings (`Run::reconfigure`): the Adam learning rates, the targets'
    /// soft-update rates, the target smoothing (its noise and clip), the actor's delay and its
    /// update rule (inverting gradients or plain DPG) of `cfg` from the next update on. Adam's
    /// moments are kept (they do not depend on the rate); the smoothing noise is drawn at every
    /// update whatever its std, so the random stream's use is the same under any. Every other
    /// setting stays the one the networks were built under.
    pub fn retune(&mut self, cfg: &Td3Config) -> Result<()> {
        cfg.check("td3")?;
        self.cfg.actor_lr = cfg.actor_lr;
        self.cfg.critic_lr = cfg.critic_lr;
        self.cfg.tau = cfg.tau;
        self.cfg.tau_actor = cfg.tau_actor;
        self.cfg.policy_noise = cfg.policy_noise;
        self.cfg.noise_clip = cfg.noise_clip;
        self.cfg.policy_freq = cfg.policy_freq;
        self.cfg.actor_update = cfg.actor_update;
        self.nets.actor_opt.lr = cfg.actor_lr;
        self.nets.critic_opt.lr = cfg.critic_lr;
        Ok(())
    }

    /// Actor and twin critics for `state_dim` observations and actions of `embed_dim + latent_dim`.
    pub fn new(cfg: Td3Config, state_dim: usize, embed_dim: usize, latent_dim: usize, rng: &mut Rng) -> Result<Self> {
        cfg.check("td3")?;
        let actor = LatentActor::new(state_dim, embed_dim, latent_dim, cfg.hidden, rng)?;
        let critic = TwinCritic::new(state_dim, embed_dim + latent_dim, cfg.hidden, rng)?;
        Ok(Td3 {
            nets: ActorCritic::new(actor, critic, cfg.actor_lr, cfg.critic_lr)?,
            cfg,
            relabeler: Relabeler::new(),
            scratch: Scratch::default(),
        })
    }

    /// One training call on a sampled batch: the critic step on RSC-relabelled latents and,
    /// every `policy_freq` calls, the actor step and the target updates.
    pub fn train(&mut self, batch: &LatentBatch<T>, rsc: Option<Rsc<'_, T>>, rng: &mut Rng) -> Result<TrainStats> {
        let n = batch.len();
        let (d1, d2) = (self.nets.actor.embed_dim, self.nets.actor.latent_dim);

        // Representation Shift Correction of the stored latents (App. A), beside the target
        // actor's pass on s', which does not depend on it (the smoothing noise is drawn after
        // RSC's, in the stream's order).
        let Td3 {
            cfg,
            nets,
            relabeler,
            scratch,
        } = self;
        let (relabelled, a_next) = par::join(
            || critic_actions(relabeler, &cfg.rsc, rsc, batch, scratch.a_used.rows(n, d1 + d2), rng),
            || nets.actor_target.forward(batch.s_next.view()),
        );
        relabelled?;
        target_q(cfg, &mut nets.critic_target, scratch, a_next?, batch, rng)?;
        let critic_loss = self.critic_step(batch)?;

        let mut stats = TrainStats {
            critic_loss,
            actor_loss: None,
            discrete_relabelled: self.relabeler.stats.discrete_relabelled,
            continuous_relabelled: self.relabeler.stats.continuous_relabelled,
        };

        // Delayed policy updates.
        if self.nets.iterations.is_multiple_of(self.cfg.policy_freq) {
            stats.actor_loss = Some(latent_actor_step(
                &mut self.nets.actor,
                &mut self.nets.critic.q1,
                &mut self.nets.actor_opt,
                batch.s.view(),
                &mut self.scratch.a_pi,
                &mut self.scratch.da,
                self.cfg.actor_update,
                self.cfg.actor_clip_norm,
                self.nets.iterations,
            )?);
            let tau_actor = self.cfg.tau_actor.unwrap_or(self.cfg.tau);
            let (nets, tau) = (&mut self.nets, self.cfg.tau);
            par::join(
                || soft_update(&mut nets.critic_target, &nets.critic, tau),
                || soft_update(&mut nets.actor_target, &nets.actor, tau_actor),
            );
        }
        Ok(stats)
    }

    /// The critics' step on the relabelled actions: MSE(Q1, y) + MSE(Q2, y); returns the loss.
    fn critic_step(&mut self, batch: &LatentBatch<T>) -> Result<f64> {
        let Scratch {
            a_used, y, dq1, dq2, ..
        } = &mut self.scratch;
        let (s, a, y) = (batch.s.view(), a_used.view(), y.view());
        // Each critic's forward, loss and backward on its own net and buffers, so the two run
        // side by side on a pool of two or more threads.
        let step = |q: &mut Critic<T>, dq: &mut Buf<T>| -> Result<f64> {
            let loss = mse(q.forward(s, a)?, y, dq);
            q.net.zero_grad();
            q.backward(dq.view())?;
            Ok(loss)
        };
        let TwinCritic { q1, q2 } = &mut self.nets.critic;
        let (l1, l2) = par::join(|| step(q1, dq1), || step(q2, dq2));
        let critic_loss = l1? + l2?;
        Error::check_finite("critic loss", critic_loss, self.nets.iterations)?;
        self.nets.critic_opt.step(&mut self.nets.critic);
        self.nets.iterations += 1;

        Ok(critic_loss)
    }
}

/// The regression target y = r + gamma (1 - done) min(Q1', Q2')(s', a_next + clipped noise)
/// (Eq. 7: target policy smoothing and clipped double Q; Q1' alone without `clipped_double_q`),
/// with `a_next` the target actor's action on s', written to the scratch.
fn target_q<T: Float>(
    cfg: &Td3Config,
    critic_target: &mut TwinCritic<T>,
    sc: &mut Scratch<T>,
    a_next: ArrayView2<T>,
    batch: &LatentBatch<T>,
    rng: &mut Rng,
) -> Result<()> {
    let one = T::one();
    let mut an = sc.a_next.rows(a_next.nrows(), a_next.ncols());
    let (sigma, clip) = (cfg.policy_noise, cfg.noise_clip);
    Zip::from(&mut an).and(&a_next).for_each(|o, &a| {
        let noise = T::from_f64((rng.normal() * sigma).clamp(-clip, clip));
        *o = (a + noise).clamp_to(-one, one);
    });
    // The twin targets side by side (each on its own net; the same numbers either way).
    let TwinCritic { q1, q2 } = critic_target;
    let (s_next, a_next) = (batch.s_next.view(), sc.a_next.view());
    let (q1n, q2n) = par::join(|| q1.forward(s_next, a_next), || q2.forward(s_next, a_next));
    let (q1n, q2n) = (q1n?, q2n?);
    let (gamma, cdq) = (T::from_f64(cfg.gamma), cfg.clipped_double_q);
    let mut y = sc.y.rows(batch.len(), 1);
    Zip::from(&mut y)
        .and(&batch.r)
        .and(&batch.not_done)
        .and(&q1n)
        .and(&q2n)
        .for_each(|y, &r, &nd, &q1, &q2| {
            let q = if cdq { q1.min(q2) } else { q1 };
            *y = r + nd * gamma * q
        });
    Ok(())
}

/// The actions the critic regresses on: the stored [e | z] relabelled by RSC against the
/// current representation, or as stored when there is none (the PATD3 / PADDPG baselines).
pub(crate) fn critic_actions<T: Float>(
    relabeler: &mut Relabeler<T>,
    cfg: &RscConfig,
    rsc: Option<Rsc<'_, T>>,
    batch: &LatentBatch<T>,
    mut a: ArrayViewMut2<T>,
    rng: &mut Rng,
) -> Result<()> {
    let d1 = batch.e.ncols();
    relabeler.stats = Default::default();
    if let Some(rsc) = rsc {
        let rsc_batch = RscBatch {
            s: batch.s.view(),
            k: &batch.k,
            x: batch.x.view(),
            e: batch.e.view(),
            z: batch.z.view(),
            delta: batch.delta.view(),
        };
        relabeler.relabel(cfg, rsc, rsc_batch, rng)?;
        a.slice_mut(s![.., ..d1]).assign(&relabeler.e());
        a.slice_mut(s![.., d1..]).assign(&relabeler.z());
    } else {
        a.slice_mut(s![.., ..d1]).assign(&batch.e);
        a.slice_mut(s![.., d1..]).assign(&batch.z);
    }
    Ok(())
}

/// The latent actor's step (shared by HyAR-TD3 and HyAR-DDPG): ascend mean Q(s, actor(s)) by
/// the chain rule through the critic's dQ/da, with inverting gradients (CODE) or the plain
/// deterministic policy gradient (Eq. 8), then global norm clipping. Returns -mean Q.
#[allow(clippy::too_many_arguments)]
pub(crate) fn latent_actor_step<T: Float>(
    actor: &mut LatentActor<T>,
    critic: &mut Critic<T>,
    opt: &mut Adam<T>,
    s: ArrayView2<T>,
    a_pi: &mut Buf<T>,
    da_buf: &mut Buf<T>,
    update: ActorUpdate,
    clip_norm: f64,
    step: u64,
) -> Result<f64> {
    let n = s.nrows();
    let a = actor.forward(s)?;
    a_pi.rows(n, a.ncols()).assign(&a);
    let q = critic.forward(s, a_pi.view())?;
    let actor_loss = -q.iter().map(|v| v.to_f64()).sum::<f64>() / n as f64;
    Error::check_finite("actor loss", actor_loss, step)?;
    // g = d mean_n Q / da, then the actor descends -g (after inverting gradients).
    let g = critic.action_grad(T::from_f64(1.0 / n as f64))?;
    let mut da = da_buf.rows(n, g.ncols());
    da.assign(&g);
    if update == ActorUpdate::InvertingGradients {
        invert_gradients(da.view_mut(), a_pi.view(), -T::one(), T::one());
    }
    da.mapv_inplace(|v| -v);
    actor.zero_grad();
    actor.backward(da_buf.view())?;
    clip_grad_norm(actor, clip_norm);
    opt.step(actor);
    Ok(actor_loss)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::param::{grads_of, values_of};
    use ndarray::Array2;

    /// The actor step by hand (Eq. 8, the CODE's inverting gradients, global norm clipping):
    /// after the step the actor's gradients are the backward through the actor of
    /// -invert(d mean_n Q / da), scaled to the clip norm when above it, the returned loss is
    /// -mean Q, the actor has moved and the critic has not. Each update rule, with the clip
    /// binding and not.
    #[test]
    fn latent_actor_step_is_the_clipped_policy_gradient_by_hand() {
        let (n, sd, d1, d2) = (6, 3, 2, 2);
        let mut rng = Rng::new(3);
        let actor = LatentActor::<f64>::new(sd, d1, d2, 16, &mut rng).unwrap();
        let critic = Critic::<f64>::new("q", sd, d1 + d2, 16, &mut rng).unwrap();
        let s = Array2::from_shape_fn((n, sd), |_| rng.normal());
        for update in [ActorUpdate::InvertingGradients, ActorUpdate::Dpg] {
            for (clip, binds) in [(1e9, false), (1e-3, true)] {
                let (mut a_h, mut c_h) = (actor.clone(), critic.clone());
                let a = a_h.forward(s.view()).unwrap().to_owned();
                let q = c_h.forward(s.view(), a.view()).unwrap().to_owned();
                let want_loss = -q.mean().unwrap();
                let mut g = c_h.action_grad(1.0 / n as f64).unwrap().to_owned();
                if update == ActorUpdate::InvertingGradients {
                    // Bounds [-1, 1]: the push towards a bound shrinks with the distance left.
                    g.zip_mut_with(&a, |g, &a| {
                        *g *= if *g > 0.0 { (1.0 - a) / 2.0 } else { (a + 1.0) / 2.0 }
                    });
                }
                a_h.zero_grad();
                a_h.backward(g.mapv(|v| -v).view()).unwrap();
                let mut want = grads_of(&a_h);
                let norm = want
                    .iter()
                    .map(|g| g.iter().map(|v| v * v).sum::<f64>())
                    .sum::<f64>()
                    .sqrt();
                assert_eq!(norm > clip, binds, "{update:?}: norm {norm}");
                if binds {
                    want.iter_mut().for_each(|g| *g *= clip / (norm + 1e-6));
                }

                let (mut a_s, mut c_s) = (actor.clone(), critic.clone());
                let mut opt = Adam::new(1e-3).unwrap();
                let (mut a_pi, mut da) = (Buf::new(), Buf::new());
                let loss = latent_actor_step(
                    &mut a_s,
                    &mut c_s,
                    &mut opt,
                    s.view(),
                    &mut a_pi,
                    &mut da,
                    update,
                    clip,
                    0,
                )
                .unwrap();
                assert!(
                    (loss - want_loss).abs() <= 1e-14,
                    "{update:?}: loss {loss} by hand {want_loss}"
                );
                for (got, want) in grads_of(&a_s).iter().zip(&want) {
                    let err = (got - want).iter().fold(0.0f64, |e, v| e.max(v.abs()));
                    let scale = want.iter().fold(0.0f64, |e, v| e.max(v.abs()));
                    assert!(err <= 1e-12 * scale, "{update:?}, clip {clip}: {err} of {scale}");
                }
                let (stepped, before) = (values_of(&a_s), values_of(&actor));
                assert!(
                    stepped.iter().zip(&before).all(|(x, y)| x != y),
                    "every actor tensor steps"
                );
                assert_eq!(values_of(&c_s), values_of(&critic), "the critic is left as it was");
            }
        }
    }
}
