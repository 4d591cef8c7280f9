//! Naming and building envs: `EnvId` ("platform", "goal", "hard-goal", "catch-point",
//! "hard-move-N"), the options a run may set, and `Env`, one enum over every env so a run can
//! hold, clone and checkpoint any of them.

use super::particle::Placement;
use super::{
    ActionSpace, CatchPoint, CatchPointConfig, EnvError, Goal, GoalConfig, GoalVariant, HardGoalSegments, HardMove,
    HardMoveConfig, HybridEnv, Metric, Platform, PlatformConfig, Step,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The benchmarks, by their CLI names (`platform`, `goal`, `hard-goal`, `catch-point`, `hard-move-N`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum EnvId {
    /// Platform (3 actions, one parameter each).
    Platform,
    /// Goal (3 actions: kick-to, shoot-goal-left, shoot-goal-right).
    Goal,
    /// Hard Goal (the goal line in 10 segments: 11 actions).
    HardGoal,
    /// Catch Point (2 actions).
    CatchPoint,
    /// Hard Move with n actuators (K = 2^n actions, one parameter each).
    HardMove(u32),
}

impl EnvId {
    /// The paper's eight configurations, in Table 2's order.
    pub const TABLE2: [EnvId; 8] = [
        EnvId::Goal,
        EnvId::HardGoal,
        EnvId::Platform,
        EnvId::CatchPoint,
        EnvId::HardMove(4),
        EnvId::HardMove(6),
        EnvId::HardMove(8),
        EnvId::HardMove(10),
    ];

    /// K, without building the env (a test checks it against each env's action space).
    pub fn discrete_actions(self) -> usize {
        match self {
            EnvId::Platform | EnvId::Goal => 3,
            EnvId::HardGoal => 11,
            EnvId::CatchPoint => 2,
            EnvId::HardMove(n) => 1 << n,
        }
    }

    /// The file stem of the env's config (`data/configs/<stem>.toml`).
    pub fn config_stem(self) -> &'static str {
        match self {
            EnvId::Platform => "platform",
            EnvId::Goal => "goal",
            EnvId::HardGoal => "hard_goal",
            EnvId::CatchPoint => "catch_point",
            EnvId::HardMove(_) => "hard_move",
        }
    }

    /// Caps as the CODE sets them (environments spec 2.3), for listings.
    pub fn episode_end(self) -> &'static str {
        match self {
            EnvId::Platform => "terminal, or truncated at 200 steps (PAPER horizon 20)",
            EnvId::Goal | EnvId::HardGoal => "terminal; the 100th step call ends it (PAPER horizon 50)",
            EnvId::CatchPoint => "catch, chances exhausted, or truncated at 25 (PAPER 20)",
            EnvId::HardMove(_) => "target reached, or truncated at 30 (PAPER 25)",
        }
    }
}

impl fmt::Display for EnvId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EnvId::Platform => write!(f, "platform"),
            EnvId::Goal => write!(f, "goal"),
            EnvId::HardGoal => write!(f, "hard-goal"),
            EnvId::CatchPoint => write!(f, "catch-point"),
            EnvId::HardMove(n) => write!(f, "hard-move-{n}"),
        }
    }
}

impl FromStr for EnvId {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self, EnvError> {
        let norm = s.trim().to_ascii_lowercase().replace('_', "-");
        Ok(match norm.as_str() {
            "platform" => EnvId::Platform,
            "goal" => EnvId::Goal,
            "hard-goal" => EnvId::HardGoal,
            "catch-point" => EnvId::CatchPoint,
            other => {
                let n = other
                    .strip_prefix("hard-move-")
                    .and_then(|n| n.parse::<u32>().ok())
                    .ok_or_else(|| {
                        EnvError::BadOption(format!(
                            "unknown env {s:?}; expected platform, goal, hard-goal, catch-point or hard-move-N"
                        ))
                    })?;
                if !(1..=super::hard_move::MAX_ACTUATORS).contains(&n) {
                    return Err(EnvError::BadOption(format!("hard-move n = {n} must be in 1..=12")));
                }
                EnvId::HardMove(n)
            }
        })
    }
}

