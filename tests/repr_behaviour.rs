//! Behaviour of the representation model and the HyAR-TD3 update beyond gradients: typed
//! errors on bad input, LSC and RSC on hand-built cases, learning on a toy problem,
//! determinism.

use hyar::Error;
use hyar::agents::networks::ActorCritic;
use hyar::agents::{ActorUpdate, Ddpg, DdpgConfig, LatentBatch, Rsc, Td3, Td3Config};
#[path = "common/fixtures.rs"]
mod fixtures;
use fixtures::{Shape, UpdateFixture};
use hyar::float::Float;
use hyar::nn::{Activation, Linear, Mlp, Module};
use hyar::repr::{
    ActionRepr, LatentBounds, LossWeights, Relabeler, ReprBatch, ReprConfig, ReprDims, RscBatch, RscConfig,
};
use hyar::rng::Rng;
use ndarray::{Array2, array, s};

#[test]
fn shape_mismatch_names_the_layer_and_both_shapes() {
    let mut rng = Rng::new(0);
    let mut l = Linear::<f32>::new("critic.l0", 4, 3, Activation::Relu, &mut rng).unwrap();
    let e = l.forward(Array2::zeros((2, 5)).view()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, hyar::nn::NnError::Shape { .. }));
    assert!(
        msg.contains("critic.l0") && msg.contains("B x 4") && msg.contains("2 x 5"),
        "{msg}"
    );
    l.forward(Array2::zeros((2, 4)).view()).unwrap();
    let msg = l.backward(Array2::zeros((3, 3)).view()).unwrap_err().to_string();
    assert!(
        msg.contains("critic.l0") && msg.contains("2 x 3") && msg.contains("3 x 3"),
        "{msg}"
    );
    let mut mlp = Mlp::<f32>::new("actor", &[3, 8, 2], Activation::Tanh, &mut rng).unwrap();
    let msg = mlp.forward(Array2::zeros((1, 7)).view()).unwrap_err().to_string();
    assert!(msg.contains("actor.l0"), "{msg}");
}

#[test]
fn constructors_reject_bad_sizes_and_options() {
    let mut rng = Rng::new(0);
    assert!(matches!(
        Linear::<f32>::new("x", 0, 3, Activation::Relu, &mut rng),
        Err(hyar::nn::NnError::Config { .. })
    ));
    assert!(Mlp::<f32>::new("x", &[3], Activation::Tanh, &mut rng).is_err());
    let dims = dims(4, 3, 1);
    let mut cfg = ReprConfig::sized(6, 6);
    cfg.latent_dim = 0;
    let e = ActionRepr::<f32>::new(dims, cfg.clone(), &mut rng)
        .unwrap_err()
        .to_string();
    assert!(e.contains("latent_dim"), "{e}");
    cfg.latent_dim = 6;
    cfg.log_std_min = 20.0;
    assert!(
        ActionRepr::<f32>::new(dims, cfg.clone(), &mut rng)
            .unwrap_err()
            .to_string()
            .contains("log_std")
    );
    cfg.log_std_min = -4.0;
    cfg.w_kl = f64::NAN;
    assert!(
        ActionRepr::<f32>::new(dims, cfg, &mut rng)
            .unwrap_err()
            .to_string()
            .contains("repr.w_kl")
    );
    let td3 = Td3Config {
        policy_freq: 0,
        ..Td3Config::default()
    };
    assert!(
        Td3::<f32>::new(td3, 4, 6, 6, &mut rng)
            .unwrap_err()
            .to_string()
            .contains("policy_freq")
    );
    let td3 = Td3Config {
        gamma: 1.5,
        ..Td3Config::default()
    };
    assert!(Td3::<f32>::new(td3, 4, 6, 6, &mut rng).is_err());
    assert!(LatentBounds::<f32>::from_samples(Array2::zeros((10, 2)).view(), 0.0).is_err());
}

