//! `hyar reproduce --ablations` (Table 8): every row's profile changes exactly the part Table 8
//! names, and the command runs the rows in one pool into their own folders (the default row
//! in Table 2's), resumes by skipping finished runs, and writes the table and the curves.

use hyar::envs::EnvId;
use hyar::experiment::reproduce::{ABLATION_ENVS, TABLE8};
use hyar::experiment::{Algo, RunConfig};
use std::collections::BTreeSet;
use std::path::Path;
#[path = "common/cli.rs"]
mod cli;
use cli::hyar;

/// The dotted keys at which two configs' TOML differ.
fn differences(a: &RunConfig, b: &RunConfig) -> BTreeSet<String> {
    fn walk(p: &str, a: &toml::Value, b: &toml::Value, out: &mut BTreeSet<String>) {
        match (a, b) {
            (toml::Value::Table(x), toml::Value::Table(y)) => {
                let keys: BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let q = if p.is_empty() { k.clone() } else { format!("{p}.{k}") };
                    match (x.get(k), y.get(k)) {
                        (Some(u), Some(v)) => walk(&q, u, v, out),
                        _ => {
                            out.insert(q);
                        }
                    }
                }
            }
            _ if a != b => {
                out.insert(p.to_string());
            }
            _ => {}
        }
    }
    let parse = |c: &RunConfig| toml::Value::Table(toml::from_str::<toml::Table>(&c.to_toml()).unwrap());
    let mut out = BTreeSet::new();
    walk("", &parse(a), &parse(b), &mut out);
    out
}

#[test]
fn every_ablation_profile_changes_exactly_its_part_on_both_envs() {
    let expected: [&[&str]; 10] = [
        &[],
        &["repr.fusion"],
        &["repr.dynamics_head"],
        &["td3.rsc.enabled"],
        &["repr.lsc_range_pct"],
        &["repr.lsc_range_pct"],
        &["repr.lsc_range_pct"],
        &["repr.embed_dim", "repr.latent_dim"],
        &["repr.embed_dim", "repr.latent_dim"],
        &["repr.w_dynamics"],
    ];
    for env in ABLATION_ENVS {
        let base = RunConfig::load_builtin(env, Algo::HyarTd3, 0, &[]).unwrap();
        for (a, want) in TABLE8.iter().zip(expected) {
            let set: Vec<String> = a.profile.map(|p| format!("profile={p}")).into_iter().collect();
            let cfg = RunConfig::load_builtin(env, Algo::HyarTd3, 0, &set).unwrap();
            let got = differences(&base, &cfg);
            let want: BTreeSet<String> = want.iter().map(|s| s.to_string()).collect();
            assert_eq!(got, want, "{env} {}", a.name());
        }
    }
    let cfg = |p: &str| RunConfig::load_builtin(EnvId::Goal, Algo::HyarTd3, 0, &[format!("profile={p}")]).unwrap();
    assert_eq!(cfg("ablation-lsc-80").repr.lsc_range_pct, 80.0);
    assert_eq!(cfg("ablation-dim-12").repr.latent_dim, 12);
    assert!(!cfg("ablation-no-rsc").td3.rsc.enabled);
    assert_eq!(cfg("ablation-no-dynamics").repr.w_dynamics, 0.0);
}

