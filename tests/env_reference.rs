//! Spec section 8: the reference numbers obtained by executing the CODE environments,
//! reproduced to 1e-4 (observations, rewards, sub-step counts), in noise-free mode.

use hyar::envs::{
    CatchPoint, CatchPointConfig, Env, EnvId, EnvInit, EnvOptions, Goal, GoalConfig, HardMove, HardMoveConfig,
    HybridEnv, Platform, PlatformConfig, hard_move,
};

use std::f64::consts::{FRAC_1_SQRT_2, SQRT_2};

const TOL: f64 = 1e-4;

fn close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= TOL,
            "{what}[{i}]: got {g}, want {w}\n got  {got:?}\n want {want:?}"
        );
    }
}

fn close1(got: f64, want: f64, what: &str) {
    assert!((got - want).abs() <= TOL, "{what}: got {got}, want {want}");
}

fn platform() -> Platform {
    Platform::new(
        PlatformConfig {
            noise_free: true,
            ..Default::default()
        },
        0,
    )
    .unwrap()
}

#[test]
fn platform_reset_and_runs() {
    let mut env = platform();
    close(
        env.reset(),
        &[-0.962085, -1.0, -0.555556, -1.0, 0.818182, 1.0, 0.914894, -1.0, -1.0],
        "reset obs",
    );
    let s = env.step_raw(0, 30.0).unwrap();
    assert_eq!(s.substeps, 20);
    assert!(!s.terminated);
    close1(s.reward, 0.0652029, "run reward");
    let [x, _, vx, _] = env.player();
    close1(x, 67.485, "x");
    close1(vx, 69.3, "vx");
    close1(env.enemy_x()[0], 201.5, "enemy1 x");
    close(
        env.obs(),
        &[-0.834152, 0.386, -0.610628, -1.0, 0.818182, 1.0, 0.914894, -1.0, -1.0],
        "obs after run",
    );
    let s = env.step_raw(0, 30.0).unwrap();
    close1(s.reward, 0.0676329, "second run reward");
    close1(env.player()[0], 137.485, "x after second run");
    let s = env.step_raw(0, 30.0).unwrap();
    assert!(s.terminated, "third run hits enemy1");
    assert_eq!(s.substeps, 3);
    close1(s.reward, 0.0101449, "third run reward");
}

#[test]
fn platform_hop_and_leap() {
    let mut env = platform();
    let s = env.step_raw(1, 300.0).unwrap();
    assert_eq!(s.substeps, 144);
    assert!(!s.terminated);
    close1(s.reward, 0.1108382, "hop reward");
    close1(env.player()[0], 114.7175, "hop lands at");
    close1(env.player()[2], 0.0, "vx after landing");
    close(
        env.obs(),
        &[-0.744611, -1.0, -0.970048, -1.0, 0.818182, 1.0, 0.914894, -1.0, -1.0],
        "obs after hop",
    );
    let mut env = platform();
    let s = env.step_raw(2, 200.0).unwrap();
    assert_eq!(s.substeps, 84);
    assert!(s.terminated, "leap lands on enemy1");
    close1(s.reward, 0.0826248, "leap reward");
}

fn goal(y0: f64) -> Goal {
    Goal::new(
        GoalConfig {
            noise_free: true,
            init_y0: Some(y0),
            ..Default::default()
        },
        0,
    )
    .unwrap()
}

#[test]
fn goal_reset_observation() {
    let env = goal(0.0);
    let pi = std::f64::consts::PI;
    close(
        &env.raw_state(),
        &[
            0.0, 0.0, 0.0, 0.0, 0.0, 14.5, 0.0, 0.0, 0.0, pi, 1.6, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0,
        ],
        "raw state",
    );
    close(
        env.obs(),
        &[
            -1.0, 0.0, 0.0, 0.0, 0.0, 0.45, 0.0, 0.0, 0.0, 1.0, -0.84, 0.0, 0.0, 0.0, -1.0, 0.0, -0.33333,
        ],
        "scaled obs",
    );
    let env = goal(5.0);
    let s = env.raw_state();
    close1(s[4], -0.24498, "player orientation");
    close(&s[5..7], &[14.5, 1.375], "keeper");
    close(&s[10..12], &[1.55223, 4.61194], "ball");
    close1(s[16], 0.0, "g");
}