/// One way to break a config, and the key it must be refused under.
type Break<C> = (fn(&mut C), &'static str);

/// `r` is the typed error naming `key`.
fn refused(r: hyar::Result<()>, key: &str) {
    let e = r.expect_err(key).to_string();
    assert!(e.starts_with(&format!("invalid configuration: {key}: ")), "{key}: {e}");
}

/// Each break applied alone to `start` (to the config itself or a section of it, `part`) is
/// refused under `<prefix>.<key>`.
fn each<C: Clone, S>(
    start: &C,
    breaks: &[Break<S>],
    part: fn(&mut C) -> &mut S,
    check: impl Fn(&C) -> hyar::Result<()>,
    prefix: &str,
) {
    for (bad, key) in breaks {
        let mut c = start.clone();
        bad(part(&mut c));
        refused(check(&c), &format!("{prefix}.{key}"));
    }
}

/// The latent learners' config checks refuse each bad value under its own dotted key, and pass
/// the defaults. (Each `check` line is a rule a user's `--set` can break; a rule that is not
/// applied would let a run start on an unusable value.)
#[test]
fn latent_learner_configs_refuse_each_bad_value_by_its_key() {
    let rsc_bad: [Break<RscConfig>; 3] = [
        (|c| c.threshold_mult = -1.0, "threshold_mult"),
        (|c| c.disc_noise_std = f64::NAN, "disc_noise_std"),
        (|c| c.disc_noise_clip = -0.5, "disc_noise_clip"),
    ];

    DdpgConfig::default().check("ddpg").unwrap();
    let ddpg_bad: [Break<DdpgConfig>; 7] = [
        (|c| c.actor_lr = 0.0, "actor_lr"),
        (|c| c.critic_lr = -1e-3, "critic_lr"),
        (|c| c.actor_clip_norm = f64::NAN, "actor_clip_norm"),
        (|c| c.gamma = 1.5, "gamma"),
        (|c| c.tau_actor = -0.1, "tau_actor"),
        (|c| c.tau_critic = 2.0, "tau_critic"),
        (|c| c.hidden = 0, "hidden"),
    ];
    let ddpg_check = |c: &DdpgConfig| c.check("ddpg");
    let ddpg = DdpgConfig::default();
    each(&ddpg, &ddpg_bad, |c| c, ddpg_check, "ddpg");
    each(&ddpg, &rsc_bad, |c| &mut c.rsc, ddpg_check, "ddpg.rsc");
    // The twin critic is HyAR-DDPG's option: accepted under [ddpg], refused under PADDPG's section.
    let twin = DdpgConfig {
        twin_critic: true,
        ..DdpgConfig::default()
    };
    twin.check("ddpg").unwrap();
    refused(twin.check("paddpg"), "paddpg.twin_critic");
    // TD3's smoothing and delay: options of the twin critic's update, refused by the single critic's.
    let td3_parts = DdpgConfig {
        policy_noise: 0.1,
        noise_clip: 0.3,
        policy_freq: 2,
        ..twin.clone()
    };
    td3_parts.check("ddpg").unwrap();
    let single: [Break<DdpgConfig>; 3] = [
        (|c| c.policy_noise = 0.1, "policy_noise"),
        (|c| c.noise_clip = 0.3, "noise_clip"),
        (|c| c.policy_freq = 2, "policy_freq"),
    ];
    for (set, key) in single {
        let mut c = DdpgConfig::default();
        set(&mut c);
        refused(c.check("ddpg"), &format!("ddpg.{key}"));
    }
    let twin_bad: [Break<DdpgConfig>; 3] = [
        (|c| c.policy_noise = -0.1, "policy_noise"),
        (|c| c.noise_clip = f64::NAN, "noise_clip"),
        (|c| c.policy_freq = 0, "policy_freq"),
    ];
    each(&twin, &twin_bad, |c| c, ddpg_check, "ddpg");

    Td3Config::default().check("td3").unwrap();
    let td3_bad: [Break<Td3Config>; 10] = [
        (|c| c.actor_lr = f64::INFINITY, "actor_lr"),
        (|c| c.critic_lr = 0.0, "critic_lr"),
        (|c| c.actor_clip_norm = -10.0, "actor_clip_norm"),
        (|c| c.gamma = -0.01, "gamma"),
        (|c| c.tau = 1.01, "tau"),
        (|c| c.tau_actor = Some(-1e-3), "tau_actor"),
        (|c| c.policy_noise = -0.1, "policy_noise"),
        (|c| c.noise_clip = f64::NAN, "noise_clip"),
        (|c| c.policy_freq = 0, "policy_freq"),
        (|c| c.hidden = 0, "hidden"),
    ];
    let td3 = Td3Config::default();
    each(&td3, &td3_bad, |c| c, |c: &Td3Config| c.check("td3"), "td3");
    each(
        &td3,
        &rsc_bad,
        |c| &mut c.rsc,
        |c: &Td3Config| c.check("patd3"),
        "patd3.rsc",
    );
    let one_rate = Td3Config {
        tau_actor: Some(1e-3),
        ..Td3Config::default()
    };
    one_rate.check("td3").unwrap();
}

/// The representation's config and sizes refuse each bad value under its `repr.` key (the
/// checks `ActionRepr::new` runs before building anything); the constructors set what they name.
#[test]
fn representation_configs_refuse_each_bad_value_by_its_key() {
    let repr = ReprConfig::default();
    repr.check().unwrap();
    let repr_bad: [Break<ReprConfig>; 15] = [
        (|c| c.embed_dim = 0, "embed_dim"),
        (|c| c.latent_dim = 0, "latent_dim"),
        (|c| c.hidden = 0, "hidden"),
        (|c| c.w_dynamics = -1.0, "w_dynamics"),
        (|c| c.w_reconstruction = f64::NAN, "w_reconstruction"),
        (|c| c.w_kl = -0.5, "w_kl"),
        (|c| c.lr = 0.0, "lr"),
        // The log_std range: each bound finite, and min strictly below max.
        (|c| c.log_std_min = f64::NEG_INFINITY, "log_std_min"),
        (|c| c.log_std_max = f64::INFINITY, "log_std_min"),
        (|c| c.log_std_min = c.log_std_max, "log_std_min"),
        (|c| c.log_std_min = c.log_std_max + 1.0, "log_std_min"),
        (|c| c.batch_size = 0, "batch_size"),
        (|c| c.lsc_range_pct = 0.0, "lsc_range_pct"),
        (|c| c.lsc_range_pct = 100.5, "lsc_range_pct"),
        (|c| c.lsc_samples = 0, "lsc_samples"),
    ];
    each(&repr, &repr_bad, |c| c, ReprConfig::check, "repr");
    let mut edges = repr.clone();
    edges.lsc_range_pct = 100.0;
    edges.log_std_min = edges.log_std_max - 1e-9;
    edges.check().unwrap();

    let sizes = dims(5, 3, 2);
    sizes.check().unwrap();
    let dims_bad: [Break<ReprDims>; 3] = [
        (|d| d.state_dim = 0, "state_dim"),
        (|d| d.num_actions = 0, "num_actions"),
        (|d| d.param_dim = 0, "param_dim"),
    ];
    each(&sizes, &dims_bad, |d| d, ReprDims::check, "repr");

    // X = max_k P_k, with a padded column when no action has parameters.
    assert_eq!(ReprDims::of_env(5, &[2, 0, 3]), dims(5, 3, 3));
    assert_eq!(ReprDims::of_env(4, &[0, 0]), dims(4, 2, 1));
    let sized = ReprConfig::sized(3, 4);
    assert_eq!((sized.embed_dim, sized.latent_dim), (3, 4));
    assert_eq!(
        ReprConfig {
            embed_dim: 6,
            latent_dim: 6,
            ..sized
        },
        ReprConfig::default()
    );
    let paper = ReprConfig::default().with_loss(LossWeights::PAPER);
    assert_eq!(paper.loss(), LossWeights::PAPER);
    assert_ne!(ReprConfig::default().loss(), LossWeights::PAPER);
}

fn toy_batch(rng: &mut Rng, n: usize) -> (Array2<f32>, Vec<usize>, Array2<f32>, Array2<f32>) {
    // s' - s depends on (k, x): action k moves state dim k by 0.5 x.
    let s = Array2::from_shape_fn((n, 3), |_| rng.uniform() as f32 * 2.0 - 1.0);
    let k: Vec<usize> = (0..n).map(|_| rng.below(3)).collect();
    let x = Array2::from_shape_fn((n, 1), |_| rng.uniform() as f32 * 2.0 - 1.0);
    let mut d = Array2::zeros((n, 3));
    for i in 0..n {
        d[[i, k[i]]] = 0.5 * x[[i, 0]];
    }
    (s, k, x, d)
}

#[test]
fn bad_actions_in_a_batch_are_errors_and_nan_loss_is_reported() {
    let mut rng = Rng::new(1);
    let mut repr = ActionRepr::<f32>::new(dims(3, 3, 1), ReprConfig::sized(4, 4), &mut rng).unwrap();
    let (s, mut k, x, d) = toy_batch(&mut rng, 8);
    k[2] = 3;
    let b = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: d.view(),
    };
    let e = repr.train_step(b, &mut rng).unwrap_err().to_string();
    assert!(e.contains("k = 3"), "{e}");
    k[2] = 0;
    let mut xn = x.clone();
    xn[[0, 0]] = f32::NAN;
    let before = repr.encoder.input.w.value.clone();
    let b = ReprBatch {
        s: s.view(),
        k: &k,
        x: xn.view(),
        delta: d.view(),
    };
    let e = repr.train_step(b, &mut rng).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFinite {
                what: "representation loss",
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(repr.encoder.input.w.value, before, "a failed step changes nothing");
    assert_eq!(repr.steps, 0);

    // The TD3 update reports a non-finite critic loss instead of stepping.
    let mut fx = UpdateFixture::<f32>::new(Shape::PLATFORM, 16, 2);
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    fx.batch.r[[3, 0]] = f32::INFINITY;
    let before = fx.agent.nets.critic.q1.net.layers[1].w.value.clone();
    let e = fx
        .agent
        .train(
            &fx.batch,
            Some(Rsc {
                repr: &mut fx.repr,
                bounds: &fx.bounds,
                e_bounds: None,
                d_ref: fx.d_ref,
            }),
            &mut fx.rng,
        )
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFinite {
                what: "critic loss",
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(fx.agent.nets.critic.q1.net.layers[1].w.value, before);
}

#[test]
fn representation_learns_a_toy_dynamics() {
    let mut rng = Rng::new(7);
    let dims = dims(3, 3, 1);
    let mut cfg = ReprConfig::sized(4, 4);
    // Persistent Adam at a larger step: the CODE's sign-SGD 1e-4 learns, but slowly.
    cfg.adam_reset = false;
    cfg.lr = 1e-3;
    let mut repr = ActionRepr::<f32>::new(dims, cfg, &mut rng).unwrap();
    let mut first = None;
    let mut last = 0.0;
    for step in 0..400 {
        let (s, k, x, d) = toy_batch(&mut rng, 64);
        let b = ReprBatch {
            s: s.view(),
            k: &k,
            x: x.view(),
            delta: d.view(),
        };
        let l = repr.train_step(b, &mut rng).unwrap();
        if step < 10 {
            first = Some(first.unwrap_or(0.0) + (l.dynamics + l.reconstruction) / 10.0);
        }
        if step >= 390 {
            last += (l.dynamics + l.reconstruction) / 10.0;
        }
    }
    let first = first.unwrap();
    assert!(last < 0.3 * first, "dyn + rec loss {first} -> {last}");
}

#[test]
fn lsc_pass_bounds_cover_the_central_latent_mass() {
    let mut rng = Rng::new(3);
    let mut repr = ActionRepr::<f32>::new(dims(3, 3, 1), ReprConfig::sized(4, 4), &mut rng).unwrap();
    let (s, k, x, d) = toy_batch(&mut rng, 5000);
    let b = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: d.view(),
    };
    let (bounds, d_ref) = repr.latent_bounds(b, 96.0, &mut rng).unwrap();
    assert!(d_ref > 0.0 && d_ref.is_finite());
    // A fresh encoding of the same data falls inside the bounds about 96 % of the time per dim.
    let z = repr.encode(s.view(), &k, x.view(), &mut rng).unwrap().to_owned();
    for j in 0..4 {
        let inside = z
            .column(j)
            .iter()
            .filter(|&&v| v >= bounds.lower[j] && v <= bounds.upper[j])
            .count();
        let frac = inside as f64 / 5000.0;
        assert!((frac - 0.96).abs() < 0.015, "dim {j}: {frac}");
    }
}

/// The LSC pass goes through the networks in chunks; the bounds and D_ref are those of the
/// whole batch at once (chunk = M), bit for bit, for chunk sizes that split M unevenly.
#[test]
fn lsc_pass_does_not_depend_on_its_chunking() {
    let mut rng = Rng::new(4);
    let repr = ActionRepr::<f32>::new(dims(3, 3, 1), ReprConfig::sized(4, 4), &mut rng).unwrap();
    let (s, k, x, d) = toy_batch(&mut rng, 1000);
    let b = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: d.view(),
    };
    let run = |chunk: usize| {
        let mut r = repr.clone();
        let (bounds, d_ref) = r.latent_bounds_in_chunks(b, 96.0, &mut Rng::new(9), chunk).unwrap();
        (bounds.lower, bounds.upper, d_ref)
    };
    let whole = run(1000);
    for chunk in [7, 128, 256, 999] {
        assert_eq!(run(chunk), whole, "chunk {chunk}");
    }
    // The default chunking too, and a different noise stream does change the result.
    let mut r = repr.clone();
    let (bounds, d_ref) = r.latent_bounds(b, 96.0, &mut Rng::new(9)).unwrap();
    assert_eq!((bounds.lower, bounds.upper, d_ref), whole);
    let mut r = repr.clone();
    assert_ne!(r.latent_bounds(b, 96.0, &mut Rng::new(10)).unwrap().1, whole.2);
}

