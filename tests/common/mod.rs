//! Helpers shared by the integration tests: the run directory's TensorBoard scalars as the
//! `tensorboard` package reads them.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python with the `tensorboard` package: `$HYAR_PYTHON`, else the repository's `.venv`
/// (`make venv` makes it; `make test` does so first).
pub fn python() -> PathBuf {
    let p = std::env::var_os("HYAR_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python"));
    assert!(
        p.exists(),
        "{} not found: run `make venv` (scripts/python-env.sh) or set HYAR_PYTHON",
        p.display()
    );
    p
}

/// The run directory's scalars as TensorBoard reads them: tag -> [[step, value, wall_time]].
pub fn events(run: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_events.py");
    let out = Command::new(python()).arg(script).arg(run).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// A tag's (step, value) pairs.
pub fn tagged(ev: &serde_json::Value, tag: &str) -> Vec<(u64, f64)> {
    ev[tag]
        .as_array()
        .unwrap_or_else(|| panic!("no tag {tag} in {ev}"))
        .iter()
        .map(|p| (p[0].as_u64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

/// The same steps, and values equal to f32 precision.
pub fn close(a: &[(u64, f64)], b: &[(u64, f64)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.0 == y.0 && (x.1 - y.1).abs() <= 1e-6 * (1.0 + y.1.abs()))
}
