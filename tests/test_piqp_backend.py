"""The direct PIQP backend: every block present, the high-accuracy reference's
solution, a clear message when PIQP is absent."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import (
    Scaling,
    SubproblemData,
    SubproblemError,
    SubproblemSpec,
    data_from_record,
)
from mpc_docking.opt.solvers import SolverSettings, default_settings
from mpc_docking.studies.solver_study import variants, violation

DATA = Path(__file__).resolve().parent / "data"


def _recorded() -> tuple[SubproblemSpec, list[SubproblemData]]:
    z = np.load(DATA / "tumbling_mpc_subproblems.npz")
    spec = SubproblemSpec(**{k[5:]: (z[k].item() if z[k].dtype.kind != "U" else str(z[k]))
                             for k in z.files if k.startswith("spec_")})
    keys = sorted({k.split("/")[0] for k in z.files if "/" in k})
    return spec, [data_from_record({f.split("/")[1]: z[f] for f in z.files
                                    if f.startswith(key + "/")}) for key in keys]


def test_piqp_solves_the_recorded_subproblems_as_the_reference_does() -> None:
    pytest.importorskip("piqp")
    spec, records = _recorded()
    ref = DirectSubproblem(spec, Scaling(), backend="clarabel")
    sub = DirectSubproblem(spec, Scaling(), backend="piqp")
    for d in records:  # the same workspace, updated with values only
        ref.update(d)
        J = ref.solve(SolverSettings(name="clarabel", eps=1e-10, max_iter=500)).cost_total
        sub.update(d)
        sol = sub.solve(default_settings("clarabel"))
        assert sub.last_problem is not None and sub.last_result is not None
        assert sol.status == "optimal"
        # both at 1e-8 of their own measures: objective and rows to 1e-6 (scaled units)
        assert abs(sol.cost_total - J) <= 1e-6 * max(1.0, abs(J))
        assert violation(sub.last_problem, sub.last_result.z) <= 1e-6
        backend = sub.backend(default_settings("clarabel"))
        assert backend.emitted() == sub.last_problem.tags()


def test_kept_scaling_solves_the_recorded_sequence_as_the_reference_does() -> None:
    """``reuse_scaling`` (the controller's PIQP): the Ruiz scaling of the first subproblem
    kept through the updates of a closed loop's sequence; every solve still accurate and at
    the reference's objective (the same measures as above)."""
    pytest.importorskip("piqp")
    spec, records = _recorded()
    ref = DirectSubproblem(spec, Scaling(), backend="clarabel")
    sub = DirectSubproblem(spec, Scaling(), backend="piqp")
    settings = SolverSettings(name="piqp", eps=1e-8, max_iter=250, reuse_scaling=True)
    for d in records:
        ref.update(d)
        J = ref.solve(SolverSettings(name="clarabel", eps=1e-10, max_iter=500)).cost_total
        sub.update(d)
        sol = sub.solve(settings)
        assert sol.status == "optimal"
        assert abs(sol.cost_total - J) <= 1e-6 * max(1.0, abs(J))
        assert sub.last_problem is not None and sub.last_result is not None
        assert violation(sub.last_problem, sub.last_result.z) <= 1e-6
    solver = sub.backend(settings)._solver  # type: ignore[attr-defined]
    assert solver.settings.preconditioner_reuse_on_update


def test_absent_piqp_is_one_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "piqp", None)  # import piqp raises ImportError
    spec, records = _recorded()
    sub = DirectSubproblem(spec, Scaling(), backend="piqp")
    sub.update(records[0])
    with pytest.raises(SubproblemError, match="pip install piqp"):
        sub.solve(default_settings("clarabel"))


def test_the_study_uses_the_direct_piqp_backend_when_installed() -> None:
    pytest.importorskip("piqp")
    vs, skipped = variants(["piqp"])
    assert [(v.name, v.backend) for v in vs] == [("piqp", "piqp")] and not skipped


def test_an_inaccurate_solve_is_solved_again_by_the_fallback() -> None:
    """A PIQP solve stopped at its iteration cap is solved again by the settings' fallback
    (Clarabel), whose solution is returned and counted; an accurate one is not."""
    from mpc_docking.opt.solvers import planner_solver_settings

    spec, records = _recorded()
    ref = DirectSubproblem(spec, Scaling())
    ref.update(records[0])
    expected = ref.solve(planner_solver_settings("clarabel"))
    sub = DirectSubproblem(spec, Scaling())
    settings = planner_solver_settings("piqp")
    assert settings.fallback == planner_solver_settings("clarabel")
    sub.update(records[0])
    sub.solve(settings)
    assert sub.fallback_solves == 0
    capped = SolverSettings(name="piqp", eps=1e-8, max_iter=2, fallback=settings.fallback)
    sub.update(records[0])
    sol = sub.solve(capped)
    assert sub.fallback_solves == 1 and sol.status == "optimal"
    assert sub.last_result is not None and sub.last_result.iterations > 2
    np.testing.assert_array_equal(sol.v, expected.v)
    with pytest.raises(ValueError, match="another solver"):
        SolverSettings(name="clarabel", fallback=planner_solver_settings("clarabel"))


def test_the_controller_solves_again_with_clarabel_what_piqp_ends_inaccurately(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The MPC's PIQP has Clarabel (the controller's settings) as its fallback.  With PIQP
    capped at 2 iterations every step's subproblem falls back, so the run is Clarabel's own
    run step for step, and the summary counts every re-solve (not as fallback steps)."""
    from dataclasses import replace

    from mpc_docking import load_scenario
    from mpc_docking.control import docking as controller
    from mpc_docking.sim.flight.manager import run_closed_loop

    settings = controller.mpc_solver_settings("piqp")
    assert settings.fallback == controller.mpc_solver_settings("clarabel")
    short = Path(__file__).resolve().parent / "data" / "short_docking.toml"
    sc = load_scenario(short)
    clarabel = run_closed_loop(sc, t_dock=200.0, mode="point", solver="clarabel")
    original = controller.mpc_solver_settings
    monkeypatch.setattr(controller, "mpc_solver_settings", lambda name: replace(
        original(name), max_iter=2) if name == "piqp" else original(name))
    piqp = run_closed_loop(sc, t_dock=200.0, mode="point", solver="piqp")
    s, c = piqp.summary, clarabel.summary
    assert s.solver == "piqp" and s.status == c.status == "point_reached", s.reason
    solves = int(np.sum(piqp.log["scp_iterations"]))  # one subproblem per SCP iteration
    assert s.steps == c.steps and solves >= s.steps and s.fallbacks == 0
    assert s.solver_fallback_solves == solves
    assert c.solver_fallback_solves == 0
    for key in ("force_lvlh_cmd", "torque_body_cmd"):
        np.testing.assert_array_equal(piqp.log[key], clarabel.log[key])
    assert s.cost == c.cost