/// Each input of the representation's entry points, one at a time of another size, is a typed
/// shape error naming the call (a check joined with `&&` instead of `||` would let one through).
#[test]
fn representation_calls_refuse_each_input_of_another_size() {
    let mut rng = Rng::new(2);
    let mut repr = ActionRepr::<f32>::new(dims(3, 3, 1), ReprConfig::sized(4, 4), &mut rng).unwrap();
    let (s, k, x, d) = toy_batch(&mut rng, 8);
    let (s_narrow, x_short, x_wide, d_short, d_narrow) = (
        Array2::<f32>::zeros((8, 2)),
        Array2::<f32>::zeros((7, 1)),
        Array2::<f32>::zeros((8, 2)),
        Array2::<f32>::zeros((7, 3)),
        Array2::<f32>::zeros((8, 2)),
    );
    let good = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: d.view(),
    };
    let bad = [
        ReprBatch {
            s: s_narrow.view(),
            ..good
        },
        ReprBatch {
            x: x_short.view(),
            ..good
        },
        ReprBatch {
            x: x_wide.view(),
            ..good
        },
        ReprBatch {
            delta: d_short.view(),
            ..good
        },
        ReprBatch {
            delta: d_narrow.view(),
            ..good
        },
        ReprBatch { k: &k[..7], ..good },
    ];
    for (i, b) in bad.into_iter().enumerate() {
        let e = repr.train_step(b, &mut rng).unwrap_err().to_string();
        assert!(e.contains("repr batch"), "case {i}: {e}");
        let e = repr.latent_bounds(b, 96.0, &mut rng).unwrap_err().to_string();
        assert!(e.contains("repr batch"), "case {i}: {e}");
    }
    assert_eq!(repr.steps, 0);
    repr.train_step(good, &mut rng).unwrap();

    let bounds = LatentBounds::identity(4);
    let (e, z) = (Array2::<f32>::zeros((8, 4)), Array2::<f32>::zeros((8, 4)));
    let mut k_out = vec![0; 8];
    repr.decode(s.view(), e.view(), z.view(), &bounds, &mut k_out).unwrap();
    let (short, narrow) = (Array2::<f32>::zeros((7, 4)), Array2::<f32>::zeros((8, 3)));
    for (i, (e, z, kn)) in [
        (short.view(), z.view(), 8),
        (narrow.view(), z.view(), 8),
        (e.view(), short.view(), 8),
        (e.view(), narrow.view(), 8),
        (e.view(), z.view(), 7),
    ]
    .into_iter()
    .enumerate()
    {
        let err = repr
            .decode(s.view(), e, z, &bounds, &mut k_out[..kn])
            .unwrap_err()
            .to_string();
        assert!(err.contains("decode"), "case {i}: {err}");
    }
    repr.predict_dynamics(s.view(), &k, z.view(), &bounds).unwrap();
    for z in [short.view(), narrow.view()] {
        let err = repr.predict_dynamics(s.view(), &k, z, &bounds).unwrap_err().to_string();
        assert!(err.contains("predict_dynamics"), "{err}");
    }
    let err = repr.predict_dynamics(s.view(), &k[..7], z.view(), &bounds).unwrap_err();
    assert!(err.to_string().contains("k of length 8"), "{err}");
    let err = repr.encode(s.view(), &k[..7], x.view(), &mut rng).unwrap_err();
    assert!(err.to_string().contains("k of length 8"), "{err}");
}

/// The LSC pass by hand: the bounds are the percentiles of the encoder's sample under the first
/// noise draw, and D_ref is the mean squared error of the dynamics head at a second sample
/// (the same mu and std, the second draw), over every element of delta.
#[test]
fn lsc_pass_by_hand_bounds_the_first_sample_and_scores_the_second() {
    let mut rng = Rng::new(6);
    let mut repr = ActionRepr::<f64>::new(dims(3, 3, 1), ReprConfig::sized(4, 4), &mut rng).unwrap();
    let (s, k, x, d) = toy_batch(&mut rng, 200);
    let (s, x, d) = (s.mapv(f64::from), x.mapv(f64::from), d.mapv(f64::from));
    let b = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: d.view(),
    };
    let mut r = repr.clone();
    let (bounds, d_ref) = r.latent_bounds(b, 90.0, &mut Rng::new(2)).unwrap();

    let mut noise = Rng::new(2);
    let eps1 = Array2::from_shape_fn((200, 4), |_| noise.normal());
    let eps2 = Array2::from_shape_fn((200, 4), |_| noise.normal());
    let e = repr.embedding.squashed().select(ndarray::Axis(0), &k);
    repr.encoder.forward(s.view(), e.view(), x.view(), eps1.view()).unwrap();
    let want = LatentBounds::from_samples(repr.encoder.z(), 90.0).unwrap();
    assert_eq!((&bounds.lower, &bounds.upper), (&want.lower, &want.upper));
    let z2 = &repr.encoder.mu() + &(&repr.encoder.std() * &eps2);
    let d_hat = repr.decoder.forward_dynamics(z2.view(), s.view(), e.view()).unwrap();
    let mse = (&d_hat - &d).mapv(|v| v * v).sum() / (200.0 * 3.0);
    assert!((d_ref - mse).abs() <= 1e-12 * mse, "D_ref {d_ref} against {mse}");
    // Not the first sample's error: the second draw matters.
    let z1 = repr.encoder.z().to_owned();
    let d1 = repr.decoder.forward_dynamics(z1.view(), s.view(), e.view()).unwrap();
    let mse1 = (&d1 - &d).mapv(|v| v * v).sum() / (200.0 * 3.0);
    assert!((d_ref - mse1).abs() > 1e-9 * mse1, "{d_ref} {mse1}");
}

/// A model whose embedding rows are far apart, so nearest-neighbour decoding is unambiguous.
fn separated_repr(rng: &mut Rng) -> ActionRepr<f64> {
    let mut repr = ActionRepr::<f64>::new(dims(2, 3, 1), ReprConfig::sized(2, 2), rng).unwrap();
    repr.embedding.table.value = array![[3.0, 3.0], [-3.0, 3.0], [0.0, -3.0]];
    repr.embedding.refresh();
    repr
}

#[test]
fn rsc_relabels_exactly_the_stale_latents() {
    let mut rng = Rng::new(5);
    let mut repr = separated_repr(&mut rng);
    let n = 4;
    let s = Array2::from_shape_fn((n, 2), |_| rng.uniform() - 0.5);
    let k = vec![0, 1, 2, 0];
    let x = Array2::from_shape_fn((n, 1), |_| rng.uniform() - 0.5);
    // Rows 0 and 2 store an e near their own action's embedding; rows 1 and 3 an e that now
    // decodes to another action.
    let e = array![[0.9, 0.9], [0.9, 0.9], [0.0, -0.9], [-0.9, 0.9]];
    let z = Array2::from_shape_fn((n, 2), |_| rng.uniform() - 0.5);
    let bounds = LatentBounds::new(vec![-2.0, -1.0], vec![2.0, 3.0]).unwrap();
    // Dynamics targets: rows 0 and 1 equal the model's own prediction from the stored z (error
    // 0), rows 2 and 3 are far off.
    let e_tab = {
        let mut t = Array2::zeros((n, 2));
        repr.embedding.gather(&k, t.view_mut());
        t
    };
    let pred = repr
        .decoder
        .forward_dynamics(z.view(), s.view(), e_tab.view())
        .unwrap()
        .to_owned();
    let mut delta = pred.clone();
    delta.slice_mut(s![2.., ..]).mapv_inplace(|v| v + 3.0);
    let cfg = RscConfig::default();
    let mut rl = Relabeler::<f64>::new();
    let batch = RscBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        e: e.view(),
        z: z.view(),
        delta: delta.view(),
    };
    // The expected relabelled z: the whole batch encoded with the noise the relabeller draws
    // after the discrete part's n x d1 draws (the CODE's computation), mapped by the LSC inverse.
    let mut stream = rng.clone();
    for _ in 0..n * 2 {
        stream.normal();
    }
    let z_full = repr.encode(s.view(), &k, x.view(), &mut stream).unwrap().to_owned();
    let mut z_expected = Array2::zeros((n, 2));
    bounds.to_actor(z_full.view(), z_expected.view_mut());
    z_expected.mapv_inplace(|v: f64| v.clamp(-1.0, 1.0));
    rl.relabel(
        &cfg,
        Rsc {
            repr: &mut repr,
            bounds: &bounds,
            e_bounds: None,
            // Rows 0 and 1 miss by exactly 0: any threshold above 0 keeps them, however
            // small (an error of |pred + delta|, say, would not).
            d_ref: 1e-9,
        },
        batch,
        &mut rng,
    )
    .unwrap();
    assert_eq!(rl.stats.discrete_relabelled, 2);
    assert_eq!(rl.stats.continuous_relabelled, 2);
    let (eu, zu) = (rl.e().to_owned(), rl.z().to_owned());
    // Kept rows are untouched.
    assert_eq!(eu.row(0), e.row(0));
    assert_eq!(eu.row(2), e.row(2));
    assert_eq!(zu.slice(s![..2, ..]), z.slice(s![..2, ..]));
    // Relabelled e lie within the clipped noise (0.5) of tanh(E[k]).
    for r in [1, 3] {
        for j in 0..2 {
            assert!((eu[[r, j]] - e_tab[[r, j]]).abs() <= 0.5 + 1e-12);
            assert!(eu[[r, j]].abs() <= 1.0);
        }
    }
    // Relabelled z: the encoder's latent mapped to actor space by the LSC inverse, clamped;
    // only the stale rows are encoded, so the sums differ from the whole-batch pass in rounding.
    for r in [2, 3] {
        assert_ne!(zu.row(r), z.row(r));
        for j in 0..2 {
            assert!(
                (zu[[r, j]] - z_expected[[r, j]]).abs() < 1e-12,
                "row {r}: {zu} vs {z_expected}"
            );
        }
    }
    // With RSC off, nothing changes.
    let off = RscConfig { enabled: false, ..cfg };
    rl.relabel(
        &off,
        Rsc {
            repr: &mut repr,
            bounds: &bounds,
            e_bounds: None,
            d_ref: 0.01,
        },
        batch,
        &mut rng,
    )
    .unwrap();
    assert_eq!(rl.e(), e.view());
    assert_eq!(rl.z(), z.view());
}

