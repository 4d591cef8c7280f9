//! Properties over arbitrary inputs: every env's `step` and the replay parser never panic,
//! refuse exactly the invalid actions, leave the env untouched when they refuse, and play an
//! accepted action exactly as the validated path does.

use hyar::envs::{Env, EnvId, EnvOptions, HybridEnv, replay_line};
use proptest::collection::vec;
use proptest::prelude::*;

/// Every env of Table 2 (Hard Move 4 to 10 among them).
const ENVS: [EnvId; 8] = EnvId::TABLE2;

/// Parameters: mostly in [-1, 1], sometimes anything (huge, NaN, infinite, just outside).
fn param() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -1.0f64..=1.0,
        1 => any::<f64>(),
        1 => prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1.0 + f64::EPSILON),
            Just(-1.0 - f64::EPSILON),
            Just(-1.0),
            Just(1.0),
        ],
    ]
}

/// A discrete action: mostly in range for some env, sometimes anything.
fn discrete() -> impl Strategy<Value = usize> {
    prop_oneof![8 => 0usize..12, 1 => 1000usize..2000, 1 => any::<usize>()]
}

/// Actions whose parameter count is usually right for Platform / Goal / particle envs.
fn action() -> impl Strategy<Value = (usize, Vec<f64>)> {
    (
        discrete(),
        prop_oneof![3 => vec(param(), 1..=1), 1 => vec(param(), 0..5)],
    )
}

/// What the env must accept: a live episode, k < K, P_k parameters, each finite in [-1, 1].
fn valid(env: &Env, k: usize, x: &[f64]) -> bool {
    let sizes = &env.action_space().param_sizes;
    !env.episode_over()
        && k < sizes.len()
        && x.len() == sizes[k]
        && x.iter().all(|v| v.is_finite() && (-1.0..=1.0).contains(v))
}

fn new_env(i: usize, seed: u64) -> Env {
    let mut env = Env::new(ENVS[i], &EnvOptions::default(), seed).unwrap();
    env.reset();
    env
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn step_accepts_exactly_the_valid_actions_and_a_refusal_changes_nothing(
        which in 0..ENVS.len(),
        seed in any::<u64>(),
        actions in vec(action(), 1..60),
    ) {
        let mut env = new_env(which, seed);
        for (k, x) in actions {
            let before = env.clone();
            let ok = valid(&env, k, &x);
            match env.step(k, &x) {
                Err(e) => {
                    prop_assert!(!ok, "{}: refused a valid action k={k} x={x:?}: {e}", env.name());
                    prop_assert!(env == before, "{}: a refused action changed the env", env.name());
                }
                Ok(step) => {
                    prop_assert!(ok, "{}: accepted k={k} x={x:?}", env.name());
                    prop_assert!(step.reward.is_finite() && env.obs().iter().all(|v| v.is_finite()));
                    // The same action from the same state: the same step and the same state.
                    let mut again = before.clone();
                    prop_assert_eq!(again.step(k, &x).unwrap(), step);
                    prop_assert!(again == env);
                    if step.done() {
                        env.reset();
                    }
                }
            }
        }
    }

    #[test]
    fn replay_lines_never_panic_and_play_as_the_env_does(
        which in 0..ENVS.len(),
        seed in any::<u64>(),
        lines in vec(prop_oneof![
            // Well-formed actions with arbitrary numbers (NaN prints as invalid JSON: an error).
            action().prop_map(|(k, x)| {
                let xs: Vec<String> = x.iter().map(|v| format!("{v:?}")).collect();
                format!("{{\"k\": {k}, \"x\": [{}]}}", xs.join(","))
            }),
            (discrete(), vec(-1e3f64..1e3, 0..3)).prop_map(|(k, r)| {
                let rs: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
                format!("{{\"k\": {k}, \"raw\": [{}]}}", rs.join(","))
            }),
            discrete().prop_map(|k| format!("{{\"k\": {k}}}")),
            // Near misses and garbage.
            Just("[1, [0.1]]".to_string()),
            Just("{\"k\": -1, \"x\": [0.0]}".to_string()),
            Just("{\"k\": 0, \"x\": [0.0], \"raw\": [1.0]}".to_string()),
            Just("{\"k\": 0, \"y\": [0.0]}".to_string()),
            ".{0,40}",
        ], 1..40),
    ) {
        let mut env = new_env(which, seed);
        for line in lines {
            let before = env.clone();
            match replay_line(&mut env, &line) {
                Err(_) => prop_assert!(env == before, "{}: refused {line:?} but changed the env", env.name()),
                Ok(step) => {
                    prop_assert!(step.reward.is_finite() && env.obs().iter().all(|v| v.is_finite()));
                    // An `x` line is exactly the env's own step on the parsed action.
                    let parsed: serde_json::Value = serde_json::from_str(&line).unwrap();
                    if let Some(x) = parsed.get("x") {
                        let k = parsed["k"].as_u64().unwrap() as usize;
                        let x: Vec<f64> = x.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
                        let mut again = before.clone();
                        prop_assert_eq!(again.step(k, &x).unwrap(), step);
                        prop_assert!(again == env);
                    }
                    if step.done() {
                        env.reset();
                    }
                }
            }
        }
    }
}
