"""Committed results that match the code: every committed report comes from one commit
(``reports/manifest.json``, written by ``python -m mpc_docking.jobs.regenerate``), its PDF
is the one recorded, and the settings its job used (solver, mode, plant, navigation, SCP
iterations) are those the printed command would use today
(:func:`mpc_docking.cli.settings.command_settings`).  A changed default fails here until
the reports are regenerated.

The resolution itself is held against real jobs: cheap commands are flown and their
``summary.json`` settings compared with :func:`command_settings` of the same command."""

from __future__ import annotations

import hashlib
import json
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from mpc_docking.cli.settings import command_settings
from mpc_docking.jobs.regenerate import MANIFEST, REPORTS, command_line, recorded_settings

ROOT = Path(__file__).resolve().parents[1]
REPORTS_DIR = ROOT / "reports"
CAMPAIGN = REPORTS_DIR / "campaign_tumbling_target"


def _manifest() -> dict[str, object]:
    data: dict[str, object] = json.loads((REPORTS_DIR / MANIFEST).read_text("utf-8"))
    return data


def _argv(command: str) -> list[str]:
    words = shlex.split(command)
    assert words[0] == "mpc-docking", command
    return words[1:]


def test_every_committed_report_is_in_the_manifest_from_one_commit() -> None:
    m = _manifest()
    reports = m["reports"]
    assert isinstance(reports, dict)
    assert sorted(reports) == sorted(j.name for j in REPORTS)
    assert m["dirty"] is False, "regenerated from a checkout with uncommitted changes"
    commits = {r["git_commit"] for r in reports.values()}
    assert commits == {m["git_commit"]}, commits
    for job in REPORTS:
        rec = reports[job.name]
        assert rec["command"] == command_line(job)
        pdf = REPORTS_DIR / f"{job.name}.pdf"
        assert hashlib.sha256(pdf.read_bytes()).hexdigest() == rec["sha256"], (
            f"{pdf.name} is not the PDF the manifest records (regenerate the set)")


@pytest.mark.parametrize("job", REPORTS, ids=[j.name for j in REPORTS])
def test_recorded_settings_are_todays(job: object) -> None:
    reports = _manifest()["reports"]
    assert isinstance(reports, dict)
    rec = reports[job.name]  # type: ignore[attr-defined]
    today = command_settings(_argv(rec["command"]))
    assert rec["settings"] == today, (
        f"{job.name}: recorded {rec['settings']}, today's command uses {today}: "  # type: ignore[attr-defined]
        "regenerate the reports (python -m mpc_docking.jobs.regenerate reports/)")


def test_the_committed_campaign_used_todays_settings() -> None:
    summary = json.loads((CAMPAIGN / "summary.json").read_text("utf-8"))
    argv = _argv(summary["command"])
    today = command_settings(argv)
    assert summary.get("settings") == today, (summary.get("settings"), today)
    # every row from one commit: the one the campaign's README names
    readme = " ".join((CAMPAIGN / "README.md").read_text("utf-8").split())
    codes = list(summary["code_versions"])  # "0.1.0 (git abc1234)": count
    assert len(codes) == 1, codes
    commit = codes[0].rsplit("git ", 1)[-1].rstrip(")")
    assert f"`{commit}`" in readme, codes


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["run", "tests/data/short_docking.toml"],
    ["run", "tests/data/short_docking.toml", "--mode", "point", "--solver", "clarabel"],
    ["plan", "tests/data/short_docking.toml", "--N", "20", "--compare", ""],
    ["plan", "tests/data/short_docking.toml", "--mode", "synchronized", "--N", "20"],
    ["plan", "tests/data/short_rendezvous.toml"],
    ["run", "tests/data/short_rendezvous.toml"],
], ids=["run", "run-point-clarabel", "plan", "plan-sync", "rendezvous-plan", "rendezvous-run"])
def test_resolution_agrees_with_what_jobs_record(argv: list[str], tmp_path: Path) -> None:
    """``command_settings`` follows the verbs: each job's summary.json says the same."""
    done = subprocess.run([sys.executable, "-m", "mpc_docking", *argv, "--out",
                           str(tmp_path / "out"), "--quiet"], cwd=ROOT, capture_output=True,
                          text=True, check=False)
    assert done.returncode in (0, 1), done.stderr[-2000:]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text("utf-8"))
    assert recorded_settings(summary) == command_settings(argv)
