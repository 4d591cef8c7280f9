//! `hyar tsne` and its parts: t-SNE separates what is separate (a neighbour-purity figure, not
//! a picture), the purity and spread figures on hand-made points, bad settings as typed
//! errors, and the command end to end on a trained HyAR run: its files, its determinism,
//! and that it never overwrites an earlier analysis. `hyar geometry`, the other reading of the
//! learned latent space, end to end on the same kind of run.

use hyar::envs::EnvId;
use hyar::experiment::run_dir::{Quiet, RunDir};
use hyar::experiment::tsne::{TsneSettings, chance_purity, embed, knn_purity, nearest, neighbour_spread};
use hyar::experiment::{Algo, RunConfig};
use hyar::rng::Rng;
use std::path::{Path, PathBuf};
#[path = "common/cli.rs"]
mod cli;
use cli::hyar;

const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs");

/// `per` points around each of `centres` centres in `dim` dimensions (std 1, centres 20
/// apart), with their cluster labels.
fn clusters(centres: usize, per: usize, dim: usize, seed: u64) -> (Vec<Vec<f32>>, Vec<usize>) {
    let mut rng = Rng::new(seed);
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for c in 0..centres {
        for _ in 0..per {
            rows.push(
                (0..dim)
                    .map(|j| (if j == c % dim { 20.0 * (1 + c / dim) as f64 } else { 0.0 } + rng.normal()) as f32)
                    .collect(),
            );
            labels.push(c);
        }
    }
    (rows, labels)
}

fn settings(samples: usize) -> TsneSettings {
    TsneSettings {
        samples,
        perplexity: 15.0,
        epochs: 500,
        ..TsneSettings::default()
    }
}

#[test]
fn tsne_keeps_well_separated_clusters_apart_in_2d_and_1d() {
    let (rows, labels) = clusters(4, 40, 10, 1);
    let refs: Vec<&[f32]> = rows.iter().map(Vec::as_slice).collect();
    let s = settings(rows.len());
    // Before t-SNE the clusters are separate in 10-D; a random 2-D placement is not.
    let flat: Vec<f64> = rows.iter().flatten().map(|&v| v as f64).collect();
    assert_eq!(knn_purity(&flat, 10, &labels, 10), 1.0);
    let mut rng = Rng::new(2);
    let noise: Vec<f64> = (0..rows.len() * 2).map(|_| rng.normal()).collect();
    let random = knn_purity(&noise, 2, &labels, 10);
    assert!(random < 0.5, "random map purity {random}");
    for theta in [0.5, 0.0] {
        let map = embed::<2>(&refs, &TsneSettings { theta, ..s }).unwrap();
        assert_eq!(map.len(), rows.len() * 2);
        let p = knn_purity(&map, 2, &labels, 10);
        assert!(p >= 0.95, "2-D t-SNE (theta {theta}) purity {p}");
    }
    let line = embed::<1>(&refs, &s).unwrap();
    assert_eq!(line.len(), rows.len());
    let p = knn_purity(&line, 1, &labels, 10);
    assert!(p >= 0.95, "1-D t-SNE purity {p}");
}

#[test]
fn tsne_gives_the_same_bits_for_a_seed_on_any_thread_count() {
    let (rows, _) = clusters(3, 20, 5, 3);
    let refs: Vec<&[f32]> = rows.iter().map(Vec::as_slice).collect();
    let s = TsneSettings {
        epochs: 300,
        ..settings(rows.len())
    };
    let a = embed::<2>(&refs, &s).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let b = pool.install(|| embed::<2>(&refs, &s).unwrap());
    assert_eq!(a, b);
    let c = embed::<2>(&refs, &TsneSettings { seed: 1, ..s }).unwrap();
    assert_ne!(a, c);
}

