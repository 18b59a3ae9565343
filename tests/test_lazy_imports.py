"""A command line that answers at once: ``--version``, ``--help``, ``validate`` and every
bad input are answered before any solver, Dask, matplotlib or compiled kernel loads
(issue: start-up at most twice ``python -c "import numpy, scipy"``; the timings themselves
are ``mpc-docking bench startup``, never a timed test).

Each case runs the CLI in a fresh interpreter and lists the heavy packages it imported."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = str(ROOT / "scenarios" / "tumbling_target.toml")
RENDEZVOUS = str(ROOT / "scenarios" / "bevilacqua2008_case1.toml")
HEAVY = ("cvxpy", "clarabel", "osqp", "piqp", "numba", "matplotlib", "dask", "distributed",
         "casadi", "pyarrow", "Basilisk", "plotly", "mpc_docking.guidance.docking_kernels")

PROBE = """
import contextlib, io, json, sys
from mpc_docking.cli import main
out, err = io.StringIO(), io.StringIO()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
    try:
        rc = main(sys.argv[1:])
    except SystemExit as exc:
        rc = exc.code
heavy = sorted(m for m in {heavy!r} if m in sys.modules)
print(json.dumps({{"rc": rc, "heavy": heavy, "err": err.getvalue()}}))
"""


def _probe(argv: list[str]) -> dict[str, object]:
    done = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv],
                          capture_output=True, text=True, check=True, cwd=ROOT)
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


@pytest.mark.parametrize(("argv", "rc"), [
    (["--version"], 0),
    (["--help"], 0),
    (["run", "--help"], 0),
    (["validate", SCENARIO], 0),
    (["run", SCENARIO, "--bogus"], 2),
    (["run", "/nonexistent/scenario.toml"], 2),
    (["run", SCENARIO, "--tf", "-1"], 2),
    (["run", SCENARIO, "--out", "/proc/x"], 2),
    (["run", SCENARIO, "--tf", "1e6"], 2),  # a horizon too fine: refused before any solver
    (["run", RENDEZVOUS, "--out", "/proc/x"], 2),
    (["plan", SCENARIO, "--N", "1"], 2),
    (["plan", SCENARIO, "--out", "/proc/x"], 2),
    (["plan", RENDEZVOUS, "--mode", "synchronized"], 2),
    (["campaign", SCENARIO, "--runs", "0", "--out", "/tmp/mpc-docking-lazy-campaign"], 2),
    (["campaign", SCENARIO, "--runs", "2", "--out", "/proc/x"], 2),
])
def test_answers_without_heavy_imports(argv: list[str], rc: int) -> None:
    result = _probe(argv)
    assert result["rc"] == rc, result["err"]
    assert result["heavy"] == [], (argv, result["heavy"])
    if rc == 2:
        lines = str(result["err"]).strip().splitlines()
        assert lines and lines[-1].startswith("error:"), result["err"]
