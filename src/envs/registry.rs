//! Naming and building envs: `EnvId` ("platform", "goal", "hard-goal", "catch-point",
//! "hard-move-N", or a user's own env by its name), the options a run may set, and `Env`, one
//! enum over every built-in env so a run can hold, clone and checkpoint any of them.

use super::particle::Placement;
use super::{
    ActionSpace, CatchPoint, CatchPointConfig, EnvError, Goal, GoalConfig, GoalVariant, HardGoalSegments, HardMove,
    HardMoveConfig, HybridEnv, Metric, Platform, PlatformConfig, Step,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The benchmarks, by their CLI names (`platform`, `goal`, `hard-goal`, `catch-point`, `hard-move-N`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(into = "String")]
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
    /// A user's own env (any [`HybridEnv`] handed to `Run::with_envs`), by the name it gives
    /// ([`HybridEnv::name`]): lower-case letters, digits, `-` and `_`, not a built-in name.
    Custom(&'static str),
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

    /// K of a built-in env, without building it (a test checks it against each env's action
    /// space); None for a custom env, whose K only the env itself knows.
    pub fn discrete_actions(self) -> Option<usize> {
        match self {
            EnvId::Platform | EnvId::Goal => Some(3),
            EnvId::HardGoal => Some(11),
            EnvId::CatchPoint => Some(2),
            EnvId::HardMove(n) => Some(1 << n),
            EnvId::Custom(_) => None,
        }
    }

    /// Whether this is one of the paper's benchmarks (built by [`Env::new`]).
    pub fn is_builtin(self) -> bool {
        !matches!(self, EnvId::Custom(_))
    }

    /// A custom env's id: `name` checked (lower-case letters, digits, `-` and `_`, at most 64
    /// characters, not a built-in env's name) and kept for the life of the process.
    pub fn custom(name: &str) -> Result<EnvId, EnvError> {
        let plain = name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_');
        if name.is_empty() || name.len() > 64 || !plain {
            return Err(EnvError::BadOption(format!(
                "{name:?} is not an env name: use 1 to 64 lower-case letters, digits, - and _"
            )));
        }
        let builtin = name.parse::<EnvId>().is_ok() || name.replace('_', "-").starts_with("hard-move-");
        if builtin {
            return Err(EnvError::BadOption(format!(
                "{name:?} names a built-in env; give a custom env a name of its own"
            )));
        }
        Ok(EnvId::Custom(intern(name)))
    }

    /// The file stem of the env's config (`data/configs/<stem>.toml`; a custom env's is its
    /// name, looked for only in a config directory given to the run).
    pub fn config_stem(self) -> &'static str {
        match self {
            EnvId::Platform => "platform",
            EnvId::Goal => "goal",
            EnvId::HardGoal => "hard_goal",
            EnvId::CatchPoint => "catch_point",
            EnvId::HardMove(_) => "hard_move",
            EnvId::Custom(name) => name,
        }
    }

    /// Caps as the CODE sets them (environments spec 2.3), for listings.
    pub fn episode_end(self) -> &'static str {
        match self {
            EnvId::Platform => "terminal, or truncated at 200 steps (PAPER horizon 20)",
            EnvId::Goal | EnvId::HardGoal => "terminal; the 100th step call ends it (PAPER horizon 50)",
            EnvId::CatchPoint => "catch, chances exhausted, or truncated at 25 (PAPER 20)",
            EnvId::HardMove(_) => "target reached, or truncated at 30 (PAPER 25)",
            EnvId::Custom(_) => "as the env decides",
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
            EnvId::Custom(name) => f.write_str(name),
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

/// A saved config's env (config.toml, a checkpoint's header): a built-in name, or else a
/// custom env's. The CLI's `--env` parses with [`FromStr`], which takes built-in names only.
impl TryFrom<String> for EnvId {
    type Error = EnvError;
    fn try_from(s: String) -> Result<Self, EnvError> {
        match s.parse() {
            Ok(id) => Ok(id),
            Err(e) if s.replace('_', "-").starts_with("hard-move-") => Err(e),
            Err(_) => EnvId::custom(&s),
        }
    }
}

// By hand: serde's derive would ask a `'static` input of the custom name's `&'static str`.
impl<'de> Deserialize<'de> for EnvId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        EnvId::try_from(String::deserialize(d)?).map_err(serde::de::Error::custom)
    }
}

/// The process's one copy of each custom env name, so [`EnvId`] stays `Copy` (a run names
/// few envs; each name is kept once however often configs naming it are read).
fn intern(name: &str) -> &'static str {
    static NAMES: std::sync::Mutex<std::collections::BTreeSet<&'static str>> =
        std::sync::Mutex::new(std::collections::BTreeSet::new());
    let mut names = NAMES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(kept) = names.get(name) {
        return kept;
    }
    let kept: &'static str = Box::leak(name.to_owned().into_boxed_str());
    names.insert(kept);
    kept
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
            EnvId::Custom(name) => {
                return Err(EnvError::BadOption(format!(
                    "{name:?} is not a built-in env (platform, goal, hard-goal, catch-point, hard-move-N); \
                     a custom env trains through Run::with_envs, which takes the env itself"
                )));
            }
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

    /// Each parameter's meaning in raw units: its value at x = -1 and at x = +1 of the affine
    /// map every env applies to the agents' [-1, 1] (one list per discrete action).
    pub fn param_ranges(&self) -> Vec<Vec<(f64, f64)>> {
        match self {
            Env::Platform(e) => e.param_ranges(),
            Env::Goal(e) => e.param_ranges(),
            Env::CatchPoint(e) => e.param_ranges(),
            Env::HardMove(e) => e.param_ranges(),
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
