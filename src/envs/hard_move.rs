//! Hard Move(n) (the HyAR authors' "simple_move_4_direction_v1" scenario, environments spec 7).
//!
//! n actuators point along 2 pi j / n (direction cosines rounded to 3 decimals); discrete
//! action k switches actuator j on iff bit n-1-j of k is set (most significant bit first), and
//! its one parameter p scales the summed direction, normalised by the longest motion. The agent
//! must reach the disc of radius 0.2 around the target.

use super::noise::Noise;
use super::particle::{Placement, World};
use super::{ActionSpace, EnvError, HybridEnv, Metric, Step, validate};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

const NAME: &str = "hard-move";
const TARGET_RADIUS2: f64 = 0.04;
/// The most actuators an env takes (K = 4096).
pub const MAX_ACTUATORS: u32 = 12;

/// Hard Move's options (environments spec 7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HardMoveConfig {
    /// Number of actuators, 1..=12 (K = 2^n).
    pub n: u32,
    /// Step cap, a non-terminal truncation (CODE 30; PAPER 25).
    pub max_steps: u32,
    /// No random draws (a deterministic env, for tests).
    pub noise_free: bool,
    /// Fixed (agent, target) positions after every reset.
    pub init: Option<Placement>,
}

impl HardMoveConfig {
    /// The CODE's options for n actuators.
    pub fn new(n: u32) -> Self {
        HardMoveConfig {
            n,
            max_steps: 30,
            noise_free: false,
            init: None,
        }
    }
}

/// Hard Move n: steer an agent to a target with n on/off actuators.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HardMove {
    cfg: HardMoveConfig,
    space: ActionSpace,
    noise: Noise,
    world: World,
    /// Unit-normalised motion of every pattern k (environments spec 7.1).
    motions: Vec<[f64; 2]>,
    steps: u32,
    over: bool,
    obs: [f64; 4],
}

/// Python's round(v, 3) for these values (no exact ties occur among the direction cosines).
fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The motion table m_k / max_k |m_k| for n actuators (environments spec 7.1).
///
/// The reference computes m_k as a dot product of the 0/1 pattern with the direction matrix;
/// its BLAS accumulates every fourth term into one of four partial sums and adds them as
/// (s0 + s1) + (s2 + s3). With the rounded cosines that order decides which cancelling patterns
/// come out as exact zeros (n = 10: 20 exact zeros, 14 of norm ~1e-16), so it is kept.
pub fn motion_table(n: u32) -> Vec<[f64; 2]> {
    let step = 2.0 * PI / n as f64;
    let dirs: Vec<[f64; 2]> = (0..n)
        .map(|j| {
            let a = j as f64 * step;
            [round3(a.cos()), round3(a.sin())]
        })
        .collect();
    let raw: Vec<[f64; 2]> = (0..1usize << n)
        .map(|k| {
            let mut m = [0.0, 0.0];
            for (c, mc) in m.iter_mut().enumerate() {
                let mut partial = [0.0f64; 4];
                for (j, d) in dirs.iter().enumerate() {
                    let bit = ((k >> (n as usize - 1 - j)) & 1) as f64;
                    partial[j % 4] += bit * d[c];
                }
                *mc = (partial[0] + partial[1]) + (partial[2] + partial[3]);
            }
            m
        })
        .collect();
    let max = raw.iter().map(|m| m[0].hypot(m[1])).fold(0.0, f64::max);
    raw.iter().map(|m| [m[0] / max, m[1] / max]).collect()
}

impl HardMove {
    /// A Hard Move env, its noise seeded by `seed`, reset.
    pub fn new(cfg: HardMoveConfig, seed: u64) -> Result<Self, EnvError> {
        if !(1..=MAX_ACTUATORS).contains(&cfg.n) {
            return Err(EnvError::BadOption(format!(
                "hard-move n = {} is not supported: n must be in 1..={MAX_ACTUATORS}",
                cfg.n
            )));
        }
        if cfg.max_steps == 0 {
            return Err(EnvError::BadOption("hard-move max_steps must be at least 1".into()));
        }
        let world = World::new(cfg.init, NAME)?;
        let k = 1usize << cfg.n;
        let mut env = HardMove {
            noise: Noise::new(seed, cfg.noise_free),
            motions: motion_table(cfg.n),
            cfg,
            space: ActionSpace {
                param_sizes: vec![1; k],
            },
            world,
            steps: 0,
            over: true,
            obs: [0.0; 4],
        };
        env.reset();
        Ok(env)
    }

    /// Each parameter's meaning in raw units, as its value at x = -1 and at x = +1 (the map
    /// from the agents' [-1, 1] is affine; environments spec 2.1). Hard Move: every pattern's
    /// force scale 2 x.
    pub fn param_ranges(&self) -> Vec<Vec<(f64, f64)>> {
        vec![vec![(-2.0, 2.0)]; self.space.num_actions()]
    }

    /// n, the number of actuators.
    pub fn n(&self) -> u32 {
        self.cfg.n
    }

    /// (agent, target) positions.
    pub fn positions(&self) -> ([f64; 2], [f64; 2]) {
        (self.world.agent, self.world.target)
    }

    /// The unit motion of every discrete action (environments spec 7.1).
    pub fn motions(&self) -> &[[f64; 2]] {
        &self.motions
    }
}

impl HybridEnv for HardMove {
    fn name(&self) -> &'static str {
        NAME
    }
    fn obs_dim(&self) -> usize {
        4
    }
    fn action_space(&self) -> &ActionSpace {
        &self.space
    }
    fn metric(&self) -> Metric {
        Metric::SuccessRate
    }

    fn reset(&mut self) -> &[f64] {
        self.world.reset(&mut self.noise);
        self.steps = 0;
        self.over = false;
        self.world.observe(&mut self.obs);
        &self.obs
    }

    /// Spec 7.2 / 7.4: force 2 p m_k; reward -d2, +20 inside the target disc (terminal).
    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        if self.over {
            return Err(EnvError::EpisodeOver { env: NAME });
        }
        validate(NAME, &self.space, k, x)?;
        let m = self.motions[k];
        self.world.step([2.0 * x[0] * m[0], 2.0 * x[0] * m[1]]);
        let d2 = self.world.dist2();
        let success = d2 <= TARGET_RADIUS2;
        let reward = if success { 20.0 - d2 } else { -d2 };
        self.steps += 1;
        let truncated = !success && self.steps >= self.cfg.max_steps;
        self.over = success || truncated;
        self.world.observe(&mut self.obs);
        Ok(Step {
            reward,
            terminated: success,
            truncated,
            success,
            substeps: 1,
        })
    }

    fn obs(&self) -> &[f64] {
        &self.obs
    }
    fn episode_over(&self) -> bool {
        self.over
    }
}