#[test]
fn purity_and_spread_on_hand_made_points() {
    // Six points on a line: 0, 1, 2 | 10, 11, 12.
    let pts = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
    assert_eq!(nearest(&pts, 1, 2)[0], vec![1, 2]);
    assert_eq!(nearest(&pts, 1, 2)[1], vec![0, 2]);
    assert_eq!(nearest(&pts, 1, 1)[2], vec![1]);
    // Labels that follow the groups: pure. Alternating labels: point 0's neighbours 1, 2 have
    // labels 1, 0 (1/2), point 1's 0, 2 have 0, 0 (0/2), ...
    assert_eq!(knn_purity(&pts, 1, &[0, 0, 0, 1, 1, 1], 2), 1.0);
    let alt = [0, 1, 0, 1, 0, 1];
    let want = (0.5 + 0.0 + 0.5 + 0.5 + 0.0 + 0.5) / 6.0;
    assert!((knn_purity(&pts, 1, &alt, 2) - want).abs() < 1e-12);
    // Chance: two labels of three points each, 2 * 3 * 2 / (6 * 5) = 0.4.
    assert!((chance_purity(&alt) - 0.4).abs() < 1e-12);
    assert_eq!(chance_purity(&[7, 7, 7]), 1.0);
    // Values equal to the positions, 1-NN: every point's nearest is 1 away; the 15 pairs'
    // distances sum to 4 + 4 within the groups and 33 + 30 + 27 across: ratio 1 / (98 / 15).
    assert!((neighbour_spread(&pts, 1, &pts, 1, 1) - 15.0 / 98.0).abs() < 1e-12);
    // Values that ignore the map (the group's order reversed in one half) score higher.
    let vals = [0.0, 11.0, 2.0, 10.0, 1.0, 12.0];
    assert!(neighbour_spread(&pts, 1, &vals, 1, 1) > 0.5);
}

