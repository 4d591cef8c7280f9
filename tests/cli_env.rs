//! `hyar env list` and `hyar env replay` as a user runs them.

use std::io::Write;
use std::process::{Command, Stdio};

fn hyar(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hyar"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(stdin.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn json(line: &str) -> serde_json::Value {
    serde_json::from_str(line).unwrap()
}

#[test]
fn list_names_every_env() {
    let (code, out, _) = hyar(&["env", "list"], "");
    assert_eq!(code, 0);
    for name in [
        "platform",
        "goal",
        "hard-goal",
        "catch-point",
        "hard-move-4",
        "hard-move-10",
    ] {
        assert!(out.contains(name), "{name} missing from\n{out}");
    }
    assert!(out.contains("success rate") && out.contains("mean return"));
}

#[test]
fn replay_steps_resets_and_stops_at_a_bad_line() {
    let input = "{\"k\": 0, \"x\": [1.0]}\n{\"k\": 0, \"x\": [1.0]}\n{\"k\": 0, \"x\": [1.0]}\n{\"k\": 7, \"x\": [0.0]}\n{\"k\": 0, \"x\": [1.0]}\n";
    let (code, out, err) = hyar(&["env", "replay", "--env", "platform", "--noise-free"], input);
    let lines: Vec<&str> = out.lines().collect();
    assert_ne!(code, 0);
    assert!(err.contains("line 4") && err.contains("out of range"), "{err}");
    // reset, 3 steps (the third terminal), the reset after it; nothing after the bad line.
    assert_eq!(lines.len(), 5, "{out}");
    assert_eq!(json(lines[0])["reset"], true);
    let first = json(lines[1]);
    assert_eq!(first["substeps"], 20);
    assert!((first["reward"].as_f64().unwrap() - 0.0652029).abs() < 1e-6);
    assert_eq!(json(lines[3])["terminated"], true);
    assert_eq!(json(lines[4])["reset"], true);
}

#[test]
fn replay_with_init_checks_multi_step_dynamics() {
    let input = "{\"k\": 8, \"x\": [1.0]}\n{\"k\": 8, \"x\": [1.0]}\n";
    let init = "{\"agent\": [0, 0], \"target\": [0.5, 0]}";
    let args = [
        "env",
        "replay",
        "--env",
        "hard-move",
        "--n",
        "4",
        "--noise-free",
        "--init",
        init,
    ];
    let (code, out, err) = hyar(&args, input);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    let second = json(lines[2]);
    assert!((second["obs"][0].as_f64().unwrap() - 0.247487).abs() < 1e-6);
    assert!((second["reward"].as_f64().unwrap() + 0.212622).abs() < 1e-6);

    let (code, out, _) = hyar(
        &[
            "env",
            "replay",
            "--env",
            "goal",
            "--noise-free",
            "--init",
            "{\"y0\": 5}",
        ],
        "{\"k\": 1, \"raw\": [5.0]}\n",
    );
    assert_eq!(code, 0);
    let shot = json(out.lines().nth(1).unwrap());
    assert_eq!(shot["reward"], 50.0);
    assert_eq!(shot["substeps"], 38);
}

#[test]
fn replay_rejects_bad_arguments() {
    for args in [
        vec!["env", "replay", "--env", "pong"],
        vec!["env", "replay", "--env", "hard-move"],
        vec!["env", "replay", "--env", "hard-move", "--n", "13"],
        vec!["env", "replay", "--env", "goal", "--init", "{\"agent\": [0, 0]}"],
        vec!["env", "replay", "--env", "goal", "--init", "{\"y0\": 99}"],
        vec!["env", "replay", "--env", "catch-point", "--init", "{\"wat\": 1}"],
    ] {
        let (code, out, err) = hyar(&args, "");
        assert_ne!(code, 0, "{args:?} should fail");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert!(err.starts_with("error:"), "{args:?}: {err}");
    }
    let (code, _, err) = hyar(&["env", "replay", "--env", "goal"], "{\"k\": 0, \"x\": [0.1]}\n");
    assert_ne!(code, 0);
    assert!(err.contains("takes 2 parameter"), "{err}");
    let (code, _, err) = hyar(&["env", "replay", "--env", "goal"], "not json\n");
    assert_ne!(code, 0);
    assert!(err.contains("bad action line"), "{err}");
}

