//! Goal (Masson et al. 2016, reference `gym-goal`) and the HyAR authors' Hard Goal
//! (environments spec 4, 5).
//!
//! A player must score past a keeper. One agent step is a macro-action: KICK-TO kicks and then
//! chases until it stands next to a nearly stopped ball; SHOOT keeps chasing and re-kicking
//! towards a point on the goal line until the episode ends. The return is 50 for a goal,
//! otherwise minus the ball's distance to the goal mouth.

use super::noise::Noise;
use super::{ActionSpace, EnvError, HybridEnv, Metric, Step, scale_obs, to_raw, validate};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// An entity's physical constants (environments spec 4.1).
struct Kind {
    power_rate: f64,
    size: f64,
    rand: f64,
    accel_max: f64,
    speed_max: f64,
    decay: f64,
}

const PLAYER: Kind = Kind {
    power_rate: 0.006,
    size: 0.9,
    rand: 0.1,
    accel_max: 1.0,
    speed_max: 1.0,
    decay: 0.4,
};
const BALL: Kind = Kind {
    power_rate: 0.027,
    size: 0.4,
    rand: 0.05,
    accel_max: 2.7,
    speed_max: 2.7,
    decay: 0.94,
};
const KICKABLE: f64 = PLAYER.size + 0.7;
const CATCHABLE: f64 = 2.0;
const CATCH_PROBABILITY: f64 = 1.0;
const INERTIA_MOMENT: f64 = 5.0;
const POWER_MAX: f64 = 100.0;
const PITCH_LENGTH: f64 = 40.0;
const HALF_LENGTH: f64 = PITCH_LENGTH / 2.0;
const PITCH_WIDTH: f64 = 30.0;
const HALF_WIDTH: f64 = PITCH_WIDTH / 2.0;
const GOAL_WIDTH: f64 = 14.02;
const GOAL_DEPTH: f64 = 2.44;
const GOAL_AREA_LENGTH: f64 = 5.5;
const GOAL_AREA_WIDTH: f64 = 18.32;
const MAX_TIME: u32 = 100;
/// A SHOOT or KICK-TO macro-action that has not ended after this many sub-steps is stopped as
/// terminal. The reference has no such cap; it never binds in practice (the longest chains
/// are a few hundred sub-steps) and guarantees the loop ends.
const MAX_SUBSTEPS: u32 = 100_000;

/// Observation bounds of the 17 features (environments spec 4.4), for the wrapper's scaling.
const OBS_LOW: [f64; 17] = [
    0.0,
    -HALF_WIDTH,
    -1.0,
    -1.0,
    -PI,
    0.0,
    -HALF_WIDTH,
    -1.0,
    -1.0,
    -PI,
    0.0,
    -HALF_WIDTH,
    -3.0,
    -3.0,
    -1.0,
    -1.0,
    -GOAL_WIDTH / 2.0,
];
const OBS_HIGH: [f64; 17] = [
    HALF_LENGTH,
    HALF_WIDTH,
    1.0,
    1.0,
    PI,
    HALF_LENGTH,
    HALF_WIDTH,
    1.0,
    1.0,
    PI,
    HALF_LENGTH,
    HALF_WIDTH,
    3.0,
    3.0,
    1.0,
    1.0,
    GOAL_WIDTH,
];

/// Hard Goal's shoot segments in scaled units [c0, c1] (environments spec 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum HardGoalSegments {
    /// The CODE's five segments (one degenerate), each used by two actions.
    Code,
    /// The paper's ten equal segments, no duplicates.
    PaperTen,
}

const CODE_SEGMENTS: [(f64, f64); 5] = [(-1.0, -0.6), (-0.6, -0.2), (0.2, 0.2), (0.2, 0.6), (0.6, 1.0)];

/// Goal or Hard Goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalVariant {
    /// K = 3: KICK-TO(x, y), SHOOT-GOAL-LEFT(h), SHOOT-GOAL-RIGHT(h).
    Goal,
    /// K = 11: KICK-TO(x, y) and ten shoot-into-segment actions.
    HardGoal(HardGoalSegments),
}

