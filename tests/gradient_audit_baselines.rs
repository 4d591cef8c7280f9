//! Finite-difference audits (f64, the core's helper and tolerance) of the baselines' new
//! backward passes: P-DQN's summed-over-actions parameter objective through the passthrough
//! and the Q network, the multi-pass Q of MP-DQN, and the Q step's chosen-action loss.

use hyar::agents::pdqn::{Layout, ParamNet, Passthrough, param_loss_and_grad, param_objective, q_forward};
use hyar::nn::gradcheck::{STEP, assert_all_pass, check_input, check_params};
use hyar::nn::{Activation, Mlp, Module};
use hyar::rng::Rng;
use ndarray::Array2;

/// The parameter objective sums K x B Q values of order 1, so its rounding noise at the core's
/// step (1e-5) is about 1e-12, the size of the smallest gradient elements' tolerance; a 1e-4
/// step keeps the fourth-order stencil's truncation error negligible and the noise 10x lower.
const OBJECTIVE_STEP: f64 = 1e-4;

fn randn(rng: &mut Rng, r: usize, c: usize, scale: f64) -> Array2<f64> {
    Array2::from_shape_fn((r, c), |_| rng.normal() * scale)
}

/// Goal-like layout: K = 3, parameter sizes (2, 1, 1), plus an action without parameters.
fn layout(multipass: bool) -> Layout {
    Layout::new(5, vec![2, 1, 0, 1], multipass)
}

fn nets(rng: &mut Rng, lay: &Layout) -> (ParamNet<f64>, Mlp<f64>) {
    let x = ParamNet::new(
        Mlp::new("x", &[lay.state_dim, 12, 12, lay.p()], Activation::Identity, rng).unwrap(),
        Passthrough {
            bias: vec![0.3, -0.2, 0.5, 0.1],
            weights: Vec::new(),
        },
    );
    let q = Mlp::new(
        "q",
        &[lay.state_dim + lay.p(), 12, 12, lay.k()],
        Activation::Identity,
        rng,
    )
    .unwrap();
    (x, q)
}

#[test]
fn parameter_objective_gradient_single_and_multi_pass() {
    for multipass in [false, true] {
        let lay = layout(multipass);
        let mut rng = Rng::new(5 + multipass as u64);
        let (mut xnet, mut q) = nets(&mut rng, &lay);
        let s = randn(&mut rng, 6, lay.state_dim, 1.0);
        // dL/dx through the (multi-pass) Q network.
        let x = xnet.forward(s.view()).unwrap().to_owned();
        let (_, gx) = param_objective(&mut q, &lay, s.view(), x.view()).unwrap();
        let mut q2 = q.clone();
        let rx = check_input("dL/dx", &x, &gx, OBJECTIVE_STEP, |xp| {
            q_forward(&mut q2, &lay, s.view(), xp.view()).unwrap().sum() / 6.0
        });
        assert!(rx.max_abs_grad > 1e-3, "multipass {multipass}: nothing audited");
        // ... and into the parameter network (the passthrough is a constant).
        xnet.zero_grad();
        param_loss_and_grad(&mut xnet, &mut q, &lay, s.view()).unwrap();
        let mut qc = q.clone();
        let mut reports = check_params(&mut xnet, OBJECTIVE_STEP, |xn| {
            let x = xn.forward(s.view()).unwrap();
            q_forward(&mut qc, &lay, s.view(), x.view()).unwrap().sum() / 6.0
        });
        assert_eq!(reports.len(), 6);
        reports.push(rx);
        assert_all_pass(&reports);
        // The objective leaves the Q network's own gradients untouched.
        let mut untouched = true;
        q.visit(&mut |p| untouched &= p.grad.iter().all(|&g| g == 0.0));
        assert!(untouched);
    }
}

#[test]
fn the_passthrough_adds_w_s_plus_b_and_has_no_parameters() {
    // Goal's passthrough depends on the state; it is frozen, so the parameter net's gradient
    // (audited above) is all there is. Its forward against a naive sum:
    let lay = layout(false);
    let mut rng = Rng::new(13);
    let (mut xnet, _) = nets(&mut rng, &lay);
    let s = randn(&mut rng, 4, lay.state_dim, 1.0);
    let plain = xnet.forward(s.view()).unwrap().to_owned();
    let w = randn(&mut rng, lay.p(), lay.state_dim, 0.5);
    xnet.passthrough.weights = w.iter().copied().collect();
    let with_w = xnet.forward(s.view()).unwrap().to_owned();
    for n in 0..4 {
        for j in 0..lay.p() {
            let ws: f64 = (0..lay.state_dim).map(|i| w[[j, i]] * s[[n, i]]).sum();
            assert!((with_w[[n, j]] - plain[[n, j]] - ws).abs() < 1e-12, "({n}, {j})");
        }
    }
    let mut tensors = 0;
    xnet.visit(&mut |_| tensors += 1);
    assert_eq!(tensors, 6, "the passthrough must not be a trained parameter");
}

