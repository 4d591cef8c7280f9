//! `reproduce --emit slurm` against a real Slurm (scripts/slurm-cluster.sh starts a one-node
//! cluster; CI runs it first): a small grid is submitted, every run finishes as an array task,
//! the summary job writes the table after them, and emitting again finds nothing left to run.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn slurm_up() {
    let out = Command::new("sinfo").args(["-h", "-o", "%T"]).output();
    let state = out
        .map(|o| String::from_utf8_lossy(&o.stdout).to_string())
        .unwrap_or_default();
    assert!(
        ["idle", "mixed", "allocated"].iter().any(|s| state.contains(s)),
        "no Slurm node takes jobs here (sinfo says {state:?}): start one with scripts/slurm-cluster.sh (make cluster)"
    );
}

#[test]
fn a_small_grid_runs_as_a_slurm_array_and_its_summary_writes_the_table() {
    slurm_up();
    let root = std::env::temp_dir().join(format!("hyar-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(root.join("cfg")).unwrap();
    // A few hundred steps per run: the grid's shape, not its budget.
    std::fs::write(
        root.join("cfg/platform.toml"),
        "[train]\ntotal_steps = 400\neval_every = 200\neval_episodes = 5\n[pdqn]\nhidden = 16\n[hppo]\nrollout_steps = 128\n",
    )
    .unwrap();
    let hyar = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_hyar"))
            .args(args)
            .current_dir(&root)
            .output()
            .unwrap()
    };
    let grid = [
        "reproduce",
        "--emit",
        "slurm",
        "--envs",
        "platform",
        "--algos",
        "pdqn,hppo",
        "--seeds",
        "2",
        "--runs",
        "runs",
        "--results",
        "results",
        "--config-dir",
        "cfg",
        "--time",
        "00:10:00",
        "--sbatch=--job-name=hyar-test",
    ];
    let out = hyar(&grid);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(said.contains("(4 runs as a job array)"), "{said}");
    let script = std::fs::read_to_string(root.join("runs/slurm/grid.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=1-4\n") && script.contains("#SBATCH --time=00:10:00\n"));

    let sub = Command::new("bash")
        .arg(root.join("runs/slurm/submit.sh"))
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&sub.stdout).to_string();
    assert!(sub.status.success(), "{said}{}", String::from_utf8_lossy(&sub.stderr));
    // "submitted array A (4 runs) and summary S"
    let words: Vec<&str> = said.split_whitespace().collect();
    let (array, summary) = (words[2], words[words.len() - 1]);
    let t0 = Instant::now();
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-o", "%i %T", "-j", &format!("{array},{summary}")])
            .output()
            .unwrap();
        let left = String::from_utf8_lossy(&q.stdout).to_string();
        if left.trim().is_empty() {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(600), "jobs still queued: {left}");
        std::thread::sleep(Duration::from_millis(500));
    }
    for algo in ["pdqn", "hppo"] {
        for seed in 0..2 {
            let run = root.join(format!("runs/platform/{algo}/seed{seed}"));
            assert!(run.join("final.json").exists(), "{} did not finish", run.display());
        }
    }
    // Each task's log has the run's progress lines (no terminal under Slurm) and its end.
    let logs: Vec<String> = std::fs::read_dir(root.join("runs/slurm/logs"))
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    assert_eq!(
        logs.iter()
            .filter(|l| l.contains("/400 (") && l.contains("written to"))
            .count(),
        4,
        "{logs:?}"
    );
    // The summary job ran after the array: the table lists both cells with two seeds each.
    let table = std::fs::read_to_string(root.join("results/table2.md")).unwrap();
    let row = table.lines().find(|l| l.starts_with("| platform | 400 |")).unwrap();
    assert_eq!(row.matches(" (2)<br>").count(), 2, "{row}");
    assert!(Path::new(&root.join("results/curves.png")).exists());

    // Submitted again, the grid has nothing left to train.
    let out = hyar(&grid);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("nothing to submit"));
    let _ = std::fs::remove_dir_all(&root);
}

/// A task given several CPUs (`--cpus-per-task 2`) trains on that many threads; one CPU (the
/// default) runs `hyar train` as before. Writing the scripts needs no Slurm.
#[test]
fn tasks_with_several_cpus_train_on_that_many_threads() {
    let root = std::env::temp_dir().join(format!("hyar-slurm-cpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    for (cpus, threads) in [(None, None), (Some("2"), Some("--threads 2"))] {
        let runs = format!("runs{}", cpus.unwrap_or("1"));
        let mut args = vec![
            "reproduce",
            "--emit",
            "slurm",
            "--envs",
            "platform",
            "--algos",
            "pdqn",
            "--seeds",
            "1",
        ];
        args.extend(["--runs", &runs, "--results", "results"]);
        if let Some(c) = cpus {
            args.extend(["--cpus-per-task", c]);
        }
        let out = Command::new(env!("CARGO_BIN_EXE_hyar"))
            .args(&args)
            .current_dir(&root)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let script = std::fs::read_to_string(root.join(&runs).join("slurm/grid.sbatch")).unwrap();
        let task = script.lines().find(|l| l.trim_start().starts_with("1)")).unwrap();
        assert!(task.contains(" train "), "{task}");
        match threads {
            Some(t) => assert!(
                task.contains(t) && script.contains("#SBATCH --cpus-per-task=2\n"),
                "{script}"
            ),
            None => assert!(!task.contains("--threads"), "{task}"),
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}