/// RSC's continuous test compares the per-state-dimension mean of the squared dynamics error
/// with threshold_mult * D_ref (algorithms spec 5, step 7), not its sum: with two state
/// dimensions, an error of 0.2 in each (mean 0.04, sum 0.08) stays under 5 * 0.01, one of
/// 0.25 (mean 0.0625) does not. A batch whose sizes disagree is refused, whichever one is off.
#[test]
fn rsc_thresholds_the_mean_squared_error_per_state_dimension() {
    let mut rng = Rng::new(9);
    let mut repr = separated_repr(&mut rng);
    let n = 3;
    let s = Array2::from_shape_fn((n, 2), |_| rng.uniform() - 0.5);
    let k = vec![0, 1, 2];
    let x = Array2::from_shape_fn((n, 1), |_| rng.uniform() - 0.5);
    // Every stored e is its own action's, so only the continuous part can relabel.
    let e = array![[0.9, 0.9], [-0.9, 0.9], [0.0, -0.9]];
    let z = Array2::from_shape_fn((n, 2), |_| rng.uniform() - 0.5);
    let bounds = LatentBounds::new(vec![-2.0, -1.0], vec![2.0, 3.0]).unwrap();
    let mut e_tab = Array2::zeros((n, 2));
    repr.embedding.gather(&k, e_tab.view_mut());
    let mut delta = repr
        .decoder
        .forward_dynamics(z.view(), s.view(), e_tab.view())
        .unwrap()
        .to_owned();
    // Row 0 exact, row 1 off by 0.2 in both dimensions, row 2 by 0.25.
    for (r, off) in [(1, 0.2), (2, 0.25)] {
        delta.row_mut(r).mapv_inplace(|v| v + off);
    }
    let batch = RscBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        e: e.view(),
        z: z.view(),
        delta: delta.view(),
    };
    let mut rl = Relabeler::<f64>::new();
    fn ctx<'a>(repr: &'a mut ActionRepr<f64>, bounds: &'a LatentBounds<f64>) -> Rsc<'a, f64> {
        Rsc {
            repr,
            bounds,
            e_bounds: None,
            d_ref: 0.01,
        }
    }
    rl.relabel(&RscConfig::default(), ctx(&mut repr, &bounds), batch, &mut rng)
        .unwrap();
    assert_eq!(rl.stats.discrete_relabelled, 0);
    assert_eq!(
        rl.stats.continuous_relabelled, 1,
        "only the row whose mean error passes 0.05"
    );
    let zu = rl.z().to_owned();
    assert_eq!(zu.slice(s![..2, ..]), z.slice(s![..2, ..]));
    assert_ne!(zu.row(2), z.row(2));

    // Each size alone off: k short, e or z a row short, z a column short.
    let short_k = [0usize, 1];
    let short = z.slice(s![..2, ..]);
    let narrow = z.slice(s![.., ..1]);
    let e_short = e.slice(s![..2, ..]);
    let bad = [
        RscBatch { k: &short_k, ..batch },
        RscBatch { e: e_short, ..batch },
        RscBatch { z: short, ..batch },
        RscBatch { z: narrow, ..batch },
    ];
    for (i, b) in bad.into_iter().enumerate() {
        let e = rl
            .relabel(&RscConfig::default(), ctx(&mut repr, &bounds), b, &mut rng)
            .unwrap_err();
        assert!(e.to_string().contains("rsc batch"), "case {i}: {e}");
    }
}

#[test]
fn decode_maps_latents_through_lsc_and_nearest_embedding() {
    let mut rng = Rng::new(9);
    let mut repr = separated_repr(&mut rng);
    let s = array![[0.1, -0.2], [0.3, 0.4]];
    let e = array![[-0.8, 0.9], [0.1, -0.7]];
    let za = array![[1.0, -1.0], [0.0, 0.0]];
    let bounds = LatentBounds::new(vec![-2.0, -1.0], vec![2.0, 3.0]).unwrap();
    let mut k = [9, 9];
    let x = repr
        .decode(s.view(), e.view(), za.view(), &bounds, &mut k)
        .unwrap()
        .to_owned();
    assert_eq!(k, [1, 2]);
    // Same as decoding the mapped latent z = za * half + mid directly.
    let z = array![[2.0, -1.0], [0.0, 1.0]];
    let mut e_tab = Array2::zeros((2, 2));
    repr.embedding.gather(&k, e_tab.view_mut());
    let direct = repr
        .decoder
        .forward_recon(z.view(), s.view(), e_tab.view())
        .unwrap()
        .to_owned();
    assert_eq!(x, direct);
    assert!(x.iter().all(|v| v.abs() < 1.0));
}

#[test]
fn predicted_dynamics_are_the_dynamics_head_at_the_decoded_action() {
    // The t-SNE's colouring: delta_hat at (LSC map of z_actor, s, tanh(E[k])). A prediction
    // at the unmapped z, or at another action's embedding, differs.
    let mut rng = Rng::new(11);
    let mut repr = separated_repr(&mut rng);
    let s = array![[0.1, -0.2], [0.3, 0.4]];
    let za = array![[1.0, -1.0], [0.5, 0.25]];
    let bounds = LatentBounds::new(vec![-2.0, -1.0], vec![2.0, 3.0]).unwrap();
    let k = [1, 2];
    let got = repr
        .predict_dynamics(s.view(), &k, za.view(), &bounds)
        .unwrap()
        .to_owned();
    assert_eq!(got.dim(), (2, 2));
    let z = array![[2.0, -1.0], [1.0, 1.5]];
    let mut e_tab = Array2::zeros((2, 2));
    repr.embedding.gather(&k, e_tab.view_mut());
    repr.decoder.forward(z.view(), s.view(), e_tab.view()).unwrap();
    assert_eq!(got, repr.decoder.dynamics().to_owned());
    let unmapped = repr
        .predict_dynamics(s.view(), &k, za.view(), &LatentBounds::identity(2))
        .unwrap()
        .to_owned();
    assert_ne!(got, unmapped);
    let other = repr
        .predict_dynamics(s.view(), &[0, 0], za.view(), &bounds)
        .unwrap()
        .to_owned();
    assert_ne!(got, other);
    let e = repr
        .predict_dynamics(s.view(), &[1], za.view(), &bounds)
        .unwrap_err()
        .to_string();
    assert!(e.contains("k of length 2"), "{e}");
    let e = repr
        .predict_dynamics(s.view(), &k, array![[1.0], [0.0]].view(), &bounds)
        .unwrap_err()
        .to_string();
    assert!(e.contains("predict_dynamics"), "{e}");
}

