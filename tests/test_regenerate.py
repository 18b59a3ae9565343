"""The regeneration command of the committed reports (its table and index; the jobs
themselves are the CLI's, tested elsewhere) and the reusable page-1 box."""

from __future__ import annotations

import io

import pypdf
import pytest

from mpc_docking.jobs import regenerate
from mpc_docking.report.builder import ReportBuilder
from mpc_docking.report.tables import KeyResult, state_cell, status_state


def test_every_committed_report_is_listed() -> None:
    """Each PDF named in reports/README.md's table has a job; references are plans."""
    names = {j.name for j in regenerate.REPORTS}
    assert len(names) == len(regenerate.REPORTS) == 14
    for job in regenerate.REPORTS:
        assert job.args[0] in ("plan", "run")
        for ref in (job.reference, job.counterpart):
            assert ref is None or (ref in names and ref.endswith("_plan"))


def test_index_names_the_commit() -> None:
    jobs = list(regenerate.REPORTS[:2])
    text = regenerate._index(jobs, "abc1234", False, {jobs[0].name: (12.0, 3.5)})
    assert "one commit, `abc1234`**" in text and "uncommitted" not in text
    assert f"[{jobs[0].name}.pdf]({jobs[0].name}.pdf)" in text and "12.0 s / 3.5 s" in text
    assert "Key results" in text  # the layout of each report kind
    assert "(with uncommitted changes)" in regenerate._index(jobs, "abc1234", True, {})


def test_unknown_report_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        regenerate.main(["--only", "no_such_report", "/nonexistent"])
    assert "unknown report(s) no_such_report" in capsys.readouterr().err


def test_key_results_page_is_reusable() -> None:
    """The campaign / solver-study page 1: states as words and colours, never a bare PASS
    for a criterion that is not required; the section is the outline's first entry."""
    b = ReportBuilder("mpc-docking campaign report: x", footer="campaign report · x")
    b.key_results_page("Campaign: x", [
        KeyResult("Docked", "97 of 100", "≥ 95 %", "ok"),
        KeyResult("Worst misalignment", "2.4 deg", "≤ 2 deg", "fail", "run 17"),
        ("Port alignment", "15.7 deg", "≤ 2 deg", "not_required", "point mode"),
        ("Median delta-v", "0.089 m/s", "", "warn", "above the plan"),
    ], status="point_reached", reason="3 runs in safe hold")
    b.text_page("1 Details", ["text"])
    pdf = b.render()
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    text = " ".join(reader.pages[0].extract_text().split())
    assert "Status: point_reached 3 runs in safe hold" in text
    assert "Worst misalignment 2.4 deg <= 2 deg NOT MET: run 17" in text
    assert "15.7 deg <= 2 deg not required: point mode" in text
    assert "caution: above the plan" in text and "PASS" not in text
    assert [o.title for o in reader.outline] == ["Key results", "1 Details"]
    assert status_state("point_reached") == "warn" and status_state("converged, verified") == "ok"
    assert status_state("collision") == "fail" and status_state("optimal, NOT verified") == "fail"
    assert state_cell("fail").text == "NOT MET"
