//! scripts/lane.sh, the queue of long runs the project keeps going on a core of its own: it runs
//! its lines in order (training runs and forks), skips what is finished, stops at a failing line
//! without touching the lines after it, and starts nothing past its last start time; and
//! scripts/keep_run.sh, which keeps a finished run's files in results/.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Settings that make a HyAR run take a second.
const SMALL: &str = "--set hyar.warmup_episodes=20 --set repr.pretrain_steps=20 --set repr.lsc_samples=100 \
    --set train.eval_every=100 --set train.eval_episodes=5 --set hyar.rl_buffer=2000 \
    --set hyar.embed_buffer=2000 --set td3.hidden=16 --set repr.hidden=16";

fn lane(dir: &Path) -> (i32, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/lane.sh");
    let out = Command::new("bash").arg(script).arg(dir).arg("a").output().unwrap();
    let log = std::fs::read_to_string(dir.join("a.log")).unwrap_or_default();
    (out.status.code().unwrap_or(-1), log)
}

fn starts(log: &str) -> Vec<String> {
    log.lines()
        .filter_map(|l| {
            l.split_once(" start ")
                .map(|(_, rest)| rest.split(' ').take(4).collect::<Vec<_>>().join(" "))
        })
        .collect()
}

#[test]
fn a_lane_runs_its_queue_in_order_forks_included_and_stops_at_a_failing_line() {
    let dir: PathBuf = std::env::temp_dir().join(format!("hyar-lane-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_hyar"), dir.join("hyar")).unwrap();
    let d = dir.display();
    let source = format!("{d}/long/goal/hyar-td3/seed1");
    let queue = format!(
        "# a comment, then a blank line\n\n\
         goal hyar-td3 1 - {SMALL} --set train.total_steps=200\n\
         fork - - {d}/fork --from {source} --steps 300 --set hyar.sigma_end=0.05\n\
         goal hyar-td3 2 {d}/bad {SMALL} --set nosuch.key=1\n\
         goal hyar-td3 3 {d}/after {SMALL} --set train.total_steps=200\n"
    );
    std::fs::write(dir.join("a.queue"), queue).unwrap();

    let (code, log) = lane(&dir);
    assert_eq!(code, 1, "a failing line stops the lane with an error: {log}");
    assert_eq!(
        starts(&log),
        [
            format!("goal hyar-td3 1 {source}"),
            format!("fork - - {d}/fork"),
            format!("goal hyar-td3 2 {d}/bad")
        ]
    );
    assert!(
        log.contains(&format!("FAILED (exit 2) goal hyar-td3 2 {d}/bad")),
        "{log}"
    );
    assert!(Path::new(&source).join("final.json").exists());
    let fork: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fork/fork.json")).unwrap()).unwrap();
    assert_eq!(fork["changes"][0]["key"], "hyar.sigma_end", "{fork}");
    let last = std::fs::read_to_string(dir.join("fork/eval.csv")).unwrap();
    assert!(last.lines().last().unwrap().starts_with("300,"), "{last}");
    assert!(!dir.join("after").exists(), "the lane ran past its failing line");

    // The bad line fixed: the finished lines are skipped, the rest runs.
    let queue = std::fs::read_to_string(dir.join("a.queue")).unwrap();
    std::fs::write(
        dir.join("a.queue"),
        queue.replace(" --set nosuch.key=1", " --set train.total_steps=200"),
    )
    .unwrap();
    std::fs::write(dir.join("a.log"), "").unwrap();
    let (code, log) = lane(&dir);
    assert_eq!(code, 0, "{log}");
    assert_eq!(
        starts(&log),
        [format!("goal hyar-td3 2 {d}/bad"), format!("goal hyar-td3 3 {d}/after")]
    );
    assert!(log.trim_end().ends_with("queue empty"), "{log}");

    // Past its last start time, a lane starts nothing.
    std::fs::write(
        dir.join("a.queue"),
        format!("goal hyar-td3 4 {d}/late {SMALL} --set train.total_steps=200\n"),
    )
    .unwrap();
    std::fs::write(dir.join("a.last-start"), "2000-01-01 00:00").unwrap();
    let (code, log) = lane(&dir);
    assert_eq!(code, 0);
    assert!(
        log.contains("past the last start time (2000-01-01 00:00): not starting"),
        "{log}"
    );
    assert!(!dir.join("late").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// scripts/keep_run.sh: a finished run's kept files and its windows, never an unfinished run, never
/// over another run.
#[test]
fn keep_run_copies_a_finished_run_once_and_refuses_an_unfinished_one_or_another_run() {
    let dir: PathBuf = std::env::temp_dir().join(format!("hyar-keep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let train = |seed: u64, steps: u64| {
        let out = dir.join(format!("run{seed}"));
        let mut args: Vec<String> = format!("train --env goal --algo hyar-td3 --seed {seed} --quiet --steps {steps}")
            .split(' ')
            .map(String::from)
            .collect();
        args.extend(SMALL.split(' ').map(String::from));
        args.extend(["--out".into(), out.display().to_string()]);
        let st = Command::new(env!("CARGO_BIN_EXE_hyar")).args(&args).output().unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        out
    };
    let keep = |run: &Path, dest: &Path| {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/keep_run.sh");
        let out = Command::new("bash").arg(script).arg(run).arg(dest).output().unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let run0 = train(0, 300);
    let dest = dir.join("results/runs/goal/hyar-td3/seed0");
    let (code, err) = keep(&run0, &dest);
    assert_eq!(code, 0, "{err}");
    for f in ["config.toml", "eval.csv", "final.json"] {
        assert_eq!(
            std::fs::read(run0.join(f)).unwrap(),
            std::fs::read(dest.join(f)).unwrap(),
            "{f} is not the run's"
        );
    }
    assert!(!dest.join("progress.csv").exists() && !dest.join("checkpoint.bin").exists());
    let windows = std::fs::read_to_string(dest.join("windows.csv")).unwrap();
    let mut lines = windows.lines();
    assert_eq!(
        lines.next(),
        Some("start,end,greedy,exploring,critic_loss,rsc_discrete")
    );
    // One window of 10k steps holds the whole 300-step run.
    assert!(lines.next().unwrap().starts_with("0,10000,"), "{windows}");
    assert_eq!(lines.next(), None, "{windows}");
    // The same run again: nothing changes.
    assert_eq!(keep(&run0, &dest).0, 0);
    // Another run into the same place: refused, the kept one untouched.
    let run1 = train(1, 300);
    let (code, err) = keep(&run1, &dest);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("holds another run (config.toml differs)"), "{err}");
    assert_eq!(
        std::fs::read(run0.join("eval.csv")).unwrap(),
        std::fs::read(dest.join("eval.csv")).unwrap()
    );
    // An unfinished run (no final.json): refused, nothing written.
    std::fs::remove_file(run1.join("final.json")).unwrap();
    let other = dir.join("results/runs/goal/hyar-td3/seed1");
    let (code, err) = keep(&run1, &other);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("has no final.json: not a finished run"), "{err}");
    assert!(!other.exists());
    let left: Vec<_> = std::fs::read_dir(dest.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["seed0"], "a partial folder was left behind");
    let _ = std::fs::remove_dir_all(&dir);
}
