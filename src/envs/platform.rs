//! Platform (Masson et al. 2016), as in the reference `gym-platform` (environments spec 3).
//!
//! The player runs, hops and leaps along three platforms past two enemies. One agent step is
//! a macro-action of many 0.05 s sub-steps: RUN exactly 20, HOP/LEAP until the player stands
//! on a platform again. The reward is measured from the macro-action's start position, taken
//! from the last sub-step only, so an episode's return is its final x / 1035.

use super::noise::Noise;
use super::{ActionSpace, EnvError, HybridEnv, Metric, Step, to_raw, validate};
use serde::{Deserialize, Serialize};

const NAME: &str = "platform";

/// Platforms as (left x, width); all at y = 0 with thickness 40.
const PLATFORMS: [(f64, f64); 3] = [(0.0, 250.0), (475.0, 275.0), (985.0, 50.0)];
const PLATFORM_HEIGHT: f64 = 40.0;
const TOTAL_WIDTH: f64 = 1035.0;
const SIZE: (f64, f64) = (20.0, 30.0);
const DT: f64 = 0.05;
const MAX_DX: f64 = 100.0;
const MAX_DY: f64 = 200.0;
const MAX_DX_ON: f64 = 70.0;
const MAX_DDX: f64 = (MAX_DX - MAX_DX_ON) / DT;
const MAX_DDY: f64 = MAX_DY / DT;
const GRAVITY: f64 = 9.8;
const VELOCITY_DECAY: f64 = 0.99;
const ENEMY_SPEED: f64 = 30.0;
const NOISE: f64 = 0.5;
const JUMP_DEV: f64 = 1.0;
const HOP_DY: f64 = 35.0;
const LEAP_DY: f64 = 25.0;
/// Raw parameter upper bounds of RUN, HOP, LEAP (lower bounds are 0).
pub const PARAM_HIGH: [f64; 3] = [30.0, 720.0, 430.0];

/// Observation shift and scale of the reference env (environments spec 3.3); the agent sees
/// 2 (s + shift) / scale - 1.
const SHIFT: [f64; 9] = [20.0, 0.0, 0.0, ENEMY_SPEED, 0.0, 0.0, 0.0, 0.0, 0.0];
const SCALE: [f64; 9] = [
    TOTAL_WIDTH + 20.0,
    MAX_DX,
    TOTAL_WIDTH,
    2.0 * ENEMY_SPEED,
    275.0,
    275.0,
    235.0,
    TOTAL_WIDTH,
    1.0,
];

/// Platform's options (environments spec).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlatformConfig {
    /// Agent steps before truncation (CODE: gym TimeLimit 200; PAPER: 20).
    pub max_steps: u32,
    /// No random draws (a deterministic env, for tests).
    pub noise_free: bool,
}

