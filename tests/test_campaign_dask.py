"""Campaigns on Dask: the same seed gives the same rows whatever the worker count, a
campaign killed with SIGKILL resumes and loses nothing, another campaign's directory is
refused, and ``--only`` re-flies a row exactly (campaign_short.toml, point mode)."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from mpc_docking.campaign.results import ResultStore
from mpc_docking.campaign.runner import rows_equal, run_campaign
from mpc_docking.campaign.spec import CampaignSpec
from mpc_docking.cli import main
from mpc_docking.scenario import load_scenario

pytestmark = pytest.mark.slow
ROOT = Path(__file__).parents[1]
SHORT = Path("tests") / "data" / "campaign_short.toml"
RUNS = 3


def _spec() -> CampaignSpec:
    return CampaignSpec(scenario=load_scenario(ROOT / SHORT),
                        scenario_text=(ROOT / SHORT).read_text(encoding="utf-8"),
                        scenario_path=str(SHORT), runs=RUNS, seed=7, mode="point")


def _rows(root: Path) -> list[dict[str, Any]]:
    table = ResultStore(root).table()
    assert table is not None
    return table.to_pylist()


def _assert_same_rows(a: list[dict[str, Any]], b: list[dict[str, Any]]) -> None:
    assert [r["index"] for r in a] == [r["index"] for r in b] == list(range(RUNS))
    for x, y in zip(a, b, strict=True):
        assert rows_equal(x, y) == []


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted campaign on one worker, one run per task."""
    out = tmp_path_factory.mktemp("reference")
    run_campaign(_spec(), out, workers=1, chunk=1, progress=False)
    return out


def test_same_rows_with_two_workers(reference: Path, tmp_path: Path) -> None:
    run_campaign(_spec(), tmp_path, workers=2, chunk=2, progress=False)
    rows = _rows(tmp_path)
    _assert_same_rows(rows, _rows(reference))
    assert all(r["status"] in ("docked", "timeout", "collision", "aborted", "error",
                               "point_reached", "not_dockable", "safe_hold") for r in rows)
    assert {r["seed"] for r in rows} == {7}
    assert all(r["budget_fallbacks"] == 0 for r in rows)  # the test scenario's 5 s budget
    # every row says which code flew it (a resumed campaign may mix versions)
    from mpc_docking.util.provenance import code_version

    assert {r["code"] for r in rows} == {code_version()}


def _command(out: Path, seed: int = 7) -> list[str]:
    return [sys.executable, "-m", "mpc_docking", "campaign", str(SHORT), "--runs", str(RUNS),
            "--seed", str(seed), "--mode", "point", "--out", str(out), "--workers", "1",
            "--chunk", "1", "--quiet", "--no-report"]


def test_sigkill_and_resume_loses_nothing(reference: Path, tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    proc = subprocess.Popen(_command(out), cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300.0
        while not list((out / "runs").glob("part-*.parquet")):
            assert proc.poll() is None, "the campaign ended before its first part"
            assert time.monotonic() < deadline
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its worker processes
        proc.wait()
    parts = list((out / "runs").glob("part-*.parquet"))
    assert 1 <= len(parts) < RUNS
    # another campaign in the same directory is refused, with the difference named
    refused = subprocess.run(_command(out, seed=8), cwd=ROOT, capture_output=True, text=True)
    assert refused.returncode == 2
    assert "other arguments" in refused.stderr and "seed" in refused.stderr
    done = subprocess.run(_command(out), cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    indices = [i for p in (out / "runs").glob("part-*.parquet")
               for i in pq.read_table(p, columns=["index"])["index"].to_pylist()]
    assert sorted(indices) == list(range(RUNS))  # every index exactly once
    _assert_same_rows(_rows(out), _rows(reference))
    assert (out / "summary.json").is_file()


def test_only_reflies_a_row(reference: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["campaign", str(ROOT / SHORT), "--runs", str(RUNS), "--seed", "7", "--mode",
            "point", "--out", str(reference), "--only", "1"]
    code = main(argv)
    text = capsys.readouterr().out
    assert "matches the campaign's row" in text, text
    assert code == 0
    assert (reference / "replay" / "run-1" / "summary.json").is_file()


def test_grid_campaign_on_an_existing_scheduler(tmp_path: Path) -> None:
    """--scheduler: a campaign on a cluster it did not start; the grid's cells and the
    physical bound reach the rows, summary.json and the report."""
    import json

    from distributed import LocalCluster

    from mpc_docking.campaign.envelope import parse_grid_axis
    from mpc_docking.jobs.campaign import finish

    spec = dataclasses.replace(_spec(), runs=1, grid=(parse_grid_axis("thrust=0.08:0.12:2"),))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        store = run_campaign(spec, tmp_path, scheduler=cluster.scheduler_address,
                             progress=False)
    rows = _rows(tmp_path)
    assert [r["cell"] for r in rows] == [0, 1]
    assert [r["grid_thrust"] for r in rows] == [0.08, 0.12]
    summary = finish(spec, store, str(tmp_path))  # the summary, then the report
    bound = json.loads((tmp_path / "summary.json").read_text())["physical_bound"]
    assert bound == summary["physical_bound"]
    assert bound["authority_mps2"] == pytest.approx(0.1 / 100.0)
    assert (tmp_path / "report.pdf").stat().st_size > 10_000


def test_summary_only_reports_a_stopped_campaign(reference: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """A campaign stopped part-way (here: one part of the reference's three kept):
    ``--summary-only`` flies nothing, writes the summary and the report of the finished
    runs, says how many are missing, exits 1; on a directory without a campaign it is one
    line, exit 2."""
    import shutil

    out = tmp_path / "stopped"
    shutil.copytree(reference, out)
    for f in ResultStore(out).part_files()[1:]:
        f.unlink()
    for f in ("summary.json", "report.pdf"):
        (out / f).unlink(missing_ok=True)
    args = ["campaign", str(SHORT), "--runs", str(RUNS), "--seed", "7", "--mode", "point",
            "--out", str(out), "--quiet", "--summary-only"]
    assert main(args) == 1
    text = capsys.readouterr().out
    assert f"1 of {RUNS} runs finished" in text
    import json

    s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert s["runs_finished"] == 1 and s["runs_total"] == RUNS
    assert (out / "report.pdf").stat().st_size > 0
    assert len(_rows(out)) == 1  # nothing was flown
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([*args[:-4], "--out", str(empty), "--quiet", "--summary-only"]) == 2
    assert "no campaign here" in capsys.readouterr().err
