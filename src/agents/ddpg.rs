//! HyAR-DDPG update (paper Algorithm 2; algorithms spec 5, 6.2): one critic on the
//! RSC-relabelled latent actions with target y = r + gamma * Q'(s', actor'(s')) (no smoothing,
//! no twin, no delay), then the actor step with inverting gradients and norm clip 1, then soft
//! target updates with separate rates.

use crate::agents::TrainStats;
use crate::agents::networks::{ActorCritic, Critic, LatentActor};
use crate::agents::replay::LatentBatch;
use crate::agents::td3::{ActorUpdate, Td3Config, critic_actions, latent_actor_step};
use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Buf, Module, mse, par, soft_update};
use crate::repr::{Relabeler, Rsc, RscConfig};
use crate::rng::Rng;
use crate::validate::Keys;
use ndarray::Zip;
use serde::{Deserialize, Serialize};

/// HyAR-DDPG's `[ddpg]` section (and PADDPG's `[paddpg]`); defaults the CODE's (algorithms spec 6.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DdpgConfig {
    /// Hidden width of the actor's and critic's two layers (256).
    pub hidden: usize,
    /// The actor's Adam learning rate.
    pub actor_lr: f64,
    /// The critic's Adam learning rate.
    pub critic_lr: f64,
    /// Discount.
    pub gamma: f64,
    /// Soft-update rate of the actor's target (CODE 5e-3, paper 1e-3).
    pub tau_actor: f64,
    /// Soft-update rate of the critic's target.
    pub tau_critic: f64,
    /// Global norm limit of the actor gradient (CODE 1).
    pub actor_clip_norm: f64,
    /// How the actor's gradient is formed (the CODE's or the plain DPG).
    pub actor_update: ActorUpdate,
    /// Representation Shift Correction of the sampled latents.
    pub rsc: RscConfig,
    /// HyAR-DDPG only (off in the CODE): two critics and the smaller of their targets, the
    /// remedy for the single critic's overestimation (results/README.md, Catch Point and Hard
    /// Move). Everything else stays DDPG's unless `policy_noise` or `policy_freq` says
    /// otherwise: no target smoothing, the actor stepped every update, the actor's and the
    /// critics' own soft-update rates. Built as the latent TD3 with those settings
    /// ([`DdpgConfig::as_twin_td3`]).
    pub twin_critic: bool,
    /// With `twin_critic` only (0, off, in DDPG): TD3's target policy smoothing, the std of the
    /// clipped noise added to the target actor's latent action (TD3's CODE value 0.1), for the
    /// diagnosis of the twin critic's breaks on Hard Move (results/README.md).
    pub policy_noise: f64,
    /// With `twin_critic` only: the smoothing noise is clipped to [-noise_clip, noise_clip] (0.5, TD3's).
    pub noise_clip: f64,
    /// With `twin_critic` only (1 in DDPG): TD3's delayed actor, stepped with the targets every
    /// this many critic updates (TD3's CODE value 2).
    pub policy_freq: u64,
}

impl Default for DdpgConfig {
    /// The CODE values for Platform, Catch Point and Hard Move (algorithms spec 6.2).
    fn default() -> Self {
        DdpgConfig {
            hidden: 256,
            actor_lr: 1e-4,
            critic_lr: 1e-3,
            gamma: 0.99,
            tau_actor: 5e-3,
            tau_critic: 5e-3,
            actor_clip_norm: 1.0,
            actor_update: ActorUpdate::InvertingGradients,
            rsc: RscConfig::default(),
            twin_critic: false,
            policy_noise: 0.0,
            noise_clip: Td3Config::default().noise_clip,
            policy_freq: 1,
        }
    }
}

impl DdpgConfig {
    /// Every value usable, or a typed error naming `<section>.<key>`.
    pub fn check(&self, section: &str) -> Result<()> {
        let k = Keys::new(section);
        k.positive("actor_lr", self.actor_lr)?;
        k.positive("critic_lr", self.critic_lr)?;
        k.positive("actor_clip_norm", self.actor_clip_norm)?;
        k.fraction("gamma", self.gamma)?;
        k.fraction("tau_actor", self.tau_actor)?;
        k.fraction("tau_critic", self.tau_critic)?;
        k.size("hidden", self.hidden)?;
        k.require(
            "twin_critic",
            !self.twin_critic || section == "ddpg",
            "is HyAR-DDPG's option (ddpg.twin_critic); PADDPG keeps the CODE's single critic",
        )?;
        k.non_negative("policy_noise", self.policy_noise)?;
        k.non_negative("noise_clip", self.noise_clip)?;
        k.at_least_one("policy_freq", self.policy_freq)?;
        let td3_part = "is a part of TD3 the twin critic's update can take (set twin_critic = true); \
                        the single critic's DDPG update has no target smoothing and no delay";
        k.require("policy_noise", self.twin_critic || self.policy_noise == 0.0, td3_part)?;
        k.require("policy_freq", self.twin_critic || self.policy_freq == 1, td3_part)?;
        let default_clip = DdpgConfig::default().noise_clip;
        k.require(
            "noise_clip",
            self.twin_critic || self.noise_clip == default_clip,
            td3_part,
        )?;
        self.rsc.check(&k.nested("rsc"))
    }

