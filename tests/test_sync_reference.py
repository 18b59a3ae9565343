"""J against a reference for synchronized runs: the synchronized plan job
(``plan --mode synchronized``), a run report held against it, and, without one, against
the controller's own initial plan at t = 0 (summary.json ``initial_plan``).
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pypdf
import pytest

from mpc_docking import report
from mpc_docking.opt.scp import Trajectory
from mpc_docking.report import Provenance
from mpc_docking.report.records import initial_plan_reference, load_reference_plan

DATA = Path(__file__).parent / "data"
RUN = DATA / "run_small"
PLAN = DATA / "plan_n20"
PROVENANCE = Provenance("0.1.0", "abc1234", "3.11.0", (("numpy", "2.0.0"),))


def _norm(text: str) -> str:
    return " ".join(text.split())


def _copy(src: Path, dest: Path, **changes: Any) -> Path:
    """A copy of a result directory with summary.json fields changed."""
    shutil.copytree(src, dest)
    path = dest / "summary.json"
    data = json.loads(path.read_text())
    data.update(changes)
    path.write_text(json.dumps(data))
    return dest


def _texts(pdf: bytes) -> list[str]:
    return [_norm(p.extract_text()) for p in pypdf.PdfReader(io.BytesIO(pdf)).pages]


def _outline(pdf: bytes) -> list[str]:
    top = pypdf.PdfReader(io.BytesIO(pdf)).outline
    return [o.title for o in top if not isinstance(o, list)]


def test_synchronized_run_against_a_synchronized_plan(tmp_path: Path) -> None:
    """Page 1 of a synchronized run given a synchronized plan: J, the plan's J and
    J/J_plan (values from the two summaries), the plan named as synchronized, the
    planned-vs-flown page in the outline, no temporary path anywhere."""
    run = _copy(RUN, tmp_path / "run", mode="synchronized")
    plan = _copy(PLAN, tmp_path / "plan", mode="synchronized", cost=0.4975)
    ref = load_reference_plan(plan)
    assert ref.mode == "synchronized" and ref.kind == "plan"
    rec = report.load_run_record(run, reference_plan=plan)
    pdf = report.build_run_report(rec, PROVENANCE).render()
    texts = _texts(pdf)
    cost = json.loads((RUN / "summary.json").read_text())["cost"]
    assert f"Cost J (closed loop) {cost:.6g} plan J = 0.4975; J/J_plan = {cost / 0.4975:.4g}" \
        in texts[0]
    assert "Reference plan the synchronized plan of" in texts[0]
    assert "3 Planned and flown" in _outline(pdf)
    assert all(str(tmp_path) not in t and "/tmp" not in t for t in texts)


def test_run_without_a_plan_is_held_against_its_initial_plan(tmp_path: Path) -> None:
    """No plan given: J against the controller's initial plan at t = 0, labelled so."""
    initial = {"cost": 0.4991, "cost_thrust": 0.4991, "cost_torque": 0.0,
               "delta_v_mps": 0.0811, "tf_s": 420.0, "n_intervals": 30,
               "mode": "synchronized"}
    run = _copy(RUN, tmp_path / "run", mode="synchronized", initial_plan=initial)
    pdf = report.build_run_report(report.load_run_record(run), PROVENANCE).render()
    page1 = _texts(pdf)[0]
    cost = json.loads((RUN / "summary.json").read_text())["cost"]
    assert f"initial plan (t = 0) J = 0.4991; J/J_init = {cost / 0.4991:.4g}" in page1
    assert ("no open-loop plan given: J is held against the controller's initial plan at "
            "t = 0 (synchronized multi-start, horizon grid N = 30, tf = 420 s)") in page1
    assert "3 Planned and flown" not in _outline(pdf)  # no trajectory to overlay


def test_run_without_any_reference_says_so(tmp_path: Path) -> None:
    pdf = report.build_run_report(report.load_run_record(RUN), PROVENANCE).render()
    assert "no reference plan given" in _texts(pdf)[0]
    assert initial_plan_reference({}) is None and initial_plan_reference(None) is None


