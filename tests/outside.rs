//! The binary as a user outside the repository meets it: installed elsewhere and run from an
//! empty directory, without a terminal (a cluster log), its TensorBoard file read back by the
//! `tensorboard` package, and a grid folder that holds a run of other settings.

mod common;

use common::{close, events, tagged};
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hyar-outside-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A CSV log's column as (total_steps, value) pairs.
fn column(path: &Path, name: &str) -> Vec<(u64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (s, c) = (
        head.iter().position(|h| *h == "total_steps").unwrap(),
        head.iter().position(|h| *h == name).unwrap(),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[s].parse().unwrap(), f[c].parse().unwrap())
        })
        .collect()
}

#[test]
fn the_installed_binary_runs_from_an_empty_directory_logs_lines_and_tensorboard() {
    let root = tmp("installed");
    let bin = root.join("bin/hyar");
    std::fs::create_dir_all(bin.parent().unwrap()).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_hyar"), &bin).unwrap();
    let work = root.join("work");
    std::fs::create_dir_all(&work).unwrap();
    let hyar = |args: &[&str]| Command::new(&bin).args(args).current_dir(&work).output().unwrap();

    // No config files beside it, stderr not a terminal: the built-in configs, and log lines.
    let small = [
        "--set",
        "train.eval_every=200",
        "--set",
        "train.eval_episodes=3",
        "--set",
        "pdqn.hidden=16",
    ];
    let mut args = vec![
        "train",
        "--env",
        "platform",
        "--algo",
        "pdqn",
        "--steps",
        "600",
        "--log-secs",
        "0",
    ];
    args.extend(small);
    let out = hyar(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let run = work.join("runs/platform/pdqn/seed0");
    assert!(run.join("final.json").exists());
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("step ")).collect();
    assert_eq!(lines.len(), 3, "one line per evaluation with --log-secs 0:\n{err}");
    for l in &lines {
        assert!(
            l.contains("/600 (") && l.contains(" steps/s | ETA ") && l.contains("| eval "),
            "{l}"
        );
    }

    // The event file holds the logs' columns at their steps, as the tensorboard package reads it.
    let ev = events(&run);
    assert!(close(
        &tagged(&ev, "eval/score"),
        &column(&run.join("eval.csv"), "score")
    ));
    assert!(close(
        &tagged(&ev, "train/return"),
        &column(&run.join("progress.csv"), "return")
    ));
    assert!(close(
        &tagged(&ev, "train/critic_loss"),
        &column(&run.join("progress.csv"), "critic_loss")
    ));
    assert!(ev.get("train/repr_loss").is_none(), "PDQN has no representation loss");

    // A built-in profile from there too.
    let mut args = vec![
        "train",
        "--env",
        "goal",
        "--algo",
        "pdqn",
        "--profile",
        "paper",
        "--steps",
        "200",
        "--out",
        "g",
    ];
    args.extend(small);
    let out = hyar(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cfg = std::fs::read_to_string(work.join("g/config.toml")).unwrap();
    assert!(cfg.contains("gamma = 0.99"), "{cfg}");

    // The run above sits in the grid's folder with another budget: `--status` and `reproduce`
    // both name it as another run, and reproduce leaves it as it was.
    let before = std::fs::read(run.join("final.json")).unwrap();
    let grid = ["--envs", "platform", "--algos", "pdqn", "--seeds", "1", "--jobs", "1"];
    let mut args = vec!["reproduce", "--status"];
    args.extend(&grid[..6]);
    let out = hyar(&args);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        said.contains(
            "holds another run (pdqn.hidden, train.eval_episodes, train.eval_every, train.total_steps differs)"
        ),
        "{said}"
    );
    assert!(said.contains("1 holding another run"), "{said}");
    let mut args = vec!["reproduce"];
    args.extend(grid);
    let out = hyar(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("FAILED platform pdqn seed 0") && err.contains("holds another run"),
        "{err}"
    );
    assert_eq!(std::fs::read(run.join("final.json")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&root);
}
