"""``mpc-docking plan`` and ``run`` on dof-3 rendezvous scenarios, and their PDF reports.

Plans use N = 100 (about a second each).  OSQP solves the ``fuel_l1`` LP at this N (ADMM with
polishing; the rendezvous settings allow 100 000 iterations) to the same delta-v as Clarabel,
and cannot solve the ``fuel`` SOCP (exit 2).  The closed-loop CLI test flies case 2 (1982 s,
199 steps) with the energy cost, the fastest QP.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pypdf
import pypdfium2 as pdfium
import pytest

from mpc_docking import cli, report
from mpc_docking.jobs import rendezvous as job
from mpc_docking.report import rendezvous as rreport

pytestmark = pytest.mark.slow  # every test here plans or flies a full 3-DOF case

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "scenarios" / "bevilacqua2008_case1.toml"
CASE2 = ROOT / "scenarios" / "bevilacqua2008_case2.toml"
SHORT_DOCKING = ROOT / "tests" / "data" / "short_docking.toml"
N = "100"


def _texts(pdf: bytes) -> list[str]:
    return [" ".join(p.extract_text().split()) for p in pypdf.PdfReader(io.BytesIO(pdf)).pages]


def _assert_pages_render(pdf: bytes) -> int:
    doc = pdfium.PdfDocument(pdf)
    try:
        for i in range(len(doc)):
            image = doc[i].render(scale=0.25).to_numpy()
            assert image.ndim == 3 and image.shape[0] > image.shape[1]  # portrait A4
            assert np.ptp(image) > 100, f"page {i + 1} is blank"
        return len(doc)
    finally:
        doc.close()


def _summary(out: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return data


@pytest.fixture(scope="module")
def plans(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``plan`` on case 1 with every cost (Clarabel) and fuel_l1 with OSQP."""
    base = tmp_path_factory.mktemp("plans")
    out: dict[str, Path] = {}
    for cost, solver in (("fuel", "clarabel"), ("fuel_l1", "clarabel"), ("energy", "clarabel"),
                         ("time_fuel", "clarabel"), ("fuel_l1", "osqp")):
        d = base / f"{cost}_{solver}"
        code = cli.main(["plan", str(CASE1), "--N", N, "--cost", cost, "--solver", solver,
                         "--out", str(d)])
        assert code == cli.EXIT_OK, (cost, solver)
        out[f"{cost}_{solver}"] = d
    return out


def test_plan_writes_every_output_for_every_cost(plans: dict[str, Path]) -> None:
    for key, d in plans.items():
        for name in ("summary.json", "trajectory.npz", "scenario.toml", "report.pdf"):
            assert (d / name).is_file(), (key, name)
        s = _summary(d)
        assert s["kind"] == "rendezvous_plan" and s["verified"] and s["N"] == 100
        assert s["final_position_error_m"] <= 1e-6 and s["final_velocity_error_mps"] <= 1e-7
        assert s["max_violation_pct"] <= 1e-4
        assert s["paper"]["tf_s"] == 3025.0 and s["paper"]["delta_v_mps"] == 0.5
        assert s["fuel_at_paper_tf"]["tf_s"] == 3025.0
        # the fuel optimum is a lower bound of every plan's Eq. (38) delta-v at the same tf
        assert s["delta_v_mps"] >= s["fuel_at_tf"]["delta_v_mps"] * (1.0 - 1e-6)
        assert 0.0 < s["compute_pct_of_tf"] < 1.0
        with np.load(d / "trajectory.npz") as npz:
            assert npz["u"].shape == (100, 3) and npz["x"].shape == (101, 6)
    fuel = _summary(plans["fuel_clarabel"])
    assert fuel["tf_source"] == "paper" and fuel["cost"] == "fuel"
    assert fuel["delta_v_mps"] == pytest.approx(fuel["fuel_at_paper_tf"]["delta_v_mps"],
                                                rel=1e-6)
    tfuel = _summary(plans["time_fuel_clarabel"])
    assert tfuel["tf_source"] == "search" and tfuel["search_n_solves"] > 10
    assert tfuel["tf_s"] == pytest.approx(600.0, abs=1.0)  # the minimum time dominates J(tf)
    l1 = [_summary(plans[f"fuel_l1_{s}"])["delta_v_l1_mps"] for s in ("clarabel", "osqp")]
    assert l1[1] == pytest.approx(l1[0], rel=1e-4)


