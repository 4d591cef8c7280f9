//! The multi-agent particle world shared by Catch Point and Hard Move (environments spec 6.1, 6.3, 7.3):
//! one agent of mass 1 and a fixed target, dt 0.1, damping 0.25, no walls, no speed cap.

use super::EnvError;
use super::noise::Noise;
use serde::{Deserialize, Serialize};

const DT: f64 = 0.1;
const DAMPING: f64 = 0.25;
/// The largest |coordinate| a fixed initial position may have: the world has no walls, but
/// the reward's squared distance must stay finite.
pub const MAX_POSITION: f64 = 1000.0;

/// Fixed (agent, target) positions.
pub type Placement = ([f64; 2], [f64; 2]);

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct World {
    pub agent: [f64; 2],
    pub vel: [f64; 2],
    pub target: [f64; 2],
    /// Fixed (agent, target) positions applied at every reset instead of the uniform draws.
    pub init: Option<Placement>,
}

impl World {
    pub fn new(init: Option<Placement>, env: &'static str) -> Result<Self, EnvError> {
        if let Some((a, t)) = init
            && !a.iter().chain(&t).all(|v| v.abs() <= MAX_POSITION)
        {
            return Err(EnvError::BadInit {
                env,
                reason: format!(
                    "agent {a:?} and target {t:?} must lie in [-{MAX_POSITION}, {MAX_POSITION}] (resets \
                     draw them in [-1, 1]; further out the squared distance overflows)"
                ),
            });
        }
        Ok(World {
            agent: [0.0; 2],
            vel: [0.0; 2],
            target: [0.0; 2],
            init,
        })
    }

    /// Agent and target uniform in [-1, 1]^2 (midpoints in noise-free mode), velocity 0.
    pub fn reset(&mut self, noise: &mut Noise) {
        let agent = [noise.uniform(-1.0, 1.0), noise.uniform(-1.0, 1.0)];
        let target = [noise.uniform(-1.0, 1.0), noise.uniform(-1.0, 1.0)];
        (self.agent, self.target) = self.init.unwrap_or((agent, target));
        self.vel = [0.0; 2];
    }

    /// One physics step with force f: v <- (1 - damping) v + f dt; p <- p + v dt.
    pub fn step(&mut self, f: [f64; 2]) {
        for ((v, p), f) in self.vel.iter_mut().zip(&mut self.agent).zip(f) {
            *v = *v * (1.0 - DAMPING) + f * DT;
            *p += *v * DT;
        }
    }

    /// Squared agent-target distance.
    pub fn dist2(&self) -> f64 {
        let dx = self.target[0] - self.agent[0];
        let dy = self.target[1] - self.agent[1];
        dx * dx + dy * dy
    }

    /// [vx, vy, target - agent] (unscaled).
    pub fn observe(&self, obs: &mut [f64; 4]) {
        *obs = [
            self.vel[0],
            self.vel[1],
            self.target[0] - self.agent[0],
            self.target[1] - self.agent[1],
        ];
    }
}
