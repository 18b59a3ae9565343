"""Every example runs in its fast mode (so they never rot) and writes what it says."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _run(name: str, out: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MPLBACKEND": "Agg",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), "--fast", "--out", str(out)],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=1800,
                          check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    return proc


def test_every_example_is_listed_and_tested() -> None:
    scripts = {p.name for p in EXAMPLES.glob("*.py") if not p.name.startswith("_")}
    listed = (EXAMPLES / "README.md").read_text(encoding="utf-8")
    assert scripts == set(EXAMPLES_TESTED)
    for name in scripts:
        assert f"`{name}`" in listed, name


EXAMPLES_TESTED = ("seed_plan.py", "noisy_docking.py", "custom_target.py",
                   "compare_solvers.py", "campaign.py")


@pytest.mark.slow
def test_campaign_example(tmp_path: Path) -> None:
    proc = _run("campaign.py", tmp_path / "campaign")
    assert "/2 docked; statuses" in proc.stdout
    assert (tmp_path / "campaign" / "summary.json").is_file()


@pytest.mark.slow
def test_seed_plan_example(tmp_path: Path) -> None:
    proc = _run("seed_plan.py", tmp_path / "seed")
    assert "converged, verified True, N = 50, tf = 420 s" in proc.stdout
    assert (tmp_path / "seed" / "report.pdf").is_file()


@pytest.mark.slow
def test_noisy_docking_example(tmp_path: Path) -> None:
    proc = _run("noisy_docking.py", tmp_path / "noisy")
    assert "navigation position error" in proc.stdout
    assert (tmp_path / "noisy" / "log.parquet").is_file()


@pytest.mark.slow
def test_custom_target_example(tmp_path: Path) -> None:
    proc = _run("custom_target.py", tmp_path / "custom")
    assert "plan: converged, verified True" in proc.stdout
    assert "flight from the plan: point_reached" in proc.stdout  # point mode
    assert (tmp_path / "custom" / "run" / "scenario.toml").is_file()


@pytest.mark.slow
def test_compare_solvers_example(tmp_path: Path) -> None:
    proc = _run("compare_solvers.py", tmp_path / "cmp")
    header = proc.stdout.splitlines()[0].split()
    assert header == ["clarabel", "osqp"]
    assert (tmp_path / "cmp" / "osqp" / "summary.json").is_file()
