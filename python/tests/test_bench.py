"""python/bench.py runs (a very short measurement; the numbers are in
docs/python.md) and checks its numpy step against the Rust one first."""

import json
import subprocess
import sys

from conftest import REPO


def test_bench_runs(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, str(REPO / "python" / "bench.py"), "--seconds", "0.05", "--sizes", "1", "8",
         "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(out.read_text())
    assert [row["n"] for row in rows] == [1, 8]
    assert all(row["rust_1"] > 0 and row["numpy"] > 0 for row in rows)