#[test]
fn bad_settings_are_typed_errors_naming_the_option() {
    let ok = TsneSettings::default();
    ok.check().unwrap();
    let cases = [
        (TsneSettings { samples: 3, ..ok }, "--samples"),
        (TsneSettings { perplexity: 0.0, ..ok }, "--perplexity"),
        (
            TsneSettings {
                perplexity: f64::NAN,
                ..ok
            },
            "--perplexity",
        ),
        (
            TsneSettings {
                samples: 60,
                perplexity: 20.0,
                ..ok
            },
            "--perplexity",
        ),
        (TsneSettings { epochs: 0, ..ok }, "--epochs"),
        (TsneSettings { theta: -0.1, ..ok }, "--theta"),
        (TsneSettings { neighbours: 0, ..ok }, "--neighbours"),
        (
            TsneSettings {
                samples: 100,
                perplexity: 5.0,
                neighbours: 100,
                ..ok
            },
            "--neighbours",
        ),
    ];
    for (s, name) in cases {
        let e = s.check().unwrap_err().to_string();
        assert!(e.contains(name), "{s:?}: {e}");
    }
    // The largest perplexity for 61 samples is 20 (3 x 20 neighbours).
    TsneSettings {
        samples: 61,
        perplexity: 20.0,
        ..ok
    }
    .check()
    .unwrap();
    let rows: Vec<Vec<f32>> = vec![vec![0.0, 1.0]; 10];
    let mut bad = rows.clone();
    bad[3] = vec![f32::NAN, 0.0];
    let refs: Vec<&[f32]> = bad.iter().map(Vec::as_slice).collect();
    let s = TsneSettings {
        perplexity: 2.0,
        neighbours: 3,
        ..ok
    };
    assert!(embed::<2>(&refs, &s).unwrap_err().to_string().contains("finite"));
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hyar-tsne-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small trained run of `algo` on Goal.
fn trained(algo: Algo, name: &str) -> PathBuf {
    trained_with(EnvId::Goal, algo, name, &[])
}

/// `trained` on `env` with more `--set` overrides.
fn trained_with(env: EnvId, algo: Algo, name: &str, more: &[&str]) -> PathBuf {
    let set: Vec<String> = [
        "hyar.warmup_episodes=40",
        "repr.pretrain_steps=40",
        "repr.lsc_samples=200",
        "train.total_steps=300",
        "train.eval_every=150",
        "train.eval_episodes=3",
        "train.checkpoint_secs=0",
        "hyar.rl_buffer=3000",
        "hyar.rl_buffer_ddpg=3000",
        "hyar.embed_buffer=3000",
        "td3.hidden=32",
        "repr.hidden=32",
        "repr.update_start_episode=10",
    ]
    .iter()
    .chain(more)
    .map(|s| s.to_string())
    .collect();
    let cfg = RunConfig::load(Path::new(CONFIGS), env, algo, 0, &set).unwrap();
    let dir = tmp(name);
    RunDir::new(&dir).train(cfg, &mut Quiet).unwrap();
    dir
}

#[test]
fn tsne_command_writes_both_views_deterministically_and_never_overwrites() {
    let run = trained(Algo::HyarTd3, "run");
    let r = run.to_str().unwrap();
    let opts = [
        "--samples",
        "90",
        "--perplexity",
        "8",
        "--epochs",
        "300",
        "--neighbours",
        "5",
    ];
    let mut args = vec!["tsne", "--run", r];
    args.extend(opts);
    let (ok, stdout, stderr) = hyar(&args);
    assert!(ok, "{stdout}{stderr}");
    assert!(stdout.contains("purity") && stdout.contains("spread"), "{stdout}");
    assert!(stderr.contains("tsne: 90 greedy steps"), "{stderr}");
    let out = run.join("tsne");
    for f in [
        "tsne-z.png",
        "tsne-z.svg",
        "tsne-ez.png",
        "tsne-ez.svg",
        "tsne.csv",
        "tsne.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("tsne.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 91);
    // Goal: 17 observations, d1 = 6 and d2 = 6 by the CODE's defaults.
    let head: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(head[..2], ["sample", "k"]);
    assert!(head.contains(&"e5") && head.contains(&"z5") && head.contains(&"delta_hat16") && head.contains(&"delta16"));
    assert_eq!(
        head[head.len() - 5..],
        ["z_map_x", "z_map_y", "ez_map_x", "ez_map_y", "delta_hat_map"]
    );
    assert!(lines[1..].iter().all(|l| l.split(',').count() == head.len()));
    let k_col: Vec<usize> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert!(k_col.iter().all(|&k| k < 3), "Goal has 3 discrete actions: {k_col:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tsne.json")).unwrap()).unwrap();
    assert_eq!(json["env"], "goal");
    assert_eq!(json["algo"], "hyar-td3");
    assert_eq!(json["total_steps"], 300);
    assert_eq!(json["num_actions"], 3);
    for key in ["purity_latent", "purity_map", "purity_chance"] {
        let v = json[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    assert!(json["delta_hat_spread_map"].as_f64().unwrap() > 0.0);
    // Again into another folder: the same numbers, byte for byte.
    let again = tmp("again");
    let mut args2 = vec!["tsne", "--run", r, "--out", again.to_str().unwrap()];
    args2.extend(opts);
    let (ok, ..) = hyar(&args2);
    assert!(ok);
    assert_eq!(std::fs::read(again.join("tsne.csv")).unwrap(), csv.as_bytes());
    // The first folder again: refused by name, and nothing in it changed.
    let before = std::fs::read(out.join("tsne-z.png")).unwrap();
    let (ok, _, stderr) = hyar(&args);
    assert!(!ok);
    assert!(stderr.contains("--out") && stderr.contains("tsne.json"), "{stderr}");
    assert_eq!(std::fs::read(out.join("tsne-z.png")).unwrap(), before);
    assert_eq!(std::fs::read_to_string(out.join("tsne.csv")).unwrap(), csv);
    // A perplexity too large for the samples: refused before the checkpoint is read.
    let third = tmp("third");
    let (ok, _, stderr) = hyar(&[
        "tsne",
        "--run",
        r,
        "--out",
        third.to_str().unwrap(),
        "--samples",
        "30",
        "--perplexity",
        "30",
    ]);
    assert!(
        !ok && stderr.contains("--perplexity") && stderr.contains("at most 9"),
        "{stderr}"
    );
    assert!(!third.exists());
    for d in [run, again] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn geometry_command_measures_the_embedding_deterministically_and_never_overwrites() {
    let run = trained(Algo::HyarTd3, "geometry");
    let r = run.to_str().unwrap();
    let opts = ["--samples", "60", "--draws", "5", "--sigma", "0,0.1,5"];
    let mut args = vec!["geometry", "--run", r];
    args.extend(opts);
    let (ok, stdout, stderr) = hyar(&args);
    assert!(ok, "{stdout}{stderr}");
    assert!(stderr.contains("geometry: 60 greedy steps"), "{stderr}");
    assert!(
        stdout.contains("noise sigma 0.1:") && stdout.contains("margin"),
        "{stdout}"
    );
    // The default file is named by the checkpoint's steps.
    let out = run.join("geometry-300.json");
    let text = std::fs::read_to_string(&out).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["env"], "goal");
    assert_eq!(json["algo"], "hyar-td3");
    assert_eq!(json["total_steps"], 300);
    // Goal: 3 discrete actions; d1 = d2 = 6 by the CODE's defaults.
    assert_eq!(json["num_actions"], 3);
    assert_eq!(json["embed_dim"], 6);
    let used = json["actions_used"].as_u64().unwrap();
    assert!((1..=3).contains(&used), "{used}");
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    let spacing = &json["row_spacing"];
    assert!(f(&spacing["min"]) > 0.0 && f(&spacing["min"]) <= f(&spacing["median"]));
    assert!(f(&spacing["max"]) <= 2.0 * 6f64.sqrt(), "tanh rows lie in [-1, 1]^6");
    for key in ["row_norm", "e_norm"] {
        let n = &json[key];
        assert!(f(&n["min"]) >= 0.0 && f(&n["max"]) <= 6f64.sqrt() + 1e-9, "{key}: {n}");
    }
    let margin = &json["margin"];
    assert!(f(&margin["min"]) >= 0.0 && f(&margin["p10"]) <= f(&margin["median"]));
    let crossing: Vec<f64> = json["crossing"].as_array().unwrap().iter().map(f).collect();
    assert_eq!(crossing.len(), 3);
    // No noise never crosses; noise far wider than [-1, 1] scatters e over the corners.
    assert_eq!(crossing[0], 0.0);
    assert!(
        crossing[2] > 0.0 && crossing.iter().all(|c| (0.0..=1.0).contains(c)),
        "{crossing:?}"
    );
    assert_eq!(json["lsc_width"].as_array().unwrap().len(), 6);
    assert!(json["lsc_width"].as_array().unwrap().iter().all(|w| f(w) > 0.0));
    assert!(f(&json["d_ref"]) > 0.0, "the LSC pass ran after pre-training");
    let (dpg, inv) = (f(&json["inward_push_dpg"]), f(&json["inward_push_inverting"]));
    assert!(
        (-1.0..=1.0).contains(&dpg) && (-1.0..=1.0).contains(&inv) && dpg != inv,
        "{dpg} {inv}"
    );
    assert!(stdout.contains("after inverting gradients"), "{stdout}");
    assert_eq!(json["e_mapped"], false);
    assert_eq!(f(&json["nearest_is_taken"]), 1.0, "measured where the decoder searched");
    // Again into another file: the same figures, byte for byte.
    let again = tmp("geometry-again.json");
    let _ = std::fs::remove_file(&again);
    let mut args2 = vec!["geometry", "--run", r, "--out", again.to_str().unwrap()];
    args2.extend(opts);
    let (ok, ..) = hyar(&args2);
    assert!(ok);
    assert_eq!(std::fs::read_to_string(&again).unwrap(), text);
    // The first file again: refused by name, before the checkpoint is read, and unchanged.
    let (ok, _, stderr) = hyar(&args);
    assert!(!ok);
    assert!(
        stderr.contains("--out") && stderr.contains("geometry-300.json"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), text);
    // A negative noise level: refused by name, nothing written.
    let third = tmp("geometry-third.json");
    let _ = std::fs::remove_file(&third);
    let (ok, _, stderr) = hyar(&[
        "geometry",
        "--run",
        r,
        "--out",
        third.to_str().unwrap(),
        "--sigma",
        "0.1,-1",
    ]);
    assert!(!ok && stderr.contains("--sigma") && stderr.contains("-1"), "{stderr}");
    assert!(!third.exists());
    let _ = std::fs::remove_dir_all(run);
    let _ = std::fs::remove_file(again);
}

/// Under the PAPER's LSC on e and raw rows, decoding searches the nearest row at the actor's e
/// mapped into the rows' central range: the geometry measures there, so each greedy step's
/// nearest row is the action it took (measured at the actor's e, 75 % of them are not).
#[test]
fn geometry_measures_at_the_e_decoding_searches_under_the_papers_lsc_on_e() {
    let run = trained_with(
        EnvId::HardMove(4),
        Algo::HyarTd3,
        "geometry-paper",
        // A narrow range (20 %, not 96 %) maps e far from where the actor puts it.
        &[
            "repr.lsc_rescale_e=true",
            "repr.embedding_tanh=false",
            "repr.lsc_range_pct=20",
        ],
    );
    let out = run.join("g.json");
    let (ok, stdout, stderr) = hyar(&[
        "geometry",
        "--run",
        run.to_str().unwrap(),
        "--samples",
        "200",
        "--draws",
        "5",
        "--sigma",
        "0,0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stdout}{stderr}");
    assert!(stdout.contains("mapped by the LSC on e"), "{stdout}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(json["e_mapped"], true);
    assert_eq!(json["nearest_is_taken"].as_f64().unwrap(), 1.0);
    // Noiseless copies decode to the greedy action: the noise path maps e as decoding does.
    assert_eq!(json["crossing"][0].as_f64().unwrap(), 0.0);
    let _ = std::fs::remove_dir_all(run);
}

/// The critic's push `hyar geometry` reads is dQ/da of the critic it evaluates: central
/// differences of `q_value` agree with `action_gradient` in every component, e's and z's, where
/// no ReLU of the critic switches within the step (the two one-sided differences agree; a
/// kink makes the central one a blend of two slopes).
#[test]
fn the_action_gradient_is_the_critics_slope() {
    use hyar::experiment::AnyAgent;
    use ndarray::Array2;
    let run = trained(Algo::HyarTd3, "action-gradient");
    let (run_state, ..) = RunDir::new(&run).load_checkpoint(None).unwrap();
    let AnyAgent::Hyar(agent) = run_state.agent() else {
        panic!("a HyAR run")
    };
    let mut rng = Rng::new(5);
    // Goal: 17 observations, d1 = d2 = 6.
    let (n, sd, ad) = (8, 17, 12);
    let s = Array2::from_shape_fn((n, sd), |_| rng.normal() as f32);
    let a = Array2::from_shape_fn((n, ad), |_| (rng.uniform() * 1.6 - 0.8) as f32);
    let g = agent.action_gradient(s.view(), a.view()).unwrap();
    assert_eq!(g.dim(), (n, ad));
    let q0 = agent.q_value(s.view(), a.view()).unwrap();
    let h = 1e-2f32;
    let mut checked = 0;
    for i in 0..n {
        for j in 0..ad {
            let (mut up, mut down) = (a.clone(), a.clone());
            up[[i, j]] += h;
            down[[i, j]] -= h;
            let qu = agent.q_value(s.view(), up.view()).unwrap()[[i, 0]] as f64;
            let qd = agent.q_value(s.view(), down.view()).unwrap()[[i, 0]] as f64;
            let q = q0[[i, 0]] as f64;
            let (fwd, bwd) = ((qu - q) / h as f64, (q - qd) / h as f64);
            if (fwd - bwd).abs() > 1e-2 {
                continue;
            }
            let fd = (qu - qd) / (2.0 * h as f64);
            let gj = g[[i, j]] as f64;
            assert!(
                (fd - gj).abs() <= 2e-3 + 1e-2 * gj.abs(),
                "row {i}, a[{j}]: {fd} against {gj}"
            );
            checked += 1;
        }
    }
    assert!(
        checked >= n * ad * 3 / 4,
        "{checked} of {} components away from kinks",
        n * ad
    );
    // Rows are independent: one state's slope does not depend on the others in the batch (up
    // to rounding: a single row takes the matrix-vector kernels, a batch the GEMM).
    let one = agent
        .action_gradient(s.slice(ndarray::s![..1, ..]), a.slice(ndarray::s![..1, ..]))
        .unwrap();
    for (x, y) in one.row(0).iter().zip(g.row(0)) {
        assert!((x - y).abs() <= 1e-5 * (1.0 + y.abs()), "{x} against {y}");
    }
    let _ = std::fs::remove_dir_all(run);
}

/// `--at` reads a kept checkpoint (its step in the file's name and figures); a step the run
/// did not keep is refused by name, with the steps it did keep, and nothing written.
#[test]
fn geometry_reads_a_kept_checkpoint_at_a_step() {
    let run = trained_with(
        EnvId::Goal,
        Algo::HyarTd3,
        "geometry-kept",
        &["train.keep_checkpoint_every=150"],
    );
    let r = run.to_str().unwrap();
    let (ok, stdout, stderr) = hyar(&["geometry", "--run", r, "--samples", "20", "--at", "150"]);
    assert!(ok, "{stdout}{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("geometry-150.json")).unwrap()).unwrap();
    assert_eq!(json["total_steps"], 150);
    let (ok, _, stderr) = hyar(&["geometry", "--run", r, "--samples", "20", "--at", "140"]);
    assert!(!ok, "no checkpoint was kept at 140");
    assert!(
        stderr.contains("--at") && stderr.contains("step 140") && stderr.contains("150, 300"),
        "{stderr}"
    );
    assert!(!run.join("geometry-140.json").exists());
    let _ = std::fs::remove_dir_all(run);
}

/// `--kept` measures every kept checkpoint and the last, in step order: each one's file the
/// same bytes as `--at` (or the plain call, for the last) writes, the table's rows those
/// files' figures; a folder already written to, `--at` beside it, and a run that keeps no
/// checkpoints are refused by name, with nothing written.
#[test]
fn geometry_kept_measures_every_kept_checkpoint_and_the_last_into_one_table() {
    let run = trained_with(
        EnvId::Goal,
        Algo::HyarTd3,
        "geometry-along",
        &["train.keep_checkpoint_every=200"],
    );
    let r = run.to_str().unwrap();
    let opts = ["--samples", "20", "--draws", "3", "--sigma", "0.1,0.5"];
    let mut args = vec!["geometry", "--run", r, "--kept"];
    args.extend(opts);
    let (ok, stdout, stderr) = hyar(&args);
    assert!(ok, "{stdout}{stderr}");
    let folder = run.join("geometry");
    let table = std::fs::read_to_string(folder.join("along.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(
        lines[0],
        "total_steps,actions_used,row_spacing_median,row_norm_median,e_norm_median,to_nearest_median,\
         margin_p10,margin_median,inward_push_dpg,inward_push_inverting,crossing_sigma_0.1,crossing_sigma_0.5,\
         exploration_sigma,d_ref"
    );
    // Kept at 0 (after pre-training) and at the episode crossing 200; the last at 300.
    let steps: Vec<u64> = lines[1..]
        .iter()
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(steps.len(), 3, "{table}");
    assert_eq!((steps[0], steps[2]), (0, 300), "{table}");
    assert!((200..300).contains(&steps[1]), "{table}");
    let mut names: Vec<String> = std::fs::read_dir(&folder)
        .unwrap()
        .map(|f| f.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut expect = vec!["along.csv".to_string()];
    expect.extend(steps.iter().map(|k| format!("geometry-{k}.json")));
    expect.sort();
    assert_eq!(names, expect);
    for (line, &step) in lines[1..].iter().zip(&steps) {
        let text = std::fs::read_to_string(folder.join(format!("geometry-{step}.json"))).unwrap();
        // The same bytes as one measurement of that checkpoint on its own.
        let single = tmp(&format!("geometry-single-{step}.json"));
        let mut one = vec!["geometry", "--run", r, "--out", single.to_str().unwrap()];
        match step {
            0 => one.extend(["--at", "0"]),
            300 => {}
            _ => one.extend(["--at", "200"]),
        }
        one.extend(opts);
        let (ok, _, stderr) = hyar(&one);
        assert!(ok, "{stderr}");
        assert_eq!(std::fs::read_to_string(&single).unwrap(), text, "step {step}");
        let _ = std::fs::remove_file(single);
        // The row: that file's figures.
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        let f = |v: &serde_json::Value| v.as_f64().unwrap();
        let want = [
            f(&json["total_steps"]),
            f(&json["actions_used"]),
            f(&json["row_spacing"]["median"]),
            f(&json["row_norm"]["median"]),
            f(&json["e_norm"]["median"]),
            f(&json["to_nearest"]["median"]),
            f(&json["margin"]["p10"]),
            f(&json["margin"]["median"]),
            f(&json["inward_push_dpg"]),
            f(&json["inward_push_inverting"]),
            f(&json["crossing"][0]),
            f(&json["crossing"][1]),
            f(&json["exploration_sigma"]),
            f(&json["d_ref"]),
        ];
        assert_eq!(cells, want, "step {step}");
    }
    assert!(
        stdout.contains("3 checkpoints") && stdout.contains("crossings"),
        "{stdout}"
    );
    // Again into the same folder: refused by name, before any checkpoint is read; nothing changed.
    let (ok, _, stderr) = hyar(&args);
    assert!(
        !ok && stderr.contains("--out") && stderr.contains(folder.to_str().unwrap()) && stderr.contains("not empty"),
        "{stderr}"
    );
    assert!(!stderr.contains("greedy steps"), "{stderr}");
    assert_eq!(std::fs::read_to_string(folder.join("along.csv")).unwrap(), table);
    // --kept and --at together: refused by the parser.
    let (ok, _, stderr) = hyar(&["geometry", "--run", r, "--kept", "--at", "200"]);
    assert!(!ok && stderr.contains("--kept") && stderr.contains("--at"), "{stderr}");
    // A run that keeps no checkpoints: refused by name, no folder made.
    let plain = trained(Algo::HyarTd3, "geometry-along-none");
    let (ok, _, stderr) = hyar(&["geometry", "--run", plain.to_str().unwrap(), "--kept", "--samples", "5"]);
    assert!(
        !ok && stderr.contains("--kept") && stderr.contains("kept no checkpoints"),
        "{stderr}"
    );
    assert!(!plain.join("geometry").exists());
    for d in [run, plain] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn tsne_and_geometry_refuse_a_run_without_latent_actions_and_a_folder_without_a_run() {
    let run = trained(Algo::Pdqn, "pdqn");
    let (ok, _, stderr) = hyar(&[
        "tsne",
        "--run",
        run.to_str().unwrap(),
        "--samples",
        "40",
        "--perplexity",
        "5",
    ]);
    assert!(!ok);
    assert!(stderr.contains("--run") && stderr.contains("pdqn"), "{stderr}");
    assert!(!run.join("tsne").exists(), "nothing is written for a refused run");
    let (ok, _, stderr) = hyar(&["geometry", "--run", run.to_str().unwrap(), "--samples", "10"]);
    assert!(!ok && stderr.contains("--run") && stderr.contains("pdqn"), "{stderr}");
    assert!(
        std::fs::read_dir(&run)
            .unwrap()
            .all(|f| !f.unwrap().file_name().to_string_lossy().starts_with("geometry"))
    );
    let none = tmp("none");
    std::fs::create_dir_all(&none).unwrap();
    let (ok, _, stderr) = hyar(&["tsne", "--run", none.to_str().unwrap()]);
    assert!(!ok && stderr.contains("checkpoint"), "{stderr}");
    for d in [run, none] {
        let _ = std::fs::remove_dir_all(d);
    }
}
