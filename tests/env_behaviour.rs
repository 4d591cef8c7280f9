//! Env behaviour beyond the fixed reference numbers: the uniform-random-policy statistics of
//! environments spec 8, seeded determinism, scripted policies that reach success, and typed errors
//! for bad actions that leave the env untouched.

use hyar::envs::{Env, EnvError, EnvId, EnvOptions, HybridEnv};
use hyar::rng::Rng;

/// The CODE's warm-up policy: uniform k, uniform parameters in [-1, 1].
fn random_action(env: &Env, rng: &mut Rng, x: &mut Vec<f64>) -> usize {
    let space = env.action_space();
    let k = rng.below(space.num_actions());
    x.clear();
    x.extend((0..space.param_sizes[k]).map(|_| rng.uniform() * 2.0 - 1.0));
    k
}

struct Stats {
    ret_mean: f64,
    ret_se: f64,
    success: f64,
    success_se: f64,
    len: f64,
}

fn random_policy(id: EnvId, episodes: usize, seed: u64) -> Stats {
    let mut env = Env::new(id, &EnvOptions::default(), seed).unwrap();
    let mut rng = Rng::new(seed ^ 0x5eed);
    let mut x = Vec::new();
    let (mut sum, mut sum2, mut wins, mut steps) = (0.0, 0.0, 0usize, 0usize);
    for _ in 0..episodes {
        env.reset();
        let mut ret = 0.0;
        loop {
            let k = random_action(&env, &mut rng, &mut x);
            let s = env.step(k, &x).unwrap();
            ret += s.reward;
            steps += 1;
            if s.done() {
                wins += usize::from(s.success);
                break;
            }
        }
        sum += ret;
        sum2 += ret * ret;
    }
    let n = episodes as f64;
    let mean = sum / n;
    let var = (sum2 / n - mean * mean).max(0.0);
    let p = wins as f64 / n;
    Stats {
        ret_mean: mean,
        ret_se: (var / n).sqrt(),
        success: p,
        success_se: (p * (1.0 - p) / n).sqrt().max(1.0 / n),
        len: steps as f64 / n,
    }
}

/// |ours - reference| within 4 standard errors of our estimate plus the reference's own
/// rounding and sampling slack (`slack`, stated per figure).
fn within(what: &str, ours: f64, se: f64, reference: f64, slack: f64) {
    let tol = 4.0 * se + slack;
    eprintln!("{what}: ours {ours:.4} (se {se:.4}), reference {reference}, tolerance {tol:.4}");
    assert!(
        (ours - reference).abs() <= tol,
        "{what}: ours {ours:.4} vs reference {reference} (tolerance {tol:.4})"
    );
}

#[test]
fn random_policy_matches_spec_figures() {
    let s = random_policy(EnvId::Platform, 4000, 1);
    within("platform return", s.ret_mean, s.ret_se, 0.155, 0.005);
    within("platform length", s.len, 0.0, 2.2, 0.1);

    let s = random_policy(EnvId::Goal, 4000, 2);
    assert!(s.success < 0.003, "goal random success {}", s.success);
    within("goal return", s.ret_mean, s.ret_se, -8.2, 0.1);
    within("goal length", s.len, 0.0, 1.03, 0.02);

    let s = random_policy(EnvId::CatchPoint, 4000, 3);
    within("catch success", s.success, s.success_se, 0.046, 0.005);
    within("catch return", s.ret_mean, s.ret_se, -28.2, 0.5);

    for (n, p) in [(4, 0.052), (6, 0.042), (8, 0.049), (10, 0.032)] {
        let s = random_policy(EnvId::HardMove(n), 4000, 4 + n as u64);
        within(&format!("hard-move-{n} success"), s.success, s.success_se, p, 0.005);
        within(&format!("hard-move-{n} return"), s.ret_mean, s.ret_se, -39.0, 1.5);
    }
}

fn trajectory(id: EnvId, seed: u64, steps: usize) -> Vec<f64> {
    let mut env = Env::new(id, &EnvOptions::default(), seed).unwrap();
    let mut rng = Rng::new(99);
    let mut x = Vec::new();
    let mut out = env.reset().to_vec();
    for _ in 0..steps {
        let k = random_action(&env, &mut rng, &mut x);
        let s = env.step(k, &x).unwrap();
        out.extend_from_slice(env.obs());
        out.push(s.reward);
        if s.done() {
            out.extend_from_slice(env.reset());
        }
    }
    out
}

#[test]
fn seeded_determinism() {
    for id in EnvId::TABLE2 {
        let a = trajectory(id, 7, 200);
        assert_eq!(a, trajectory(id, 7, 200), "{id}: same seed, same trajectory");
        assert_ne!(a, trajectory(id, 8, 200), "{id}: other seed differs");
    }
}

