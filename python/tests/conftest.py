"""Shared fixtures: the repository, the `glider` command line."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
TIME_POLICY = REPO / "policies" / "time-b0.1-r200.policy"
ENERGY_POLICY = REPO / "policies" / "energy-b0.1-r200.policy"


@pytest.fixture(scope="session")
def glider_bin() -> pathlib.Path:
    """The `glider` binary: $GLIDER_BIN, else target/release/glider (built by
    `cargo build --release -p trainer --bin glider`; scripts/test.sh does)."""
    p = pathlib.Path(os.environ.get("GLIDER_BIN", REPO / "target" / "release" / "glider"))
    if not p.is_file():
        pytest.fail(
            f"{p} not found: run `cargo build --release -p trainer --bin glider` "
            "or set GLIDER_BIN (the bit-for-bit tests compare against the CLI)"
        )
    return p


def run(bin_path, *args) -> str:
    """Runs the CLI, failing the test with its stderr if it fails."""
    r = subprocess.run([str(bin_path), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"glider {' '.join(map(str, args))} failed:\n{r.stderr}"
    return r.stdout


def read_csv(path):
    """Rows of a trajectory CSV as lists of floats (exact: the CLI writes the
    shortest round-trip representation)."""
    lines = pathlib.Path(path).read_text().splitlines()
    assert lines[0] == "t,x,y,theta,u,v,w,tau"
    return [[float(v) for v in line.split(",")] for line in lines[1:]]
