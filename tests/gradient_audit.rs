//! Gradient audit: every backward pass against central finite differences in f64, max
//! relative error |a - n| / max(|a| + |n|, 1e-8) <= 1e-6 per tensor (nn::gradcheck).
//! Networks are shrunk (hidden 16, batch 6) so the audit is exhaustive and fast; the code is
//! the same generic code that trains in f32.

use hyar::agents::{Critic, LatentActor};
use hyar::nn::gradcheck::{GradReport, REL_TOL, STEP, assert_all_pass, check_input, check_params};
use hyar::nn::{Activation, Adam, Linear, Mlp, Module, Param, invert_gradients};
use hyar::repr::{ActionRepr, DynamicsHead, Fusion, LossWeights, ReprBatch, ReprConfig, ReprDims};
use hyar::rng::Rng;
use ndarray::{Array2, ArrayView2, array};

fn randn(rng: &mut Rng, r: usize, c: usize, scale: f64) -> Array2<f64> {
    Array2::from_shape_fn((r, c), |_| rng.normal() * scale)
}

/// A fixed random linear functional L(y) = sum(y * w), so dL/dy = w.
fn probe(rng: &mut Rng, r: usize, c: usize) -> Array2<f64> {
    randn(rng, r, c, 1.0)
}

fn dotsum(a: ArrayView2<f64>, b: &Array2<f64>) -> f64 {
    (&a * b).sum()
}

fn audit_linear(act: Activation) -> Vec<GradReport> {
    let mut rng = Rng::new(11);
    let mut layer = Linear::<f64>::new("lin", 5, 4, act, &mut rng).unwrap();
    let x = randn(&mut rng, 6, 5, 1.0);
    let w = probe(&mut rng, 6, 4);
    layer.forward(x.view()).unwrap();
    let dx = layer.backward(w.view()).unwrap().to_owned();
    let mut reports = check_params(&mut layer, STEP, |l| dotsum(l.forward(x.view()).unwrap(), &w));
    let mut l2 = layer.clone();
    reports.push(check_input("lin.input", &x, &dx, STEP, |xp| {
        dotsum(l2.forward(xp.view()).unwrap(), &w)
    }));
    reports
}

#[test]
fn linear_every_activation() {
    for act in [Activation::Identity, Activation::Relu, Activation::Tanh] {
        let r = audit_linear(act);
        assert_eq!(r.len(), 3);
        assert_all_pass(&r);
    }
}

#[test]
fn linear_input_only_and_params_only_paths_agree_with_full_backward() {
    let mut rng = Rng::new(2);
    let mut layer = Linear::<f64>::new("lin", 7, 3, Activation::Tanh, &mut rng).unwrap();
    let x = randn(&mut rng, 5, 7, 1.0);
    let dy = randn(&mut rng, 5, 3, 1.0);
    layer.forward(x.view()).unwrap();
    let full = layer.backward(dy.view()).unwrap().to_owned();
    let gw = layer.w.grad.clone();
    layer.zero_grad();
    let only = layer.backward_input(dy.view()).unwrap().to_owned();
    assert_eq!(full, only);
    assert!(layer.w.grad.iter().all(|&g| g == 0.0));
    layer.backward_params(dy.view()).unwrap();
    assert_eq!(layer.w.grad, gw);
}

#[test]
fn mlp_identity_and_tanh_outputs() {
    for out in [Activation::Identity, Activation::Tanh] {
        let mut rng = Rng::new(5);
        let mut mlp = Mlp::<f64>::new("mlp", &[4, 16, 16, 3], out, &mut rng).unwrap();
        let x = randn(&mut rng, 6, 4, 1.0);
        let w = probe(&mut rng, 6, 3);
        mlp.forward(x.view()).unwrap();
        let dx = mlp.backward(w.view()).unwrap().to_owned();
        let mut reports = check_params(&mut mlp, STEP, |m| dotsum(m.forward(x.view()).unwrap(), &w));
        let mut m2 = mlp.clone();
        reports.push(check_input("mlp.input", &x, &dx, STEP, |xp| {
            dotsum(m2.forward(xp.view()).unwrap(), &w)
        }));
        assert_eq!(reports.len(), 7);
        assert_all_pass(&reports);
    }
}