/// Goal's and Hard Goal's options (environments spec).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalConfig {
    /// Goal or Hard Goal.
    pub variant: GoalVariant,
    /// No random draws (a deterministic env, for tests).
    pub noise_free: bool,
    /// The player's initial y (else U(-15, 15); 0 in noise-free mode).
    pub init_y0: Option<f64>,
}

impl Default for GoalConfig {
    fn default() -> Self {
        GoalConfig {
            variant: GoalVariant::Goal,
            noise_free: false,
            init_y0: None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Body {
    pos: [f64; 2],
    vel: [f64; 2],
    orientation: f64,
}

/// Which simulator behaviour the player runs.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Behaviour {
    /// Kick to the point (x, x): the reference passes only the first component (environments spec 4.5).
    KickTo(f64),
    Shoot(f64),
}

/// Goal and Hard Goal: score past a keeper (the robot soccer goal task).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    cfg: GoalConfig,
    space: ActionSpace,
    noise: Noise,
    player: Body,
    keeper: Body,
    ball: Body,
    time: u32,
    over: bool,
    obs: [f64; 17],
}

#[inline]
fn norm(v: [f64; 2]) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Wrap into [-pi, pi] by repeated 2 pi steps.
fn norm_angle(mut a: f64) -> f64 {
    while a > PI {
        a -= 2.0 * PI;
    }
    while a < -PI {
        a += 2.0 * PI;
    }
    a
}

fn angle_between(from: [f64; 2], to: [f64; 2]) -> f64 {
    (to[1] - from[1]).atan2(to[0] - from[0])
}

impl Body {
    fn distance(&self, other: &Body) -> f64 {
        norm(sub(self.pos, other.pos))
    }

    fn update(&mut self, kind: &Kind) {
        self.pos[0] += self.vel[0];
        self.pos[1] += self.vel[1];
        self.vel[0] *= kind.decay;
        self.vel[1] *= kind.decay;
    }

