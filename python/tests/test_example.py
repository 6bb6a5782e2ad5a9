"""The example trainer runs end to end (its --quick CI setting): trains,
exports with write_policy, and `glider eval` flies the export with the same
bits as the Python env."""

import os
import subprocess
import sys

from conftest import REPO


def test_cem_example_quick(glider_bin, tmp_path):
    out = tmp_path / "cem.policy"
    r = subprocess.run(
        [sys.executable, str(REPO / "python" / "examples" / "cem_perch.py"), "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "GLIDER_BIN": str(glider_bin)},
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "glider eval: " in r.stdout and "(identical)" in r.stdout
    assert out.is_file()