#[test]
fn goal_shots() {
    let mut env = goal(0.0);
    let s = env.shoot_raw(0.0).unwrap();
    assert!(s.terminated);
    assert_eq!(s.substeps, 15);
    close1(s.reward, -6.0640, "caught reward");
    close(&env.positions()[2], &[13.936, 0.0], "ball when caught");

    // The knife-edge case of environments spec 8.1, with the raw parameter h = 5 exactly.
    let mut env = goal(5.0);
    let s = env.shoot_raw(5.0).unwrap();
    assert!(s.terminated && s.success);
    assert_eq!(s.substeps, 38);
    assert_eq!(s.reward, 50.0);
    let mut env = goal(5.0);
    let s = env.shoot_raw(5.0 + 1e-9).unwrap();
    assert_eq!(s.substeps, 13);
    close1(s.reward, -7.17402, "h off the knife edge");

    for h in [6.5, -6.5] {
        let mut env = goal(0.0);
        let s = env.shoot_raw(h).unwrap();
        assert!(s.terminated && !s.success);
        assert_eq!(s.substeps, 12, "h = {h}");
        close1(s.reward, -7.7088, "wide shot caught");
    }
}

#[test]
fn goal_kick_to_ignores_y() {
    let mut env = goal(0.0);
    let s = env.kick_to_raw(5.0).unwrap();
    assert!(!s.terminated);
    assert_eq!(s.substeps, 73);
    let [p, _, b] = env.positions();
    close(&p, &[5.74323, 3.65814], "player");
    close(&b, &[6.54539, 4.94539], "ball");
    // Through the agent interface, kick-to's y parameter has no effect (the (x, x) quirk).
    let x = 5.0 / 20.0 - 1.0;
    let mut a = goal(0.0);
    let mut b = goal(0.0);
    a.step(0, &[x, -0.9]).unwrap();
    b.step(0, &[x, 0.7]).unwrap();
    assert_eq!(a.obs(), b.obs());
    close(a.obs(), env.obs(), "agent-space kick-to = raw kick-to");
}

#[test]
fn goal_dummy_last_step() {
    let mut env = goal(0.0);
    let mut last = None;
    for t in 1..=100 {
        let s = env.kick_to_raw(0.0).unwrap();
        if s.done() {
            last = Some((t, s));
            break;
        }
    }
    // kick-to (0, 0) from the start rolls the ball backwards out of the field or keeps it; in
    // either case the episode must end by the 100th call, and a 100th call is the dummy.
    let (t, s) = last.expect("the episode ends by the 100th call");
    if t == 100 {
        assert!(s.terminated && s.substeps == 0);
    }
}

#[test]
fn catch_point_reference() {
    let cfg = |a: [f64; 2], t: [f64; 2]| CatchPointConfig {
        noise_free: true,
        init: Some((a, t)),
        ..Default::default()
    };
    let mut env = CatchPoint::new(cfg([0.0, 0.0], [0.0, 0.5]), 0).unwrap();
    let s = env.step(0, &[0.0]).unwrap();
    close(env.obs(), &[0.0, 0.2, 0.0, 0.48], "move obs");
    close1(s.reward, -0.2304, "move reward");

    let mut env = CatchPoint::new(cfg([0.0, 0.0], [0.0, 1.0]), 0).unwrap();
    for i in 0..11 {
        let s = env.step(1, &[]).unwrap();
        close1(s.reward, -1.0, &format!("failed catch {i}"));
        assert!(!s.done());
    }
    let s = env.step(1, &[]).unwrap();
    assert_eq!(s.reward, 0.0);
    assert!(s.terminated && !s.success, "chances exhausted ends the episode");
}

#[test]
fn hard_move_reference() {
    let cfg = |a: [f64; 2], t: [f64; 2]| HardMoveConfig {
        noise_free: true,
        init: Some((a, t)),
        ..HardMoveConfig::new(4)
    };
    let mut env = HardMove::new(cfg([0.0, 0.0], [0.5, 0.0]), 0).unwrap();
    let s = env.step(8, &[1.0]).unwrap();
    close(env.obs(), &[0.141421, 0.0, 0.485858, 0.0], "k=8 once");
    close1(s.reward, -0.236058, "k=8 reward");
    let s = env.step(8, &[1.0]).unwrap();
    close(env.obs(), &[0.247487, 0.0, 0.461109, 0.0], "k=8 twice");
    close1(s.reward, -0.212622, "k=8 second reward");

    let mut env = HardMove::new(cfg([0.0, 0.0], [0.5, 0.5]), 0).unwrap();
    let s = env.step(12, &[1.0]).unwrap();
    close(env.obs(), &[0.141421, 0.141421, 0.485858, 0.485858], "k=12");
    close1(s.reward, -0.472116, "k=12 reward");

    let mut env = HardMove::new(cfg([0.0, 0.0], [0.1, 0.1]), 0).unwrap();
    let s = env.step(0, &[0.3]).unwrap();
    close1(s.reward, 19.98, "inside the disc");
    assert!(s.terminated && s.success);
}