/// `hyar eval --trace` records each evaluation episode so that `hyar env replay --init` plays
/// it again step for step: Hard Move's steps are deterministic given the initial state.
#[test]
fn an_evaluation_trace_replays_to_the_same_episodes() {
    let dir = std::env::temp_dir().join(format!("hyar-test-{}-trace", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = dir.to_str().unwrap();
    let (code, _, err) = hyar(
        &[
            "train",
            "--env",
            "hard-move-4",
            "--algo",
            "hppo",
            "--steps",
            "1000",
            "--set",
            "train.eval_every=250",
            "--set",
            "train.eval_episodes=5",
            "--out",
            run,
            "--quiet",
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let trace = dir.join("trace.jsonl");
    let trace_arg = trace.to_str().unwrap();
    let (code, out, err) = hyar(&["eval", "--run", run, "--episodes", "6", "--trace", trace_arg], "");
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&trace).unwrap();
    let episodes: Vec<serde_json::Value> = text.lines().map(json).collect();
    assert_eq!(episodes.len(), 6);
    let mut wins = 0;
    for (i, ep) in episodes.iter().enumerate() {
        assert_eq!(ep["episode"], i);
        let actions: String = ep["actions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| format!("{a}\n"))
            .collect();
        let init = ep["init"].to_string();
        let (code, out, err) = hyar(
            &["env", "replay", "--env", "hard-move", "--n", "4", "--init", &init],
            &actions,
        );
        assert_eq!(code, 0, "{err}");
        let lines: Vec<serde_json::Value> = out.lines().map(json).collect();
        // reset, one line per action, the reset after the episode's end.
        let n = ep["actions"].as_array().unwrap().len();
        assert_eq!(lines.len(), n + 2, "episode {i}: {out}");
        let last = &lines[n];
        assert_eq!(last["obs"], ep["final_obs"], "episode {i}");
        assert_eq!(last["success"], ep["success"], "episode {i}");
        assert!(
            last["terminated"] == true || last["truncated"] == true,
            "episode {i} ends where the trace ends"
        );
        let ret: f64 = lines[1..=n].iter().map(|l| l["reward"].as_f64().unwrap()).sum();
        assert_eq!(ret, ep["return"].as_f64().unwrap(), "episode {i}");
        wins += usize::from(ep["success"] == true);
    }
    // The printed success rate is the trace's.
    assert!(out.contains(&format!("success {:.3}", wins as f64 / 6.0)), "{out}");
    // An existing trace is never overwritten; the command fails before evaluating.
    let (code, out, err) = hyar(&["eval", "--run", run, "--episodes", "6", "--trace", trace_arg], "");
    assert_ne!(code, 0);
    assert!(
        out.is_empty() && err.contains("trace.jsonl") && err.contains("exists"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&trace).unwrap(), text);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The replay inputs that used to be accepted and played as something else (issue of
/// silently wrong inputs): each is now refused, naming what was wrong, and nothing is played.
#[test]
fn replay_refuses_actions_it_used_to_misread() {
    let cases: [(&[&str], &str, &str); 6] = [
        (
            &["--env", "goal"],
            "{\"k\":999999,\"raw\":[0.0]}",
            "k = 999999 is out of range",
        ),
        (
            &["--env", "hard-goal"],
            "{\"k\":50,\"raw\":[0.0]}",
            "k = 50 is out of range",
        ),
        (
            &["--env", "goal"],
            "{\"k\":0,\"raw\":[10.0, 1.0, 2.0, 3.0]}",
            "exactly one value, got 4",
        ),
        (&["--env", "goal"], "[1,[0.1]]", "not a JSON object"),
        (&["--env", "catch-point"], "{\"k\":2}", "k = 2 is out of range"),
        (
            &["--env", "hard-move", "--n", "4"],
            "{\"k\":0,\"raw\":[0.1]}",
            "Platform and Goal",
        ),
    ];
    for (args, line, want) in cases {
        let mut all = vec!["env", "replay"];
        all.extend_from_slice(args);
        let (code, out, err) = hyar(&all, &format!("{line}\n"));
        assert_ne!(code, 0, "{line}");
        assert!(err.contains(want), "{line}: {err}");
        assert_eq!(out.lines().count(), 1, "{line}: only the reset line, got {out}");
    }
    // A position so far out that the reward overflows is refused up front.
    let (code, _, err) = hyar(
        &[
            "env",
            "replay",
            "--env",
            "hard-move",
            "--n",
            "4",
            "--init",
            "{\"agent\":[1e300,0],\"target\":[0,0]}",
        ],
        "",
    );
    assert_ne!(code, 0);
    assert!(err.contains("must lie in [-1000, 1000]"), "{err}");
}

/// Command lines that used to panic, abort, or be taken silently are refused with exit 2 and
/// a message naming the argument; none of them writes anything.
#[test]
fn bad_command_lines_are_refused_before_anything_runs() {
    let dir = std::env::temp_dir().join(format!("hyar-cli-bad-{}", std::process::id()));
    let out = dir.to_string_lossy().to_string();
    let runs = dir.join("runs").to_string_lossy().to_string();
    let emit = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "reproduce",
            "--emit",
            "slurm",
            "--envs",
            "platform",
            "--algos",
            "pdqn",
            "--runs",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.push(runs.clone());
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let slurm_cases: [(Vec<String>, &str); 6] = [
        (emit(&["--time", "1:2:3:4"]), "\"1:2:3:4\" is not a Slurm time"),
        (emit(&["--time", "12h"]), "\"12h\" is not a Slurm time"),
        (emit(&["--mem", "4GB"]), "\"4GB\" is not a Slurm memory size"),
        (emit(&["--partition", "a b"]), "\"a b\" is not a Slurm partition name"),
        (
            emit(&["--sbatch", "account=x"]),
            "\"account=x\" is not an sbatch option",
        ),
        (
            vec!["reproduce".into(), "--time".into(), "10".into(), "--status".into()],
            "--emit",
        ),
    ];
    for (args, want) in &slurm_cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, _, err) = hyar(&args, "");
        assert!(code == 2 || code == 1, "{args:?}: exit {code}\n{err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} wrote {}", dir.display());
    }
    let cases: [(Vec<&str>, &str); 6] = [
        (
            vec![
                "reproduce",
                "--envs",
                "platform",
                "--algos",
                "hppo",
                "--seeds",
                "0..18446744073709551615",
                "--status",
            ],
            "at most 10000",
        ),
        (
            vec![
                "reproduce",
                "--envs",
                "platform",
                "--seeds",
                "1000000000000",
                "--status",
            ],
            "at most 10000",
        ),
        (vec!["reproduce", "--jobs", "0", "--status"], "must be at least 1"),
        (
            vec!["train", "--env", "platform", "--set", "env=goal", "--out", &out],
            "given by --env",
        ),
        (
            vec!["train", "--env", "platform", "--profile", "../../..", "--out", &out],
            "not a profile name",
        ),
        (
            vec![
                "train", "--env", "platform", "--algo", "hppo", "--steps", "400", "--out", &out,
            ],
            "train.eval_every",
        ),
    ];
    for (args, want) in cases {
        let (code, _, err) = hyar(&args, "");
        assert!(code == 2 || code == 1, "{args:?}: exit {code}\n{err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} wrote {}", dir.display());
    }
}

/// A reader that goes away (`hyar env list | head -0`) ends the listing quietly with exit 0,
/// not with a panic; a stdin line that is not UTF-8 is refused naming its line.
#[test]
fn a_closed_stdout_is_not_a_panic_and_bad_stdin_names_its_line() {
    for _ in 0..5 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_hyar"))
            .args(["env", "list"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_hyar"))
        .args(["env", "replay", "--env", "platform"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"{\"k\": 0, \"x\": [0.5]}\nab\xff\xfe\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("line 2") && err.contains("UTF-8"), "{err}");
}

/// A final.json that does not parse is reported, naming it, by the table and `--status`: the
/// old reader took the run for unfinished and left it out of the table without a word.
#[test]
fn a_damaged_final_json_is_reported_not_skipped() {
    let root = std::env::temp_dir().join(format!("hyar-cli-final-{}", std::process::id()));
    let run = root.join("runs/platform/hhqn/seed0");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("final.json"), "{\"env\": \"platform\", \"sco").unwrap();
    let (runs, results) = (root.join("runs"), root.join("results"));
    let configs = concat!(env!("CARGO_MANIFEST_DIR"), "/data/configs");
    for mode in ["--summarise-only", "--status"] {
        let (code, _, err) = hyar(
            &[
                "reproduce",
                mode,
                "--envs",
                "platform",
                "--algos",
                "hhqn",
                "--seeds",
                "1",
                "--runs",
                &runs.to_string_lossy(),
                "--results",
                &results.to_string_lossy(),
                "--config-dir",
                configs,
            ],
            "",
        );
        assert_eq!(code, 2, "{mode}: {err}");
        assert!(err.contains("final.json is damaged"), "{mode}: {err}");
    }
    assert!(!results.join("table2.md").exists());
    std::fs::remove_dir_all(&root).unwrap();
}
