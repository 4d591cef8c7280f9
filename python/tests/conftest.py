"""Shared helpers: the `hyar` binary the Rust build made (for `hyar env replay`)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def hyar_bin():
    """`$HYAR_BIN`, or the release binary of this checkout (built by `cargo build --release`)."""
    path = pathlib.Path(os.environ.get("HYAR_BIN", ROOT / "target" / "release" / "hyar"))
    if not path.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "hyar"], cwd=ROOT, check=True)
    return str(path)
