"""OSQP on the 6-DOF convex subproblem: same solution as Clarabel, the iteration cap, planner
convergence, the staged solve."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.guidance.planner import Planner
from mpc_docking.opt.backends.osqp import OsqpBackend, staged_osqp_solve
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import SubproblemError
from mpc_docking.opt.scp import ScpSettings
from mpc_docking.opt.solvers import SolverSettings, default_settings

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "michael2013_tumbling.toml"
CLARABEL = SolverSettings(name="clarabel", eps=1e-8)
# the recorded subproblem needs ~6e3 ADMM iterations cold: allow them (the default 5e3
# limit would accept it as optimal_inaccurate)
OSQP = replace(default_settings("osqp"), max_iter=20000)


@pytest.fixture(scope="module")
def mid_scp() -> DirectSubproblem:
    """The subproblem of the 5th SCP iteration of the paper case at N = 50 (Clarabel run).

    The subproblem keeps the data of its last update."""
    sc = load_scenario(SCENARIO)
    planner = Planner(sc, 50, "clarabel", ScpSettings(max_iterations=5))
    planner.plan_fixed_tf(420.0)
    return planner.subproblem


def test_osqp_and_clarabel_give_the_same_subproblem_solution(mid_scp: DirectSubproblem) -> None:
    ref = mid_scp.solve(CLARABEL)
    sol = mid_scp.solve(OSQP)
    assert sol.status == "optimal"
    # measured: objective 1e-10 relative, thrust 6e-9 N, torque 1e-9 N m, position 4e-7 m
    # (OSQP's polished point; Clarabel's interior point at 1e-8)
    assert sol.cost_total == pytest.approx(ref.cost_total, rel=1e-7)
    assert sol.cost == pytest.approx(ref.cost, rel=1e-7)
    np.testing.assert_allclose(sol.v, ref.v, rtol=0.0, atol=1e-7)
    assert sol.m is not None and ref.m is not None and sol.xa is not None and ref.xa is not None
    np.testing.assert_allclose(sol.m, ref.m, rtol=0.0, atol=1e-7)
    np.testing.assert_allclose(sol.x[:, :3], ref.x[:, :3], rtol=0.0, atol=1e-5)
    np.testing.assert_allclose(sol.xa, ref.xa, rtol=0.0, atol=1e-6)
    # the exact penalties are inactive: slacks zero in both (OSQP's slacks are polished zeros)
    assert sol.penalty_l1 <= 1e-10 and ref.penalty_l1 <= 1e-10
    np.testing.assert_allclose(sol.terminal_slack, 0.0, atol=1e-10)
    # a re-solve of the same data gives the same point
    again = mid_scp.solve(OSQP)
    np.testing.assert_allclose(again.v, sol.v, rtol=0.0, atol=1e-9)


def test_iteration_limit_is_accepted_only_with_small_residuals(
    mid_scp: DirectSubproblem,
) -> None:
    """The plain ADMM (no active-set KKT polish, ``kkt_steps = None``, and no row scaling,
    with which 30 iterations already solve the first, 1e-3 stage): a solve ended by the
    iteration cap before any stage is used only when its residuals are below
    accept_residual."""
    strict = SolverSettings(name="osqp", eps=1e-5, max_iter=30)
    plain = OsqpBackend()
    plain.kkt_steps, plain.row_scale = None, {}
    sub = DirectSubproblem(mid_scp.spec, mid_scp.scaling, backend=plain)
    assert mid_scp._data is not None
    sub.update(mid_scp._data)
    with pytest.raises(SubproblemError, match="osqp returned status"):
        sub.solve(strict)
    lenient = replace(strict, accept_residual=1e3)
    sol = sub.solve(lenient)
    assert sol.status == "optimal_inaccurate" and sol.iterations == 30
    # the default backend (dynamics rows scaled): a cap reached after its 1e-3 stage is
    # solved gives a capped solve that is used, as inaccurate (the SCP's merit test guards
    # it); on this subproblem that stage takes 60-100 iterations (measured; 30 on the
    # subproblems of iterations 4, 6 and 8)
    scaled = DirectSubproblem(mid_scp.spec, mid_scp.scaling)
    scaled.update(mid_scp._data)
    assert scaled.solve(replace(strict, max_iter=100)).status == "optimal_inaccurate"


def test_settings_pass_polishing_and_ignore_dpp() -> None:
    opts = SolverSettings(name="osqp", ignore_dpp=True).cvxpy_options()
    assert opts["polishing"] is True and "polish" not in opts and opts["ignore_dpp"] is True
    assert "ignore_dpp" not in SolverSettings(name="clarabel").cvxpy_options()
    assert SolverSettings(name="clarabel", ignore_dpp=True).cvxpy_options()["ignore_dpp"]
    with pytest.raises(ValueError):
        SolverSettings(name="osqp", accept_residual=-1.0)


@pytest.mark.parametrize("n_intervals", [50, 210])
@pytest.mark.slow
def test_osqp_planner_converges_to_the_clarabel_plan(n_intervals: int) -> None:
    # N = 210, the grid, through the coarse grid (coarse-to-fine); both solvers
    # converge to the same local optimum (measured 2.1e-5 / 8.6e-6 relative: each stops at
    # the SCP's tolerances, not at the same point)
    sc = load_scenario(SCENARIO)
    clarabel = Planner(sc, n_intervals, "clarabel").plan_fixed_tf(420.0)
    osqp = Planner(sc, n_intervals, "osqp").plan_fixed_tf(420.0)
    assert clarabel.scp.converged and osqp.scp.converged
    assert osqp.scp.max_violation <= 1e-8
    assert osqp.cost == pytest.approx(clarabel.cost, rel=1e-4)
    assert np.min(np.linalg.norm(osqp.trajectory.x[:, :3], axis=1)) >= 2.0 - 1e-8


class _ScriptedOsqp:
    """An OSQP workspace stand-in that returns scripted results, one per ``solve``.

    Each script entry: ``(status_val, iterations, prim_res, dual_res, polish_ok)``."""

    def __init__(self, script: list[tuple[int, int, float, float, bool]]) -> None:
        self.script = list(script)
        self.limits: list[tuple[float, int]] = []

    def update_settings(self, eps_abs: float, eps_rel: float, max_iter: int) -> None:
        self.limits.append((eps_abs, max_iter))

    def solve(self, raise_error: bool = False) -> SimpleNamespace:
        status, iters, prim, dual, polish_ok = self.script.pop(0)
        text = {1: "solved", 7: "maximum iterations reached"}[status]
        info = SimpleNamespace(status_val=status, status=text, iter=iters, prim_res=prim,
                               dual_res=dual, status_polish=1 if polish_ok else -1)
        return SimpleNamespace(info=info, x=np.zeros(2), y=np.zeros(3))


STAGES = [1e-3, 1e-4, 1e-5]
BOUNDS = (np.zeros(3), np.ones(3))
SOLVED, CAPPED = 1, 7


def test_staged_osqp_solve_reports_a_loose_stage_cut_by_the_cap_as_inaccurate() -> None:
    """A stage looser than ``eps`` solved, then the cap: a solution to 1e-3 only --
    ``optimal_inaccurate`` (the SCP does not take it as converged), never ``optimal``; no
    rescue budget for it (the rescue is for solves that solved nothing)."""
    settings = SolverSettings(name="osqp", eps=1e-5, max_iter=100, accept_residual=1e-6,
                              max_iter_rescue=500)
    ws = _ScriptedOsqp([(SOLVED, 60, 1e-3, 1e-3, False), (CAPPED, 40, 1e-4, 1e-4, False)])
    _, used, outcome = staged_osqp_solve(ws, STAGES, settings, *BOUNDS, 100)
    assert (used, outcome) == (100, "optimal_inaccurate")
    assert ws.limits == [(1e-3, 100), (1e-4, 40)]


def test_staged_osqp_solve_rescues_a_capped_solve_once_then_fails() -> None:
    settings = SolverSettings(name="osqp", eps=1e-5, max_iter=100, accept_residual=1e-6,
                              max_iter_rescue=500)
    # capped with large residuals: the budget rises to 500 and the same stage goes on
    ws = _ScriptedOsqp([(CAPPED, 100, 1e-2, 1e-2, False), (SOLVED, 200, 1e-10, 1e-10, True)])
    _, used, outcome = staged_osqp_solve(ws, STAGES, settings, *BOUNDS, 100)
    assert (used, outcome) == (300, "optimal")  # the polished point is a KKT point
    assert ws.limits == [(1e-3, 100), (1e-3, 400)]
    # never solved within the rescue budget either: a failure, OSQP's status text
    ws = _ScriptedOsqp([(CAPPED, 100, 1e-2, 1e-2, False), (CAPPED, 400, 1e-3, 1e-3, False)])
    _, used, outcome = staged_osqp_solve(ws, STAGES, settings, *BOUNDS, 100)
    assert (used, outcome) == (500, "maximum iterations reached")
    # capped with residuals below accept_residual: used as it is
    ws = _ScriptedOsqp([(CAPPED, 100, 1e-7, 1e-7, False)])
    assert staged_osqp_solve(ws, STAGES, settings, *BOUNDS, 100)[2] == "optimal_inaccurate"
    # the last stage solved: optimal whatever the polish says
    ws = _ScriptedOsqp([(SOLVED, 10, 1e-3, 1e-3, False), (SOLVED, 10, 1e-4, 1e-4, False),
                        (SOLVED, 10, 1e-5, 1e-5, False)])
    assert staged_osqp_solve(ws, STAGES, settings, *BOUNDS, 100)[1:] == (30, "optimal")
