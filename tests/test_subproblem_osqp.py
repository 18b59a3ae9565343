"""OSQP on the 6-DOF convex subproblem: same solution as Clarabel, planner convergence, DPP."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mpc_docking import load_scenario
from mpc_docking.opt.scp import ScpSettings
from mpc_docking.opt.solvers import SolverSettings, default_settings
from mpc_docking.opt.subproblem import (
    ConvexSubproblem,
    Scaling,
    SubproblemError,
    SubproblemSpec,
    _Formulation,
)
from mpc_docking.planner import Planner

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "michael2013_tumbling.toml"
CLARABEL = SolverSettings(name="clarabel", eps=1e-8)
# the recorded subproblem needs ~6e3 ADMM iterations cold: allow them (the default 5e3
# limit would accept it as optimal_inaccurate)
OSQP = replace(default_settings("osqp"), max_iter=20000)


@pytest.fixture(scope="module")
def mid_scp() -> ConvexSubproblem:
    """The subproblem of the 5th SCP iteration of the paper case at N = 50 (Clarabel run).

    The subproblem keeps the data of its last update; every formulation compiled later is
    assigned from it."""
    sc = load_scenario(SCENARIO)
    planner = Planner(sc, 50, "clarabel", ScpSettings(max_iterations=5))
    planner.plan_fixed_tf(420.0)
    return planner.subproblem


@pytest.mark.parametrize(
    "spec",
    [
        SubproblemSpec(n_intervals=10),
        SubproblemSpec(n_intervals=10, terminal="synchronized", virtual_control=True),
        SubproblemSpec(n_intervals=10, attitude=False, thrust_box="lvlh", keepout=False,
                       terminal="state", thrust_cost="l2"),
        SubproblemSpec(n_intervals=10, attitude=False, thrust_box="lvlh", keepout=False,
                       terminal="state", thrust_cost="l1"),
        SubproblemSpec(n_intervals=10, attitude=False, thrust_box="lvlh", keepout=False,
                       terminal="state"),
    ],
)
def test_every_formulation_is_dpp(spec: SubproblemSpec) -> None:
    sub = ConvexSubproblem(spec)
    assert sub.is_dpp("clarabel") and sub.is_dpp("osqp") and sub.is_dpp()


def test_osqp_and_clarabel_give_the_same_subproblem_solution(mid_scp: ConvexSubproblem) -> None:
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
    mid_scp: ConvexSubproblem,
) -> None:
    strict = SolverSettings(name="osqp", eps=1e-5, max_iter=30)
    sub = ConvexSubproblem(mid_scp.spec)
    assert mid_scp._data is not None
    sub.update(mid_scp._data)
    with pytest.raises(SubproblemError, match="user_limit"):
        sub.solve(strict)
    lenient = replace(strict, accept_residual=1e3)
    sol = sub.solve(lenient)
    assert sol.status == "optimal_inaccurate" and sol.iterations == 30


def test_compensated_variable_scaling_keeps_the_problem(mid_scp: ConvexSubproblem) -> None:
    # the formulation's variable units are a change of variables only: the trust region,
    # the penalties and the reported slacks stay in the public scaling
    ref = mid_scp.solve(CLARABEL)
    sub = ConvexSubproblem(mid_scp.spec)
    odd = Scaling(position_m=0.5, velocity_mps=0.02, force_N=0.02, rate_radps=0.002,
                  torque_Nm=0.02)
    sub._forms["clarabel"] = _Formulation(odd, slack_units=True)
    sub._compiled.clear()
    assert mid_scp._data is not None
    sub.update(mid_scp._data)
    assert sub.is_dpp("clarabel")
    sol = sub.solve(CLARABEL)
    assert sol.cost_total == pytest.approx(ref.cost_total, rel=1e-7)
    np.testing.assert_allclose(sol.v, ref.v, rtol=0.0, atol=1e-7)
    assert sol.penalty_l1 <= 1e-9


def test_settings_pass_polishing_and_ignore_dpp() -> None:
    opts = SolverSettings(name="osqp", ignore_dpp=True).cvxpy_options()
    assert opts["polishing"] is True and "polish" not in opts and opts["ignore_dpp"] is True
    assert "ignore_dpp" not in SolverSettings(name="clarabel").cvxpy_options()
    assert SolverSettings(name="clarabel", ignore_dpp=True).cvxpy_options()["ignore_dpp"]
    with pytest.raises(ValueError):
        SolverSettings(name="osqp", accept_residual=-1.0)


@pytest.mark.parametrize("n_intervals", [50, 210])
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