/// A small representation model and a batch for it (state 5, K 4, X 2, d1 3, d2 3).
struct VaeCase {
    repr: ActionRepr<f64>,
    s: Array2<f64>,
    k: Vec<usize>,
    x: Array2<f64>,
    delta: Array2<f64>,
    eps: Array2<f64>,
}

fn vae_case(fusion: Fusion, head: DynamicsHead, loss: LossWeights, seed: u64) -> VaeCase {
    vae_case_with(fusion, head, loss, seed, |_| {})
}

fn vae_case_with(
    fusion: Fusion,
    head: DynamicsHead,
    loss: LossWeights,
    seed: u64,
    tweak: impl FnOnce(&mut ReprConfig),
) -> VaeCase {
    let mut rng = Rng::new(seed);
    let dims = dims(5, 4, 2);
    let mut cfg = ReprConfig::sized(3, 3);
    cfg.hidden = 16;
    cfg.fusion = fusion;
    cfg.dynamics_head = head;
    cfg = cfg.with_loss(loss);
    tweak(&mut cfg);
    let repr = ActionRepr::<f64>::new(dims, cfg, &mut rng).unwrap();
    let b = 6;
    VaeCase {
        repr,
        s: randn(&mut rng, b, 5, 1.0),
        k: (0..b).map(|i| i % 4).collect(),
        x: Array2::from_shape_fn((b, 2), |_| rng.uniform() * 2.0 - 1.0),
        delta: randn(&mut rng, b, 5, 0.3),
        eps: randn(&mut rng, b, 3, 1.0),
    }
}

fn audit_vae(case: &mut VaeCase) -> Vec<GradReport> {
    let VaeCase {
        repr,
        s,
        k,
        x,
        delta,
        eps,
    } = case;
    let batch = ReprBatch {
        s: s.view(),
        k,
        x: x.view(),
        delta: delta.view(),
    };
    hyar::repr::audit::audit(repr, batch, eps.view())
}