#[test]
fn multipass_pass_k_sees_only_its_own_parameters() {
    let lay = layout(true);
    let mut rng = Rng::new(9);
    let (_, mut q) = nets(&mut rng, &lay);
    let s = randn(&mut rng, 3, lay.state_dim, 1.0);
    let x = randn(&mut rng, 3, lay.p(), 0.5);
    let base = q_forward(&mut q, &lay, s.view(), x.view()).unwrap();
    // Changing action 0's parameters moves Q[., 0] only.
    let mut x2 = x.clone();
    x2[[1, 0]] += 0.7;
    x2[[1, 1]] -= 0.4;
    let moved = q_forward(&mut q, &lay, s.view(), x2.view()).unwrap();
    assert_ne!(moved[[1, 0]], base[[1, 0]]);
    for j in 1..lay.k() {
        assert_eq!(moved[[1, j]], base[[1, j]], "Q[1, {j}] saw action 0's parameters");
    }
    assert_eq!(moved.row(0), base.row(0));
}

#[test]
fn chosen_action_q_loss_gradient() {
    for multipass in [false, true] {
        let lay = layout(multipass);
        let mut rng = Rng::new(13);
        let (_, mut q) = nets(&mut rng, &lay);
        let b = 5;
        let s = randn(&mut rng, b, lay.state_dim, 1.0);
        let x = randn(&mut rng, b, lay.p(), 0.5);
        let k: Vec<usize> = (0..b).map(|n| n % lay.k()).collect();
        let y: Vec<f64> = (0..b).map(|_| rng.normal()).collect();
        let loss = |q: &mut Mlp<f64>| {
            let qv = q_forward(q, &lay, s.view(), x.view()).unwrap();
            (0..b).map(|n| (qv[[n, k[n]]] - y[n]).powi(2)).sum::<f64>() / b as f64
        };
        let qv = q_forward(&mut q, &lay, s.view(), x.view()).unwrap();
        let mut dq = Array2::zeros(qv.raw_dim());
        for n in 0..b {
            dq[[n, k[n]]] = 2.0 * (qv[[n, k[n]]] - y[n]) / b as f64;
        }
        q.zero_grad();
        let g_out = lay.q_out_grad(dq.view());
        q.backward_params(g_out.view()).unwrap();
        assert_all_pass(&check_params(&mut q, STEP, loss));
    }
}

#[test]
fn hhqn_joint_actor_gradient_reaches_the_high_level_through_the_low_level() {
    use hyar::agents::hhqn::Hierarchy;
    let mut rng = Rng::new(21);
    let (sd, k, p) = (4, 3, 4);
    let mut h = Hierarchy::<f64>::new(sd, k, p, 10, &mut rng).unwrap();
    let s = randn(&mut rng, 5, sd, 1.0);
    // Fixed output weights c: L = -sum(c_a * a_K) - sum(c_x * x_P), the actor step's loss
    // once the (inverted) critic gradient is held fixed.
    let ca = randn(&mut rng, 5, k, 1.0);
    let cx = randn(&mut rng, 5, p, 1.0);
    let loss = |h: &mut Hierarchy<f64>| {
        let (a, x) = h.forward(s.view()).unwrap();
        -(&a * &ca).sum() - (&x * &cx).sum()
    };
    h.forward(s.view()).unwrap();
    h.zero_grad();
    h.backward((-&ca).view(), (-&cx).view()).unwrap();
    let reports = check_params(&mut h, STEP, loss);
    assert_eq!(reports.len(), 12);
    assert_all_pass(&reports);
    // Without the low level's contribution the high level's gradient is wrong.
    let mut broken = h.clone();
    broken.forward(s.view()).unwrap();
    broken.zero_grad();
    broken.hi.backward_params((-&ca).view()).unwrap();
    let r = check_params(&mut broken.hi, STEP, |hi| {
        let mut full = h.clone();
        full.hi = hi.clone();
        loss(&mut full)
    });
    assert!(
        r.iter().any(|r| !r.passes()),
        "the audit must see the missing chain-rule term"
    );
}

mod hppo {
    use super::*;
    use hyar::agents::hppo::{SurrogateBatch, gae, surrogate};

    /// (logits, mu, log_std, k, pi, old discrete, old continuous log-probs, advantages).
    type Case = (
        Array2<f64>,
        Array2<f64>,
        Vec<f64>,
        Vec<usize>,
        Array2<f64>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
    );

