"""The PDF run report (closed-loop MPC docking) and the plan/run report dispatch.

Fixture ``tests/data/run_small``: ``execute_run(load_scenario("scenarios/tumbling_target.toml"))``
(perfect navigation, Clarabel; docked at 420 s after 210 steps): its ``summary.json``
(``run_summary_dict``), ``scenario.toml`` and ``log.npz`` subsampled to every 10th step plus
the last one (22 rows; the summary keeps the figures of all 210 steps).
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pypdf
import pypdfium2 as pdfium
import pytest
from matplotlib.figure import Figure

from mpc_docking import report
from mpc_docking.report import Cell, Group, Provenance, ReportBuilder
from mpc_docking.report import run as run_module
from mpc_docking.report import scaffold as scaffold_module
from mpc_docking.scenario import load_scenario

DATA = Path(__file__).parent / "data"
RUN = DATA / "run_small"
PLAN = DATA / "plan_n20"
PROVENANCE = Provenance("0.1.0", "abc1234", "3.11.0", (("numpy", "2.0.0"),))
"""Fixed provenance, so the bytes do not depend on the checkout or the environment."""
PAGES = 20  # 4.5-4.8: range and closing speed, projections, relative attitude, port frame;
# A.1 on four pages since the roll capture tolerances
"""Key results, events, budget, 8 figure pages, 2 scenario pages, settings, checks."""
SECTIONS = ["Key results", "1 Outcome and sequence of events",
            "2 Delta-v budget and constraint margins",
            "4.1 Docking-point errors", "4.2 Applied thrust and torque in body axes",
            "4.3 Trajectory in LVLH", "4.4 Attitude", "4.5 Range and closing speed",
            "4.6 Projections in LVLH", "4.7 Relative attitude before contact",
            "4.8 Approach in the target's port frame", "5.1 Constraint margins",
            "5.2 Terminal and keep-out slacks", "5.3 Timing, SCP iterations and fallbacks",
            "A.1 Scenario parameters", "A.2 Run options and solver settings", "A.3 All checks"]


def _copy(src: Path, dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        shutil.copy2(f, dest / f.name)
    return dest


def _norm(text: str) -> str:
    return " ".join(text.split())


def _section(texts: list[str], number: str) -> str:
    """The pages of the section whose title starts with ``number``, continuations included
    (the title follows the running header's closing parenthesis)."""
    return " ".join(t for t in texts if f") {number}" in t[:250])


def _summary() -> dict[str, Any]:
    data: dict[str, Any] = json.loads((RUN / "summary.json").read_text())
    return data


def _log() -> dict[str, Any]:
    with np.load(RUN / "log.npz") as npz:
        return {k: npz[k] for k in npz.files}


@pytest.fixture(scope="module")
def record() -> report.RunRecord:
    return report.load_run_record(RUN)


@pytest.fixture(scope="module")
def built(record: report.RunRecord) -> tuple[ReportBuilder, bytes]:
    b = report.build_run_report(record, PROVENANCE)
    return b, b.render()


@pytest.fixture(scope="module")
def texts(built: tuple[ReportBuilder, bytes]) -> list[str]:
    return [_norm(p.extract_text()) for p in pypdf.PdfReader(io.BytesIO(built[1])).pages]


def test_pages_and_sections(built: tuple[ReportBuilder, bytes], texts: list[str]) -> None:
    b, _ = built
    titles = [t for t, _ in b.sections]
    assert len(titles) == len(SECTIONS)
    for want, got in zip(SECTIONS, titles, strict=True):
        assert got.startswith(want)
    assert len(texts) == b.page_count == PAGES
    for title, number in b.sections:  # the contents point at the right pages
        assert _norm(title) in texts[number - 1]
        assert f"page {number} of {PAGES}" in texts[number - 1]
    assert "(continued)" in texts[15]


def test_outline(built: tuple[ReportBuilder, bytes]) -> None:
    """Bookmarks: one per section, the appendix sections nested under "Appendix"."""
    reader = pypdf.PdfReader(io.BytesIO(built[1]))
    top = reader.outline
    names = [o.title for o in top if not isinstance(o, list)]
    assert names[:3] == SECTIONS[:3] and names[-1] == "Appendix"
    nested = [o.title for o in top[-1]] if isinstance(top[-1], list) else []
    assert [n[:4] for n in nested] == ["A.1 ", "A.2 ", "A.3 "]
    pages = [reader.get_destination_page_number(o) for o in top if not isinstance(o, list)]
    assert pages == sorted(pages) and pages[0] == 0
    assert reader.metadata is not None
    assert reader.metadata.title == "mpc-docking run report: tumbling_target (point, clarabel)"


def test_key_figures_as_text(texts: list[str]) -> None:
    """Page 1 leads with the result: status, every criterion against its tolerance, the
    keep-out margin, delta-v, J, t_capture, compute and fallbacks."""
    s = _summary()
    page1 = texts[0]
    assert "Status: point_reached" in page1  # an older job's 'docked' in point mode
    assert "PASS" not in page1
    assert f"{s['docking_position_error_m']:.3g} m <= 0.01 m met" in page1
    assert f"{s['docking_velocity_error_mps']:.3g} m/s <= 0.001 m/s met" in page1
    att, rate = s["attitude_error_deg"], s["rate_error_degps"]
    assert f"{att:.3g} deg <= 2 deg caution: not required in point mode; {att / 2:.3g}" in page1
    assert f"{rate:.3g} deg/s <= 0.1 deg/s caution: not required in point mode" in page1
    margin = s["min_separation_m"] - s["keepout_m"]  # in the final approach, named apart
    assert f"final approach and contact: {margin:+.3g} m at t =" in page1
    assert "Minimum keep-out margin, approach (t <= 400 s)" in page1
    assert f"{s['delta_v_mps']:.4g} m/s" in page1 and f"{s['cost']:.6g}" in page1
    assert "no reference plan given" in page1
    assert (f"{s['step_time_median_ms']:.3g} / {s['step_time_p95_ms']:.3g} / "
            f"{s['step_time_max_ms']:.3g} ms") in page1
    assert "Fallbacks (previous plan applied) 0 of 210 steps met" in page1
    assert f"Run computed {s['created_utc']}" in page1 and "git abc1234" in page1
    settings = _section(texts, "A.2 ")
    assert "as saved in summary.json" in settings and "solver.eps 1e-08" in settings
    checks = _section(texts, "A.3 ")
    assert "Outcome of the run docked point_reached or docked PASS" in checks


@pytest.mark.slow
def test_no_temporary_paths(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run directory under a temporary directory: its path appears on no page."""
    monkeypatch.setattr(scaffold_module, "collect_provenance", lambda: PROVENANCE)
    run_dir = _copy(RUN, tmp_path / "run")
    out = report.write_run_report(run_dir)
    text = " ".join(p.extract_text() for p in pypdf.PdfReader(out).pages)
    assert str(tmp_path) not in text and "/tmp" not in text


@pytest.mark.slow
def test_saved_capture_and_events_are_used(record: report.RunRecord) -> None:
    """Newer summaries: status, capture criteria and events come from summary.json."""
    s = _summary() | {
        "status": "point_reached", "reason": "point mode: ports 15.7 deg apart",
        "capture": {"position_m": {"value": 2e-5, "tolerance": 0.01, "required": True,
                                   "met": True},
                    "attitude_deg": {"value": 15.7, "tolerance": 2.0, "required": False,
                                     "met": False}},
        "events": [{"t_s": 0.0, "kind": "initial_plan", "detail": "plan J = 0.5"},
                   {"t_s": 420.0, "kind": "capture", "detail": "point reached"}],
        "cli_overrides": {"tf": 420.0, "mode": "point", "out": "/tmp/mpc-x/run"}}
    b = report.build_run_report(report.run_record(s, record.log, record.scenario), PROVENANCE)
    texts = [_norm(p.extract_text()) for p in pypdf.PdfReader(io.BytesIO(b.render())).pages]
    assert "Status: point_reached point mode: ports 15.7 deg apart" in texts[0]
    assert "15.7 deg <= 2 deg caution: not required" in texts[0]
    assert ("scenario.toml --tf 420 --mode point --out run" in texts[0]
            and "inferred" not in texts[0])
    assert "--out run" in texts[0] and "/tmp" not in " ".join(texts)  # no temporary path
    assert "initial_plan plan J = 0.5" in texts[1]
    assert "PASS" not in texts[0]


@pytest.mark.slow
def test_reference_plan(record: report.RunRecord) -> None:
    """With the plan of the same docking: J/J_plan on page 1 and the overlay page."""
    ref = report.records.load_reference_plan(PLAN)
    rec = report.run_record(_summary(), record.log, record.scenario, reference=ref)
    b = report.build_run_report(rec, PROVENANCE)
    assert "3 Planned and flown" in [t for t, _ in b.sections]
    page1 = _norm(pypdf.PdfReader(io.BytesIO(b.render())).pages[0].extract_text())
    ratio = _summary()["cost"] / ref.cost
    assert f"J/J_plan = {ratio:.4g}" in page1


def test_every_page_renders(built: tuple[ReportBuilder, bytes]) -> None:
    doc = pdfium.PdfDocument(built[1])
    try:
        assert len(doc) == PAGES
        for i in range(len(doc)):
            image = doc[i].render(scale=0.25).to_numpy()
            assert image.ndim == 3 and image.shape[0] > image.shape[1]  # portrait A4
            assert np.ptp(image) > 100, f"page {i + 1} is blank"
    finally:
        doc.close()


@pytest.mark.slow
def test_deterministic_bytes(built: tuple[ReportBuilder, bytes], tmp_path: Path,
                             monkeypatch: pytest.MonkeyPatch) -> None:
    """A second, independent render of the same files gives the same bytes."""
    monkeypatch.setattr(scaffold_module, "collect_provenance", lambda: PROVENANCE)
    out = report.write_run_report(RUN, tmp_path / "report.pdf")
    assert out == tmp_path / "report.pdf"
    assert out.read_bytes() == built[1]
    assert not (RUN / "report.pdf").exists()


@pytest.mark.slow
def test_in_memory_report(texts: list[str]) -> None:
    """What the run job renders before writing anything: the same pages, no directory."""
    scenario = load_scenario(RUN / "scenario.toml")
    data = report.run_report(_summary(), _log(), scenario, provenance=PROVENANCE)
    assert data.startswith(b"%PDF-") and len(data) < 3 * 1024 * 1024
    reader = pypdf.PdfReader(io.BytesIO(data))
    assert reader.metadata is not None and reader.metadata.title.startswith(
        "mpc-docking run report: tumbling_target")
    assert "/CreationDate" not in reader.metadata and "/ModDate" not in reader.metadata
    assert len(reader.pages) == PAGES
    assert _norm(reader.pages[4].extract_text()) == texts[4]


def _boom(*_args: object, **_kwargs: object) -> Figure:
    raise RuntimeError("figure failed")


def test_failure_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run_dir = _copy(RUN, tmp_path / "run")
    monkeypatch.setattr(run_module, "figure_run_timing", _boom)
    before = sorted(run_dir.iterdir())
    with pytest.raises(RuntimeError, match="figure failed"):
        report.write_run_report(run_dir)
    assert sorted(run_dir.iterdir()) == before  # no report.pdf, no temporary file
    old = run_dir / "report.pdf"
    old.write_bytes(b"previous report")
    with pytest.raises(RuntimeError, match="figure failed"):
        report.write_report(run_dir)
    assert old.read_bytes() == b"previous report"


def _cell_text(cell: object) -> str:
    return cell.text if isinstance(cell, Cell) else str(cell)


def test_failed_run_is_marked(record: report.RunRecord) -> None:
    """A collision: the status, separation and capture checks fail, the bounds still pass."""
    s = _summary() | {"status": "collision", "reason": "separation 1.990000 m",
                      "t_capture_s": None, "min_separation_m": 1.99,
                      "docking_position_error_m": 0.5}
    rec = report.run_record(s, record.log, record.scenario)
    rows, passed = run_module.outcome_rows(rec)
    assert not passed
    results = {_cell_text(r[0]): _cell_text(r[3]) for r in rows if not isinstance(r, Group)}
    assert results["Outcome of the run"] == "FAIL"
    assert results["Minimum separation |rho| (truth, dense output of every step)"] == "FAIL"
    assert results["Docking-point position error at the end"] == "FAIL"
    assert results["Docking-point relative velocity at the end"] == "PASS"
    assert results["Maximum applied torque, max ||m||_inf"] == "PASS"


def test_run_without_steps_still_reports(record: report.RunRecord) -> None:
    empty = {k: v[:0] for k, v in record.log.items()}
    s = _summary() | {"status": "aborted", "reason": "solver failed", "t_capture_s": None,
                      "steps": 0}
    b = report.build_run_report(report.run_record(s, empty, record.scenario), PROVENANCE)
    assert "1 Figures" in [t for t, _ in b.sections]
    text = _norm(pypdf.PdfReader(io.BytesIO(b.render())).pages[0].extract_text())
    assert "Status: aborted solver failed" in text


def test_bad_inputs_are_refused(record: report.RunRecord, tmp_path: Path) -> None:
    s = _summary()
    del s["status"]
    with pytest.raises(ValueError, match="missing status"):
        report.run_record(s, record.log, record.scenario)
    log = dict(record.log)
    del log["terminal_slack"]
    with pytest.raises(ValueError, match="terminal_slack"):
        report.run_record(_summary(), log, record.scenario)
    log = dict(record.log) | {"t": record.log["t"][:-1]}
    with pytest.raises(ValueError, match="differ in length"):
        report.run_record(_summary(), log, record.scenario)
    run_dir = _copy(RUN, tmp_path / "run")
    (run_dir / "log.npz").unlink()
    with pytest.raises(FileNotFoundError, match=r"log\.npz: missing"):
        report.load_run_record(run_dir)


def test_write_report_dispatch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """trajectory.npz -> plan report, log.npz -> run report; neither or both is an error.

    The writers are stubbed (both are tested above; test_failure_writes_nothing goes
    through the real dispatch to the run report).
    """
    seen: list[tuple[str, str]] = []

    def stub(kind: str) -> Any:
        def write(result_dir: Path, out: Path | None = None) -> Path:
            seen.append((kind, Path(result_dir).name))
            return out or Path(result_dir) / "report.pdf"
        return write

    monkeypatch.setattr(report, "write_plan_report", stub("plan"))
    monkeypatch.setattr(report, "write_run_report", stub("run"))
    run_dir, plan_dir = _copy(RUN, tmp_path / "a_run"), _copy(PLAN, tmp_path / "a_plan")
    assert report.report_kind(run_dir) == "run" and report.report_kind(plan_dir) == "plan"
    assert report.write_report(plan_dir) == plan_dir / "report.pdf"
    assert report.write_report(run_dir, tmp_path / "x.pdf") == tmp_path / "x.pdf"
    assert seen == [("plan", "a_plan"), ("run", "a_run")]
    with pytest.raises(report.ResultDirError, match="no such directory"):
        report.write_report(tmp_path / "nothing")
    shutil.copy(RUN / "log.npz", plan_dir / "log.npz")
    with pytest.raises(ValueError, match="both"):
        report.write_report(plan_dir)


def test_compute_is_cpu_against_the_budget_and_includes_the_initial_plan(
        record: report.RunRecord) -> None:
    """Issue 32: the compute figures were wall times against a budget defined in CPU time,
    without the initial plan.  With CPU times in the log, page 1 holds the CPU time per step
    against the budget, the wall time apart, and the totals include the initial plan."""
    from dataclasses import replace

    from mpc_docking.report.run_tables import compute_rows

    n = record.steps
    log = dict(record.log) | {"compute_time_s": np.full(n, 0.004)}
    s = _summary() | {"initial_plan": {"wall_time_s": 2.0, "compute_time_s": 1.5}}
    rec = report.run_record(s, log, record.scenario)
    rows = {r.label: r for r in compute_rows(rec)}
    cpu = rows["Compute per step, CPU (controller thread), median / p95 / max"]
    assert cpu.value == "4 / 4 / 4 ms" and "time budget" in cpu.reference
    wall = rows["Wall time per step, median / p95 / max"]
    assert "initial plan 2 s = 1 Ts" in wall.reason
    total = next(r for label, r in rows.items() if label.startswith("Compute in total"))
    expected_cpu = 0.004 * n + 1.5
    assert total.value.startswith(f"{expected_cpu:.3g} s / ")
    old = compute_rows(replace(record))  # an older job: no CPU column
    assert not any("CPU (controller" in r.label for r in old)
    assert any("is CPU time, not recorded" in r.reference for r in old)


def test_keepout_margin_is_the_approachs_minimum(record: report.RunRecord) -> None:
    """Page 1's keep-out margin was the contact geometry at t = 420 s; now the approach's
    minimum (before the final approach), the final approach and contact named apart."""
    from mpc_docking.report.run_tables import approach_margin, margin_rows

    split = approach_margin(record)
    assert split is not None and split.approach_m is not None
    t_end = record.column("t") + record.summary.control_period_s
    early = t_end <= split.t_final_approach_s + 1e-9
    assert split.approach_m == pytest.approx(np.min(record.column("separation_margin_m")[early]))
    row = margin_rows(record)[0]
    assert row.label.startswith("Minimum keep-out margin, approach")
    assert "final approach and contact" in row.reason


def test_infeasible_steps_say_why(record: report.RunRecord) -> None:
    from mpc_docking.report.run_tables import infeasible_row

    status = np.asarray(record.log["status"]).astype("<U16")
    reason = np.asarray(record.log["reason"]).astype("<U80").copy()
    status[1], reason[1] = "infeasible", "terminal velocity slack 0.0022 m/s > 0.001 m/s"
    rec = report.run_record(_summary(), dict(record.log) | {"status": status,
                                                            "reason": reason},
                            record.scenario)
    row = infeasible_row(rec)
    assert row is not None and row.value == "1"
    assert "terminal velocity slack 0.0022 m/s" in row.reason
    assert infeasible_row(record) is None or "first at t =" in infeasible_row(record).reason