/// Every layer of the model but the four output heads (mu, log_std, recon, dyn_out), with the
/// input it read in the last forward (a body's deeper layers read the layer below's output,
/// which they do not keep).
fn layers_and_inputs(repr: &ActionRepr<f64>) -> Vec<(&Linear<f64>, ArrayView2<'_, f64>)> {
    let (e, d) = (&repr.encoder, &repr.decoder);
    let mut all: Vec<(&Linear<f64>, ArrayView2<'_, f64>)> = [&e.cond, &e.input, &d.cond, &d.latent]
        .into_iter()
        .map(|l| (l, l.input()))
        .collect();
    all.extend(d.dyn_hidden.as_ref().map(|l| (l, l.input())));
    for body in [&e.body, &d.body] {
        for (i, l) in body.layers.iter().enumerate() {
            all.push((l, if i == 0 { l.input() } else { body.layers[i - 1].output() }));
        }
    }
    all
}

/// The audit's precondition: after `keep_relus_active`, every ReLU unit of the model has a
/// pre-activation of at least 0.5 on the batch (a fresh forward, so each layer sees the inputs
/// the lifted layers below it now give). Over 40 random models per dynamics head: stopping one
/// round early (a layer lifted in the last round, the layers above it not re-checked) leaves a
/// unit below 0.5 on only a few of them.
#[test]
fn keep_relus_active_lifts_every_relu_unit_above_one_half() {
    for (head, seed) in [DynamicsHead::Cascaded, DynamicsHead::Parallel]
        .into_iter()
        .flat_map(|h| (0..40).map(move |s| (h, s)))
    {
        let mut case = vae_case(Fusion::Product, head, LossWeights::CODE, seed);
        let VaeCase {
            repr,
            s,
            k,
            x,
            delta,
            eps,
        } = &mut case;
        let batch = ReprBatch {
            s: s.view(),
            k,
            x: x.view(),
            delta: delta.view(),
        };
        let min_pre = |repr: &ActionRepr<f64>| -> f64 {
            let relus: Vec<_> = layers_and_inputs(repr)
                .into_iter()
                .filter(|(l, _)| l.act == Activation::Relu)
                .collect();
            // Every ReLU layer of the model is one of these (the heads are linear or tanh).
            let mut others = 0;
            repr.visit(&mut |p| others += usize::from(p.name.ends_with(".w")));
            assert_eq!(
                others - relus.len(),
                4,
                "{head:?}: the linear heads are mu, log_std, recon, dyn_out"
            );
            let pre = |(l, x): (&Linear<f64>, ArrayView2<f64>)| {
                (x.dot(&l.w.value) + &l.b.value).fold(f64::INFINITY, |m, &v| m.min(v))
            };
            relus.into_iter().map(pre).fold(f64::INFINITY, f64::min)
        };
        repr.loss_backward(batch, eps.view()).unwrap();
        let before = min_pre(repr);
        assert!(before < 0.0, "{head:?}: the random model has inactive units ({before})");
        hyar::repr::audit::keep_relus_active(repr, batch, eps.view());
        repr.loss_backward(batch, eps.view()).unwrap();
        let after = min_pre(repr);
        assert!(after >= 0.5 - 1e-12, "{head:?}: a ReLU unit at {after} after lifting");
    }
}

fn names(reports: &[GradReport]) -> Vec<String> {
    reports.iter().map(|r| r.name.clone()).collect()
}

#[test]
fn vae_loss_every_tensor_product_cascaded_code_weights() {
    let mut case = vae_case(Fusion::Product, DynamicsHead::Cascaded, LossWeights::CODE, 21);
    let reports = audit_vae(&mut case);
    let n = names(&reports);
    // Embedding, encoder (cond, input, 2 body, mu, log_std) and decoder (cond, latent, 2 body,
    // recon, dynamics hidden, dynamics out): 1 + 2 * 6 + 2 * 7 tensors.
    assert_eq!(reports.len(), 27, "{n:?}");
    for must in [
        "embedding",
        "encoder.log_std.w",
        "decoder.dyn_hidden.w",
        "decoder.dyn_out.b",
        "decoder.latent.w",
    ] {
        assert!(n.iter().any(|x| x == must), "{must} missing from {n:?}");
    }
    // The embedding receives gradient (through tanh, from both conditions).
    let emb = &reports[0];
    assert!(emb.max_abs_grad > 1e-4, "{emb}");
    assert!(
        reports.iter().all(|r| r.max_abs_grad > 0.0),
        "a tensor without gradient: {reports:#?}"
    );
    assert_all_pass(&reports);
}

#[test]
fn embedding_gradient_comes_from_both_conditions() {
    // Zeroing the decoder's condition weights on the e columns must change the embedding
    // gradient but leave it non-zero (the encoder still conditions on e), and vice versa.
    for zero_encoder in [false, true] {
        let mut case = vae_case(Fusion::Product, DynamicsHead::Cascaded, LossWeights::CODE, 23);
        let layer = if zero_encoder {
            &mut case.repr.encoder.cond
        } else {
            &mut case.repr.decoder.cond
        };
        for r in 5..8 {
            layer.w.value.row_mut(r).fill(0.0);
        }
        let reports = audit_vae(&mut case);
        assert!(
            reports[0].max_abs_grad > 1e-5,
            "zero_encoder={zero_encoder}: {}",
            reports[0]
        );
        assert_all_pass(&reports);
    }
}

#[test]
fn vae_ablation_concat_fusion() {
    let mut case = vae_case(Fusion::Concat, DynamicsHead::Cascaded, LossWeights::CODE, 31);
    let reports = audit_vae(&mut case);
    assert_eq!(reports[3 + 2].elements, 32 * 16, "body input is 2h wide");
    assert_all_pass(&reports);
}

#[test]
fn vae_ablation_parallel_head() {
    let mut case = vae_case(Fusion::Product, DynamicsHead::Parallel, LossWeights::CODE, 41);
    let reports = audit_vae(&mut case);
    assert_eq!(reports.len(), 25);
    assert!(!names(&reports).iter().any(|n| n.contains("dyn_hidden")));
    assert_all_pass(&reports);
}

/// The PAPER's raw embedding rows: the table's gradient skips the tanh derivative (checked
/// numerically, and it differs from the tanh case's on the same table).
#[test]
fn vae_paper_raw_embedding_rows() {
    let mut raw = vae_case_with(Fusion::Product, DynamicsHead::Cascaded, LossWeights::PAPER, 53, |c| {
        c.embedding_tanh = false
    });
    let reports = audit_vae(&mut raw);
    assert!(reports[0].max_abs_grad > 1e-4, "{}", reports[0]);
    assert_all_pass(&reports);
    let mut squashed = vae_case(Fusion::Product, DynamicsHead::Cascaded, LossWeights::PAPER, 53);
    let reports_sq = audit_vae(&mut squashed);
    assert_ne!(reports[0].max_abs_grad, reports_sq[0].max_abs_grad);
}

#[test]
fn vae_paper_loss_form_sum_reduction() {
    let mut case = vae_case(Fusion::Product, DynamicsHead::Cascaded, LossWeights::PAPER, 51);
    assert_all_pass(&audit_vae(&mut case));
}

#[test]
fn log_std_clamp_passes_no_gradient_outside_its_range() {
    // The clamp bounds are configuration; [-2, 1] instead of [-4, 15] keeps std = exp(15)
    // from swamping the finite differences, the mechanism is the same.
    let mut case = vae_case(Fusion::Product, DynamicsHead::Cascaded, LossWeights::CODE, 61);
    let mut cfg = case.repr.cfg.clone();
    cfg.log_std_min = -2.0;
    cfg.log_std_max = 1.0;
    let mut rng = Rng::new(61);
    case.repr = ActionRepr::new(case.repr.dims, cfg, &mut rng).unwrap();
    // Push latent dim 0 far above the upper bound and dim 1 far below the lower; dim 2 stays inside.
    let b = &mut case.repr.encoder.log_std.b.value;
    b[[0, 0]] = 20.0;
    b[[0, 1]] = -20.0;
    b[[0, 2]] = -0.5;
    let reports = audit_vae(&mut case);
    assert_all_pass(&reports);
    let g = &case.repr.encoder.log_std;
    assert_eq!(g.b.grad[[0, 0]], 0.0);
    assert_eq!(g.b.grad[[0, 1]], 0.0);
    assert!(g.b.grad[[0, 2]] != 0.0);
    assert!(g.w.grad.column(0).iter().all(|&v| v == 0.0));
    assert!(g.w.grad.column(2).iter().any(|&v| v != 0.0));
    // The clamped values are exactly the bounds.
    let ls = case.repr.encoder.log_std();
    assert!(ls.column(0).iter().all(|&v| v == 1.0));
    assert!(ls.column(1).iter().all(|&v| v == -2.0));
}

#[test]
fn critic_action_gradient() {
    let mut rng = Rng::new(71);
    let mut critic = Critic::<f64>::new("q", 4, 5, 16, &mut rng).unwrap();
    let s = randn(&mut rng, 6, 4, 1.0);
    let a = Array2::from_shape_fn((6, 5), |_| rng.uniform() * 2.0 - 1.0);
    critic.forward(s.view(), a.view()).unwrap();
    let ga = critic.action_grad(1.0 / 6.0).unwrap().to_owned();
    let mut c2 = critic.clone();
    let r = check_input("dQ/da", &a, &ga, STEP, |ap| {
        c2.forward(s.view(), ap.view()).unwrap().mean().unwrap()
    });
    assert!(r.max_abs_grad > 1e-3);
    assert_all_pass(&[r]);
    // Critic parameters audited too (the critic step's backward).
    let dq = Array2::from_elem((6, 1), 1.0 / 6.0);
    critic.forward(s.view(), a.view()).unwrap();
    critic.zero_grad();
    critic.backward(dq.view()).unwrap();
    assert_all_pass(&check_params(&mut critic, STEP, |c| {
        c.forward(s.view(), a.view()).unwrap().mean().unwrap()
    }));
}

#[test]
fn inverting_gradients_by_hand() {
    // bounds [-1, 1]: g > 0 scales by (1 - a)/2, otherwise by (a + 1)/2.
    let mut g = array![[0.4, -0.4, 2.0, -1.0]];
    let a = array![[0.5, 0.5, -1.0, 1.0]];
    invert_gradients(g.view_mut(), a.view(), -1.0, 1.0);
    assert_eq!(g, array![[0.4 * 0.25, -0.4 * 0.75, 2.0, -1.0]]);
    // At the bound it pushes towards, the gradient vanishes.
    let mut g = array![[1.0, -1.0]];
    invert_gradients(g.view_mut(), array![[1.0, -1.0]].view(), -1.0, 1.0);
    assert_eq!(g, array![[0.0, 0.0]]);
}

#[test]
fn actor_gradient_through_critic_with_inverting_gradients() {
    let mut rng = Rng::new(81);
    let (sd, d1, d2) = (4, 3, 2);
    let mut actor = LatentActor::<f64>::new(sd, d1, d2, 16, &mut rng).unwrap();
    let mut critic = Critic::<f64>::new("q1", sd, d1 + d2, 16, &mut rng).unwrap();
    let s = randn(&mut rng, 6, sd, 1.0);
    let a = actor.forward(s.view()).unwrap().to_owned();
    critic.forward(s.view(), a.view()).unwrap();
    let g = critic.action_grad(1.0 / 6.0).unwrap().to_owned();
    // dQ/da itself against finite differences.
    let mut c2 = critic.clone();
    let rg = check_input("dQ/da", &a, &g, STEP, |ap| {
        c2.forward(s.view(), ap.view()).unwrap().mean().unwrap()
    });
    let mut c = g.clone();
    invert_gradients(c.view_mut(), a.view(), -1.0, 1.0);
    assert!(c != g, "the transform changed nothing");
    let da = c.mapv(|v| -v);
    actor.zero_grad();
    actor.backward(da.view()).unwrap();
    // The actor step descends L(theta) = -sum_nj c_nj a_nj(theta) with c held fixed.
    let mut reports = check_params(&mut actor, STEP, |ac| -dotsum(ac.forward(s.view()).unwrap(), &c));
    reports.push(rg);
    assert_eq!(reports.len(), 7);
    assert_all_pass(&reports);
}

#[test]
fn adam_matches_hand_computed_steps() {
    let mut p = Param::new("p", array![[1.0, -2.0]]);
    let mut opt = Adam::<f64>::new(0.1).unwrap();
    // Step 1, g = (0.5, -3): m = 0.1 g, v = 0.001 g^2; m_hat = g, v_hat = g^2;
    // update = 0.1 * g / (|g| + 1e-8).
    p.grad = array![[0.5, -3.0]];
    opt.step(&mut p);
    let s1 = [1.0 - 0.1 * 0.5 / (0.5 + 1e-8), -2.0 + 0.1 * 3.0 / (3.0 + 1e-8)];
    assert!((p.value[[0, 0]] - s1[0]).abs() < 1e-15 && (p.value[[0, 1]] - s1[1]).abs() < 1e-15);
    // Step 2, g = (1, 1): m = 0.9 * 0.05 + 0.1 = 0.145 (el. 0), v = 0.999 * 0.00025 + 0.001;
    // m_hat = m / 0.19, v_hat = v / 0.001999.
    p.grad = array![[1.0, 1.0]];
    opt.step(&mut p);
    let m = 0.9 * 0.05 + 0.1;
    let v = 0.999 * 0.00025 + 0.001;
    let expect = s1[0] - 0.1 * (m / 0.19) / ((v / (1.0 - 0.999f64.powi(2))).sqrt() + 1e-8);
    assert!(
        (p.value[[0, 0]] - expect).abs() < 1e-14,
        "{} vs {expect}",
        p.value[[0, 0]]
    );
    assert_eq!(opt.steps(), 2);
}

#[test]
fn adam_reset_mode_is_sign_sgd() {
    let mut p = Param::new("p", array![[0.0, 0.0, 0.0]]);
    let mut opt = Adam::<f64>::with(1e-4, 0.9, 0.999, 1e-8, true).unwrap();
    for step in 0..3 {
        p.grad = array![[2.0, -1e-3, 0.0]];
        opt.step(&mut p);
        let k = (step + 1) as f64;
        // Every step is -lr * g / (|g| + eps), independent of history.
        let e = [-1e-4 * 2.0 / (2.0 + 1e-8), 1e-4 * 1e-3 / (1e-3 + 1e-8), 0.0];
        for (j, ej) in e.iter().enumerate() {
            assert!((p.value[[0, j]] - k * ej).abs() < 1e-15, "step {step} el {j}");
        }
        assert_eq!(opt.steps(), 1);
    }
    assert!(Adam::<f64>::new(-1.0).is_err());
    assert!(Adam::<f64>::with(1e-3, 1.0, 0.999, 1e-8, false).is_err());
}

/// A layer whose backward forgets the activation derivative: the audit must catch it.
struct BrokenTanh(Linear<f64>);
impl Module<f64> for BrokenTanh {
    fn visit(&self, f: &mut dyn FnMut(&Param<f64>)) {
        self.0.visit(f)
    }
    fn visit_mut(&mut self, f: &mut dyn FnMut(&mut Param<f64>)) {
        self.0.visit_mut(f)
    }
    fn visit_pair(&mut self, o: &Self, f: &mut dyn FnMut(&mut Param<f64>, &Param<f64>)) {
        self.0.visit_pair(&o.0, f)
    }
}

#[test]
fn the_audit_reports_a_wrong_backward() {
    let mut rng = Rng::new(91);
    let mut tanh = Linear::<f64>::new("broken", 5, 4, Activation::Tanh, &mut rng).unwrap();
    let x = randn(&mut rng, 6, 5, 1.0);
    let w = probe(&mut rng, 6, 4);
    // Broken backward: the gradient of the identity layer with the same weights, i.e. the
    // tanh derivative dropped.
    let mut ident = Linear::from_weights(
        "broken",
        tanh.w.value.clone(),
        tanh.b.value.clone(),
        Activation::Identity,
    );
    ident.forward(x.view()).unwrap();
    ident.backward(w.view()).unwrap();
    tanh.w.grad.assign(&ident.w.grad);
    tanh.b.grad.assign(&ident.b.grad);
    let mut broken = BrokenTanh(tanh);
    let reports = check_params(&mut broken, STEP, |l| dotsum(l.0.forward(x.view()).unwrap(), &w));
    assert!(reports.iter().all(|r| !r.passes()), "{reports:#?}");
    assert!(reports.iter().all(|r| r.max_rel_err > 1e3 * REL_TOL));
    // A transposed input gradient is caught as well.
    let mut good = Linear::<f64>::new("ok", 4, 4, Activation::Identity, &mut rng).unwrap();
    let x4 = randn(&mut rng, 4, 4, 1.0);
    let w4 = probe(&mut rng, 4, 4);
    good.forward(x4.view()).unwrap();
    let dx = good.backward(w4.view()).unwrap().t().to_owned();
    let r = check_input("transposed", &x4, &dx, STEP, |xp| {
        dotsum(good.clone().forward(xp.view()).unwrap(), &w4)
    });
    assert!(!r.passes(), "{r}");
}

/// The sizes of a representation: observation width, discrete actions K, parameter width X.
fn dims(state_dim: usize, num_actions: usize, param_dim: usize) -> ReprDims {
    ReprDims {
        state_dim,
        num_actions,
        param_dim,
    }
}
