//! The replay protocol of `hyar env replay`: one JSON action per line, played on an env, so a
//! trace from another implementation (or from our own evaluation) can be checked step by step.

use super::{Env, HybridEnv, Step};
use serde::Deserialize;

/// One replay line's fields.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplayAction {
    k: usize,
    #[serde(default)]
    x: Option<Vec<f64>>,
    #[serde(default)]
    raw: Option<Vec<f64>>,
}

/// One line of the replay protocol played on `env`: a JSON object `{"k": K, "x": [..]}` (the
/// agent's parameters in [-1, 1]), `{"k": K, "raw": [v]}` (one raw parameter: Platform's,
/// Goal's shot height or kick-to target), or `{"k": K}` for an action without parameters.
/// A line that is not such an object, or whose action the env refuses, is an error saying
/// why, and the env is left as it was.
pub fn replay_line(env: &mut Env, line: &str) -> Result<Step, String> {
    // An object only: serde would also take the fields as an array, `[1, [0.1]]`.
    let value: serde_json::Value = serde_json::from_str(line).map_err(|e| format!("bad action line: {e}"))?;
    if !value.is_object() {
        return Err(format!(
            "bad action line: {line:?} is not a JSON object like {{\"k\": 0, \"x\": [0.5]}}"
        ));
    }
    let a: ReplayAction = serde_json::from_value(value).map_err(|e| format!("bad action line: {e}"))?;
    let k_count = env.action_space().num_actions();
    if a.k >= k_count {
        return Err(format!(
            "k = {} is out of range: {} has {k_count} discrete actions (0..={})",
            a.k,
            env.name(),
            k_count - 1
        ));
    }
    let step = match (&a.x, &a.raw, &mut *env) {
        (Some(x), None, env) => env.step(a.k, x),
        (None, Some(raw), _) if raw.len() != 1 => {
            return Err(format!("\"raw\" takes exactly one value, got {}", raw.len()));
        }
        (None, Some(raw), Env::Platform(p)) => p.step_raw(a.k, raw[0]),
        (None, Some(raw), Env::Goal(g)) if a.k > 0 => g.shoot_raw(raw[0]),
        (None, Some(raw), Env::Goal(g)) => g.kick_to_raw(raw[0]),
        (None, Some(_), _) => {
            return Err("\"raw\" applies to Platform and Goal / Hard Goal only; give \"x\" in [-1, 1]".into());
        }
        (None, None, env) if env.action_space().param_sizes.get(a.k) == Some(&0) => env.step(a.k, &[]),
        _ => return Err("give exactly one of \"x\" (in [-1, 1]) or \"raw\"".into()),
    };
    step.map_err(|e| e.to_string())
}
