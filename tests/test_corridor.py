"""Approach corridor (issue 4): a cone around the target's rotating port axis near docking.

The short tumbling case (``tests/data/short_docking.toml``) slides along the 2 m keep-out
sphere for its last ~100 s and reaches the port from ~150 deg off the port axis 60 s
before docking: a 20 deg corridor over the last 40 s is violated by ~50 deg without the
constraint, and binds with it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from mpc_docking import load_scenario
from mpc_docking.control.docking import MpcController
from mpc_docking.guidance.docking import CorridorSettings, corridor_margin_deg
from mpc_docking.models.attitude import rotation_matrix
from mpc_docking.models.frames import lvlh_from_reference
from mpc_docking.nav.estimate import Estimate
from mpc_docking.opt.backends.cvxpy import CvxpyBackend
from mpc_docking.opt.blocks.corridor import corridor_violation
from mpc_docking.opt.direct import DirectSubproblem
from mpc_docking.opt.problem import ConeKind
from mpc_docking.opt.solvers import default_settings
from mpc_docking.sim.flight.manager import run_closed_loop
from mpc_docking.sim.flight.records import RunResult

FloatArray = NDArray[np.float64]
SHORT = Path(__file__).resolve().parent / "data" / "short_docking.toml"
T_DOCK = 200.0
CORRIDOR = CorridorSettings(half_angle_deg=20.0, active_time_s=40.0)
TRUTH_TOL_DEG = 0.05
"""Tolerance of the truth against the cone: the controller's model (HCW, LVLH-held thrust)
against the truth plant; measured 0.006 deg."""


def test_polyhedral_corridor_is_an_inner_approximation() -> None:
    """The OSQP formulation's 8 planes keep the solution inside the exact cone."""
    sc = load_scenario(SHORT)
    ctrl = MpcController(sc, t_dock=T_DOCK, corridor=CORRIDOR)
    m = ctrl.model
    est = Estimate(0.0, m.x0, m.xa0_servicer, m.xa0_target)
    ctrl.initialize(est)
    grid = ctrl.grid(0.0)
    ref, lin = ctrl._prepare(grid, est)
    data = lin(ref).data
    data.w_trust, data.penalty = 1e-3, 1e3
    sub = ctrl.subproblem
    sub.update(data)
    soc = sub.solve(default_settings("clarabel"))
    assert lin.corridor_axis is not None and lin.corridor_active is not None
    active = lin.corridor_active.astype(bool)
    assert 3 <= int(active.sum()) < grid.size
    assert not active[0] and active[-1]
    # the polyhedral form (the problem OSQP gets), solved here by Clarabel through cvxpy
    qp_clarabel = CvxpyBackend("CLARABEL", cones=frozenset({ConeKind.ZERO, ConeKind.NONNEG}))
    poly_sub = DirectSubproblem(sub.spec, sub.scaling, backend=qp_clarabel)
    poly_sub.update(data)
    sol = poly_sub.solve(default_settings("clarabel"))
    for s in (soc, sol):
        assert s.corridor_slack_m is not None and np.max(s.corridor_slack_m) < 1e-8
        assert np.max(corridor_violation(s.x[active, :3], lin.corridor_axis[active],
                                         CORRIDOR.tan)) < 1e-7
    # inner: the inscribed 8-gon touches the cone only at its vertices
    margins = corridor_margin_deg(sol.x[active, :3], lin.corridor_axis[active], 20.0)
    assert np.max(margins) <= 1e-6
    # the SOC one binds (on the boundary at the first active node); the inner one costs more
    assert np.max(corridor_margin_deg(soc.x[active, :3], lin.corridor_axis[active], 20.0)) \
        == pytest.approx(0.0, abs=1e-4)
    assert sol.cost_total >= soc.cost_total - 1e-9


def _truth_margins(r: RunResult, half_angle_deg: float) -> tuple[FloatArray, FloatArray]:
    """Step-end times and truth margins (deg) recomputed from the log."""
    sc = load_scenario(SHORT)
    log = r.log
    t_end = log["t"] + sc.mpc.control_period_s
    C = lvlh_from_reference(t_end, sc.orbit.mean_motion_radps, sc.attitude_frame)
    assert sc.target.body is not None
    axis = (C @ rotation_matrix(log["xa_target"][:, 3:])) @ np.array(
        sc.target.body.docking_point_body_m)
    return t_end, corridor_margin_deg(log["rho"], axis, half_angle_deg)


@pytest.fixture(scope="module")
def runs() -> tuple[RunResult, RunResult]:
    sc = load_scenario(SHORT)
    return (run_closed_loop(sc, t_dock=T_DOCK, mode="point"),
            run_closed_loop(sc, t_dock=T_DOCK, mode="point", corridor=CORRIDOR))


@pytest.mark.slow
def test_closed_loop_with_corridor_docks_inside_the_cone(
        runs: tuple[RunResult, RunResult]) -> None:
    free, cone = runs
    sc = load_scenario(SHORT)
    s = cone.summary
    # point mode: the docking points meet (the ports are not required to align)
    assert s.status == "point_reached", s.reason
    assert s.fallbacks == 0
    assert s.docking_position_error_m <= sc.capture.position_tol_m
    assert s.min_separation_m >= s.keepout_m
    t_end, margin = _truth_margins(cone, 20.0)
    active = t_end >= T_DOCK - CORRIDOR.active_time_s - 1e-9
    assert int(active.sum()) >= 8
    # the logged margin (truth LVLH basis) is the recomputed one, NaN where inactive
    logged = cone.log["corridor_margin_deg"]
    assert np.all(np.isnan(logged[~active])) and np.all(np.isfinite(logged[active]))
    np.testing.assert_allclose(logged[active], margin[active], atol=1e-3)
    assert np.max(margin[active]) <= TRUTH_TOL_DEG
    # the constraint binds: at the start of the active part the servicer is on the boundary
    assert np.max(margin[active]) >= -0.5
    # without the corridor, the same check is violated by tens of degrees
    t_free, margin_free = _truth_margins(free, 20.0)
    assert free.summary.status == "point_reached"
    assert np.max(margin_free[t_free >= T_DOCK - CORRIDOR.active_time_s - 1e-9]) > 20.0
    assert "corridor_margin_deg" not in free.log
