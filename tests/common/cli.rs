//! The `hyar` binary as the tests call it.

use std::process::Command;

/// Runs `hyar args`: (success, stdout, stderr).
pub fn hyar(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hyar")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
