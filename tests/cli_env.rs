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