#[test]
fn same_seed_same_updates_different_seed_differs() {
    let run = |seed| {
        let mut fx = UpdateFixture::<f32>::new(Shape::PLATFORM, 32, seed);
        for _ in 0..6 {
            fx.step();
        }
        let mut v = Vec::new();
        fx.agent.nets.actor.visit(&mut |p| v.extend(p.value.iter().copied()));
        fx.agent.nets.critic.visit(&mut |p| v.extend(p.value.iter().copied()));
        fx.repr.visit(&mut |p| v.extend(p.value.iter().copied()));
        v
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
}

#[test]
fn td3_update_moves_the_critic_towards_its_targets() {
    // A fixed batch with reward 0.5 and terminal next states: Q1 and Q2 must approach 0.5.
    let mut fx = UpdateFixture::<f32>::new(Shape::PLATFORM, 64, 4);
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    fx.batch.r.fill(0.5);
    fx.batch.not_done.fill(0.0);
    let batch: LatentBatch<f32> = fx.batch.clone();
    let mut losses = Vec::new();
    for _ in 0..200 {
        let st = fx
            .agent
            .train(
                &batch,
                Some(Rsc {
                    repr: &mut fx.repr,
                    bounds: &fx.bounds,
                    e_bounds: None,
                    d_ref: fx.d_ref,
                }),
                &mut fx.rng,
            )
            .unwrap();
        losses.push(st.critic_loss);
    }
    assert!(losses[199] < 0.01 * losses[0], "{} -> {}", losses[0], losses[199]);
}

/// A three-row batch (actions 0, 1, 2) whose dynamics targets are the model's own predictions
/// from z = 0, so only the discrete part of RSC can relabel.
struct DiscreteCase {
    s: Array2<f64>,
    k: Vec<usize>,
    x: Array2<f64>,
    z: Array2<f64>,
    delta: Array2<f64>,
    e_tab: Array2<f64>,
}

impl DiscreteCase {
    fn new(repr: &mut ActionRepr<f64>, rng: &mut Rng) -> Self {
        let n = 3;
        let s = Array2::from_shape_fn((n, 2), |_| rng.uniform() - 0.5);
        let k = vec![0, 1, 2];
        let x = Array2::from_shape_fn((n, 1), |_| rng.uniform() - 0.5);
        let z = Array2::zeros((n, 2));
        let mut e_tab = Array2::zeros((n, 2));
        repr.embedding.gather(&k, e_tab.view_mut());
        let delta = repr
            .decoder
            .forward_dynamics(z.view(), s.view(), e_tab.view())
            .unwrap()
            .to_owned();
        DiscreteCase {
            s,
            k,
            x,
            z,
            delta,
            e_tab,
        }
    }

    /// RSC with identity z bounds, D_ref 1 and the given e bounds on stored latents `e`, noise
    /// from `seed`: (discrete relabels, the e the critic would regress on).
    fn relabel_e(
        &self,
        repr: &mut ActionRepr<f64>,
        e: &Array2<f64>,
        e_bounds: Option<&LatentBounds<f64>>,
        seed: u64,
    ) -> (usize, Array2<f64>) {
        self.relabel_e_with(repr, e, e_bounds, &RscConfig::default(), seed)
    }

    /// `relabel_e` under the RSC settings `cfg`.
    fn relabel_e_with(
        &self,
        repr: &mut ActionRepr<f64>,
        e: &Array2<f64>,
        e_bounds: Option<&LatentBounds<f64>>,
        cfg: &RscConfig,
        seed: u64,
    ) -> (usize, Array2<f64>) {
        let mut rl = Relabeler::<f64>::new();
        let batch = RscBatch {
            s: self.s.view(),
            k: &self.k,
            x: self.x.view(),
            e: e.view(),
            z: self.z.view(),
            delta: self.delta.view(),
        };
        let zb = LatentBounds::identity(2);
        let ctx = Rsc {
            repr,
            bounds: &zb,
            e_bounds,
            d_ref: 1.0,
        };
        rl.relabel(cfg, ctx, batch, &mut Rng::new(seed)).unwrap();
        (rl.stats.discrete_relabelled, rl.e().to_owned())
    }
}

/// RSC's discrete relabel (algorithms spec 5, steps 1-4) draw for draw: a relabelled e is
/// e_k + clip(N(0, 1) * disc_noise_std, +-disc_noise_clip), clamped to [-1, 1], with one draw
/// per element of every row (kept rows too) in row order. Bounds on |e - e_k| alone cannot see
/// the noise's scale, its sign or a clip that always binds; this asks for the exact values, at
/// the CODE's noise (where the clip never binds) and at a wide one where it does.
#[test]
fn rsc_relabelled_e_is_the_embedding_plus_its_own_clipped_draws() {
    let mut rng = Rng::new(12);
    let mut repr = separated_repr(&mut rng);
    let case = DiscreteCase::new(&mut repr, &mut rng);
    // Every stored e decodes to action 0: rows 1 and 2 are relabelled.
    let e = Array2::from_elem((3, 2), 0.9);
    let wide = RscConfig {
        disc_noise_std: 2.0,
        disc_noise_clip: 0.3,
        ..RscConfig::default()
    };
    for (cfg, seed, binds) in [(RscConfig::default(), 4, false), (wide, 5, true)] {
        let (relabelled, e_new) = case.relabel_e_with(&mut repr, &e, None, &cfg, seed);
        assert_eq!(relabelled, 2);
        let mut stream = Rng::new(seed);
        let mut clipped = 0;
        for r in 0..3 {
            for j in 0..2 {
                let raw = stream.normal() * cfg.disc_noise_std;
                let noise = raw.clamp(-cfg.disc_noise_clip, cfg.disc_noise_clip);
                clipped += usize::from(noise != raw);
                let want = match r {
                    0 => e[[0, j]],
                    _ => (case.e_tab[[r, j]] + noise).clamp(-1.0, 1.0),
                };
                assert_eq!(e_new[[r, j]], want, "std {}: row {r}, dim {j}", cfg.disc_noise_std);
            }
        }
        assert_eq!(
            clipped > 0,
            binds,
            "std {}: {clipped} draws clipped",
            cfg.disc_noise_std
        );
    }
}

#[test]
fn rsc_with_lsc_on_e_maps_the_stored_e_before_the_nearest_check() {
    // The PAPER's variant (repr.lsc_rescale_e): stored e are actor-space values that LSC maps
    // into the embedding range. With e bounds centred on action r's embedding, a stored e of 0
    // decodes to action r: for every r exactly row r keeps its e and the others are relabelled
    // (read unmapped, e = 0 would decode to one fixed action whatever the bounds).
    let mut rng = Rng::new(6);
    let mut repr = separated_repr(&mut rng);
    let case = DiscreteCase::new(&mut repr, &mut rng);
    let (n, e_tab) = (3, &case.e_tab);
    let relabelled = |e_bounds: Option<&LatentBounds<f64>>, e: &Array2<f64>, repr: &mut ActionRepr<f64>| {
        case.relabel_e(repr, e, e_bounds, 1)
    };
    for r in 0..n {
        // Bounds centred on row r's embedding, half-width 0.05: actor-space 0 maps onto it.
        let c = e_tab.row(r);
        let eb = LatentBounds::new(vec![c[0] - 0.05, c[1] - 0.05], vec![c[0] + 0.05, c[1] + 0.05]).unwrap();
        let zeros = Array2::<f64>::zeros((n, 2));
        let (mapped, e_used) = relabelled(Some(&eb), &zeros, &mut repr);
        // Only row r's stored e (0 -> its own embedding) survives under these bounds; the
        // relabelled rows hold actor-space values again (clamped to [-1, 1]).
        assert_eq!(mapped, n - 1, "row {r}");
        assert_eq!(e_used.row(r), zeros.row(r));
        assert!(e_used.iter().all(|v| v.abs() <= 1.0));
    }
    // Identity bounds on e are the same as no mapping, bit for bit.
    let e = Array2::from_shape_fn((n, 2), |_| rng.uniform() * 2.0 - 1.0);
    let (a, ea) = relabelled(None, &e, &mut repr);
    let (b, eb) = relabelled(Some(&LatentBounds::identity(2)), &e, &mut repr);
    assert_eq!((a, ea), (b, eb));
}

/// Under LSC on e with tanh rows, a relabelled e is e_k + noise clamped to the rows' own
/// [-1, 1] and then mapped to the actor's space: exactly, with draws that push rows at
/// +-tanh(3) past both ends of that range (a one-sided or missing clamp would show there).
#[test]
fn rsc_with_lsc_on_e_clamps_tanh_rows_at_both_ends_before_the_map() {
    let mut rng = Rng::new(9);
    let mut repr = separated_repr(&mut rng);
    let case = DiscreteCase::new(&mut repr, &mut rng);
    // Bounds [-2, 2] per dim (mid 0, half 2): the stored 0.9 maps to 1.8, nearest to action 0,
    // so rows 1 and 2 are relabelled; a clamped latent v arrives as v / 2, inside [-1, 1].
    let eb = LatentBounds::new(vec![-2.0, -2.0], vec![2.0, 2.0]).unwrap();
    let e = Array2::from_elem((3, 2), 0.9);
    let wide = RscConfig {
        disc_noise_std: 2.0,
        disc_noise_clip: 0.3,
        ..RscConfig::default()
    };
    let (mut low, mut high) = (0, 0);
    for seed in 0..6 {
        let (relabelled, e_new) = case.relabel_e_with(&mut repr, &e, Some(&eb), &wide, seed);
        assert_eq!(relabelled, 2, "seed {seed}");
        let mut stream = Rng::new(seed);
        for r in 0..3 {
            for j in 0..2 {
                let noise = (stream.normal() * wide.disc_noise_std).clamp(-0.3, 0.3);
                let raw = case.e_tab[[r, j]] + noise;
                let want = match r {
                    0 => e[[0, j]],
                    _ => raw.clamp(-1.0, 1.0) / 2.0,
                };
                low += usize::from(r > 0 && raw < -1.0);
                high += usize::from(r > 0 && raw > 1.0);
                assert_eq!(e_new[[r, j]], want, "seed {seed}: row {r}, dim {j}");
            }
        }
    }
    assert!(low > 0 && high > 0, "draws past -1: {low}, past 1: {high}");
}

#[test]
fn raw_embedding_rows_decode_and_relabel_in_their_own_range() {
    // The PAPER's raw rows (repr.embedding_tanh = false): rows at +-3 are used as they are, so
    // a stored e decodes by distance to the raw rows, and a relabelled e (row + noise) is
    // brought into the actor's [-1, 1] only at the end: clamped directly without LSC on e, or
    // mapped through the e bounds and then clamped.
    let mut rng = Rng::new(8);
    let dims = dims(2, 3, 1);
    let mut cfg = ReprConfig::sized(2, 2);
    cfg.embedding_tanh = false;
    let mut repr = ActionRepr::<f64>::new(dims, cfg, &mut rng).unwrap();
    repr.embedding.table.value = array![[3.0, 3.0], [-3.0, 3.0], [0.0, -3.0]];
    repr.embedding.refresh();
    assert_eq!(repr.embedding.squashed(), repr.embedding.table.value);
    let mut k_near = [9; 2];
    repr.embedding
        .nearest(array![[2.0, 2.5], [0.2, -2.0]].view(), &mut k_near);
    assert_eq!(k_near, [0, 2]);

    let n = 3;
    let case = DiscreteCase::new(&mut repr, &mut rng);
    // Every stored e decodes to action 0, so rows 1 and 2 are relabelled.
    let e = Array2::from_elem((n, 2), 0.9);
    let run = |e_bounds: Option<&LatentBounds<f64>>, repr: &mut ActionRepr<f64>| case.relabel_e(repr, &e, e_bounds, 2);
    // No LSC on e: row + noise (|noise| <= 0.5) saturates at the actor's bounds where the
    // row is +-3, and is the noise itself where the row is 0.
    let (n_relabelled, e_new) = run(None, &mut repr);
    assert_eq!(n_relabelled, 2);
    assert_eq!(e_new.row(0), e.row(0));
    assert_eq!(e_new.row(1), array![-1.0, 1.0]);
    let noise = e_new[[2, 0]];
    assert!(noise.abs() <= 0.5 && noise != 0.0, "{noise}");
    assert_eq!(e_new[[2, 1]], -1.0);
    // LSC on e with bounds [-3, 3] per dim (mid 0, half 3): the stored 0.9 maps to 2.7 and still
    // decodes to action 0; the relabelled e is (row + noise) / 3, clamped only after the map,
    // so the same noise (same stream) arrives divided by 3 instead of saturating.
    let eb = LatentBounds::new(vec![-3.0, -3.0], vec![3.0, 3.0]).unwrap();
    let (n_mapped, e_mapped) = run(Some(&eb), &mut repr);
    assert_eq!(n_mapped, 2);
    assert_eq!(e_mapped.row(0), e.row(0));
    assert_eq!(e_mapped[[2, 0]], noise / 3.0);
    assert!(e_mapped.iter().all(|v| v.abs() <= 1.0));
}

/// `visit_pair` meets every tensor of a module beside its twin, so a hard (or soft) update
/// copies the whole module: after `hard_update(a, b)` every tensor of `a` is `b`'s.
fn copies_every_tensor<M: Module<f64>>(mut a: M, b: &M, what: &str) {
    let values = |m: &M| {
        let mut v = Vec::new();
        m.visit(&mut |p| v.push(p.value.clone()));
        v
    };
    let before = values(&a);
    let want = values(b);
    assert!(
        before.len() > 2 && before != want,
        "{what}: two different modules to start from"
    );
    let mut pairs = 0;
    a.visit_pair(b, &mut |_, _| pairs += 1);
    assert_eq!(pairs, want.len(), "{what}: visit_pair meets every tensor");
    hyar::nn::hard_update(&mut a, b);
    assert_eq!(values(&a), want, "{what}");
}

#[test]
fn hard_updates_copy_every_tensor_of_the_representation() {
    use hyar::repr::decoder::Decoder;
    use hyar::repr::encoder::Encoder;
    use hyar::repr::{DynamicsHead, Fusion};
    for fusion in [Fusion::Product, Fusion::Concat] {
        for head in [DynamicsHead::Cascaded, DynamicsHead::Parallel] {
            let dims = dims(5, 3, 2);
            let mut cfg = ReprConfig::sized(4, 4);
            cfg.hidden = 16;
            cfg.fusion = fusion;
            cfg.dynamics_head = head;
            let (mut r0, mut r1) = (Rng::new(1), Rng::new(2));
            let what = format!("{fusion:?} {head:?}");
            copies_every_tensor(
                Encoder::<f64>::new(&dims, &cfg, &mut r0).unwrap(),
                &Encoder::<f64>::new(&dims, &cfg, &mut r1).unwrap(),
                &format!("encoder {what}"),
            );
            copies_every_tensor(
                Decoder::<f64>::new(&dims, &cfg, &mut r0).unwrap(),
                &Decoder::<f64>::new(&dims, &cfg, &mut r1).unwrap(),
                &format!("decoder {what}"),
            );
        }
    }
}

/// The sizes of a representation: observation width, discrete actions K, parameter width X.
fn dims(state_dim: usize, num_actions: usize, param_dim: usize) -> ReprDims {
    ReprDims {
        state_dim,
        num_actions,
        param_dim,
    }
}

/// Values of every tensor of a module, in its visiting order.
fn tensors<M: Module<f64>>(m: &M) -> Vec<Array2<f64>> {
    let mut out = Vec::new();
    m.visit(&mut |p| out.push(p.value.clone()));
    out
}

/// With `tau_actor` set (a twin-critic HyAR-DDPG on Goal or Hard Goal, whose CODE rates
/// differ), the actor's target follows the actor at that rate and the critics' targets follow
/// the critics at `tau`: target' = rate online' + (1 - rate) target, tensor by tensor.
#[test]
fn td3_soft_updates_the_actor_target_at_its_own_rate() {
    let mut fx = UpdateFixture::<f64>::new(Shape::PLATFORM, 32, 5);
    fx.agent.cfg.policy_freq = 1;
    fx.agent.cfg.tau = 0.25;
    fx.agent.cfg.tau_actor = Some(0.5);
    let (actor_t, critic_t) = (
        tensors(&fx.agent.nets.actor_target),
        tensors(&fx.agent.nets.critic_target),
    );
    fx.step();
    targets_soft_updated(&fx.agent.nets, (0.5, &actor_t), (0.25, &critic_t));
}

/// Each target tensor moved to rate online + (1 - rate) its old value (and moved at all): the
/// actor's at the first rate from `actor`'s old tensors, the critics' at the second.
fn targets_soft_updated<C: Module<f64>>(
    nets: &ActorCritic<f64, C>,
    actor: (f64, &[Array2<f64>]),
    critic: (f64, &[Array2<f64>]),
) {
    let actor_now = (tensors(&nets.actor), tensors(&nets.actor_target));
    let critic_now = (tensors(&nets.critic), tensors(&nets.critic_target));
    for (name, (rate, old), (online, new)) in [("actor", actor, actor_now), ("critic", critic, critic_now)] {
        for ((o, w), n) in old.iter().zip(&online).zip(&new) {
            let want = w * rate + o * (1.0 - rate);
            let err = (&want - n).iter().fold(0.0f64, |e, v| e.max(v.abs()));
            assert!(err < 1e-15, "{name} target: {err}");
            assert!((n - o).iter().any(|v| v.abs() > 1e-6), "{name} target moved");
        }
    }
}

/// HyAR-DDPG's learner over the fixture's representation and buffer (the CODE's DDPG settings).
fn ddpg_fixture<T: Float>(seed: u64, batch: usize) -> (UpdateFixture<T>, Ddpg<T>) {
    let fx = UpdateFixture::<T>::new(Shape::PLATFORM, batch, seed);
    let s = Shape::PLATFORM;
    let ddpg = Ddpg::new(
        DdpgConfig::default(),
        s.state_dim,
        s.embed_dim,
        s.latent_dim,
        &mut Rng::new(seed + 100),
    )
    .unwrap();
    (fx, ddpg)
}

/// `n` DDPG training calls on one fixed batch (reward 0.5, terminal next states): each call's
/// critic loss and the actor's mean Q(s, mu(s)).
fn ddpg_fit<T: Float>(fx: &mut UpdateFixture<T>, ddpg: &mut Ddpg<T>, n: usize) -> (Vec<f64>, Vec<f64>) {
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    fx.batch.r.fill(T::from_f64(0.5));
    fx.batch.not_done.fill(T::zero());
    let batch = fx.batch.clone();
    let (mut losses, mut qs) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let rsc = Rsc {
            repr: &mut fx.repr,
            bounds: &fx.bounds,
            e_bounds: None,
            d_ref: fx.d_ref,
        };
        let st = ddpg.train(&batch, Some(rsc), &mut fx.rng).unwrap();
        losses.push(st.critic_loss);
        qs.push(-st.actor_loss.expect("DDPG steps its actor at every update"));
    }
    (losses, qs)
}

