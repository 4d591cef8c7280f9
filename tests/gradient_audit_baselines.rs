//! Finite-difference audits (f64, the core's helper and tolerance) of the baselines' new
//! backward passes: P-DQN's summed-over-actions parameter objective through the passthrough
//! and the Q network, the multi-pass Q of MP-DQN, and the Q step's chosen-action loss.

use hyar::agents::pdqn::{Layout, ParamNet, param_loss_and_grad, param_objective, q_forward};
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
    let x = ParamNet {
        net: Mlp::new("x", &[lay.state_dim, 12, 12, lay.p()], Activation::Identity, rng).unwrap(),
        passthrough: vec![0.3, -0.2, 0.5, 0.1],
    };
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
        let x = xnet.forward(s.view()).unwrap();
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
