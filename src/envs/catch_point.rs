//! Catch Point (HPPO, Fan et al. 2019; the HyAR "simple_catch" scenario, environments spec 6).
//!
//! MOVE(p) pushes the agent with force 2 (sin pi p, cos pi p); CATCH succeeds inside radius 0.2
//! of the target. Eleven failed catches are allowed (counter 0..=10); after that every reward
//! is 0, which ends the episode.

use super::noise::Noise;
use super::particle::{Placement, World};
use super::{ActionSpace, EnvError, HybridEnv, Metric, Step, validate};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

const NAME: &str = "catch-point";
const CATCH_RADIUS2: f64 = 0.04;

/// Catch Point's options (environments spec).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CatchPointConfig {
    /// Step cap, a non-terminal truncation (CODE 25; PAPER 20).
    pub max_steps: u32,
    /// Failed catches allowed before rewards drop to 0 (CODE 11, i.e. counter <= 10; PAPER 10).
    pub catch_chances: u32,
    /// No random draws (a deterministic env, for tests).
    pub noise_free: bool,
    /// Fixed (agent, target) positions after every reset.
    pub init: Option<Placement>,
}

impl Default for CatchPointConfig {
    fn default() -> Self {
        CatchPointConfig {
            max_steps: 25,
            catch_chances: 11,
            noise_free: false,
            init: None,
        }
    }
}

/// Catch Point: move to a target point and catch it, with a limited number of catch attempts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CatchPoint {
    cfg: CatchPointConfig,
    space: ActionSpace,
    noise: Noise,
    world: World,
    failed_catches: u32,
    steps: u32,
    over: bool,
    obs: [f64; 4],
}

impl CatchPoint {
    /// Each parameter's meaning in raw units, as its value at x = -1 and at x = +1 (the map
    /// from the agents' [-1, 1] is affine; environments spec 2.1).
    /// Catch Point: move's heading theta = pi x (radians); catch takes none.
    pub fn param_ranges(&self) -> Vec<Vec<(f64, f64)>> {
        vec![vec![(-PI, PI)], vec![]]
    }

    /// A Catch Point env, its noise seeded by `seed`, reset.
    pub fn new(cfg: CatchPointConfig, seed: u64) -> Result<Self, EnvError> {
        if cfg.max_steps == 0 {
            return Err(EnvError::BadOption("catch-point max_steps must be at least 1".into()));
        }
        let world = World::new(cfg.init, NAME)?;
        let mut env = CatchPoint {
            noise: Noise::new(seed, cfg.noise_free),
            cfg,
            space: ActionSpace {
                param_sizes: vec![1, 0],
            },
            world,
            failed_catches: 0,
            steps: 0,
            over: true,
            obs: [0.0; 4],
        };
        env.reset();
        Ok(env)
    }

    /// (agent, target) positions.
    pub fn positions(&self) -> ([f64; 2], [f64; 2]) {
        (self.world.agent, self.world.target)
    }
}

impl HybridEnv for CatchPoint {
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
        self.failed_catches = 0;
        self.steps = 0;
        self.over = false;
        self.world.observe(&mut self.obs);
        &self.obs
    }

    /// Spec 6.4-6.6: physics first, then the reward on the post-drift position.
    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        if self.over {
            return Err(EnvError::EpisodeOver { env: NAME });
        }
        validate(NAME, &self.space, k, x)?;
        let force = if k == 0 {
            let theta = PI * x[0];
            [2.0 * theta.sin(), 2.0 * theta.cos()]
        } else {
            [0.0, 0.0]
        };
        self.world.step(force);
        let d2 = self.world.dist2();
        let reward = if self.failed_catches < self.cfg.catch_chances {
            if k == 1 {
                if d2 <= CATCH_RADIUS2 {
                    20.0 - d2
                } else {
                    self.failed_catches += 1;
                    -d2
                }
            } else {
                -d2
            }
        } else {
            0.0
        };
        self.steps += 1;
        let success = reward > 4.0;
        // The CODE's driving loop ends on success or on a reward of exactly 0.
        let terminated = success || reward == 0.0;
        let truncated = !terminated && self.steps >= self.cfg.max_steps;
        self.over = terminated || truncated;
        self.world.observe(&mut self.obs);
        Ok(Step {
            reward,
            terminated,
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