#[test]
fn ddpg_update_moves_the_critic_towards_its_targets_and_the_actor_up_its_q() {
    // Reward 0.5 with terminal next states: the critic's loss falls towards 0. In f32, the
    // precision runs train in (and a quarter of the time f64 took: 600 updates).
    let (mut fx, mut ddpg) = ddpg_fixture::<f32>(6, 64);
    let (losses, _) = ddpg_fit(&mut fx, &mut ddpg, 300);
    assert!(losses[299] < 0.01 * losses[0], "{} -> {}", losses[0], losses[299]);
    assert_eq!(ddpg.nets.iterations, 300);
    // With the critic frozen (a learning rate of 1e-12), only the actor moves: its Q(s, mu(s))
    // under the fixed critic must rise.
    let (mut fx, mut ddpg) = ddpg_fixture::<f32>(6, 64);
    ddpg.nets.critic_opt = hyar::nn::Adam::new(1e-12).unwrap();
    let (_, qs) = ddpg_fit(&mut fx, &mut ddpg, 300);
    assert!(
        qs[299] > qs[0] + 0.05,
        "the actor climbs its critic: {} -> {}",
        qs[0],
        qs[299]
    );
}

#[test]
fn ddpg_soft_updates_actor_and_critic_targets_at_their_own_rates() {
    let (mut fx, mut ddpg) = ddpg_fixture::<f64>(7, 32);
    ddpg.cfg.tau_actor = 0.5;
    ddpg.cfg.tau_critic = 0.25;
    let (actor_t, critic_t) = (tensors(&ddpg.nets.actor_target), tensors(&ddpg.nets.critic_target));
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    let rsc = Rsc {
        repr: &mut fx.repr,
        bounds: &fx.bounds,
        e_bounds: None,
        d_ref: fx.d_ref,
    };
    ddpg.train(&fx.batch, Some(rsc), &mut fx.rng).unwrap();
    targets_soft_updated(&ddpg.nets, (0.5, &actor_t), (0.25, &critic_t));
}