/// Candidate actions on a grid of parameter values.
fn candidates(env: &Env, grid: &[f64]) -> Vec<(usize, Vec<f64>)> {
    let space = env.action_space();
    let mut out = Vec::new();
    for k in 0..space.num_actions() {
        match space.param_sizes[k] {
            0 => out.push((k, vec![])),
            1 => out.extend(grid.iter().map(|&p| (k, vec![p]))),
            _ => out.extend(grid.iter().map(|&p| (k, vec![p, 0.0]))),
        }
    }
    out
}

fn grid(n: usize) -> Vec<f64> {
    (0..n).map(|i| -1.0 + 2.0 * i as f64 / (n - 1) as f64).collect()
}

/// Best achievable value within `depth` steps by exhaustive search over `cands` (the env is
/// cloned, so the search sees the env's future noise: it demonstrates reachability).
fn search(env: &Env, cands: &[(usize, Vec<f64>)], depth: usize) -> (f64, usize) {
    let mut best = (f64::NEG_INFINITY, 0);
    for (i, (k, x)) in cands.iter().enumerate() {
        let mut e = env.clone();
        let s = e.step(*k, x).unwrap();
        let failed = s.terminated && !s.success;
        let mut v = if failed { s.reward - 10.0 } else { s.reward };
        if !s.done() && depth > 1 {
            v += search(&e, cands, depth - 1).0;
        }
        if v > best.0 {
            best = (v, i);
        }
    }
    best
}

#[test]
fn scripted_platform_reaches_the_end() {
    let mut env = Env::new(EnvId::Platform, &EnvOptions::default(), 3).unwrap();
    // Depth 3 is needed: crossing a gap takes a run-up (a jump adds at most 30 to vx).
    let cands = candidates(&env, &grid(11));
    for episode in 0..3 {
        env.reset();
        let mut ret = 0.0;
        let mut last = None;
        while !env.episode_over() {
            let (_, i) = search(&env, &cands, 3);
            let s = env.step(cands[i].0, &cands[i].1).unwrap();
            ret += s.reward;
            last = Some(s);
        }
        assert!(ret >= 0.99, "episode {episode}: return {ret}");
        assert!(last.unwrap().success);
    }
}

#[test]
fn scripted_goal_scores() {
    let mut env = Env::new(EnvId::Goal, &EnvOptions::default(), 5).unwrap();
    let cands = candidates(&env, &grid(15));
    let mut goals = 0;
    let episodes = 10;
    for _ in 0..episodes {
        env.reset();
        let mut ret = 0.0;
        while !env.episode_over() {
            let (_, i) = search(&env, &cands, 2);
            ret += env.step(cands[i].0, &cands[i].1).unwrap().reward;
        }
        goals += usize::from(ret == 50.0);
    }
    assert!(goals * 2 >= episodes, "scripted goal scored {goals} of {episodes}");
}

/// Steer towards the point where the agent would come to rest (drift 0.3 v after the push),
/// catching (Catch Point) when a catch would succeed.
fn particle_controller(env: &Env, cands: &[(usize, Vec<f64>)]) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (i, (k, x)) in cands.iter().enumerate() {
        let mut e = env.clone();
        let s = e.step(*k, x).unwrap();
        if s.success {
            return i;
        }
        let o = e.obs();
        let score = (o[2] - 0.3 * o[0]).hypot(o[3] - 0.3 * o[1]);
        let is_catch = env.action_space().param_sizes[*k] == 0;
        if !is_catch && score < best.0 {
            best = (score, i);
        }
    }
    best.1
}

fn particle_success(id: EnvId, episodes: usize, grid_n: usize) -> f64 {
    let mut env = Env::new(id, &EnvOptions::default(), 11).unwrap();
    let cands = candidates(&env, &grid(grid_n));
    let mut wins = 0;
    for _ in 0..episodes {
        env.reset();
        loop {
            let i = particle_controller(&env, &cands);
            let s = env.step(cands[i].0, &cands[i].1).unwrap();
            if s.done() {
                wins += usize::from(s.success);
                break;
            }
        }
    }
    wins as f64 / episodes as f64
}

#[test]
fn scripted_catch_point_and_hard_move_succeed() {
    let catch = particle_success(EnvId::CatchPoint, 100, 73);
    assert!(catch >= 0.8, "catch point scripted success {catch}");
    let m4 = particle_success(EnvId::HardMove(4), 100, 9);
    assert!(m4 >= 0.9, "hard-move-4 scripted success {m4}");
    let m10 = particle_success(EnvId::HardMove(10), 30, 5);
    assert!(m10 >= 0.9, "hard-move-10 scripted success {m10}");
    eprintln!("scripted success: catch {catch}, hard-move-4 {m4}, hard-move-10 {m10}");
}