    /// A batch where some ratios fall inside the clip range and some outside on each side, so
    /// both branches of the clipped objective are audited (and the clipped ones give zero).
    fn case(bug: bool) -> Case {
        let mut rng = Rng::new(31 + bug as u64);
        let (n, k, p) = (8, 3, 2);
        let logits = randn(&mut rng, n, k, 1.0);
        let mu = randn(&mut rng, n, p, 0.5).mapv(f64::tanh);
        let ls = vec![-0.4, -0.7];
        let kk: Vec<usize> = (0..n).map(|i| i % k).collect();
        let pi = Array2::from_shape_fn((n, p), |(i, j)| {
            (mu[[i, j]] + 0.3 * ((i * 3 + j) as f64).sin()).clamp(-1.0, 1.0)
        });
        let probs = hyar::agents::hppo::softmax(logits.view());
        // Old log-probabilities shifted so that r spreads over [0.5, 1.6].
        let shift = [0.0, 0.35, -0.4, 0.1, 0.6, -0.05, -0.3, 0.45];
        let old_d: Vec<f64> = (0..n)
            .map(|i| {
                let new = if bug { probs[[i, kk[i]]] } else { probs[[i, kk[i]]].ln() };
                new + shift[i]
            })
            .collect();
        let old_c: Vec<f64> = (0..n)
            .map(|i| hyar::agents::hppo::gauss_logp(&pi.row(i).to_vec(), &mu.row(i).to_vec(), &ls) - shift[7 - i])
            .collect();
        // Signs chosen so that rows 0, 1 and 6 take the clipped branch of the continuous head
        // (A > 0 with r > 1.2, or A < 0 with r < 0.8) and the others the unclipped one.
        let adv = vec![0.8, -0.6, 0.5, -1.0, -0.7, 0.9, 0.4, 0.3];
        (logits, mu, ls, kk, pi, old_d, old_c, adv)
    }

    #[test]
    fn clipped_surrogate_gradients() {
        for bug in [false, true] {
            let (logits, mu, ls, k, pi, old_d, old_c, adv) = case(bug);
            let b = SurrogateBatch {
                k: &k,
                pi: pi.view(),
                old_d: &old_d,
                old_c: &old_c,
                adv: &adv,
            };
            let (_, dl, dmu, dls) = surrogate(logits.view(), mu.view(), &ls, &b, 0.2, bug);
            let f = |l: &Array2<f64>, m: &Array2<f64>, s: &[f64]| surrogate(l.view(), m.view(), s, &b, 0.2, bug).0;
            let r1 = check_input("d/dlogits", &logits, &dl, STEP, |lp| f(lp, &mu, &ls));
            let r2 = check_input("d/dmu", &mu, &dmu, STEP, |mp| f(&logits, mp, &ls));
            let lsa = Array2::from_shape_vec((1, 2), ls.clone()).unwrap();
            let dlsa = Array2::from_shape_vec((1, 2), dls.clone()).unwrap();
            let r3 = check_input("d/dlog_std", &lsa, &dlsa, STEP, |sp| {
                f(&logits, &mu, sp.as_slice().unwrap())
            });
            assert!(r1.max_abs_grad > 1e-3 && r2.max_abs_grad > 1e-3 && r3.max_abs_grad > 1e-3);
            // Clipped samples contribute nothing: some rows of dmu are exactly zero.
            let zero_rows = dmu.rows().into_iter().filter(|r| r.iter().all(|&v| v == 0.0)).count();
            assert!(
                zero_rows > 0 && zero_rows < dmu.nrows(),
                "bug {bug}: {zero_rows} clipped rows"
            );
            assert_all_pass(&[r1, r2, r3]);
        }
    }

    #[test]
    fn value_loss_gradient() {
        let mut rng = Rng::new(41);
        let mut v = Mlp::<f64>::new("v", &[4, 10, 10, 1], Activation::Identity, &mut rng).unwrap();
        let s = randn(&mut rng, 6, 4, 1.0);
        let ret: Vec<f64> = (0..6).map(|i| i as f64 * 0.3 - 0.5).collect();
        let loss = |v: &mut Mlp<f64>| {
            let out = v.forward(s.view()).unwrap();
            (0..6).map(|i| (out[[i, 0]] - ret[i]).powi(2)).sum::<f64>() / 6.0
        };
        let out = v.forward(s.view()).unwrap().to_owned();
        let g = Array2::from_shape_fn((6, 1), |(i, _)| 2.0 * (out[[i, 0]] - ret[i]) / 6.0);
        v.zero_grad();
        v.backward_params(g.view()).unwrap();
        assert_all_pass(&check_params(&mut v, STEP, loss));
    }

    #[test]
    fn gae_by_hand() {
        // gamma 0.5, lambda 0.5, three steps, last value 2.
        let (adv, ret) = gae(&[1.0, 0.0, 2.0], &[0.5, 1.0, 1.5], 2.0, 0.5, 0.5);
        // deltas: 1 + 0.5*1 - 0.5 = 1; 0 + 0.5*1.5 - 1 = -0.25; 2 + 0.5*2 - 1.5 = 1.5
        // A2 = 1.5; A1 = -0.25 + 0.25*1.5 = 0.125; A0 = 1 + 0.25*0.125 = 1.03125
        let want_adv = [1.03125, 0.125, 1.5];
        // returns: R2 = 2 + 0.5*2 = 3; R1 = 0 + 0.5*3 = 1.5; R0 = 1 + 0.5*1.5 = 1.75
        let want_ret = [1.75, 1.5, 3.0];
        for i in 0..3 {
            assert!((adv[i] - want_adv[i]).abs() < 1e-12, "A{i} = {}", adv[i]);
            assert!((ret[i] - want_ret[i]).abs() < 1e-12, "R{i} = {}", ret[i]);
        }
    }
}