impl TryFrom<String> for EnvId {
    type Error = EnvError;
    fn try_from(s: String) -> Result<Self, EnvError> {
        s.parse()
    }
}

impl From<EnvId> for String {
    fn from(id: EnvId) -> String {
        id.to_string()
    }
}

/// Random parts of the initial state, fixed at every reset (environments spec 8.1; `hyar env replay --init`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvInit {
    /// Goal / Hard Goal: the player's initial y.
    pub y0: Option<f64>,
    /// Catch Point / Hard Move: agent position.
    pub agent: Option<[f64; 2]>,
    /// Catch Point / Hard Move: target position.
    pub target: Option<[f64; 2]>,
}

/// Everything a run may change about an env. Defaults are the CODE's (environments spec 2.3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvOptions {
    /// Spec section 8: normal draws return their mean, uniforms their midpoint.
    pub noise_free: bool,
    /// Step cap; 0 keeps the CODE value (Platform 200, Catch Point 25, Hard Move 30).
    pub max_steps: u32,
    /// Hard Goal: the paper's ten equal segments instead of the CODE's five duplicated ones.
    pub paper_ten_segments: bool,
    /// Catch Point: failed catches allowed (CODE 11; PAPER 10).
    pub catch_chances: u32,
    /// A fixed initial state (`hyar env replay --init`); None: random resets.
    pub init: Option<EnvInit>,
}

impl Default for EnvOptions {
    fn default() -> Self {
        EnvOptions {
            noise_free: false,
            max_steps: 0,
            paper_ten_segments: false,
            catch_chances: 11,
            init: None,
        }
    }
}

/// Any of the benchmark envs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Env {
    /// Platform.
    Platform(Platform),
    /// Goal and Hard Goal.
    Goal(Goal),
    /// Catch Point.
    CatchPoint(CatchPoint),
    /// Hard Move n.
    HardMove(HardMove),
}

/// A particle env's initial state: agent and target positions.
fn placed((agent, target): Placement) -> EnvInit {
    EnvInit {
        agent: Some(agent),
        target: Some(target),
        y0: None,
    }
}
/// Platform under `opts`: its reset is deterministic, so it takes no initial state.
fn platform(opts: &EnvOptions, init: &EnvInit, seed: u64) -> Result<Platform, EnvError> {
    if *init != EnvInit::default() {
        return Err(EnvError::BadInit {
            env: "platform",
            reason: "platform's reset is deterministic; it takes no initial state".into(),
        });
    }
    let max_steps = if opts.max_steps == 0 { 200 } else { opts.max_steps };
    Platform::new(
        PlatformConfig {
            max_steps,
            noise_free: opts.noise_free,
        },
        seed,
    )
}

/// Goal or Hard Goal under `opts`: y0 is their only random initial value, and the episode end
/// is built into the env.
fn goal(id: EnvId, opts: &EnvOptions, init: &EnvInit, seed: u64) -> Result<Goal, EnvError> {
    if init.agent.is_some() || init.target.is_some() {
        return Err(EnvError::BadInit {
            env: "goal",
            reason: "goal's only random initial value is y0".into(),
        });
    }
    if opts.max_steps != 0 {
        return Err(EnvError::BadOption(
            "goal's episode end is built into the env (the 100th step call); max_steps does not apply".into(),
        ));
    }
    let variant = match (id, opts.paper_ten_segments) {
        (EnvId::Goal, _) => GoalVariant::Goal,
        (_, false) => GoalVariant::HardGoal(HardGoalSegments::Code),
        (_, true) => GoalVariant::HardGoal(HardGoalSegments::PaperTen),
    };
    Goal::new(
        GoalConfig {
            variant,
            noise_free: opts.noise_free,
            init_y0: init.y0,
        },
        seed,
    )
}