    /// The latent TD3 that is this DDPG with two critics and a min target (`twin_critic`):
    /// the same rates, widths, clip and RSC, target smoothing and the actor's delay as
    /// `policy_noise` and `policy_freq` set them (by default off: no smoothing, the actor
    /// stepped at every update). A HyAR-DDPG run with `twin_critic` equals a HyAR-TD3 run with
    /// this `[td3]` section, row for row (tests/training.rs).
    pub fn as_twin_td3(&self) -> Td3Config {
        Td3Config {
            hidden: self.hidden,
            actor_lr: self.actor_lr,
            critic_lr: self.critic_lr,
            gamma: self.gamma,
            tau: self.tau_critic,
            // One rate where the two agree, so the config is a plain TD3 section's.
            tau_actor: (self.tau_actor != self.tau_critic).then_some(self.tau_actor),
            policy_noise: self.policy_noise,
            noise_clip: self.noise_clip,
            policy_freq: self.policy_freq,
            clipped_double_q: true,
            actor_clip_norm: self.actor_clip_norm,
            actor_update: self.actor_update,
            rsc: self.rsc,
        }
    }
}

#[derive(Clone, Debug, Default)]
struct Scratch<T> {
    a_used: Buf<T>,
    a_pi: Buf<T>,
    y: Buf<T>,
    dq: Buf<T>,
    da: Buf<T>,
}

/// DDPG on the latent space (HyAR-DDPG) or on a baseline's flat action (PADDPG).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Ddpg<T: Float> {
    /// Its settings.
    pub cfg: DdpgConfig,
    /// Actor, critic, targets, optimisers, update count.
    pub nets: ActorCritic<T, Critic<T>>,
    #[serde(skip)]
    relabeler: Relabeler<T>,
    #[serde(skip)]
    scratch: Scratch<T>,
}

impl<T: Float> Ddpg<T> {
    /// After loading from a checkpoint: gradient buffers of every network.
    pub fn restore_grads(&mut self) {
        self.nets.restore_grads();
    }

    /// A fork's learner settings (`Run::reconfigure`): the Adam learning rates, the targets'
    /// soft-update rates and the actor's update rule of `cfg` from the next update on, as
    /// [`Td3::retune`](super::Td3::retune).
    pub fn retune(&mut self, cfg: &DdpgConfig) -> Result<()> {
        cfg.check("ddpg")?;
        self.cfg.actor_lr = cfg.actor_lr;
        self.cfg.critic_lr = cfg.critic_lr;
        self.cfg.tau_actor = cfg.tau_actor;
        self.cfg.tau_critic = cfg.tau_critic;
        self.cfg.actor_update = cfg.actor_update;
        self.nets.actor_opt.lr = cfg.actor_lr;
        self.nets.critic_opt.lr = cfg.critic_lr;
        Ok(())
    }

    /// Actor and critic for `state_dim` observations and actions of `embed_dim + latent_dim`.
    pub fn new(cfg: DdpgConfig, state_dim: usize, embed_dim: usize, latent_dim: usize, rng: &mut Rng) -> Result<Self> {
        cfg.check("ddpg")?;
        let actor = LatentActor::new(state_dim, embed_dim, latent_dim, cfg.hidden, rng)?;
        let critic = Critic::new("q", state_dim, embed_dim + latent_dim, cfg.hidden, rng)?;
        Ok(Ddpg {
            nets: ActorCritic::new(actor, critic, cfg.actor_lr, cfg.critic_lr)?,
            cfg,
            relabeler: Relabeler::new(),
            scratch: Scratch::default(),
        })
    }

    /// One training call: critic step on relabelled latents, actor step, soft updates.
    pub fn train(&mut self, batch: &LatentBatch<T>, rsc: Option<Rsc<'_, T>>, rng: &mut Rng) -> Result<TrainStats> {
        let n = batch.len();
        let (d1, d2) = (self.nets.actor.embed_dim, self.nets.actor.latent_dim);
        let Ddpg {
            cfg,
            nets,
            relabeler,
            scratch: sc,
        } = self;

        // Representation Shift Correction of the stored latents (App. A), beside the target
        // actor's pass on s', which does not depend on it (on a pool of 2+ threads).
        let (relabelled, a_next) = par::join(
            || critic_actions(relabeler, &cfg.rsc, rsc, batch, sc.a_used.rows(n, d1 + d2), rng),
            || nets.actor_target.forward(batch.s_next.view()),
        );
        relabelled?;

        // Compute the target Q value: y = r + gamma * not_done * Q'(s', actor'(s')).
        let qn = nets.critic_target.forward(batch.s_next.view(), a_next?)?;
        let gamma = T::from_f64(cfg.gamma);
        let mut y = sc.y.rows(n, 1);
        Zip::from(&mut y)
            .and(&batch.r)
            .and(&batch.not_done)
            .and(&qn)
            .for_each(|y, &r, &nd, &q| *y = r + nd * gamma * q);

        // Critic step: MSE(Q, y).
        let qv = nets.critic.forward(batch.s.view(), sc.a_used.view())?;
        let critic_loss = mse(qv, sc.y.view(), &mut sc.dq);
        Error::check_finite("critic loss", critic_loss, nets.iterations)?;
        nets.critic.net.zero_grad();
        nets.critic.backward(sc.dq.view())?;
        nets.critic_opt.step(&mut nets.critic);
        nets.iterations += 1;

        let actor_loss = latent_actor_step(
            &mut nets.actor,
            &mut nets.critic,
            &mut nets.actor_opt,
            batch.s.view(),
            &mut sc.a_pi,
            &mut sc.da,
            cfg.actor_update,
            cfg.actor_clip_norm,
            nets.iterations,
        )?;
        par::join(
            || soft_update(&mut nets.critic_target, &nets.critic, cfg.tau_critic),
            || soft_update(&mut nets.actor_target, &nets.actor, cfg.tau_actor),
        );
        Ok(TrainStats {
            critic_loss,
            actor_loss: Some(actor_loss),
            discrete_relabelled: relabeler.stats.discrete_relabelled,
            continuous_relabelled: relabeler.stats.continuous_relabelled,
        })
    }
}