    /// Spec 4.2: multiplicative angle noise, velocity-proportional additive noise, then the
    /// acceleration and speed caps (componentwise).
    fn accelerate(&mut self, kind: &Kind, power: f64, theta: f64, noise: &mut Noise) {
        let theta = (1.0 + noise.uniform(-kind.rand, kind.rand)) * theta;
        let rmax = kind.rand * norm(self.vel);
        let nx = noise.uniform(-rmax, rmax);
        let ny = noise.uniform(-rmax, rmax);
        let rate = power * kind.power_rate;
        let ax = (rate * theta.cos() + nx).clamp(-kind.accel_max, kind.accel_max);
        let ay = (rate * theta.sin() + ny).clamp(-kind.accel_max, kind.accel_max);
        self.vel[0] = (self.vel[0] + ax).clamp(-kind.speed_max, kind.speed_max);
        self.vel[1] = (self.vel[1] + ay).clamp(-kind.speed_max, kind.speed_max);
    }
}

/// Spec 4.2: if two bodies overlap, move each half the overlap away from the other along the
/// centre line and reverse both velocities.
fn decollide(a: &mut Body, size_a: f64, b: &mut Body, size_b: f64) {
    let dist = a.distance(b);
    if dist >= size_a + size_b {
        return;
    }
    let overlap = (size_a + size_b - dist) / 2.0;
    let towards_b = angle_between(a.pos, b.pos);
    let towards_a = angle_between(b.pos, a.pos);
    a.pos[0] += overlap * towards_a.cos();
    a.pos[1] += overlap * towards_a.sin();
    b.pos[0] += overlap * towards_b.cos();
    b.pos[1] += overlap * towards_b.sin();
    a.vel = [-a.vel[0], -a.vel[1]];
    b.vel = [-b.vel[0], -b.vel[1]];
}

/// Spec 4.3: where the keeper stands to cover the ball's line to the goal centre.
fn keeper_target(ball: [f64; 2]) -> [f64; 2] {
    let grad = -ball[1] / (HALF_LENGTH - ball[0]);
    let yint = ball[1] - grad * ball[0];
    let xv = if ball[0] < HALF_LENGTH - GOAL_AREA_LENGTH {
        ball[0]
    } else if ball[1] < -GOAL_AREA_WIDTH / 2.0 {
        (-GOAL_AREA_WIDTH / 2.0 - yint) / grad
    } else {
        (GOAL_AREA_WIDTH / 2.0 - yint) / grad
    };
    let xv = xv.clamp(HALF_LENGTH - GOAL_AREA_LENGTH, HALF_LENGTH);
    let yv = (grad * xv + yint).clamp(-GOAL_AREA_WIDTH / 2.0, GOAL_AREA_WIDTH / 2.0);
    [xv, yv]
}

impl Goal {
    /// Each parameter's meaning in raw units, as its value at x = -1 and at x = +1 (the map
    /// from the agents' [-1, 1] is affine; environments spec 2.1).
    /// Goal: kick-to's target x in [0, 40] (its second parameter is unused: the CODE kicks to
    /// (x, x), left as the identity), a shot's y on the goal line; Hard Goal: each segment's
    /// part of the line (p = +1 at c0, as the CODE orients it; the CODE's degenerate third
    /// segment has one value).
    pub fn param_ranges(&self) -> Vec<Vec<(f64, f64)>> {
        let y = |v: f64| to_raw(v, -GOAL_WIDTH / 2.0, GOAL_WIDTH / 2.0);
        let mut out = vec![vec![(0.0, PITCH_LENGTH), (-1.0, 1.0)]];
        for k in 1..self.action_space().num_actions() {
            let (c0, c1) = match self.cfg.variant {
                GoalVariant::Goal => (1.0, -1.0),
                GoalVariant::HardGoal(HardGoalSegments::Code) => CODE_SEGMENTS[(k - 1) % 5],
                GoalVariant::HardGoal(HardGoalSegments::PaperTen) => {
                    let j = (k - 1) as f64;
                    (-1.0 + 0.2 * j, -0.8 + 0.2 * j)
                }
            };
            out.push(vec![(y(c1), y(c0))]);
        }
        out
    }

    /// A Goal env, its noise seeded by `seed`, reset.
    pub fn new(cfg: GoalConfig, seed: u64) -> Result<Self, EnvError> {
        if let Some(y0) = cfg.init_y0
            && !(y0.is_finite() && (-HALF_WIDTH..=HALF_WIDTH).contains(&y0))
        {
            return Err(EnvError::BadInit {
                env: "goal",
                reason: format!("y0 = {y0} is outside [-15, 15]"),
            });
        }
        let param_sizes = match cfg.variant {
            GoalVariant::Goal => vec![2, 1, 1],
            GoalVariant::HardGoal(_) => {
                let mut p = vec![2];
                p.extend([1; 10]);
                p
            }
        };
        let noise = Noise::new(seed, cfg.noise_free);
        let body = Body {
            pos: [0.0; 2],
            vel: [0.0; 2],
            orientation: 0.0,
        };
        let mut env = Goal {
            cfg,
            space: ActionSpace { param_sizes },
            noise,
            player: body,
            keeper: body,
            ball: body,
            time: 0,
            over: true,
            obs: [0.0; 17],
        };
        env.reset();
        Ok(env)
    }

    fn env_name(&self) -> &'static str {
        match self.cfg.variant {
            GoalVariant::Goal => "goal",
            GoalVariant::HardGoal(_) => "hard-goal",
        }
    }

    /// (player, keeper, ball) positions, for tests and inspection.
    pub fn positions(&self) -> [[f64; 2]; 3] {
        [self.player.pos, self.keeper.pos, self.ball.pos]
    }