fn agent_target(id: EnvId, init: &EnvInit) -> Result<Option<Placement>, EnvError> {
    if init.y0.is_some() {
        return Err(EnvError::BadInit {
            env: "particle",
            reason: format!("{id} has no y0; set agent and target"),
        });
    }
    match (init.agent, init.target) {
        (Some(a), Some(t)) => Ok(Some((a, t))),
        (None, None) => Ok(None),
        _ => Err(EnvError::BadInit {
            env: "particle",
            reason: format!("{id} needs both agent and target"),
        }),
    }
}

impl Env {
    /// The env `id` with `opts`, its noise stream seeded by `seed`.
    pub fn new(id: EnvId, opts: &EnvOptions, seed: u64) -> Result<Env, EnvError> {
        let cap = |default: u32| if opts.max_steps == 0 { default } else { opts.max_steps };
        let init = opts.init.clone().unwrap_or_default();
        if opts.paper_ten_segments && id != EnvId::HardGoal {
            return Err(EnvError::BadOption(format!(
                "paper_ten_segments applies to hard-goal, not {id}"
            )));
        }
        Ok(match id {
            EnvId::Platform => Env::Platform(platform(opts, &init, seed)?),
            EnvId::Goal | EnvId::HardGoal => Env::Goal(goal(id, opts, &init, seed)?),
            EnvId::CatchPoint => {
                if opts.catch_chances == 0 {
                    return Err(EnvError::BadOption("catch_chances must be at least 1".into()));
                }
                Env::CatchPoint(CatchPoint::new(
                    CatchPointConfig {
                        max_steps: cap(25),
                        catch_chances: opts.catch_chances,
                        noise_free: opts.noise_free,
                        init: agent_target(id, &init)?,
                    },
                    seed,
                )?)
            }
            EnvId::HardMove(n) => Env::HardMove(HardMove::new(
                HardMoveConfig {
                    n,
                    max_steps: cap(30),
                    noise_free: opts.noise_free,
                    init: agent_target(id, &init)?,
                },
                seed,
            )?),
        })
    }

    /// The random parts of the state just after a reset, as `--init` takes them, so an episode
    /// can be replayed from the same start (`hyar eval --trace`, then `hyar env replay --init`).
    /// Platform's reset is deterministic: the empty init.
    pub fn initial_state(&self) -> EnvInit {
        match self {
            Env::Platform(_) => EnvInit::default(),
            Env::Goal(g) => EnvInit {
                y0: Some(g.positions()[0][1]),
                ..EnvInit::default()
            },
            Env::CatchPoint(c) => placed(c.positions()),
            Env::HardMove(h) => placed(h.positions()),
        }
    }

    fn inner(&self) -> &dyn HybridEnv {
        match self {
            Env::Platform(e) => e,
            Env::Goal(e) => e,
            Env::CatchPoint(e) => e,
            Env::HardMove(e) => e,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn HybridEnv {
        match self {
            Env::Platform(e) => e,
            Env::Goal(e) => e,
            Env::CatchPoint(e) => e,
            Env::HardMove(e) => e,
        }
    }
}

impl HybridEnv for Env {
    fn name(&self) -> &'static str {
        self.inner().name()
    }
    fn obs_dim(&self) -> usize {
        self.inner().obs_dim()
    }
    fn action_space(&self) -> &ActionSpace {
        self.inner().action_space()
    }
    fn metric(&self) -> Metric {
        self.inner().metric()
    }
    fn truncation_is_terminal(&self) -> bool {
        self.inner().truncation_is_terminal()
    }
    fn reset(&mut self) -> &[f64] {
        self.inner_mut().reset()
    }
    fn step(&mut self, k: usize, x: &[f64]) -> Result<Step, EnvError> {
        self.inner_mut().step(k, x)
    }
    fn obs(&self) -> &[f64] {
        self.inner().obs()
    }
    fn episode_over(&self) -> bool {
        self.inner().episode_over()
    }
}