#[test]
fn hard_move_motion_tables() {
    // Spec 7.1 and 8.1: the normaliser M_n and the zero-motion counts (float64 exact zeros).
    for (n, m_n, zeros) in [(4, SQRT_2, 4), (6, 2.0, 10), (8, 2.6129286, 16), (10, 3.2363690, 20)] {
        let dirs: Vec<[f64; 2]> = (0..n)
            .map(|j| {
                let a = 2.0 * std::f64::consts::PI * j as f64 / n as f64;
                [(a.cos() * 1000.0).round() / 1000.0, (a.sin() * 1000.0).round() / 1000.0]
            })
            .collect();
        // The longest normalised motion is 1, so a single actuator's motion is 1 / M_n long.
        let table = hard_move::motion_table(n);
        assert_eq!(table.len(), 1 << n);
        let single = table[1 << (n - 1)];
        close1(1.0 / single[0].hypot(single[1]), m_n, &format!("M_{n}"));
        close1(single[0] * m_n, dirs[0][0], "actuator 0 direction");
        let exact_zeros = table.iter().filter(|m| m[0] == 0.0 && m[1] == 0.0).count();
        assert_eq!(exact_zeros, zeros, "exact zero motions for n = {n}");
        let near_zeros = table.iter().filter(|m| m[0].hypot(m[1]) < 1e-12).count();
        let exact_arithmetic = [4, 10, 16, 34][(n as usize - 4) / 2];
        assert_eq!(
            near_zeros, exact_arithmetic,
            "zero motions in exact arithmetic, n = {n}"
        );
        let longest = table.iter().map(|m| m[0].hypot(m[1])).fold(0.0, f64::max);
        close1(longest, 1.0, "longest motion is unit");
    }
    // n = 4: k = 1 is actuator 3 alone, pointing down.
    let t = hard_move::motion_table(4);
    close(&t[1], &[0.0, -FRAC_1_SQRT_2], "k = 1");
    close(&t[12], &[FRAC_1_SQRT_2, FRAC_1_SQRT_2], "k = 12");
}

#[test]
fn registry_names_and_options() {
    for id in EnvId::TABLE2 {
        let parsed: EnvId = id.to_string().parse().unwrap();
        assert_eq!(parsed, id);
        let env = Env::new(id, &EnvOptions::default(), 1).unwrap();
        let k = env.action_space().num_actions();
        match id {
            EnvId::Platform => assert_eq!((env.obs_dim(), k), (9, 3)),
            EnvId::Goal => assert_eq!((env.obs_dim(), k), (17, 3)),
            EnvId::HardGoal => assert_eq!((env.obs_dim(), k, env.action_space().total_params()), (17, 11, 12)),
            EnvId::CatchPoint => assert_eq!((env.obs_dim(), k, env.action_space().total_params()), (4, 2, 1)),
            EnvId::HardMove(n) => assert_eq!((env.obs_dim(), k), (4, 1 << n)),
            EnvId::Custom(name) => panic!("Table 2 names no custom env ({name})"),
        }
    }
    for bad in ["hard-move-0", "hard-move-13", "hard-move-x", "pong"] {
        assert!(bad.parse::<EnvId>().is_err(), "{bad}");
    }
    // A saved config names a custom env by any plain name, but never a broken built-in one.
    assert_eq!(EnvId::try_from("pong".to_string()).unwrap(), EnvId::Custom("pong"));
    for bad in ["hard-move-13", "hard_move_x", "Pong", "two words"] {
        assert!(EnvId::try_from(bad.to_string()).is_err(), "{bad}");
    }
    let bad_init = EnvOptions {
        init: Some(EnvInit {
            y0: Some(1.0),
            ..Default::default()
        }),
        ..Default::default()
    };
    assert!(Env::new(EnvId::HardMove(4), &bad_init, 0).is_err());
    assert!(Env::new(EnvId::Platform, &bad_init, 0).is_err());
    assert!(Env::new(EnvId::Goal, &bad_init, 0).is_ok());
    assert!(HardMove::new(HardMoveConfig::new(13), 0).is_err());
    assert!(HardMove::new(HardMoveConfig::new(0), 0).is_err());
}
