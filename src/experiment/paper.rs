//! The paper's Table 2 (mean +- std over 5 runs at the end of training), for comparison.

use super::config::Algo;
use crate::envs::EnvId;

/// (mean, std) per column of the paper's Table 2, in the order of the first nine of
/// [`Algo::TABLE2`] (MP-DQN, the tenth, is not in the paper).
const ROWS: [(EnvId, [(f64, f64); 9]); 8] = [
    (
        EnvId::Goal,
        [
            (0.0, 0.0),
            (0.05, 0.10),
            (0.70, 0.07),
            (0.0, 0.0),
            (0.53, 0.02),
            (0.0, 0.0),
            (0.71, 0.10),
            (0.0, 0.0),
            (0.78, 0.03),
        ],
    ),
    (
        EnvId::HardGoal,
        [
            (0.0, 0.0),
            (0.0, 0.0),
            (0.0, 0.0),
            (0.0, 0.0),
            (0.30, 0.08),
            (0.44, 0.05),
            (0.06, 0.07),
            (0.01, 0.01),
            (0.60, 0.07),
        ],
    ),
    (
        EnvId::Platform,
        [
            (0.80, 0.02),
            (0.36, 0.06),
            (0.93, 0.05),
            (0.46, 0.25),
            (0.87, 0.06),
            (0.94, 0.10),
            (0.93, 0.03),
            (0.62, 0.23),
            (0.98, 0.01),
        ],
    ),
    (
        EnvId::CatchPoint,
        [
            (0.69, 0.09),
            (0.82, 0.06),
            (0.77, 0.07),
            (0.31, 0.06),
            (0.89, 0.01),
            (0.82, 0.10),
            (0.89, 0.07),
            (0.27, 0.05),
            (0.90, 0.03),
        ],
    ),
    (
        EnvId::HardMove(4),
        [
            (0.09, 0.02),
            (0.03, 0.01),
            (0.69, 0.07),
            (0.39, 0.14),
            (0.91, 0.03),
            (0.66, 0.13),
            (0.85, 0.10),
            (0.52, 0.17),
            (0.93, 0.02),
        ],
    ),
    (
        EnvId::HardMove(6),
        [
            (0.05, 0.01),
            (0.04, 0.01),
            (0.41, 0.05),
            (0.32, 0.17),
            (0.91, 0.04),
            (0.04, 0.02),
            (0.74, 0.08),
            (0.29, 0.13),
            (0.92, 0.04),
        ],
    ),
    (
        EnvId::HardMove(8),
        [
            (0.04, 0.01),
            (0.06, 0.03),
            (0.04, 0.01),
            (0.05, 0.02),
            (0.85, 0.06),
            (0.06, 0.02),
            (0.05, 0.01),
            (0.05, 0.02),
            (0.89, 0.03),
        ],
    ),
    (
        EnvId::HardMove(10),
        [
            (0.05, 0.01),
            (0.04, 0.01),
            (0.06, 0.02),
            (0.04, 0.01),
            (0.82, 0.06),
            (0.07, 0.02),
            (0.05, 0.02),
            (0.05, 0.02),
            (0.75, 0.05),
        ],
    ),
];

/// MP-DQN is not in the HyAR paper; its own paper (Bester et al. 2019) reports Platform
/// 0.987 and Goal 0.789 (no std given here).
pub fn mpdqn(env: EnvId) -> Option<f64> {
    match env {
        EnvId::Platform => Some(0.987),
        EnvId::Goal => Some(0.789),
        _ => None,
    }
}

/// The reference value to print under ours, with its source: Table 2's mean +- std, or
/// MP-DQN's paper.
pub fn reference(env: EnvId, algo: Algo) -> Option<String> {
    if algo == Algo::Mpdqn {
        return mpdqn(env).map(|m| format!("MP-DQN paper {m:.3}"));
    }
    table2(env, algo).map(|(m, s)| format!("paper {m:.2} +- {s:.2}"))
}

/// The paper's (mean, std) for an env and algorithm, if Table 2 has it.
pub fn table2(env: EnvId, algo: Algo) -> Option<(f64, f64)> {
    let col = Algo::TABLE2.iter().position(|&c| c == algo)?;
    ROWS.iter()
        .find(|(e, _)| *e == env)
        .and_then(|(_, v)| v.get(col).copied())
}