#[test]
fn ddpg_critic_loss_is_the_bootstrapped_target_by_hand() {
    // y = r + gamma (1 - done) Q'(s', actor'(s')), loss = MSE(Q(s, a), y) on the stored a = [e | z]
    // (no RSC), recomputed from copies of the networks taken before the update; the fixture's
    // batch mixes terminal and non-terminal next states.
    let (mut fx, mut ddpg) = ddpg_fixture::<f64>(11, 32);
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    let b = fx.batch.clone();
    assert!(
        b.not_done.iter().any(|&d| d == 1.0),
        "some next states are not terminal"
    );
    let mut nets = ddpg.nets.clone();
    let a_next = nets.actor_target.forward(b.s_next.view()).unwrap().to_owned();
    let qn = nets
        .critic_target
        .forward(b.s_next.view(), a_next.view())
        .unwrap()
        .to_owned();
    let gamma = ddpg.cfg.gamma;
    let y = Array2::from_shape_fn((b.len(), 1), |(i, _)| {
        b.r[[i, 0]] + b.not_done[[i, 0]] * gamma * qn[[i, 0]]
    });
    let a = ndarray::concatenate(ndarray::Axis(1), &[b.e.view(), b.z.view()]).unwrap();
    let q = nets.critic.forward(b.s.view(), a.view()).unwrap().to_owned();
    let want = (&q - &y).mapv(|d| d * d).mean().unwrap();
    let got = ddpg.train(&b, None, &mut fx.rng).unwrap().critic_loss;
    assert!(
        (got - want).abs() <= 1e-12 * (1.0 + want),
        "critic loss {got}, by hand {want}"
    );
}

/// The twin-critic profile's TD3 carries every DDPG setting over and turns TD3's own extras off.
#[test]
fn twin_critic_ddpg_is_the_latent_td3_with_its_settings() {
    let ddpg = DdpgConfig {
        hidden: 64,
        actor_lr: 2e-4,
        critic_lr: 3e-3,
        gamma: 0.95,
        tau_actor: 1e-3,
        tau_critic: 5e-3,
        actor_clip_norm: 2.0,
        actor_update: ActorUpdate::Dpg,
        rsc: RscConfig {
            threshold_mult: 4.0,
            ..RscConfig::default()
        },
        twin_critic: true,
        policy_noise: 0.15,
        noise_clip: 0.4,
        policy_freq: 3,
    };
    let want = Td3Config {
        hidden: 64,
        actor_lr: 2e-4,
        critic_lr: 3e-3,
        gamma: 0.95,
        tau: 5e-3,
        tau_actor: Some(1e-3),
        policy_noise: 0.15,
        noise_clip: 0.4,
        policy_freq: 3,
        clipped_double_q: true,
        actor_clip_norm: 2.0,
        actor_update: ActorUpdate::Dpg,
        rsc: ddpg.rsc,
    };
    assert_eq!(ddpg.as_twin_td3(), want);
    // Where the two rates agree, one rate serves both, as in a plain [td3] section.
    let one_rate = DdpgConfig {
        tau_actor: 5e-3,
        ..ddpg.clone()
    };
    assert_eq!(one_rate.as_twin_td3().tau_actor, None);
    // By default DDPG's: no smoothing, the actor stepped at every update (TD3's clip kept).
    let plain = DdpgConfig {
        twin_critic: true,
        ..DdpgConfig::default()
    }
    .as_twin_td3();
    let td3 = Td3Config::default();
    assert_eq!(
        (plain.policy_noise, plain.noise_clip, plain.policy_freq),
        (0.0, td3.noise_clip, 1)
    );
}

/// A learner read back from a checkpoint (its gradient buffers are not stored) trains on exactly
/// as the one that was saved, once `restore_grads` has rebuilt them.
#[test]
fn latent_learners_restored_from_a_checkpoint_train_on_as_before() {
    fn same(a: Vec<Array2<f64>>, b: Vec<Array2<f64>>, what: &str) {
        assert!(!a.is_empty() && a == b, "{what} differs after the restored update");
    }
    let (mut fx, mut ddpg) = ddpg_fixture::<f64>(9, 32);
    ddpg_fit(&mut fx, &mut ddpg, 3);
    let mut back: Ddpg<f64> = postcard::from_bytes(&postcard::to_allocvec(&ddpg).unwrap()).unwrap();
    back.restore_grads();
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    let (mut r1, mut r2) = (fx.rng.clone(), fx.rng.clone());
    ddpg.train(&fx.batch, None, &mut r1).unwrap();
    back.train(&fx.batch, None, &mut r2).unwrap();
    same(tensors(&ddpg.nets.actor), tensors(&back.nets.actor), "DDPG actor");
    same(tensors(&ddpg.nets.critic), tensors(&back.nets.critic), "DDPG critic");

    let mut fx = UpdateFixture::<f64>::new(Shape::PLATFORM, 32, 10);
    for _ in 0..3 {
        fx.step();
    }
    let mut back: Td3<f64> = postcard::from_bytes(&postcard::to_allocvec(&fx.agent).unwrap()).unwrap();
    back.restore_grads();
    fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
    let (mut r1, mut r2) = (fx.rng.clone(), fx.rng.clone());
    // Two calls: the second takes TD3's delayed actor step.
    for _ in 0..2 {
        fx.agent.train(&fx.batch, None, &mut r1).unwrap();
        back.train(&fx.batch, None, &mut r2).unwrap();
    }
    same(tensors(&fx.agent.nets.actor), tensors(&back.nets.actor), "TD3 actor");
    same(
        tensors(&fx.agent.nets.critic),
        tensors(&back.nets.critic),
        "TD3 critics",
    );
}