    /// The 17 unscaled features (environments spec 4.4).
    pub fn raw_state(&self) -> [f64; 17] {
        let (p, k, b) = (&self.player, &self.keeper, &self.ball);
        let d = sub(b.pos, k.pos);
        let dn = norm(d);
        let g = if k.pos[0] == b.pos[0] {
            if k.pos[1] < b.pos[1] {
                -GOAL_WIDTH / 2.0
            } else {
                GOAL_WIDTH / 2.0
            }
        } else {
            let grad = (k.pos[1] - b.pos[1]) / (k.pos[0] - b.pos[0]);
            let yint = b.pos[1] - grad * b.pos[0];
            // Upper clamp GOAL_WIDTH, not GOAL_WIDTH / 2: the reference's typo, kept.
            (grad * HALF_LENGTH + yint).clamp(-GOAL_WIDTH / 2.0, GOAL_WIDTH)
        };
        [
            p.pos[0],
            p.pos[1],
            p.vel[0],
            p.vel[1],
            p.orientation,
            k.pos[0],
            k.pos[1],
            k.vel[0],
            k.vel[1],
            k.orientation,
            b.pos[0],
            b.pos[1],
            b.vel[0],
            b.vel[1],
            d[0] / dn,
            d[1] / dn,
            g,
        ]
    }

    /// Spec 4.5 / 5: the agent's (k, x) to the simulator behaviour, raw units, clipped.
    fn behaviour(&self, k: usize, x: &[f64]) -> Behaviour {
        let shoot = |v: f64| Behaviour::Shoot(to_raw(v, -GOAL_WIDTH / 2.0, GOAL_WIDTH / 2.0));
        if k == 0 {
            return Behaviour::KickTo(to_raw(x[0], 0.0, PITCH_LENGTH));
        }
        match self.cfg.variant {
            GoalVariant::Goal => shoot(x[0]),
            GoalVariant::HardGoal(segments) => {
                let (c0, c1) = match segments {
                    HardGoalSegments::Code => CODE_SEGMENTS[(k - 1) % 5],
                    HardGoalSegments::PaperTen => {
                        let j = (k - 1) as f64;
                        (-1.0 + 0.2 * j, -0.8 + 0.2 * j)
                    }
                };
                // p = +1 gives c0, p = -1 gives c1 (the CODE's orientation).
                shoot((c0 + c1) / 2.0 + x[0] * (c0 - c1) / 2.0)
            }
        }
    }

    /// KICK-TO with raw target x in [0, 40] (both coordinates, the reference quirk).
    pub fn kick_to_raw(&mut self, x: f64) -> Result<Step, EnvError> {
        self.check_raw(x)?;
        Ok(self.macro_step(Behaviour::KickTo(x.clamp(0.0, PITCH_LENGTH))))
    }

    /// SHOOT at raw goal-line height h in [-7.01, 7.01] (environments spec 8.1 tests the knife-edge h = 5
    /// this way, not through the agent-space map).
    pub fn shoot_raw(&mut self, h: f64) -> Result<Step, EnvError> {
        self.check_raw(h)?;
        Ok(self.macro_step(Behaviour::Shoot(h.clamp(-GOAL_WIDTH / 2.0, GOAL_WIDTH / 2.0))))
    }

    fn check_raw(&self, v: f64) -> Result<(), EnvError> {
        let env = self.env_name();
        if self.over {
            return Err(EnvError::EpisodeOver { env });
        }
        if !v.is_finite() {
            return Err(EnvError::BadParam {
                env,
                k: 0,
                index: 0,
                value: v,
            });
        }
        Ok(())
    }

    /// Spec 4.8.
    fn macro_step(&mut self, behaviour: Behaviour) -> Step {
        self.time += 1;
        if self.time == MAX_TIME {
            // The reference's dummy last call: no simulation, terminal.
            self.over = true;
            self.observe();
            return Step {
                reward: -self.goal_distance(),
                terminated: true,
                truncated: false,
                success: false,
                substeps: 0,
            };
        }
        let mut substeps = 0;
        let (reward, terminal) = loop {
            substeps += 1;
            let (reward, terminal) = self.substep(behaviour);
            if terminal {
                break (reward, true);
            }
            let running = match behaviour {
                Behaviour::KickTo(_) => !self.can_kick() || norm(self.ball.vel) > 0.1,
                Behaviour::Shoot(_) => true,
            };
            if !running {
                break (reward, false);
            }
            if substeps >= MAX_SUBSTEPS {
                break (-self.goal_distance(), true);
            }
        };
        self.over = terminal;
        self.observe();
        Step {
            reward,
            terminated: terminal,
            truncated: false,
            success: reward == 50.0,
            substeps,
        }
    }