#[test]
fn ablations_run_every_row_into_its_folder_and_write_table_8() {
    let root = std::env::temp_dir().join(format!("hyar-ablations-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    // A tiny Goal config over the built-in one; each row's profile still comes built in.
    let configs = root.join("configs");
    std::fs::create_dir_all(&configs).unwrap();
    std::fs::write(
        configs.join("goal.toml"),
        "[train]\ntotal_steps = 200\neval_every = 100\neval_episodes = 3\ncheckpoint_secs = 0\n\
         [hyar]\nwarmup_episodes = 30\nrl_buffer = 2000\nembed_buffer = 2000\n\
         [repr]\npretrain_steps = 30\nlsc_samples = 200\nhidden = 16\nupdate_start_episode = 5\n\
         [td3]\nhidden = 16\n",
    )
    .unwrap();
    let (runs, results) = (root.join("runs"), root.join("results"));
    let args = [
        "reproduce",
        "--ablations",
        "--envs",
        "goal",
        "--seeds",
        "1",
        "--jobs",
        "2",
        "--runs",
        runs.to_str().unwrap(),
        "--results",
        results.to_str().unwrap(),
        "--config-dir",
        configs.to_str().unwrap(),
    ];
    // As a Slurm array first: one task per row, each training into the row's folder.
    let mut emit: Vec<&str> = args.to_vec();
    emit.extend(["--emit", "slurm"]);
    let (ok, stdout, stderr) = hyar(&emit);
    assert!(ok && stdout.contains("10 runs as a job array"), "{stdout}{stderr}");
    let array = std::fs::read_to_string(runs.join("slurm-ablations/grid.sbatch")).unwrap();
    let tasks: Vec<&str> = array.lines().filter(|l| l.contains(") exec ")).collect();
    assert_eq!(tasks.len(), 10, "{array}");
    for a in TABLE8.iter().filter_map(|a| a.profile) {
        let out = runs.join(a).join("goal/hyar-td3/seed0");
        let want = format!("--out {} --set profile={a} ", out.display());
        assert_eq!(tasks.iter().filter(|t| t.contains(&want)).count(), 1, "{a}: {array}");
    }
    let summary = std::fs::read_to_string(runs.join("slurm-ablations/summary.sbatch")).unwrap();
    assert!(
        summary.contains("--summarise-only") && summary.contains("--ablations"),
        "{summary}"
    );
    let (ok, stdout, stderr) = hyar(&args);
    assert!(ok, "{stdout}{stderr}");
    assert!(stderr.contains("10 runs of Table 8's 10 rows"), "{stderr}");
    assert!(
        stderr.contains("done goal hyar-td3 seed 0 [ablation-lsc-80]"),
        "{stderr}"
    );
    // The default row is Table 2's run; every other row under its profile's folder.
    assert!(runs.join("goal/hyar-td3/seed0/final.json").is_file());
    for a in TABLE8.iter().filter_map(|a| a.profile) {
        let dir = runs.join(a).join("goal/hyar-td3/seed0");
        assert!(dir.join("final.json").is_file(), "{a}");
        let cfg = RunConfig::from_toml(&std::fs::read_to_string(dir.join("config.toml")).unwrap()).unwrap();
        assert_eq!(cfg.train.total_steps, 200, "{a}: the config folder's budget");
    }
    let md = std::fs::read_to_string(results.join("ablations.md")).unwrap();
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| row"))
        .collect();
    assert_eq!(rows.len(), 10, "{md}");
    assert!(rows.iter().all(|r| r.contains("(1)")), "every row has its seed: {md}");
    assert!(
        rows[6].contains("`ablation-lsc-80`") && rows[6].contains("paper 0.08 +- 0.17, -0.70"),
        "{}",
        rows[6]
    );
    assert!(rows[1].contains("on 1 paired seeds"), "{}", rows[1]);
    assert!(Path::new(&results.join("ablations/goal.png")).is_file());
    assert!(Path::new(&results.join("ablations/goal.svg")).is_file());
    // Again: every run is finished, so every one is skipped and nothing is trained.
    let before = std::fs::read(runs.join("ablation-concat/goal/hyar-td3/seed0/eval.csv")).unwrap();
    let (ok, _, stderr) = hyar(&args);
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("skip goal hyar-td3 seed 0").count(), 10, "{stderr}");
    assert!(!stderr.contains("start "), "{stderr}");
    assert_eq!(
        std::fs::read(runs.join("ablation-concat/goal/hyar-td3/seed0/eval.csv")).unwrap(),
        before
    );
    // Nothing is left for an array either; every run is named with its row.
    let (ok, stdout, stderr) = hyar(&emit);
    assert!(ok && stdout.contains("nothing to submit"), "{stdout}{stderr}");
    assert!(
        stderr.contains("left out goal hyar-td3 seed 0 [ablation-no-rsc]: finished"),
        "{stderr}"
    );
    // --status names every row's run by its profile.
    let mut status: Vec<&str> = args.to_vec();
    status.push("--status");
    let (ok, stdout, _) = hyar(&status);
    assert!(ok);
    assert!(
        stdout.contains("goal hyar-td3 seed 0 [ablation-dim-3]: finished"),
        "{stdout}"
    );
    // Table 8 is HyAR-TD3's: other algorithms are refused by name.
    let (ok, _, stderr) = hyar(&["reproduce", "--ablations", "--algos", "pdqn", "--status"]);
    assert!(!ok && stderr.contains("--algos"), "{stderr}");
    std::fs::remove_dir_all(&root).unwrap();
}