def test_initial_plan_figures_on_the_horizon_grid() -> None:
    """Cost and delta-v of a plan on a non-uniform grid, against sums written out."""
    from types import SimpleNamespace

    from mpc_docking.sim.flight.records import initial_plan_figures

    model = SimpleNamespace(mu_tf=0.01, mu_v=1.0, mu_m=2.0, mass_kg=100.0)
    ctrl = SimpleNamespace(model=model, mode="synchronized")
    grid = np.array([0.0, 2.0, 12.0, 22.0])
    v = np.array([[0.1, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, -0.03]])
    m = np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.1, 0.0]])
    traj = Trajectory(x=np.zeros((4, 6)), v=v, xa=np.zeros((4, 7)), m=m)
    out = initial_plan_figures(ctrl, traj, grid)  # type: ignore[arg-type]
    cost_v = 2.0 * 0.01 + 10.0 * 0.0004 + 10.0 * 0.0009
    cost_m = 2.0 * 0.25 + 10.0 * 0.01
    assert out["cost_thrust"] == pytest.approx(cost_v, rel=1e-12)
    assert out["cost_torque"] == pytest.approx(cost_m, rel=1e-12)
    assert out["cost"] == pytest.approx(0.01 * 22.0 + cost_v + 2.0 * cost_m, rel=1e-12)
    assert out["delta_v_mps"] == pytest.approx((0.2 + 0.2 + 0.3) / 100.0, rel=1e-12)
    assert out["tf_s"] == 22.0 and out["n_intervals"] == 3 and out["mode"] == "synchronized"


@pytest.mark.slow
def test_synchronized_plan_job(tmp_path: Path) -> None:
    """``plan --mode synchronized`` on a small grid: the synchronized optimum at the run's
    tf, re-simulated with the ports aligned and the rates matched; page 1 requires (and
    meets) the attitude and rate criteria; a run can be held against it."""
    from mpc_docking.jobs.plan import execute_plan, write_plan_outputs
    from mpc_docking.scenario import load_scenario

    sc = load_scenario("scenarios/tumbling_target.toml")
    outcome = execute_plan(sc, n_intervals=30, mode="synchronized")
    s = outcome.summary
    tf = sc.maneuver.tf_s if sc.maneuver.tf_s is not None else sc.maneuver.tf_max_s
    assert s.mode == "synchronized" and s.tf_s == tf  # the run's docking time
    # converged; not "verified" on this coarse grid: the re-simulated docking point misses
    # by the attitude discretization error of 14 s intervals while the servicer spins up
    # (2e-5 m against the 1e-6 m verification tolerance; N = 210 verifies, 4e-8 m)
    assert not s.tf_free and s.status == "converged"
    assert s.docking_position_error_m < sc.capture.position_tol_m
    write_plan_outputs(outcome, tmp_path)
    path = report.write_plan_report(tmp_path)
    page1 = _norm(pypdf.PdfReader(path).pages[0].extract_text())
    assert "synchronized, N = 30" in page1
    assert "not required" not in page1  # the attitude and rate criteria are required
    # page 1 holds the plan to its verification tolerances (one rule with the appendix):
    # this coarse plan is converged but not verified, and says why
    assert "Status: converged, NOT verified" in page1, page1
    assert "tolerances here: the plan's verification" in page1
    assert "which a finer grid (--N) reduces" in page1
    assert f"Cost J {s.cost:.6g}" in page1
    ref = load_reference_plan(tmp_path)
    assert ref.mode == "synchronized" and ref.cost == pytest.approx(s.cost, rel=1e-12)


def test_plan_mode_synchronized_needs_a_docking_scenario(tmp_path: Path) -> None:
    """``plan --mode synchronized`` on a dof-3 rendezvous: one line, exit 2, no output."""
    import contextlib

    from mpc_docking import cli

    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = cli.main(["plan", "scenarios/bevilacqua2008_case1.toml", "--mode",
                       "synchronized", "--out", str(tmp_path / "out")])
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1 and "needs docking ports (dof 6)" in lines[0]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