    fn substep(&mut self, behaviour: Behaviour) -> (f64, bool) {
        match behaviour {
            Behaviour::KickTo(x) => self.kick_to([x, x]),
            Behaviour::Shoot(h) => self.kick_to([HALF_LENGTH + BALL.size, h]),
        }
        self.keeper_move();
        self.player.update(&PLAYER);
        self.keeper.update(&PLAYER);
        self.ball.update(&BALL);
        // One pass over the pairs (player, keeper), (player, ball), (keeper, ball).
        decollide(&mut self.player, PLAYER.size, &mut self.keeper, PLAYER.size);
        decollide(&mut self.player, PLAYER.size, &mut self.ball, BALL.size);
        decollide(&mut self.keeper, PLAYER.size, &mut self.ball, BALL.size);
        self.terminal_check()
    }

    /// Spec 4.9, in order; the catch draw is consumed whenever the ball is not in the net.
    fn terminal_check(&mut self) -> (f64, bool) {
        let [bx, by] = self.ball.pos;
        if (HALF_LENGTH..=HALF_LENGTH + GOAL_DEPTH).contains(&bx)
            && (-GOAL_WIDTH / 2.0..=GOAL_WIDTH / 2.0).contains(&by)
        {
            return (50.0, true);
        }
        let draw = self.noise.probability_draw();
        let catch = draw <= CATCH_PROBABILITY && self.keeper.distance(&self.ball) < CATCHABLE;
        let in_field = (0.0..=HALF_LENGTH).contains(&bx) && (-HALF_WIDTH..=HALF_WIDTH).contains(&by);
        if catch || !in_field {
            (-self.goal_distance(), true)
        } else {
            (0.0, false)
        }
    }

    fn goal_distance(&self) -> f64 {
        let [x, y] = self.ball.pos;
        let half = GOAL_WIDTH / 2.0;
        if x < HALF_LENGTH {
            if y < -half {
                norm(sub([x, y], [HALF_LENGTH, -half]))
            } else if y > half {
                norm(sub([x, y], [HALF_LENGTH, half]))
            } else {
                HALF_LENGTH - x
            }
        } else if y < -half {
            half - y // upstream asymmetry (not -half - y), kept
        } else if y > half {
            y - half
        } else {
            0.0
        }
    }

    fn can_kick(&self) -> bool {
        self.player.distance(&self.ball) <= KICKABLE
    }

    fn kick_power(&self) -> f64 {
        let angle = angle_between(self.player.pos, self.ball.pos);
        let dir_diff = norm_angle(angle - self.player.orientation).abs();
        1.0 - 0.25 * dir_diff / PI - 0.25 * self.player.distance(&self.ball) / KICKABLE
    }

    fn turn(&mut self, angle: f64) {
        let moment = norm_angle(angle);
        let speed = norm(self.player.vel);
        self.player.orientation += moment / (1.0 + INERTIA_MOMENT * speed);
    }

    fn chase_ball(&mut self) {
        let angle = angle_between(self.player.pos, self.ball.pos);
        if norm_angle(self.player.orientation - angle).abs() >= PI / 8.0 {
            self.turn(angle - self.player.orientation);
        } else if !self.can_kick() {
            let o = self.player.orientation;
            self.player.accelerate(&PLAYER, 10.0, o, &mut self.noise);
        }
    }