#[test]
fn td3_critic_loss_is_the_clipped_double_q_target_by_hand() {
    // Eq. 7: y = r + gamma (1 - done) min(Q1', Q2')(s', clip(actor'(s') + eps, -1, 1)) with the
    // smoothing noise eps = clip(N(0, 1) * policy_noise, +-noise_clip) drawn per element in row
    // order (without RSC, the update's first draws), loss = MSE(Q1(s, a), y) + MSE(Q2(s, a), y)
    // on the stored a = [e | z], recomputed from copies of the networks taken before the update.
    // No noise, the CODE's (the clip never binds), and a wide one where it does; without the
    // clipped double Q (`clipped_double_q = false`) the target is Q1' alone.
    for (policy_noise, binds, cdq) in [
        (0.0, false, true),
        (0.1, false, true),
        (2.0, true, true),
        (0.1, false, false),
    ] {
        let mut fx = UpdateFixture::<f64>::new(Shape::PLATFORM, 32, 8);
        fx.agent.cfg.policy_noise = policy_noise;
        fx.agent.cfg.clipped_double_q = cdq;
        let clip = fx.agent.cfg.noise_clip;
        fx.replay.sample(&mut fx.rng, &mut fx.batch).unwrap();
        let b = fx.batch.clone();
        let mut nets = fx.agent.nets.clone();
        let mut stream = fx.rng.clone();
        let mut clipped = 0;
        let a_next = nets.actor_target.forward(b.s_next.view()).unwrap().mapv(|v| {
            let raw = stream.normal() * policy_noise;
            let noise = raw.clamp(-clip, clip);
            clipped += usize::from(noise != raw);
            (v + noise).clamp(-1.0, 1.0)
        });
        assert_eq!(clipped > 0, binds, "noise {policy_noise}: {clipped} draws clipped");
        assert!(
            a_next.iter().any(|v| v.abs() < 0.9),
            "the actor's targets are not all at the bounds"
        );
        let q1n = nets
            .critic_target
            .q1
            .forward(b.s_next.view(), a_next.view())
            .unwrap()
            .to_owned();
        let q2n = nets
            .critic_target
            .q2
            .forward(b.s_next.view(), a_next.view())
            .unwrap()
            .to_owned();
        let gamma = fx.agent.cfg.gamma;
        // The min must bind on some rows and not on others, or the two targets would agree.
        let q2_lower = q1n.iter().zip(&q2n).filter(|(q1, q2)| q2 < q1).count();
        assert!(0 < q2_lower && q2_lower < b.len(), "Q2' below Q1' on {q2_lower} rows");
        let y = Array2::from_shape_fn((b.len(), 1), |(i, _)| {
            let q = if cdq { q1n[[i, 0]].min(q2n[[i, 0]]) } else { q1n[[i, 0]] };
            b.r[[i, 0]] + b.not_done[[i, 0]] * gamma * q
        });
        let a = ndarray::concatenate(ndarray::Axis(1), &[b.e.view(), b.z.view()]).unwrap();
        let mse = |q: ndarray::ArrayView2<f64>| (&q - &y).mapv(|d| d * d).mean().unwrap();
        let q1 = nets.critic.q1.forward(b.s.view(), a.view()).unwrap().to_owned();
        let q2 = nets.critic.q2.forward(b.s.view(), a.view()).unwrap().to_owned();
        let want = mse(q1.view()) + mse(q2.view());
        let got = fx.agent.train(&b, None, &mut fx.rng).unwrap().critic_loss;
        assert!(
            (got - want).abs() <= 1e-12 * (1.0 + want),
            "noise {policy_noise}, clipped double Q {cdq}: critic loss {got}, by hand {want}"
        );
    }
}

#[test]
fn decoder_refuses_any_one_input_of_another_batch_size() {
    // z, s and e must share B; each one off alone is a shape error naming the decoder.
    let mut rng = Rng::new(12);
    let mut repr = separated_repr(&mut rng);
    let (z, s, e) = (
        Array2::<f64>::zeros((2, 2)),
        Array2::<f64>::zeros((2, 2)),
        Array2::<f64>::zeros((2, 2)),
    );
    repr.decoder.forward(z.view(), s.view(), e.view()).unwrap();
    let three = Array2::<f64>::zeros((3, 2));
    for (zz, ss, ee) in [(&z, &three, &e), (&z, &s, &three), (&three, &s, &e)] {
        let err = repr
            .decoder
            .forward(zz.view(), ss.view(), ee.view())
            .unwrap_err()
            .to_string();
        assert!(err.contains("decoder"), "{err}");
    }
    let wide = Array2::<f64>::zeros((2, 3));
    assert!(
        repr.decoder.forward(z.view(), wide.view(), e.view()).is_err(),
        "s of another width"
    );
}

#[test]
fn encoder_refuses_any_one_input_of_another_batch_size() {
    // s, e, x and eps must share B, and s must be state-wide: each one off alone is the
    // encoder's own shape error, before any layer sees the batch (not a layer's error, nor a panic).
    let mut rng = Rng::new(13);
    let mut repr = separated_repr(&mut rng);
    let (s, e, x, eps) = (
        Array2::<f64>::zeros((2, 2)),
        Array2::<f64>::zeros((2, 2)),
        Array2::<f64>::zeros((2, 1)),
        Array2::<f64>::zeros((2, 2)),
    );
    repr.encoder.forward(s.view(), e.view(), x.view(), eps.view()).unwrap();
    let (three2, three1, wide_s) = (
        Array2::<f64>::zeros((3, 2)),
        Array2::<f64>::zeros((3, 1)),
        Array2::<f64>::zeros((2, 3)),
    );
    let cases = [
        ("e", (&s, &three2, &x, &eps)),
        ("x", (&s, &e, &three1, &eps)),
        ("eps", (&s, &e, &x, &three2)),
        ("s wide", (&wide_s, &e, &x, &eps)),
    ];
    for (what, (ss, ee, xx, ep)) in cases {
        match repr.encoder.forward(ss.view(), ee.view(), xx.view(), ep.view()) {
            Err(Error::Shape { layer, .. }) => assert_eq!(layer, "encoder", "{what} off"),
            other => panic!("{what} off: {other:?}"),
        }
    }
}

#[test]
fn set_schedule_takes_the_schedule_only_and_refuses_a_bad_config_unchanged() {
    // A fork's new schedule: the learning rate (the config's and Adam's), the refresh cadence and
    // the LSC range; the sizes it also carries are not the built model's to change.
    let mut rng = Rng::new(3);
    let mut repr = ActionRepr::<f64>::new(dims(2, 3, 1), ReprConfig::sized(2, 2), &mut rng).unwrap();
    let built = repr.cfg.clone();
    let sched = ReprConfig {
        lr: built.lr * 0.5,
        update_every_episodes: built.update_every_episodes + 3,
        lsc_range_pct: 80.0,
        ..ReprConfig::sized(5, 7)
    };
    repr.set_schedule(&sched).unwrap();
    assert_eq!((repr.cfg.lr, repr.adam.lr), (sched.lr, sched.lr));
    assert_eq!(repr.cfg.update_every_episodes, built.update_every_episodes + 3);
    assert_eq!(repr.cfg.lsc_range_pct, 80.0);
    assert_ne!(built.lsc_range_pct, 80.0);
    let want = ReprConfig {
        lr: sched.lr,
        update_every_episodes: sched.update_every_episodes,
        lsc_range_pct: 80.0,
        ..built.clone()
    };
    assert_eq!(repr.cfg, want);

    let bad = ReprConfig {
        lr: -1.0,
        ..sched.clone()
    };
    let err = repr.set_schedule(&bad).unwrap_err().to_string();
    assert!(err.contains("lr"), "{err}");
    assert_eq!(repr.cfg, want);
    assert_eq!(repr.adam.lr, sched.lr);
}

#[test]
fn restore_rebuilds_what_a_saved_model_does_not_carry() {
    // A checkpoint keeps the tables, not the caches (the embedding's rows as used) nor the
    // gradient buffers: after `restore` the loaded model trains exactly as the saved one.
    let mut rng = Rng::new(4);
    let mut repr = ActionRepr::<f32>::new(dims(3, 3, 1), ReprConfig::sized(4, 4), &mut rng).unwrap();
    let (s, k, x, d) = toy_batch(&mut rng, 8);
    let batch = ReprBatch {
        s: s.view(),
        k: &k,
        x: x.view(),
        delta: d.view(),
    };
    repr.train_step(batch, &mut rng).unwrap();
    let mut back: ActionRepr<f32> = postcard::from_bytes(&postcard::to_allocvec(&repr).unwrap()).unwrap();
    assert_eq!(back.embedding.squashed().dim(), (0, 0), "the cache is not saved");
    back.restore();
    assert_eq!(back.embedding.squashed(), repr.embedding.squashed());
    let (mut r1, mut r2) = (Rng::new(8), Rng::new(8));
    let want = repr.train_step(batch, &mut r1).unwrap();
    assert_eq!(back.train_step(batch, &mut r2).unwrap(), want);
    assert_eq!(back.embedding.table.value, repr.embedding.table.value);
    assert_eq!((repr.steps, back.steps), (2, 2), "optimiser steps counted");
}