#[test]
fn bad_actions_are_typed_errors_and_change_nothing() {
    for id in EnvId::TABLE2 {
        let mut env = Env::new(id, &EnvOptions::default(), 1).unwrap();
        let space = env.action_space().clone();
        let k_max = space.num_actions();
        let before = env.clone();
        let p0 = space.param_sizes[0];
        let ok_params = vec![0.0; p0];
        let with = |x: Vec<f64>| {
            let mut v = ok_params.clone();
            v[0] = x[0];
            v
        };
        let mut cases: Vec<(usize, Vec<f64>)> = vec![(k_max, ok_params.clone()), (0, vec![0.0; p0 + 1])];
        if p0 > 0 {
            cases.push((0, with(vec![f64::NAN])));
            cases.push((0, with(vec![f64::INFINITY])));
            cases.push((0, with(vec![f64::NEG_INFINITY])));
            cases.push((0, with(vec![1.5])));
            cases.push((0, vec![]));
        }
        for (k, x) in &cases {
            let err = env.step(*k, x).unwrap_err();
            match err {
                EnvError::ActionOutOfRange { .. } | EnvError::ParamCount { .. } | EnvError::BadParam { .. } => {}
                other => panic!("{id}: unexpected error {other:?} for k={k} x={x:?}"),
            }
            assert!(!err.to_string().is_empty());
            assert_eq!(env, before, "{id}: state changed by a rejected action k={k} x={x:?}");
        }
        // Finish an episode, then stepping again is an error that changes nothing.
        let mut rng = Rng::new(5);
        let mut x = Vec::new();
        loop {
            let k = random_action(&env, &mut rng, &mut x);
            if env.step(k, &x).unwrap().done() {
                break;
            }
        }
        let finished = env.clone();
        let k = random_action(&env, &mut rng, &mut x);
        assert!(matches!(env.step(k, &x), Err(EnvError::EpisodeOver { .. })), "{id}");
        assert_eq!(env, finished);
        env.reset();
        assert!(env.step(k, &x).is_ok(), "{id}: reset makes the env steppable again");
    }
}

/// `Env::param_ranges` gives every parameter's raw range, and stepping with x equals stepping
/// with the raw value it names (`step_raw`, `shoot_raw`, `kick_to_raw`), so the Python
/// `RawUnits` wrapper built on it means what the env does.
#[test]
fn param_ranges_name_the_raw_values_the_envs_use() {
    for id in EnvId::TABLE2 {
        let env = Env::new(id, &EnvOptions::default(), 0).unwrap();
        let ranges = env.param_ranges();
        let sizes: Vec<usize> = ranges.iter().map(Vec::len).collect();
        assert_eq!(sizes, env.action_space().param_sizes, "{id}");
    }
    let raw_of = |(a, b): (f64, f64), x: f64| a + (x + 1.0) * (b - a) / 2.0;
    let mut rng = Rng::new(4);
    for id in [EnvId::Platform, EnvId::Goal, EnvId::HardGoal] {
        let opts = [
            EnvOptions::default(),
            EnvOptions {
                paper_ten_segments: true,
                ..EnvOptions::default()
            },
        ];
        for opts in opts.iter().filter(|o| id == EnvId::HardGoal || !o.paper_ten_segments) {
            // Whole episodes: a kick-to's target only matters once the player has the ball.
            for episode in 0..20 {
                let (mut a, mut b) = (
                    Env::new(id, opts, episode).unwrap(),
                    Env::new(id, opts, episode).unwrap(),
                );
                while !a.episode_over() {
                    let k = rng.below(a.action_space().num_actions());
                    let x: Vec<f64> = (0..a.action_space().param_sizes[k])
                        .map(|_| rng.uniform() * 2.0 - 1.0)
                        .collect();
                    let raw = raw_of(a.param_ranges()[k][0], x[0]);
                    let sa = a.step(k, &x).unwrap();
                    let sb = match &mut b {
                        Env::Platform(p) => p.step_raw(k, raw),
                        Env::Goal(g) if k == 0 => g.kick_to_raw(raw),
                        Env::Goal(g) => g.shoot_raw(raw),
                        _ => unreachable!(),
                    }
                    .unwrap();
                    let near = |u: f64, v: f64| (u - v).abs() <= 1e-9 * (1.0 + u.abs());
                    let close = a.obs().iter().zip(b.obs()).all(|(&u, &v)| near(u, v));
                    assert!(
                        close && near(sa.reward, sb.reward) && sa.done() == sb.done(),
                        "{id} k={k} x={x:?}"
                    );
                }
            }
        }
    }
    // Hard Goal's segments run the CODE's way: p = +1 at c0, the segment's left end.
    let hg = Env::new(EnvId::HardGoal, &EnvOptions::default(), 0).unwrap();
    let (lo, hi) = hg.param_ranges()[1][0];
    assert!(hi < lo, "segment 1 reversed: {lo} -> {hi}");
}