    /// Spec 4.6 kick_to: the acceleration that would bring the ball to rest at the target
    /// (measured from the player), as a kick in that absolute direction.
    fn kick_to(&mut self, target: [f64; 2]) {
        if !self.can_kick() {
            self.chase_ball();
            return;
        }
        let rate = 1.0 - BALL.decay;
        let accel = [
            rate * (target[0] - self.player.pos[0]) - self.ball.vel[0],
            rate * (target[1] - self.player.pos[1]) - self.ball.vel[1],
        ];
        let kick_power = self.kick_power();
        let power = norm(accel) / (kick_power * BALL.power_rate);
        let theta = accel[1].atan2(accel[0]);
        // kick_towards -> kick_ball: the direction goes through the orientation and back.
        let o = self.player.orientation;
        let direction = theta - o;
        let power = power.clamp(-POWER_MAX, POWER_MAX) * kick_power;
        self.ball.accelerate(&BALL, power, o + direction, &mut self.noise);
    }

    /// Spec 4.7.
    fn keeper_move(&mut self) {
        let rate = 1.0 - BALL.decay;
        let b = self.ball.pos;
        let end = [b[0] + self.ball.vel[0] / rate, b[1] + self.ball.vel[1] / rate];
        let d = sub(end, b);
        let grad = if d[0] != 0.0 { d[1] / d[0] } else { 0.0 };
        let yint = b[1] - grad * b[0];
        let goal_y = grad * HALF_LENGTH + yint;
        let margin = GOAL_WIDTH / 2.0 + CATCHABLE;
        let target;
        let power;
        if end[0] > HALF_LENGTH && (-margin..=margin).contains(&goal_y) && grad != 0.0 {
            let grad2 = -1.0 / grad;
            let yint2 = self.keeper.pos[1] - grad2 * self.keeper.pos[0];
            let bx = (yint2 - yint) / (grad - grad2);
            target = [bx, grad * bx + yint];
            power = 20.0;
        } else {
            target = end;
            power = 8.0;
        }
        let theta = angle_between(self.keeper.pos, target);
        self.keeper.accelerate(&PLAYER, power, theta, &mut self.noise);
        self.keeper.orientation = theta;
    }

    fn observe(&mut self) {
        let s = self.raw_state();
        for i in 0..17 {
            self.obs[i] = scale_obs(s[i], OBS_LOW[i], OBS_HIGH[i]);
        }
    }
}

impl HybridEnv for Goal {
    fn name(&self) -> &'static str {
        self.env_name()
    }
    fn obs_dim(&self) -> usize {
        17
    }
    fn action_space(&self) -> &ActionSpace {
        &self.space
    }
    fn metric(&self) -> Metric {
        Metric::SuccessRate
    }

    /// Spec 4.3.
    fn reset(&mut self) -> &[f64] {
        let draw = self.noise.uniform(-HALF_WIDTH, HALF_WIDTH);
        let y0 = self.cfg.init_y0.unwrap_or(draw);
        let p = [0.0, y0];
        let angle = angle_between(p, [HALF_LENGTH, 0.0]);
        // The reference places the ball 1e-12 inside the kickable radius.
        let r = KICKABLE - 1e-12;
        let b = [p[0] + r * angle.cos(), p[1] + r * angle.sin()];
        let k = keeper_target(b);
        self.player = Body {
            pos: p,
            vel: [0.0; 2],
            orientation: angle,
        };
        self.ball = Body {
            pos: b,
            vel: [0.0; 2],
            orientation: 0.0,
        };
        self.keeper = Body {
            pos: k,
            vel: [0.0; 2],
            orientation: angle_between(k, b),
        };
        self.time = 0;
        self.over = false;
        self.observe();
        &self.obs
    }

    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        let env = self.env_name();
        if self.over {
            return Err(EnvError::EpisodeOver { env });
        }
        validate(env, &self.space, k, x)?;
        let b = self.behaviour(k, x);
        Ok(self.macro_step(b))
    }

    fn obs(&self) -> &[f64] {
        &self.obs
    }
    fn episode_over(&self) -> bool {
        self.over
    }
}