impl Default for PlatformConfig {
    fn default() -> Self {
        PlatformConfig {
            max_steps: 200,
            noise_free: false,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Act {
    Run,
    Hop,
    Leap,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Enemy {
    x: f64,
    dx: f64,
}

/// Platform: run and jump across two gaps and past enemies to the far end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Platform {
    cfg: PlatformConfig,
    space: ActionSpace,
    noise: Noise,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    enemies: [Enemy; 2],
    steps: u32,
    over: bool,
    obs: [f64; 9],
}

impl Platform {
    /// Each parameter's meaning in raw units, as its value at x = -1 and at x = +1 (the map
    /// from the agents' [-1, 1] is affine; environments spec 2.1).
    /// Platform: run, hop and leap, each from 0 to its top value.
    pub fn param_ranges(&self) -> Vec<Vec<(f64, f64)>> {
        PARAM_HIGH.iter().map(|&h| vec![(0.0, h)]).collect()
    }

    /// A Platform env, its noise seeded by `seed`, reset.
    pub fn new(cfg: PlatformConfig, seed: u64) -> Result<Self, EnvError> {
        if cfg.max_steps == 0 {
            return Err(EnvError::BadOption("platform max_steps must be at least 1".into()));
        }
        let noise = Noise::new(seed, cfg.noise_free);
        let mut env = Platform {
            cfg,
            space: ActionSpace {
                param_sizes: vec![1, 1, 1],
            },
            noise,
            x: 0.0,
            y: PLATFORM_HEIGHT,
            vx: 0.0,
            vy: 0.0,
            enemies: [Enemy { x: 0.0, dx: 0.0 }; 2],
            steps: 0,
            over: true,
            obs: [0.0; 9],
        };
        env.reset();
        Ok(env)
    }

    /// Player (x, y, vx, vy), for tests and inspection.
    pub fn player(&self) -> [f64; 4] {
        [self.x, self.y, self.vx, self.vy]
    }

    /// Enemy positions (x) on platform 1 and 2.
    pub fn enemy_x(&self) -> [f64; 2] {
        [self.enemies[0].x, self.enemies[1].x]
    }

    /// One agent step with a raw parameter (RUN [0, 30], HOP [0, 720], LEAP [0, 430]); the
    /// env clips it as the reference does.
    pub fn step_raw(&mut self, k: usize, raw: f64) -> Result<Step, EnvError> {
        if self.over {
            return Err(EnvError::EpisodeOver { env: NAME });
        }
        if k >= 3 {
            return Err(EnvError::ActionOutOfRange {
                env: NAME,
                k,
                num_actions: 3,
            });
        }
        if !raw.is_finite() {
            return Err(EnvError::BadParam {
                env: NAME,
                k,
                index: 0,
                value: raw,
            });
        }
        let act = [Act::Run, Act::Hop, Act::Leap][k];
        let p = raw.clamp(0.0, PARAM_HIGH[k]);
        Ok(self.macro_step(act, p))
    }

    /// Spec 3.5: sub-steps until the macro-action ends; the last sub-step's reward.
    fn macro_step(&mut self, act: Act, p: f64) -> Step {
        let x_start = self.x;
        let mut counter = 1.0;
        let mut substeps = 0u32;
        let (reward, terminal) = loop {
            let (reward, terminal) = self.substep(act, p, x_start);
            substeps += 1;
            let running = match act {
                Act::Run => {
                    counter -= DT;
                    counter > 0.0
                }
                Act::Hop | Act::Leap => !self.on_platforms(),
            };
            if terminal || !running {
                break (reward, terminal);
            }
        };
        self.steps += 1;
        let truncated = !terminal && self.steps >= self.cfg.max_steps;
        self.over = terminal || truncated;
        self.observe();
        Step {
            reward,
            terminated: terminal,
            truncated,
            success: self.x >= TOTAL_WIDTH,
            substeps,
        }
    }

    /// Spec 3.6, in order.
    fn substep(&mut self, act: Act, p: f64, x_start: f64) -> (f64, bool) {
        if self.on_platforms() {
            match act {
                Act::Run => self.accelerate(p / DT, 0.0),
                Act::Hop => self.jump_to(p, HOP_DY),
                Act::Leap => self.jump_to(p, LEAP_DY),
            }
        } else {
            self.accelerate(0.0, -GRAVITY);
        }
        if self.on_platforms() {
            self.vx = self.vx.clamp(0.0, MAX_DX_ON);
        }
        let active = usize::from(self.x > PLATFORMS[1].0);
        self.x = (self.x + self.vx * DT).clamp(0.0, TOTAL_WIDTH);
        self.y += self.vy * DT;
        self.vx *= VELOCITY_DECAY;
        self.update_enemy(active);
        for &(px, w) in &PLATFORMS {
            if self.overlaps(px, 0.0, w, PLATFORM_HEIGHT) {
                self.decollide(px, 0.0, w, PLATFORM_HEIGHT);
                self.vx = 0.0;
            }
        }
        // Spec 3.9: into a gap, onto an enemy, or past the end.
        let mut reward = (self.x - x_start) / TOTAL_WIDTH;
        let mut terminal = self.y < PLATFORM_HEIGHT;
        for e in &self.enemies {
            terminal |= self.overlaps(e.x, PLATFORM_HEIGHT, SIZE.0, SIZE.1);
        }
        if self.x >= TOTAL_WIDTH {
            reward = (TOTAL_WIDTH - x_start) / TOTAL_WIDTH;
            terminal = true;
        }
        (reward, terminal)
    }

    /// accelerate: clamp the acceleration, integrate one DT, subtract |N(0, 0.025)| from vx,
    /// clamp the velocity; the player never moves left.
    fn accelerate(&mut self, ax: f64, ay: f64) {
        self.vx += ax.clamp(-MAX_DDX, MAX_DDX) * DT;
        self.vy += ay.clamp(-MAX_DDY, MAX_DDY) * DT;
        self.vx -= self.noise.normal(0.0, NOISE * DT).abs();
        self.vx = self.vx.clamp(-MAX_DX, MAX_DX).max(0.0);
        self.vy = self.vy.clamp(-MAX_DY, MAX_DY);
    }

    /// jump_to(p, dy0): horizontal speed to cover p over the flight time, less two
    /// half-normal perturbations (x then y).
    fn jump_to(&mut self, p: f64, dy0: f64) {
        let time = 2.0 * dy0 / GRAVITY + 1.0;
        let dx0 = (p / time - self.vx).clamp(-MAX_DDX, MAX_DY - dy0);
        let nx = -self.noise.normal(0.0, JUMP_DEV).abs();
        let ny = -self.noise.normal(0.0, JUMP_DEV).abs();
        self.accelerate((dx0 + nx) / DT, (dy0 + ny) / DT);
    }

    fn update_enemy(&mut self, i: usize) {
        let (px, w) = PLATFORMS[i];
        let right = px + w - SIZE.0;
        let e = &mut self.enemies[i];
        if !(px < e.x && e.x < right) {
            e.dx = -e.dx;
        }
        e.dx = (e.dx + self.noise.normal(0.0, NOISE * DT)).clamp(-ENEMY_SPEED, ENEMY_SPEED);
        e.x = (e.x + e.dx * DT).clamp(px, right);
    }

    /// Standing on a platform: horizontally over it and y exactly at its top.
    fn on_platforms(&self) -> bool {
        PLATFORMS
            .iter()
            .any(|&(px, w)| -SIZE.0 <= self.x - px && self.x - px <= w && self.y == PLATFORM_HEIGHT)
    }

    /// Strict overlap of the player box with the box at (bx, by) of size (bw, bh).
    fn overlaps(&self, bx: f64, by: f64, bw: f64, bh: f64) -> bool {
        bx - SIZE.0 < self.x && by - SIZE.1 < self.y && self.x < bx + bw && self.y < by + bh
    }

    /// Push the player out of a box along the shorter axis (environments spec 3.7).
    fn decollide(&mut self, bx: f64, by: f64, bw: f64, bh: f64) {
        let mut nx = self.x;
        let mut ny = self.y;
        if self.x < bx {
            nx = bx - SIZE.0;
        } else if self.x > bx + bw - SIZE.0 {
            nx = bx + bw;
        }
        if self.y < by {
            ny = by - SIZE.1;
        } else if self.y > by + bh - SIZE.1 {
            ny = by + bh;
        }
        if nx == self.x {
            self.vy = 0.0;
            self.y = ny;
        } else if ny == self.y || (self.x - nx).abs() < (self.y - ny).abs() {
            self.vx = 0.0;
            self.x = nx;
        } else {
            self.vy = 0.0;
            self.y = ny;
        }
    }

    fn observe(&mut self) {
        let e = self.enemies[usize::from(self.x > PLATFORMS[1].0)];
        let (wd1, wd2, gap, pos) = if self.x < 475.0 {
            (250.0, 275.0, 225.0, 0.0)
        } else if self.x < 985.0 {
            (275.0, 50.0, 235.0, 475.0)
        } else {
            (50.0, 0.0, 0.0, 985.0)
        };
        let s = [self.x, self.vx, e.x, e.dx, wd1, wd2, gap, pos, 0.0];
        for i in 0..9 {
            self.obs[i] = 2.0 * ((s[i] + SHIFT[i]) / SCALE[i]) - 1.0;
        }
    }
}

impl HybridEnv for Platform {
    fn name(&self) -> &'static str {
        NAME
    }
    fn obs_dim(&self) -> usize {
        9
    }
    fn action_space(&self) -> &ActionSpace {
        &self.space
    }
    fn metric(&self) -> Metric {
        Metric::MeanReturn
    }
    fn truncation_is_terminal(&self) -> bool {
        true
    }

    /// Spec 3.2: deterministic; all randomness is in the dynamics.
    fn reset(&mut self) -> &[f64] {
        self.x = 0.0;
        self.y = PLATFORM_HEIGHT;
        self.vx = 0.0;
        self.vy = 0.0;
        for (e, &(px, w)) in self.enemies.iter_mut().zip(&PLATFORMS) {
            *e = Enemy {
                x: px + w - SIZE.0,
                dx: -ENEMY_SPEED,
            };
        }
        self.steps = 0;
        self.over = false;
        self.observe();
        &self.obs
    }

    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        if self.over {
            return Err(EnvError::EpisodeOver { env: NAME });
        }
        validate(NAME, &self.space, k, x)?;
        self.step_raw(k, to_raw(x[0], 0.0, PARAM_HIGH[k]))
    }

    fn obs(&self) -> &[f64] {
        &self.obs
    }
    fn episode_over(&self) -> bool {
        self.over
    }
}