def test_plan_report_pages_render_and_show_table2(plans: dict[str, Path]) -> None:
    pdf = (plans["fuel_clarabel"] / "report.pdf").read_bytes()
    pages = _assert_pages_render(pdf)
    texts = _texts(pdf)
    # key results, table, 3 figs, 3 scenario, 2 settings (the command's options recorded), checks
    assert len(texts) == pages == 11
    assert "Status: optimal, verified" in texts[0] and "PASS" not in texts[0]
    table = next(t for t in texts if "1 Comparison with the paper's Table 2" in t
                 and "final time tf" in t)
    s = _summary(plans["fuel_clarabel"])
    assert "final time tf 3025 s 3025 s 3025 s 3025 s" in table
    assert f"delta-v, Eq. (38) sum ||u|| dt 0.5 m/s {s['delta_v_mps']:.4f} m/s" in table
    assert "computing time, % of tf 2.9 %" in table
    assert "weight w of Eq. (35) 0.9" in table
    tsearch = _texts((plans["time_fuel_clarabel"] / "report.pdf").read_bytes())
    assert any("2.4 Final-time search J(tf)" in t for t in tsearch)


def test_plan_rejects_osqp_for_the_socp_and_cost_for_dof6(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x"
    assert cli.main(["plan", str(CASE1), "--N", N, "--cost", "fuel", "--solver", "osqp",
                     "--out", str(out)]) == cli.EXIT_USAGE
    assert "second-order-cone" in capsys.readouterr().err
    assert cli.main(["plan", str(SHORT_DOCKING), "--cost", "fuel", "--out", str(out)]) == 2
    assert "--cost applies to dof-3" in capsys.readouterr().err
    assert cli.main(["run", str(CASE1), "--mode", "synchronized", "--out", str(out)]) == 2
    assert "docking ports" in capsys.readouterr().err
    assert not out.exists()


def test_an_unreachable_final_state_is_infeasible_not_optimal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With a 1e-6 N thruster the final state is out of reach at the paper's tf: the convex
    problem still solves (the exact penalty's slack), but the plan says INFEASIBLE with the
    miss, exits 1, and its report's status says infeasible (it said "optimal")."""
    from mpc_docking.api import scenario_with

    weak = scenario_with(CASE1, servicer={"max_thrust_N": 1e-6}, save_as=tmp_path / "w.toml")
    out = tmp_path / "p"
    code = cli.main(["plan", weak.source, "--N", N, "--tf", "3025", "--cost", "energy",
                     "--out", str(out)])
    text = capsys.readouterr().out
    assert code == cli.EXIT_FAILURE
    assert "INFEASIBLE (solver: optimal)" in text and "NOT feasible: the plan misses" in text
    s = _summary(out)
    assert s["feasible"] is False and s["final_position_error_m"] > 100.0
    page1 = _texts((out / "report.pdf").read_bytes())[0]
    assert "Status: infeasible (solver: optimal), NOT verified" in page1


def test_plan_report_failure_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    def broken(*_args: object, **_kw: object) -> bytes:
        raise OSError("injected render failure")

    monkeypatch.setattr(rreport, "rendezvous_plan_report", broken)
    out = tmp_path / "plan"
    assert cli.main(["plan", str(CASE1), "--N", "20", "--cost", "energy",
                     "--out", str(out)]) == cli.EXIT_FAILURE
    assert "injected render failure" in capsys.readouterr().err
    assert not out.exists()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("run") / "case2"
    assert cli.main(["run", str(CASE2), "--cost", "energy", "--out", str(d)]) == cli.EXIT_OK
    return d


def test_run_writes_outputs_and_arrives(run_dir: Path) -> None:
    for name in ("summary.json", "log.parquet", "open_loop.npz", "scenario.toml", "report.pdf"):
        assert (run_dir / name).is_file(), name
    s = _summary(run_dir)
    assert s["kind"] == "rendezvous_run" and s["status"] == "captured"
    assert s["tf_s"] == 1982.0 and s["tf_source"] == "paper"
    assert s["final_position_error_m"] <= 0.01 and s["final_velocity_error_mps"] <= 0.001
    assert s["delta_v_ratio"] <= 1.05
    assert s["steps"] == 199 and s["fallbacks"] == 0
    assert s["paper"]["delta_v_mps"] == 0.898
    import pandas as pd

    log = pd.read_parquet(run_dir / "log.parquet")
    assert len(log) == 199 and "t_s" in log.columns
    with np.load(run_dir / "open_loop.npz") as npz:
        assert npz["open_loop_u"].shape == (199, 3)


def test_run_report_pages_render_and_show_table2(run_dir: Path) -> None:
    pdf = (run_dir / "report.pdf").read_bytes()
    pages = _assert_pages_render(pdf)
    texts = _texts(pdf)
    assert len(texts) == pages == 13  # A.1 on three pages (the navigation fields)
    assert "Status: captured" in texts[0]
    s = _summary(run_dir)
    assert f"Delta-v, closed loop {s['delta_v_mps']:.5g} m/s" in texts[0]
    table = next(t for t in texts if "1 Comparison with the paper's Table 2" in t
                 and "final time tf" in t)
    assert "final time tf 1982 s 1982 s 1982 s" in table
    assert (f"delta-v, Eq. (38) sum ||u|| dt 0.898 m/s {s['delta_v_mps']:.4f} m/s "
            f"{s['open_loop']['delta_v_mps']:.4f} m/s") in table
    assert "max control-bound violation (commanded) 5.9 %" in table
    assert "computing time, % of tf 4.2 %" in table
    outcome = next(t for t in texts if "A.3 Outcome" in t and "Checks" in t)
    assert outcome.count("PASS") == 5 and "FAIL" not in outcome
    # `mpc-docking report DIR` re-renders it from the files
    again = report.write_report(run_dir, run_dir / "again.pdf")
    assert _assert_pages_render(again.read_bytes()) == pages


def test_report_dispatch_and_kind(run_dir: Path, plans: dict[str, Path]) -> None:
    assert report.rendezvous_kind(run_dir) == "rendezvous_run"
    assert report.rendezvous_kind(plans["energy_clarabel"]) == "rendezvous_plan"
    assert report.rendezvous_kind(ROOT / "tests" / "data" / "run_small") is None
    out = plans["energy_clarabel"] / "re.pdf"
    assert cli.main(["report", str(plans["energy_clarabel"])]) == cli.EXIT_OK
    assert report.write_report(plans["energy_clarabel"], out) == out
    assert _assert_pages_render(out.read_bytes()) == 11
    rec = report.load_rendezvous_record(plans["energy_clarabel"])
    with pytest.raises(ValueError, match="not a rendezvous run"):
        report.write_rendezvous_run_report(plans["energy_clarabel"])
    bad = dict(rec.summary)
    del bad["tf_s"]
    with pytest.raises(ValueError, match="missing tf_s"):
        report.rendezvous_record("rendezvous_plan", bad, rec.arrays, rec.scenario)


def test_fixed_final_time_sources() -> None:
    from mpc_docking import load_scenario

    sc = load_scenario(CASE2)
    assert job.fixed_final_time(sc) == (1982.0, "paper")
    assert job.fixed_final_time(sc, 1500.0) == (1500.0, "option")
    short = load_scenario(ROOT / "tests" / "data" / "short_rendezvous.toml")
    assert job.fixed_final_time(short) == (800.0, "scenario")
