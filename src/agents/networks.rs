//! Latent-policy networks of HyAR-TD3 / HyAR-DDPG (algorithms spec 6.1):
//! the actor s -> 256 ReLU -> 256 ReLU -> (e = tanh(.) in [-1,1]^d1, z_a = tanh(.) in [-1,1]^d2)
//! and Q critics [s, e, z_a] -> 256 ReLU -> 256 ReLU -> 1.
//!
//! The two tanh heads are stored as one d1 + d2 wide output layer: each output unit has its own
//! weights and PyTorch's init depends only on fan-in, so this equals two separate heads.

use crate::error::{Error, Result};
use crate::float::Float;
use crate::nn::{Activation, Adam, Buf, Mlp, Module};
use crate::rng::Rng;
use ndarray::{ArrayView2, s};
use serde::{Deserialize, Serialize};

/// The latent actor mu(s) -> (e, z_a), tanh outputs in [-1, 1].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct LatentActor<T: Float> {
    /// Its MLP: state -> 256 -> 256 -> d1 + d2.
    pub net: Mlp<T>,
    /// d1, the width of its e part.
    pub embed_dim: usize,
    /// d2, the width of its z part.
    pub latent_dim: usize,
}

impl<T: Float> LatentActor<T> {
    /// A new actor (PyTorch-default init).
    pub fn new(state_dim: usize, embed_dim: usize, latent_dim: usize, hidden: usize, rng: &mut Rng) -> Result<Self> {
        Ok(LatentActor {
            net: Mlp::new(
                "actor",
                &[state_dim, hidden, hidden, embed_dim + latent_dim],
                Activation::Tanh,
                rng,
            )?,
            embed_dim,
            latent_dim,
        })
    }

    /// The actor-space action a = [e | z_a] (B x (d1 + d2)).
    pub fn forward(&mut self, s: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        Ok(self.net.forward(s)?)
    }

    /// Backward from dL/da; the state needs no gradient.
    pub fn backward(&mut self, da: ArrayView2<T>) -> Result<()> {
        Ok(self.net.backward_params(da)?)
    }
}

/// One Q network on [s, e, z_a].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Critic<T: Float> {
    /// Its MLP: [s, a] -> 256 -> 256 -> 1.
    pub net: Mlp<T>,
    state_dim: usize,
    #[serde(skip)]
    input: Buf<T>,
    #[serde(skip)]
    dq: Buf<T>,
}

impl<T: Float> Critic<T> {
    /// A new critic named `name` (in error messages) on actions of `action_dim`.
    pub fn new(name: &str, state_dim: usize, action_dim: usize, hidden: usize, rng: &mut Rng) -> Result<Self> {
        Ok(Critic {
            net: Mlp::new(
                name,
                &[state_dim + action_dim, hidden, hidden, 1],
                Activation::Identity,
                rng,
            )?,
            state_dim,
            input: Buf::new(),
            dq: Buf::new(),
        })
    }

    /// Q(s, a), B x 1.
    pub fn forward(&mut self, s: ArrayView2<T>, a: ArrayView2<T>) -> Result<ArrayView2<'_, T>> {
        if s.nrows() != a.nrows() || s.ncols() != self.state_dim {
            return Err(Error::shape(
                self.net.layers[0].name(),
                format!("s B x {} and a with the same B", self.state_dim),
                format!("s {:?}, a {:?}", s.dim(), a.dim()),
            ));
        }
        let sd = self.state_dim;
        let mut x = self.input.rows(s.nrows(), sd + a.ncols());
        x.slice_mut(s![.., ..sd]).assign(&s);
        x.slice_mut(s![.., sd..]).assign(&a);
        Ok(self.net.forward(self.input.view())?)
    }

    /// Accumulate parameter gradients from dL/dQ (B x 1).
    pub fn backward(&mut self, dq: ArrayView2<T>) -> Result<()> {
        Ok(self.net.backward_params(dq)?)
    }

    /// d(scale * sum_n Q(s_n, a_n)) / da after `forward`, parameters untouched. With
    /// scale = 1/B this is the gradient of the mean Q used by the actor step.
    pub fn action_grad(&mut self, scale: T) -> Result<ArrayView2<'_, T>> {
        let b = self.input.len();
        self.dq.rows(b, 1).fill(scale);
        let dx = self.net.backward_input(self.dq.view())?;
        Ok(dx.slice_move(s![.., self.state_dim..]))
    }
}

crate::impl_module!(LatentActor { net });
crate::impl_module!(Critic { net });

/// The twin critics of TD3 (independent weights; Q1 drives the actor).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct TwinCritic<T: Float> {
    /// The critic that drives the actor.
    pub q1: Critic<T>,
    /// The second critic (the target takes the minimum of both).
    pub q2: Critic<T>,
}

impl<T: Float> TwinCritic<T> {
    /// Two independent critics on actions of `action_dim`.
    pub fn new(state_dim: usize, action_dim: usize, hidden: usize, rng: &mut Rng) -> Result<Self> {
        Ok(TwinCritic {
            q1: Critic::new("q1", state_dim, action_dim, hidden, rng)?,
            q2: Critic::new("q2", state_dim, action_dim, hidden, rng)?,
        })
    }
}

crate::impl_module!(TwinCritic { q1, q2 });

/// What TD3 and DDPG share: the online and target actor and critic (TD3's twins or DDPG's
/// one), their optimisers and the update count.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound(serialize = "C: Serialize", deserialize = "C: Deserialize<'de>"))]
pub struct ActorCritic<T: Float, C> {
    /// The latent actor mu(s) -> (e, z_a).
    pub actor: LatentActor<T>,
    /// Its target copy.
    pub actor_target: LatentActor<T>,
    /// The critic(s).
    pub critic: C,
    /// Their target copy.
    pub critic_target: C,
    /// The actor's Adam.
    pub actor_opt: Adam<T>,
    /// The critic's Adam.
    pub critic_opt: Adam<T>,
    /// Critic updates so far.
    pub iterations: u64,
}

impl<T: Float, C: Module<T> + Clone> ActorCritic<T, C> {
    /// Targets start as copies of the online networks.
    pub fn new(actor: LatentActor<T>, critic: C, actor_lr: f64, critic_lr: f64) -> Result<Self> {
        Ok(ActorCritic {
            actor_target: actor.clone(),
            critic_target: critic.clone(),
            actor,
            critic,
            actor_opt: Adam::new(actor_lr)?,
            critic_opt: Adam::new(critic_lr)?,
            iterations: 0,
        })
    }

    /// After loading from a checkpoint: gradient buffers of every network.
    pub fn restore_grads(&mut self) {
        self.actor.restore_grads();
        self.actor_target.restore_grads();
        self.critic.restore_grads();
        self.critic_target.restore_grads();
    }
}
